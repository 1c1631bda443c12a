"""Shared set-up of the explicit tests: elements, bases, the Taylor bar."""
import skfem

from skfem_meshfree import MeshfreeBasis

from ..helpers import with_zones

STEEL = dict(E=200e3, nu=0.3)
SY = 250.0


def vec(kind):
    return skfem.ElementVector({"line": skfem.ElementLineP1, "quad": skfem.ElementQuad1,
                                "hex": skfem.ElementHex1, "tri": skfem.ElementTriP1}[kind]())


def bases_of(m, kind, model, support=2.0, integration="lbi"):
    """FE-only, pure meshfree or coupled (FE x < 0.4) bases on mesh m."""
    e = vec(kind)
    if model == "fe":
        return [skfem.Basis(m, e, intorder=3)]
    if model == "mf":
        return [MeshfreeBasis(m, e, support=support, integration=integration,
                              intorder=3 if integration == "gauss" else None)]
    m = with_zones(m)
    return [skfem.Basis(m, e, elements="fe", intorder=3),
            MeshfreeBasis(m, e, elements="mf", support=support, integration=integration,
                          intorder=3 if integration == "gauss" else None)]


def _taylor(model, penalty=0.1):
    """The Taylor bar's coarse level, with the wall's penalty factor at which
    these tests' figures were measured (Contact's default 0.1; the example
    itself uses 1, ``WALL_PENALTY``)."""
    from ..helpers import load_example
    tb = load_example("taylor_bar")
    tb.WALL_PENALTY = penalty
    return tb, tb.build(1, model)

