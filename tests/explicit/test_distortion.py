"""The fold check: corner Jacobians of FE cells, the Bernstein bound of hexahedra,
det F of a meshfree zone's interpolant at samples, and what a run does with a fold."""
import warnings

import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import InvertedElementError, LinearElastic, Model
from skfem_meshfree.explicit.distortion import (
    FoldCheck,
    bernstein_bound,
    corner_jacobians,
    jacobians,
)
from skfem_meshfree.explicit.errors import FoldWarning
from skfem_meshfree.tables import reference_lattice

VEC_Q1 = skfem.ElementVector(skfem.ElementQuad1())


def _dart(s, e):
    """A unit square's corners: (1, 1) pushed in to (s, s), (1, 0) and (0, 1)
    pulled out by e, so the cell keeps much of its area as its corner folds."""
    return np.array([[0.0, 0.0], [1 + e, -e], [s, s], [-e, 1 + e]]).T


def test_corner_jacobian_of_a_bilinear_quad_is_its_minimum():
    m = skfem.MeshQuad()
    rng = np.random.default_rng(3)
    dense = reference_lattice(m.elem(), 21)
    for _ in range(20):
        x = m.p + 0.35 * rng.standard_normal(m.p.shape)
        cj = corner_jacobians(x, m.t, m)
        assert np.isclose(cj.min(), jacobians(x, m.t, m.elem(), dense).min())


def test_hexahedron_bernstein_bound_is_below_every_value_and_corners_are_tets():
    h = skfem.MeshHex()
    e = h.elem()
    lattice = reference_lattice(e, 3)
    dense = reference_lattice(e, 9)
    rng = np.random.default_rng(1)
    for _ in range(10):
        x = h.p + 0.25 * rng.standard_normal(h.p.shape)
        J = jacobians(x, h.t, e, lattice)
        assert bernstein_bound(J)[0] <= jacobians(x, h.t, e, dense).min() + 1e-12
        # a corner's det J is 6 times its corner tetrahedron's signed volume
        cj = corner_jacobians(x, h.t, h)[0]
        X = e.doflocs
        for k in range(8):
            nb = [j for j in range(8) if np.abs(X[j] - X[k]).sum() == 1]
            edges = np.array([(x[:, j] - x[:, k]) * (X[j] - X[k]).sum() for j in nb])
            order = np.argsort([np.argmax(np.abs(X[j] - X[k])) for j in nb])
            assert np.isclose(cj[k], np.linalg.det(edges[order].T))
    # the unit cube (either orientation) is certified
    J = jacobians(h.p, h.t, e, lattice)
    assert bernstein_bound(J * np.sign(J[:, :1]))[0] > 0


def test_bernstein_coefficients_rebuild_the_triquadratic_det_j():
    """The coefficients are det J's own: the Bernstein sum at random points
    equals det J there (so the bound is the tight one, not merely a bound)."""
    from skfem_meshfree.explicit.distortion import _BERNSTEIN_1D
    h = skfem.MeshHex()
    e = h.elem()
    x = h.p + 0.25 * np.random.default_rng(2).standard_normal(h.p.shape)
    v = jacobians(x, h.t, e, reference_lattice(e, 3))[0].reshape(3, 3, 3)
    c = np.einsum("ai,bj,ck,ijk->abc", _BERNSTEIN_1D, _BERNSTEIN_1D, _BERNSTEIN_1D, v)
    X = np.random.default_rng(4).random((3, 50))

    def basis(t):
        return np.array([(1 - t) ** 2, 2 * t * (1 - t), t ** 2])
    rebuilt = np.einsum("abc,ap,bp,cp->p", c, basis(X[0]), basis(X[1]), basis(X[2]))
    assert np.allclose(rebuilt, jacobians(x, h.t, e, X)[0], atol=1e-13)
    assert bernstein_bound(v.reshape(1, -1))[0] == c.min()


def _one_quad_model(target, check_every=1):
    """One quad, every node driven at constant velocity to ``target`` (2, 4) at t = 1."""
    m = skfem.MeshQuad()
    fe = skfem.Basis(m, VEC_Q1, intorder=3)
    model = Model([fe], material=LinearElastic(E=1.0, nu=0.3), density=1.0)
    vel = (target - m.p)  # per node, reaches the target at t = 1
    for comp in range(2):
        model.fix(fe.nodal_dofs[comp], velocity=vel[comp])
    return m, fe, model


def test_a_dart_quad_is_flagged_while_its_gauss_points_are_above_0_4():
    m, fe, model = _one_quad_model(_dart(0.4, 0.7))
    with pytest.raises(InvertedElementError) as info:
        model.run(1.0, dt=1e-3, progress=False, fold_check_every=1)
    err = info.value
    assert err.kind == "corner" and err.cell == 0 and err.zone == 0
    assert np.allclose(err.x, [1.0, 1.0]) and err.value <= 0
    # the fold of corner (1, 1) comes when it has moved half way: s = 0.5 at t = 5/6
    assert abs(err.time - 5 / 6) < 2e-3
    assert np.allclose(err.x_current, [0.5, 0.5], atol=2e-3)
    # the integration points do not see it: det F at the 2 x 2 Gauss points
    u = fe.interpolate(err.result.u)
    F = u.grad + np.eye(2)[:, :, None, None]
    detF = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    assert detF.min() > 0.4
    assert err.result.distortion["min_ratio"][-1] == err.value
    assert err.result.distortion["folded_cells"][-1] == 1
    assert "FE element 0" in str(err) and "X = [1. 1.]" in str(err)


def test_warn_mode_warns_once_per_cell_and_off_records_nothing():
    m, fe, model = _one_quad_model(_dart(0.45, 0.7))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = model.run(1.0, dt=1e-2, progress=False, fold_check="warn", fold_check_every=1,
                      energy_tolerance=None)
    folds = [w for w in caught if issubclass(w.category, FoldWarning)]
    assert len(folds) == 1
    h = r.distortion
    assert h["folded_cells"][0] == 0 and h["folded_cells"][-1] == 1
    assert np.all(np.diff(h["time"]) > 0) and h["min_ratio"][-1] < 0
    m, fe, model = _one_quad_model(_dart(0.45, 0.7))
    r = model.run(1.0, dt=1e-2, progress=False, fold_check="off", energy_tolerance=None)
    assert r.distortion == {}


def test_fold_check_refuses_unknown_modes():
    with pytest.raises(ValueError, match="fold_check='strict'"):
        FoldCheck([], "strict")


def test_meshfree_interpolant_fold_is_found_between_integration_points():
    """A meshfree zone whose interpolant folds at a cell corner (a surface node
    driven past its neighbours) is flagged by the samples (kind "sample")."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    mf = MeshfreeBasis(m, VEC_Q1, order=1, support=2.0)
    model = Model([mf], material=LinearElastic(E=1.0, nu=0.3), density=1.0)
    node = int(np.nonzero(np.isclose(m.p[0], 0.5) & np.isclose(m.p[1], 1.0))[0][0])
    vel = np.zeros((2, m.nvertices))
    vel[1, node] = -0.6  # down through the layer below it (h = 0.25)
    fixed = np.nonzero(np.isin(np.arange(m.nvertices), m.boundary_nodes()))[0]
    for comp in range(2):
        model.fix(mf.nodal_dofs[comp, fixed], velocity=vel[comp, fixed])
    with pytest.raises(InvertedElementError) as info:
        model.run(1.0, dt=2e-3, progress=False, fold_check_every=1)
    err = info.value
    assert err.kind == "sample" and err.zone == 0 and err.value <= 0
    assert "meshfree zone" in str(err)
    assert np.isfinite(err.result.distortion["min_det_F"]).all()
    assert np.isnan(err.result.distortion["min_ratio"]).all()


@pytest.mark.parametrize("mesh, elem", [
    (skfem.MeshTri, skfem.ElementTriP1()),
    (skfem.MeshTet, skfem.ElementTetP1()),
    (skfem.MeshHex, skfem.ElementHex1()),
])
def test_fold_check_on_simplices_and_hexahedra(mesh, elem):
    """det F of a simplex (exact) and a hexahedron's lattice: a vertex moved
    through the opposite side folds its cell; its history keeps the value."""
    m = mesh()
    b = skfem.Basis(m, skfem.ElementVector(elem), intorder=3)
    model = Model([b], material=LinearElastic(E=1.0, nu=0.3), density=1.0)
    fold = FoldCheck(model.zone_forces, "error", every=1)
    state = model.state
    fold.on_sample(state)  # the reference: every ratio 1
    assert fold.history["min_ratio"][0] == pytest.approx(1.0)
    k = int(np.argmax(m.p.sum(axis=0)))  # the vertex at the far corner
    state.d[k] = -1.2 * m.p[:, k]  # through the cell(s) to the other side
    with pytest.raises(InvertedElementError) as info:
        fold.on_sample(state)
    err = info.value
    assert err.kind == "corner" and err.value <= 0 and k in m.t[:, err.cell]
    assert fold.history["folded_cells"][-1] >= 1 and fold.history["min_ratio"][-1] <= 0


def test_warn_mode_reports_folds_in_every_zone():
    """Two FE bases, each with a cell driven to fold at a different time: one
    warning per zone, pointing at the caller's run() line."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 2, 3), np.linspace(0, 1, 2))
    m = m.with_subdomains({"a": lambda x: x[0] < 1, "b": lambda x: x[0] > 1})
    ba = skfem.Basis(m, VEC_Q1, elements="a", intorder=3)
    bb = skfem.Basis(m, VEC_Q1, elements="b", intorder=3)
    model = Model([ba, bb], material=LinearElastic(E=1.0, nu=0.3), density=1.0)
    vel = np.zeros_like(m.p)
    tl = int(np.nonzero(np.isclose(m.p[0], 0) & np.isclose(m.p[1], 1))[0][0])
    tr = int(np.nonzero(np.isclose(m.p[0], 2) & np.isclose(m.p[1], 1))[0][0])
    vel[:, tl] = [1.5, -1.5]   # a corner of cell a folds at t = 1/3
    vel[:, tr] = [-1.2, -1.2]  # one of cell b at t = 5/12 (cell a's Gauss point at 0.423)
    for comp in range(2):
        model.fix(ba.nodal_dofs[comp], velocity=vel[comp])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = model.run(0.42, dt=1e-3, progress=False, fold_check="warn", fold_check_every=1,
                      energy_tolerance=None)
    folds = [w for w in caught if issubclass(w.category, FoldWarning)]
    assert ["zone 0" in str(w.message) for w in folds] == [True, False]
    assert ["t = 0.334" in str(w.message) for w in folds] == [True, False]
    assert all(w.filename == __file__ for w in folds)
    assert list(r.distortion["folded_cells"][[0, -1]]) == [0, 2]
    assert (r.distortion["zone_min"][-1] < 0).all()
