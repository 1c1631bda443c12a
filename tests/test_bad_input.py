"""Bad inputs and hard cases: every case gets the exact error class
and a key phrase of its message, or the right answer; none comes back silent.

Each case is small: the whole module runs in a few seconds.
"""
import re
import warnings

import numpy as np
import pytest
import skfem
from skfem.models.poisson import laplace

import skfem_meshfree
from skfem_meshfree import (
    InconsistentMomentError,
    InterfaceOrderWarning,
    InvalidMeshError,
    MeshfreeBasis,
    MeshfreeFacetBasis,
    Order2BoundaryWarning,
    SupportTooLargeError,
    condense_nodal,
)
from skfem_meshfree import neighbours as nb
from skfem_meshfree.mass import consistent_mass, lumped_mass
from skfem_meshfree.nitsche import (
    nitsche_elasticity,
    nitsche_elasticity_load,
    nitsche_laplace,
    nitsche_laplace_load,
)

from .helpers import make_mesh, with_zones

QUAD = skfem.ElementQuad1()


@pytest.fixture(autouse=True)
def _quiet_order2():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Order2BoundaryWarning)
        yield


def grid(n=4, kind="quad"):
    return make_mesh(kind, n)


def half_mask(m):
    return m.p[0, m.t].mean(axis=0) > 0.5


def moved(m, node_xy, to):
    """The mesh with the node nearest ``node_xy`` moved to ``to``."""
    p = m.p.copy()
    k = np.argmin(((p.T - np.asarray(node_xy)) ** 2).sum(axis=1))
    p[:, k] = to
    return type(m)(p, m.t), k


# -- the zone: masks, indices, names -------------------------------------------

def test_boolean_mask_selects_the_masked_elements():
    m = grid(2)
    mask = half_mask(m)
    mf = MeshfreeBasis(m, QUAD, elements=mask)
    assert mf.tind.tolist() == np.flatnonzero(mask).tolist()
    assert np.isclose(mf.dx.sum(), 0.5)  # was 1.0: cells 0 and 1, twice
    # a boolean list is a mask too
    mf2 = MeshfreeBasis(m, QUAD, elements=mask.tolist())
    assert mf2.tind.tolist() == mf.tind.tolist()


def test_all_false_mask_is_refused():
    m = grid(2)
    with pytest.raises(ValueError, match="selects no element"):
        MeshfreeBasis(m, QUAD, elements=np.zeros(m.nelements, dtype=bool))


def test_mask_of_the_wrong_length_is_refused():
    m = grid(2)
    with pytest.raises(ValueError, match="one entry per element"):
        MeshfreeBasis(m, QUAD, elements=np.ones(3, dtype=bool))


@pytest.mark.parametrize("els", [np.array([0, 0, 1]), [0, 0, 1]])
def test_duplicated_indices_are_refused(els):
    with pytest.raises(ValueError, match="element 0 is listed 2 times"):
        MeshfreeBasis(grid(2), QUAD, elements=els)


def test_empty_list_is_refused_but_an_empty_index_array_is_an_empty_zone():
    m = grid(2)
    with pytest.raises(ValueError, match=re.escape("elements=[] selects no element")):
        MeshfreeBasis(m, QUAD, elements=[])
    assert MeshfreeBasis(m, QUAD, elements=np.array([], dtype=np.int64)).nelems == 0


@pytest.mark.parametrize("els, phrase", [
    ([4], "element index 4 is out of range; the mesh has 4 elements"),
    (np.array([1, 7]), "element index 7 is out of range"),
    ([-1], "negative element index -1"),
    (np.array([0.0, 1.0]), "must be integers"),
    (np.array([[0, 1]]), "one-dimensional"),
    (object(), "is not understood"),
])
def test_bad_indices(els, phrase):
    with pytest.raises(ValueError, match=re.escape(phrase)):
        MeshfreeBasis(grid(2), QUAD, elements=els)


def test_unknown_subdomain_lists_the_meshs_subdomains():
    m = with_zones(grid(4))
    with pytest.raises(ValueError, match=r"no such subdomain; the mesh's subdomains are "
                                         r"'fe', 'mf'"):
        MeshfreeBasis(m, QUAD, elements="meshfree")
    with pytest.raises(ValueError, match="the mesh has no subdomains"):
        MeshfreeBasis(grid(4), QUAD, elements="mf")


def test_other_zone_forms_still_work():
    m = with_zones(grid(4))
    mf = MeshfreeBasis(m, QUAD, elements="mf")
    assert MeshfreeBasis(m, QUAD, elements=["mf"]).tind.tolist() == sorted(mf.tind)
    assert MeshfreeBasis(m, QUAD, elements=["fe", "mf"]).nelems == m.nelements
    assert MeshfreeBasis(m, QUAD, elements=lambda x: x[0] > 0.4).tind.tolist() == \
        sorted(mf.tind)
    assert MeshfreeBasis(m, QUAD, elements=3).tind.tolist() == [3]
    assert MeshfreeBasis(m, QUAD, elements={3, 1}).tind.tolist() == [1, 3]
    with pytest.raises(ValueError, match="selects no element"):
        MeshfreeBasis(m, QUAD, elements=lambda x: x[0] > 2.0)


# -- the mesh: coordinates, coincident nodes, degenerate and tangled elements --

@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_coordinates_name_the_node(bad):
    m = grid(4)
    p = m.p.copy()
    p[0, 7] = bad
    with pytest.raises(InvalidMeshError, match="node 7 of the meshfree zone has non-finite"):
        MeshfreeBasis(skfem.MeshQuad1(p, m.t), QUAD)


def _unmerged_seam():
    """Two 4 x 4 quad meshes side by side, the seam's nodes not merged."""
    g = np.linspace(0.0, 1.0, 5)
    a = skfem.MeshQuad1.init_tensor(0.5 * g, g)
    b = skfem.MeshQuad1.init_tensor(0.5 + 0.5 * g, g)
    return skfem.MeshQuad1(np.hstack([a.p, b.p]), np.hstack([a.t, b.t + a.nvertices]))


@pytest.mark.parametrize("boundary", ["fe", "interface"])
def test_coincident_nodes_are_detected(boundary):
    m = _unmerged_seam()
    with pytest.raises(InvalidMeshError, match=r"nodes \d+ and \d+ of the meshfree zone "
                                               r"coincide.*5 such pair"):
        MeshfreeBasis(m, QUAD, boundary=boundary)
    # merged, the same mesh works
    MeshfreeBasis(m.remove_duplicate_nodes(), QUAD, boundary=boundary)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_coincidence_prefilter_agrees_with_the_tree(dim):
    """The bucket-grid prefilter of the coincident-node check says "a pair
    within r" exactly when ``cKDTree.query_pairs(r)`` finds one: planted pairs
    at 0.5 r and exactly r apart (found) and at 1.01 r (not), far from the
    origin too."""
    from scipy.spatial import cKDTree

    from skfem_meshfree.checks import _any_within
    rng = np.random.default_rng(dim)
    r = 1e-6 if dim > 1 else 1e-9
    seen = set()
    for shift in (0.0, 1e3):
        x = rng.uniform(0, 1, (2000, dim)) + shift
        for gap in (None, 0.5 * r, r, 1.01 * r):
            y = x.copy()
            if gap is not None:
                y[17] = y[1234]
                y[17, 0] += gap
            found = len(cKDTree(y).query_pairs(r, output_type="ndarray")) > 0
            assert _any_within(y, r) == found
            seen.add(found)
    assert seen == {True, False}
    # a refined spot in a wide box: a crowded grid, so the tree decides
    spot = np.vstack([rng.uniform(0, 1, (500, dim)), 0.5 + 1e-4 * rng.uniform(0, 1, (5000, dim))])
    assert _any_within(spot, 1e-12) is None


def test_tangled_quad_is_refused_naming_the_element():
    m, _ = moved(grid(4), (0.5, 0.5), (0.8, 0.8))
    with pytest.raises(InvalidMeshError, match=r"element \d+ of the meshfree zone is "
                                               r"tangled \(folded\)"):
        MeshfreeBasis(m, QUAD)


def test_non_convex_quad_is_refused_naming_its_reflex_corner():
    """A reflex corner folds the bilinear map there; LBI's linear patch test then
    failed by 2e-2 to 0.8 on 15 of 18 such meshes (10 x 10, jitter 0.45 h)."""
    m, k = moved(grid(4), (0.5, 0.5), (0.7, 0.7))  # a dart: reflex at the node
    with pytest.raises(InvalidMeshError, match=rf"is tangled \(folded\).* at node {k} "):
        MeshfreeBasis(m, QUAD)


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
def test_jittered_meshes_are_accepted(kind):
    m = make_mesh(kind, 4 if kind in ("tet", "hex") else 8, 0.25, seed=3)
    MeshfreeBasis(m, {"line": skfem.ElementLineP1(), "tri": skfem.ElementTriP1(),
                      "quad": QUAD, "tet": skfem.ElementTetP1(),
                      "hex": skfem.ElementHex1()}[kind])


def test_tangled_hex_is_refused():
    m, _ = moved(make_mesh("hex", 2), (0.5, 0.5, 0.5), (1.2, 1.2, 1.2))
    with pytest.raises(InvalidMeshError, match="tangled|folded"):
        MeshfreeBasis(m, skfem.ElementHex1())


def test_folded_triangles_are_refused():
    m, _ = moved(grid(4, "tri"), (0.5, 0.5), (0.9, 0.6))
    with pytest.raises(InvalidMeshError, match="lie on the same side of their shared "
                                               "facet.*folded"):
        MeshfreeBasis(m, skfem.ElementTriP1())


@pytest.mark.parametrize("kind", ["quad", "tri"])
def test_zero_area_element_is_refused(kind):
    m = grid(2, kind)
    nv = m.nvertices
    extra = np.array([[0.0, 1.0, 2.0, 3.0], [2.0, 2.0, 2.0, 2.0]])  # collinear
    t_new = np.arange(nv, nv + 4) if kind == "quad" else np.arange(nv, nv + 3)
    mesh = type(m)(np.hstack([m.p, extra]), np.hstack([m.t, t_new[:, None]]))
    with pytest.raises(InvalidMeshError, match=f"element {m.nelements} of the meshfree "
                                               "zone has zero area"):
        MeshfreeBasis(mesh, QUAD if kind == "quad" else skfem.ElementTriP1())


def test_zone_checks_leave_elements_outside_the_zone_alone():
    m, _ = moved(grid(8), (0.125, 0.5), (0.3, 0.5))  # tangles cells near x = 0.1
    m = with_zones(m)
    mf = MeshfreeBasis(m, QUAD, elements="mf")  # the zone x >= 0.4 is fine
    assert mf.nelems > 0


# -- parameters ------------------------------------------------------------------

@pytest.mark.parametrize("sp", [1.5, 0, 3, "2", True])
def test_segment_points_must_be_1_or_2(sp):
    with pytest.raises(ValueError, match=re.escape(f"segment_points={sp!r}; use 2")):
        MeshfreeBasis(grid(4), QUAD, segment_points=sp)


@pytest.mark.parametrize("kw, phrase", [
    ({"order": 3}, "order=3; the reproducing order must be 0, 1 or 2"),
    ({"order": True}, "order=True"),
    ({"support": -1.0}, "must be a positive number"),
    ({"support": float("nan")}, "must be a positive number"),
    ({"support": "big"}, "must be a positive number"),
    ({"kernel": "gaussian"}, "cubic"),
    ({"boundary": "dirichlet"}, "'interface'"),
    ({"integration": "monte-carlo"}, "integration='monte-carlo'; use one of"),
    ({"integration": "lbi", "intorder": 4}, "intorder applies to integration='gauss'"),
])
def test_bad_parameters(kw, phrase):
    with pytest.raises(ValueError, match=re.escape(phrase)):
        MeshfreeBasis(grid(4), QUAD, **kw)


def test_unsupported_mesh_and_element():
    with pytest.raises(ValueError, match="MeshTri1/ElementTriP1"):
        MeshfreeBasis(skfem.MeshTri2.init_circle(1), skfem.ElementTriP2())
    with pytest.raises(ValueError, match="takes ElementQuad1"):
        MeshfreeBasis(grid(4), skfem.ElementQuad2())


# -- n = 2: the default support and gradient reproduction ------------------------

def test_order2_default_support_is_3_2_and_its_boundary_gradients_are_right():
    m = grid(8)
    mf = MeshfreeBasis(m, QUAD, order=2)
    assert mf.support == 3.2
    assert MeshfreeBasis(m, QUAD, order=1).support == 2.0
    x = np.array([[0.0, 0.3, 1.0, 0.55], [0.4, 0.0, 0.7, 1.0]])  # on the boundary
    V, G = mf.evaluate(x)
    f = m.p[0] ** 2 + m.p[0] * m.p[1]
    assert np.abs(G[0] @ f - (2 * x[0] + x[1])).max() < 1e-9
    assert np.abs(G[1] @ f - x[0]).max() < 1e-9


def test_order2_support3_gradients_are_refused_naming_a_working_support():
    mf = MeshfreeBasis(grid(8), QUAD, order=2, support=3.0)  # LBI: values only, fine
    x = np.array([[0.0, 0.3], [0.4, 0.0]])
    with pytest.raises(InconsistentMomentError) as err:
        mf.evaluate(x)  # else: gradients off by h, silently
    msg = str(err.value)
    assert "gradients do not reproduce degree 2" in msg and "support=3.2" in msg
    c = float(msg.split("support >= ")[1].split()[0])
    MeshfreeBasis(grid(8), QUAD, order=2, support=c).evaluate(x)
    with pytest.raises(InconsistentMomentError, match="support=3.2"):
        MeshfreeFacetBasis(mf)


def test_support_too_small_names_a_working_support():
    m = grid(6)
    with pytest.raises(InconsistentMomentError, match="support >= ") as err:
        MeshfreeBasis(m, QUAD, order=1, support=1.0, kernel="cubic-sphere")
    c = float(str(err.value).split("support=")[-1].split(",")[0])
    MeshfreeBasis(m, QUAD, order=1, support=c, kernel="cubic-sphere")


def test_order_above_fe_order_warns_with_a_named_class():
    assert issubclass(InterfaceOrderWarning, UserWarning)
    assert skfem_meshfree.InterfaceOrderWarning is InterfaceOrderWarning
    m = with_zones(grid(8))
    with pytest.warns(InterfaceOrderWarning, match="discontinuous across the FE/meshfree"):
        MeshfreeBasis(m, QUAD, elements="mf", order=2)
    with warnings.catch_warnings():  # filtering the class silences it alone
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", InterfaceOrderWarning)
        warnings.simplefilter("ignore", Order2BoundaryWarning)
        MeshfreeBasis(m, QUAD, elements="mf", order=2)


# -- points, nodal values, coefficients -------------------------------------------

@pytest.fixture(scope="module")
def mf6():
    return MeshfreeBasis(make_mesh("quad", 6, 0.2), QUAD)


def test_probes_with_points_as_rows_says_dim_npts(mf6):
    x = np.random.default_rng(0).uniform(0.1, 0.9, (5, 2))
    with pytest.raises(ValueError, match=re.escape("must have shape (dim, npts) = (2, npts), "
                                                   "got (5, 2); it looks like (npts, dim): "
                                                   "pass x.T")):
        mf6.probes(x)
    with pytest.raises(ValueError, match="must have shape"):
        mf6.evaluate(x)
    assert mf6.probes(x.T).shape == (5, mf6.N)


def test_points_must_be_finite_and_inside(mf6):
    with pytest.raises(ValueError, match="point 1 is not finite"):
        mf6.probes(np.array([[0.5, np.nan], [0.5, 0.5]]))
    with pytest.raises(ValueError, match="outside the meshfree zone"):
        mf6.probes(np.array([[1.5], [0.5]]))
    with pytest.raises(ValueError, match=r"point_source: x must be one point of shape \(2,\)"):
        mf6.point_source(np.array([[0.5], [0.5]]))


def test_evaluate_refuses_a_point_outside_its_given_cell():
    m = grid(4)
    mf = MeshfreeBasis(m, QUAD)
    x = np.array([[0.9], [0.9]])
    with pytest.raises(ValueError, match="does not lie in its given element 0"):
        mf.evaluate(x, cells=[0])  # else: clipped to the cell, a wrong answer
    with pytest.raises(ValueError, match="one element per point"):
        mf.evaluate(x, cells=[0, 1])
    with pytest.raises(ValueError, match="element of the meshfree zone"):
        MeshfreeBasis(with_zones(m), QUAD, elements="mf").evaluate(x, cells=[0])


def test_nodal_values_wrong_length_names_n(mf6):
    with pytest.raises(ValueError, match=f"length N = {mf6.N}"):
        mf6.nodal_values(np.ones(mf6.N - 1))
    with pytest.raises(ValueError, match=f"length N = {mf6.N}"):
        mf6.coefficients(np.ones(mf6.N + 1))


def test_coefficients_refuse_nan(mf6):
    u = np.ones(mf6.N)
    u[mf6.particles[3]] = np.nan
    with pytest.raises(ValueError, match=rf"u\[{mf6.particles[3]}\] = nan is not finite"):
        mf6.coefficients(u)


# -- constraints, Nitsche, mass ------------------------------------------------------

def test_condense_nodal_empty_d_means_no_constraint():
    m = make_mesh("quad", 4)
    mf = MeshfreeBasis(m, QUAD, boundary="interface")
    K = skfem.asm(laplace, mf)
    f = np.ones(mf.N)
    ref = condense_nodal(K, f, mf, np.array([], dtype=np.int64))
    for D in ([], (), {}, [[], []]):
        out = condense_nodal(K, f, mf, D)
        assert (out[0] != ref[0]).nnz == 0 and np.array_equal(out[1], ref[1])


def test_condense_nodal_bad_d():
    m = make_mesh("quad", 4)
    mf = MeshfreeBasis(m, QUAD, boundary="interface")
    K = skfem.asm(laplace, mf)
    with pytest.raises(ValueError, match="DOF indices in D must lie in"):
        condense_nodal(K, np.zeros(mf.N), mf, [mf.N + 5])
    with pytest.raises(ValueError, match="integer DOF indices"):
        condense_nodal(K, np.zeros(mf.N), mf, np.array([0.5]))
    with pytest.raises(ValueError, match="x must be a full-length vector"):
        condense_nodal(K, np.zeros(mf.N), mf, [0], x=np.ones(3))


@pytest.mark.parametrize("beta", [0, 0.0, -1.0, float("nan"), "high"])
@pytest.mark.parametrize("make", [
    lambda b: nitsche_laplace(b),
    lambda b: nitsche_laplace_load(lambda x: x[0], beta=b),
    lambda b: nitsche_elasticity(1.0, 1.0, beta=b),
    lambda b: nitsche_elasticity_load(lambda x: x, 1.0, 1.0, beta=b),
])
def test_nitsche_beta_must_be_positive(make, beta):
    with pytest.raises(ValueError, match=re.escape(f"beta={beta!r}: the Nitsche penalty "
                                                   "must be a positive number")):
        make(beta)


@pytest.mark.parametrize("rho", [-1.0, 0, 0.0, float("inf"), lambda x: 1.0 - 2.0 * x[0]])
@pytest.mark.parametrize("mass", [lumped_mass, consistent_mass])
def test_mass_density_must_be_positive(mass, rho, mf6):
    with pytest.raises(ValueError, match="rho must be a positive, finite density"):
        mass(mf6, rho=rho)


def test_mass_density_that_is_no_number():
    with pytest.raises(ValueError, match="rho must be a positive number or a callable"):
        lumped_mass(MeshfreeBasis(grid(2), QUAD), rho="steel")


# -- point location: translation and scale invariance ------------------------------

CASES = [(1e-6, 0.0), (1e-6, 1e-3), (1.0, 1e3), (1.0, 1e6), (1e6, 1e6)]


def _placed(kind, n, scale, offset):
    m = make_mesh(kind, n, 0.2)
    return type(m)(m.p * scale + offset, m.t)


@pytest.mark.parametrize("scale, offset", CASES)
@pytest.mark.parametrize("kind, n, elem", [("quad", 6, QUAD), ("hex", 3, skfem.ElementHex1()),
                                           ("tri", 6, skfem.ElementTriP1())])
def test_location_is_translation_and_scale_invariant(kind, n, elem, scale, offset):
    m = _placed(kind, n, scale, offset)
    mf = MeshfreeBasis(m, elem, integration="gauss" if kind == "hex" else "lbi")
    rng = np.random.default_rng(1)
    x = offset + scale * rng.uniform(0.02, 0.98, (m.dim(), 40))
    lin = lambda y: 1.0 + ((y - offset) / scale) @ np.arange(1.0, m.dim() + 1)  # noqa: E731
    u = lin(m.p.T)
    assert np.abs(mf.probes(x) @ u - lin(x.T)).max() < 1e-9  # not: "outside the zone"
    V, G = mf.evaluate(x)
    for d in range(m.dim()):
        assert np.abs(G[d] @ u * scale - (d + 1)).max() < 1e-6
    d_ = mf.coefficients(u)  # the nodal matrix: hexes at 1e4 failed in Newton
    assert np.abs(mf.nodal_values(d_) - u).max() < 1e-9
    assert np.abs(d_ - u).max() < 1e-9


@pytest.mark.parametrize("scale, offset", CASES)
def test_quad_facet_basis_is_translation_and_scale_invariant(scale, offset):
    m = _placed("quad", 6, scale, offset)
    mf = MeshfreeBasis(m, QUAD, order=2)
    fb = MeshfreeFacetBasis(mf)  # failed in Newton at an offset of 1e6
    perimeter = skfem.Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(fb)
    assert np.isclose(perimeter, 4.0 * scale, rtol=1e-9)


def test_inverse_map_marks_points_it_cannot_map():
    from skfem_meshfree.geometry import inverse_map
    m = grid(2)
    X = inverse_map(m, QUAD, np.array([[0.25, 40.0], [0.25, -30.0]]), np.array([0, 0]))
    assert np.allclose(X[:, 0], [0.5, 0.5]) and np.isnan(X[:, 1]).all()


# -- costs known before they are paid ----------------------------------------------

def test_huge_support_is_refused_before_allocating(monkeypatch):
    monkeypatch.setattr(nb, "MEMORY_LIMIT", 8e9)
    m = make_mesh("quad", 100)
    with pytest.raises(SupportTooLargeError, match=r"would take about [\d.]+ GB .*"
                                                   r"support <= [\d.]+ would fit") as err:
        MeshfreeBasis(m, QUAD, support=50)  # not: 27 s, then MemoryError in numba
    assert isinstance(err.value, ValueError)
    assert err.value.estimate > 8e9


def test_suggested_support_fits(monkeypatch):
    monkeypatch.setattr(nb, "MEMORY_LIMIT", 1e8)  # 100 MB
    m = make_mesh("quad", 24)
    with pytest.raises(SupportTooLargeError) as err:
        MeshfreeBasis(m, QUAD, support=8.0)
    c = float(str(err.value).split("support <= ")[1].split()[0])
    assert 2.0 < c < 8.0
    MeshfreeBasis(m, QUAD, support=c)  # fits under the same limit


def test_memory_estimate_bounds_the_real_pairs():
    m = make_mesh("quad", 12, 0.2)
    mf = MeshfreeBasis(m, QUAD, integration="gauss")
    x = mf.layout.x.reshape(2, -1).T
    cells = mf.point_cells
    ptr, _ = nb.find_neighbours_in_cells(x, cells, m, mf.zone.xp, mf.a)
    est = nb.estimate_neighbour_memory(x, cells, m, mf.zone.xp, mf.a)
    real = ptr[-1] * 8.0 * (4 + 2 * 2)
    assert real <= est < 20 * real
