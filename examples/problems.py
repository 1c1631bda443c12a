"""Benchmark problems with exact solutions, solved by any model of the package.

- ``beam``: the Timoshenko cantilever (plane stress, E = 3e7, nu = 0.3, L = 48,
  D = 12, P = 1000): exact displacements imposed at x = 0, the parabolic shear
  traction at x = L; exact tip deflection u_y(L, 0) = -0.0089000.
- ``plate``: the plate with a hole (Kirsch), from ``quickstart.py``.
- ``poisson``: -Laplace u = f on the unit square, u = sin(pi x) sin(pi y).
- ``poisson_smooth``: the same with u = exp(x) sin(2 y) + x y^2 and its
  (nonhomogeneous) boundary values, by ``condense`` on the FE nodes or by
  Nitsche's method (``skfem_meshfree.nitsche``); a solution without the
  symmetries that make n = 1, c = 2 superconvergent on sin(pi x) sin(pi y).

Models (``MODELS``): scikit-fem FE Q1 and Q2; RK (n = 1 unless ``order``) on the
whole mesh with Gauss 2 x 2 or 4 x 4, SCNI or LBI; and a coupled FE/LBI model
(meshfree where ``mf_zone`` says).  Meshfree models use ``boundary="fe"``
(eq. 17), so Dirichlet data go through plain ``condense``.

Errors are measured on the true fields: displacements and their pointwise
gradients at 4 x 4 Gauss points per cell (for RK, a Gauss basis with the same
particles and supports), relative L2 and energy norms.

A module, not a script: ``tests/test_convergence.py`` and
``benchmarks/speed_vs_error.py`` import it (``load_example``); it writes no
files.
"""
import importlib.util
import time
from pathlib import Path

import numpy as np
import skfem
from skfem.helpers import ddot, dot, grad, sym_grad
from skfem.models.elasticity import linear_elasticity, linear_stress
from skfem.models.poisson import laplace

from skfem_meshfree import MeshfreeBasis, MeshfreeFacetBasis
from skfem_meshfree.nitsche import nitsche_laplace, nitsche_laplace_load

HERE = Path(__file__).parent

MODELS = {
    "FE Q1": {"kind": "fe", "elem": "q1"},
    "FE Q2": {"kind": "fe", "elem": "q2"},
    "RK Gauss 2x2": {"kind": "mf", "integration": "gauss", "intorder": 3},
    "RK Gauss 4x4": {"kind": "mf", "integration": "gauss", "intorder": 7},
    "RK SCNI": {"kind": "mf", "integration": "scni"},
    "RK LBI": {"kind": "mf", "integration": "lbi"},
    "FE/LBI coupled": {"kind": "coupled", "integration": "lbi"},
}
#: variants run by tests and the README, not by the speed-vs-error study
VARIANTS = {
    "RK LBI 1-point sides": {"kind": "mf", "integration": "lbi", "segment_points": 1},
}
ALL_MODELS = {**MODELS, **VARIANTS}
EVAL_ORDER = 7  # 4 x 4 Gauss points per cell
#: sparse direct solver for every model: SuperLU with a symmetric ordering
#: (5x faster than the default COLAMD on the RK systems, which are symmetric)
SOLVER = skfem.solver_direct_scipy(permc_spec="MMD_AT_PLUS_A")


def load_example(name):
    """``examples/<name>.py`` as a fresh module, from any working directory.

    The one loader of the example scripts (they are not a package):
    ``tests/helpers.py`` and the benchmarks use this one.
    """
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# -- Timoshenko beam -----------------------------------------------------------

class Beam:
    E, NU, L, D, P = 3e7, 0.3, 48.0, 12.0, 1000.0
    I = D ** 3 / 12
    MU = E / (2 * (1 + NU))
    LAM = E * NU / (1 - NU ** 2)  # plane stress
    TIP = -0.0089000

    def u(self, x):
        E, NU, L, D, P, I = self.E, self.NU, self.L, self.D, self.P, self.I
        X, Y = x[0], x[1]
        ux = P * Y / (6 * E * I) * ((6 * L - 3 * X) * X + (2 + NU) * (Y ** 2 - D ** 2 / 4))
        uy = -P / (6 * E * I) * (3 * NU * Y ** 2 * (L - X) + (4 + 5 * NU) * D ** 2 * X / 4
                                 + (3 * L - X) * X ** 2)
        return np.array([ux, uy])

    def stress(self, x):
        X, Y = x[0], x[1]
        sxx = self.P * (self.L - X) * Y / self.I
        sxy = -self.P / (2 * self.I) * (self.D ** 2 / 4 - Y ** 2)
        return sxx, 0.0 * sxx, sxy

    def mesh(self, nx, ny):
        m = skfem.MeshQuad1.init_tensor(np.linspace(0, self.L, nx + 1),
                                        np.linspace(-self.D / 2, self.D / 2, ny + 1))
        return m.with_boundaries({"left": lambda x: np.isclose(x[0], 0.0),
                                  "right": lambda x: np.isclose(x[0], self.L)})

    def mf_zone(self, mid):
        """Coupled model: meshfree next to the clamped end, x < L / 3."""
        return mid[0] < self.L / 3


class Plate:
    """The quarter plate with a hole of quickstart.py."""

    def __init__(self):
        self.q = load_example("quickstart")
        self.MU, self.LAM = self.q.MU, self.q.LAM
        self.E, self.NU = self.q.E, self.q.NU

    def u(self, x):
        return self.q.exact_displacement(x)

    def stress(self, x):
        return self.q.exact_stress(x)

    def mesh(self, nr, nt):
        return self.q.plate_mesh(nr, nt)

    def mf_zone(self, mid):
        return np.hypot(*mid) < 2.0


def _strain(prob, x):
    sxx, syy, sxy = prob.stress(x)
    E, NU = prob.E, prob.NU
    exx, eyy, exy = (sxx - NU * syy) / E, (syy - NU * sxx) / E, (1 + NU) / E * sxy
    return np.array([[exx, exy], [exy, eyy]])


def _make(mesh, model, order, support, vector, mf_mask):
    """Bases of a model: FE (maybe Q2), pure RK, or coupled FE/RK."""
    cfg = ALL_MODELS[model]
    scal = skfem.ElementQuad2() if cfg.get("elem") == "q2" else skfem.ElementQuad1()
    e = skfem.ElementVector(scal) if vector else scal
    if cfg["kind"] == "fe":
        b = skfem.Basis(mesh, e)
        ev = [skfem.Basis(mesh, e, intorder=EVAL_ORDER)]
        return [b], ev, b
    opts = {k: cfg[k] for k in ("integration", "intorder", "segment_points") if k in cfg}
    if cfg["kind"] == "mf":
        mf = MeshfreeBasis(mesh, e, order=order, support=support, **opts)
        ev = [MeshfreeBasis(mesh, e, order=order, support=support, integration="gauss",
                            intorder=EVAL_ORDER)]
        return [mf], ev, mf
    mid = mesh.p[:, mesh.t].mean(axis=1)
    mfe = np.nonzero(mf_mask(mid))[0]
    fee = np.setdiff1d(np.arange(mesh.nelements), mfe)
    fe = skfem.Basis(mesh, e, elements=fee)
    mf = MeshfreeBasis(mesh, e, elements=mfe, order=order, support=support, **opts)
    ev = [skfem.Basis(mesh, e, elements=fee, intorder=EVAL_ORDER),
          MeshfreeBasis(mesh, e, elements=mfe, order=order, support=support,
                        integration="gauss", intorder=EVAL_ORDER)]
    return [fe, mf], ev, mf


def _dirichlet_values(basis, fun):
    """Values of ``fun`` at every DOF location (Lagrange DOFs: nodal values)."""
    x = np.zeros(basis.N)
    for c, ix in enumerate(basis.split_indices()):
        x[ix] = fun(basis.doflocs[:, ix])[c]
    return x


def solve_elastic(prob, mesh, model, order=1, support=2.0):
    """Solve one elasticity problem; returns errors, DOFs and timings."""
    t0 = time.perf_counter()
    bases, ev, main = _make(mesh, model, order, support, True, prob.mf_zone)
    t1 = time.perf_counter()
    K = skfem.asm(linear_elasticity(prob.LAM, prob.MU), bases)
    e = bases[0].elem
    if isinstance(prob, Beam):
        traction_facets = mesh.boundaries["right"]
        dir_dofs = bases[0].get_dofs("left").flatten()
    else:
        bf = mesh.boundary_facets()
        mid = mesh.p[:, mesh.facets[:, bf]].mean(axis=1)
        traction_facets = bf[np.isclose(mid[0], prob.q.L) | np.isclose(mid[1], prob.q.L)]
        dir_dofs = np.concatenate([bases[0].get_dofs("left").all("u^1"),
                                   bases[0].get_dofs("bottom").all("u^2")])
    fb = skfem.FacetBasis(mesh, e, facets=traction_facets)

    @skfem.LinearForm
    def traction(v, w):
        sxx, syy, sxy = prob.stress(w.x)
        n = w.n
        return (sxx * n[0] + sxy * n[1]) * v[0] + (sxy * n[0] + syy * n[1]) * v[1]

    f = skfem.asm(traction, fb)
    t2 = time.perf_counter()
    g = _dirichlet_values(skfem.Basis(mesh, e), prob.u)
    d = skfem.solve(*skfem.condense(K, f, x=g, D=dir_dofs), solver=SOLVER)
    t3 = time.perf_counter()

    @skfem.Functional
    def l2(w):
        r = w["uh"] - prob.u(w.x)
        return dot(r, r)

    @skfem.Functional
    def l2n(w):
        u = prob.u(w.x)
        return dot(u, u)

    @skfem.Functional
    def en(w):
        r = sym_grad(w["uh"]) - _strain(prob, w.x)
        return ddot(linear_stress(prob.LAM, prob.MU)(r), r)

    @skfem.Functional
    def enn(w):
        r = _strain(prob, w.x)
        return ddot(linear_stress(prob.LAM, prob.MU)(r), r)

    e2 = sum(l2.assemble(b, uh=b.interpolate(d)) for b in ev)
    n2 = sum(l2n.assemble(b) for b in ev)
    ee = sum(en.assemble(b, uh=b.interpolate(d)) for b in ev)
    ne = sum(enn.assemble(b) for b in ev)
    out = {"model": model, "order": order, "support": support, "dofs": int(K.shape[0]),
           "l2": float(np.sqrt(e2 / n2)), "energy": float(np.sqrt(ee / ne)),
           "time_basis": t1 - t0, "time_asm": t2 - t1, "time_solve": t3 - t2,
           "time_total": t3 - t0, "strain_energy": float(0.5 * d @ (K @ d))}
    if isinstance(prob, Beam):
        tip = np.nonzero(np.isclose(mesh.p[0], prob.L) & np.isclose(mesh.p[1], 0.0))[0]
        out["tip"] = float(d[bases[0].nodal_dofs[1][tip[0]]]) if len(tip) else None
    else:
        node = int(np.argmin(np.hypot(mesh.p[0], mesh.p[1] - 1.0)))
        owner = main if ALL_MODELS[model]["kind"] != "fe" else bases[0]
        out["sxx_at_hole"] = float(_sxx_at_node(prob, owner, d, node))
    return out


def _sxx_at_node(prob, basis, d, node):
    x = basis.mesh.p[:, [node]]
    if isinstance(basis, MeshfreeBasis):
        _, G = basis.evaluate(x)
        du = [[float((Gd @ d[basis.nodal_dofs[c]])[0]) for Gd in G] for c in range(2)]
    else:
        e = np.nonzero((basis.mesh.t == node).any(axis=0))[0][:1]
        loc = basis.mapping.invF(x[:, :, None], tind=e)
        du = [[0.0, 0.0], [0.0, 0.0]]
        for k in range(basis.Nbfun):
            f = basis.elem.gbasis(basis.mapping, loc, k, tind=e)[0]
            dof = basis.element_dofs[k, e[0]]
            for c in range(2):
                for i in range(2):
                    du[c][i] += f.grad[c, i, 0, 0] * d[dof]
    exx, eyy = du[0][0], du[1][1]
    return 2 * prob.MU * exx + prob.LAM * (exx + eyy)


def _poisson_system(n, model, order, support, source):
    """Mesh, bases, stiffness and load of -Laplace u = source on the unit square
    (meshfree for 0.25 < x < 0.75 in coupled models)."""
    m = skfem.MeshQuad1.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    bases, ev, _ = _make(m, model, order, support, False,
                         lambda mid: (mid[0] > 0.25) & (mid[0] < 0.75))
    K = skfem.asm(laplace, bases)
    f = skfem.asm(skfem.LinearForm(lambda v, w: source(w.x) * v), bases)
    return m, bases, ev, K, f


def _poisson_errors(ev, d, ue, ge):
    """Squared L2 and H1-seminorm errors and norms of the exact solution."""
    l2 = skfem.Functional(lambda w: (w["uh"] - ue(w.x)) ** 2)
    h1 = skfem.Functional(lambda w: dot(grad(w["uh"]) - ge(w.x), grad(w["uh"]) - ge(w.x)))
    n2 = skfem.Functional(lambda w: ue(w.x) ** 2)
    g2 = skfem.Functional(lambda w: dot(ge(w.x), ge(w.x)))
    e2 = sum(l2.assemble(b, uh=b.interpolate(d)) for b in ev)
    h2 = sum(h1.assemble(b, uh=b.interpolate(d)) for b in ev)
    return e2, h2, sum(n2.assemble(b) for b in ev), sum(g2.assemble(b) for b in ev)


def solve_poisson(n, model, order=1, support=2.0):
    """-Laplace u = 2 pi^2 sin(pi x) sin(pi y) on the unit square, u = 0 on the
    boundary; returns relative L2 and energy (H1 seminorm) errors."""

    def ue(x):
        return np.sin(np.pi * x[0]) * np.sin(np.pi * x[1])

    def ge(x):
        return np.pi * np.array([np.cos(np.pi * x[0]) * np.sin(np.pi * x[1]),
                                 np.sin(np.pi * x[0]) * np.cos(np.pi * x[1])])

    t0 = time.perf_counter()
    m, bases, ev, K, f = _poisson_system(n, model, order, support,
                                         lambda x: 2 * np.pi ** 2 * ue(x))
    d = skfem.solve(*skfem.condense(K, f, D=bases[0].get_dofs()), solver=SOLVER)
    t1 = time.perf_counter()
    e2, h2, _, _ = _poisson_errors(ev, d, ue, ge)
    return {"model": model, "n": n, "dofs": int(K.shape[0]),
            "l2": float(np.sqrt(e2 / 0.25)),
            "energy": float(np.sqrt(h2 / (np.pi ** 2 / 2))), "time_total": t1 - t0}


def _smooth_exact(x):
    return np.exp(x[0]) * np.sin(2 * x[1]) + x[0] * x[1] ** 2


def _smooth_gradient(x):
    return np.array([np.exp(x[0]) * np.sin(2 * x[1]) + x[1] ** 2,
                     2 * np.exp(x[0]) * np.cos(2 * x[1]) + 2 * x[0] * x[1]])


def _boundary_facet_bases(m, bases):
    """A facet basis per zone for the mesh boundary: MeshfreeFacetBasis on
    meshfree zones, FacetBasis on the FE zone's boundary facets."""
    out = []
    bf = m.boundary_facets()
    for b in bases:
        if isinstance(b, MeshfreeBasis):
            out.append(MeshfreeFacetBasis(b))
        else:
            zone = np.zeros(m.nelements, dtype=bool)
            zone[b.tind] = True
            out.append(skfem.FacetBasis(m, b.elem, facets=bf[zone[m.f2t[0, bf]]]))
    return out


def solve_poisson_smooth(n, model, order=1, support=2.0, bc="nitsche", beta=100.0):
    """-Laplace u = f on the unit square with u = exp(x) sin(2y) + x y^2 and
    its boundary values, imposed by ``bc="nitsche"`` (weakly, on every
    boundary facet: a MeshfreeFacetBasis on meshfree facets, a FacetBasis on
    FE facets) or ``bc="condense"`` (nodal values on the FE nodes); returns
    relative L2 and energy (H1 seminorm) errors."""
    if bc not in ("nitsche", "condense"):
        raise ValueError(f"bc={bc!r}; use 'nitsche' or 'condense'.")
    t0 = time.perf_counter()
    m, bases, ev, K, f = _poisson_system(
        n, model, order, support,
        lambda x: 3 * np.exp(x[0]) * np.sin(2 * x[1]) - 2 * x[0])
    if bc == "nitsche":
        fbs = _boundary_facet_bases(m, bases)
        K = K + skfem.asm(nitsche_laplace(beta), fbs)
        f = f + skfem.asm(nitsche_laplace_load(_smooth_exact, beta), fbs)
        d = skfem.solve(K, f, solver=SOLVER)
    else:
        d = skfem.solve(*skfem.condense(K, f, x=_smooth_exact(bases[0].doflocs),
                                        D=bases[0].get_dofs()), solver=SOLVER)
    t1 = time.perf_counter()
    e2, h2, u2, du2 = _poisson_errors(ev, d, _smooth_exact, _smooth_gradient)
    return {"model": model, "n": n, "order": order, "support": support, "bc": bc,
            "dofs": int(K.shape[0]), "l2": float(np.sqrt(e2 / u2)),
            "energy": float(np.sqrt(h2 / du2)), "time_total": t1 - t0}


def rate(h, err, last=3):
    """Least-squares slope of log(err) against log(h) over the last points."""
    return float(np.polyfit(np.log(h[-last:]), np.log(err[-last:]), 1)[0])
