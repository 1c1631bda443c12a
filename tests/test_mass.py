"""Mass matrices: consistent (eq. 12) and row-sum lumped (eq. 19)."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.mass import consistent_mass, lumped_mass

from .helpers import element_for, make_mesh, with_zones


def rho(x):
    return 2.0 + x[0]


def bases(kind, which, vector=False):
    m = with_zones(make_mesh(kind, 6, 0.0 if kind == "line" else 0.2, 4))
    e = element_for(kind)
    if vector:
        e = skfem.ElementVector(e)
    if which == "fe":
        return m, skfem.Basis(m, e)
    if which == "mf":
        return m, MeshfreeBasis(m, e, intorder=4)
    return m, [skfem.Basis(m, e, elements="fe"), MeshfreeBasis(m, e, elements="mf",
                                                                intorder=4)]


def exact_mass(m, kind):
    """int rho over the (jittered) mesh, with a high-order FE quadrature."""
    b = skfem.Basis(m, element_for(kind), intorder=4)
    return skfem.Functional(lambda w: rho(w.x)).assemble(b)


@pytest.mark.parametrize("kind", ["line", "quad", "tri", "hex"])
@pytest.mark.parametrize("which", ["fe", "mf", "coupled"])
def test_lumped_is_row_sum_and_integrates_rho(kind, which):
    m, b = bases(kind, which)
    M = consistent_mass(b, rho)
    ml = lumped_mass(b, rho)
    assert np.allclose(M @ np.ones(M.shape[0]), ml, rtol=1e-12, atol=1e-15)
    assert np.isclose(ml.sum(), exact_mass(m, kind), rtol=1e-12)
    assert abs(M - M.T).max() < 1e-15 * abs(M).max() + 1e-18


@pytest.mark.parametrize("which", ["fe", "mf", "coupled"])
def test_vector_mass_per_component(which):
    m, b = bases("quad", which, vector=True)
    ml = lumped_mass(b, 3.0)
    M = consistent_mass(b, 3.0)
    nd = skfem.Basis(m, skfem.ElementVector(element_for("quad"))).nodal_dofs
    for c in range(2):
        assert np.isclose(ml[nd[c]].sum(), 3.0, rtol=1e-12)
    assert np.allclose(M @ np.ones(M.shape[0]), ml, rtol=1e-12)


@pytest.mark.parametrize("kind", ["line", "quad"])
def test_vector_lumped_mass_is_the_scalar_one_per_component(kind):
    """A vector meshfree basis' lumped mass is, component by component, the
    scalar basis' (also for ``ElementVector`` of a 1D element, whose local
    functions carry their component axis of length 1)."""
    import warnings

    from skfem_meshfree import NonBilinearFormWarning
    m = with_zones(make_mesh(kind, 6, 0.0 if kind == "line" else 0.2, 4))
    e = element_for(kind)
    scalar = MeshfreeBasis(m, e, intorder=4)
    vector = MeshfreeBasis(m, skfem.ElementVector(e), intorder=4)
    assert np.asarray(vector.basis[0][0]).shape[0] == m.dim()
    with warnings.catch_warnings():  # fast or generic assembly, the same masses
        warnings.simplefilter("ignore", NonBilinearFormWarning)
        ml = lumped_mass(vector, rho)
        M = consistent_mass(vector, rho)
    ref = lumped_mass(scalar, rho)
    assert (ml > 0).all()
    for c in range(m.dim()):
        assert np.allclose(ml[vector.nodal_dofs[c]], ref, rtol=1e-12, atol=1e-15)
    assert np.allclose(M @ np.ones(M.shape[0]), ml, rtol=1e-12, atol=1e-15)
