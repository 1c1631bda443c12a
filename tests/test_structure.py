"""The split of MeshfreeBasis (issue 8): zone, shape functions, layout, nodal
transform and the scikit-fem adapter, and who may read what."""
import dataclasses
import gc

import numpy as np
import pytest
import skfem
from skfem.models.poisson import laplace

from skfem_meshfree import MeshfreeBasis, MeshfreeFacetBasis
from skfem_meshfree import assembly as A
from skfem_meshfree.integration import integration_points
from skfem_meshfree.layout import LayoutBasis
from skfem_meshfree.zones import Zone

from .helpers import make_mesh, with_zones


@pytest.fixture
def mf():
    m = with_zones(make_mesh("quad", 6, 0.2))
    return MeshfreeBasis(m, skfem.ElementQuad1(), elements="mf", order=1, support=2.0)


@pytest.mark.parametrize("scheme", ["lbi", "scni"])
def test_integration_schemes_take_a_zone(mf, scheme):
    zone = mf.zone
    assert isinstance(zone, Zone) and np.array_equal(zone.tind, mf.tind)
    pts = integration_points(zone, scheme, segment_points=mf.segment_points)
    assert pts.x.shape == (pts.dx.size, 2) and pts.local.shape == pts.x.shape
    if scheme == mf.integration:
        assert np.array_equal(pts.dx, mf.dx) and np.array_equal(pts.cells, mf.point_cells)
    assert np.isclose(pts.dx.sum(), mf.dx.sum())


def test_eq3_terms_reproduce_linear_fields(mf):
    m = mf.mesh
    x = m.p[:, m.t[:, mf.tind]].mean(axis=1).T  # (npts, dim)
    cells, local = mf.zone.locate(x)
    t = mf.shape.checked(x, cells, local)
    u = 1.0 + 2.0 * m.p[0] - 3.0 * m.p[1]
    nodes = np.concatenate([mf.particles[t.pnbr], t.fnod])
    row = np.concatenate([np.repeat(np.arange(len(x)), np.diff(t.pptr)),
                          np.repeat(np.arange(len(x)), np.diff(t.fptr))])
    val = np.concatenate([t.psi, t.fphi])
    uh = np.bincount(row, weights=val * u[nodes], minlength=len(x))
    assert np.abs(uh - (1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 1])).max() < 1e-12


@pytest.mark.parametrize("kind", ["quad", "tri", "hex", "tet"])
def test_value_only_solves_take_the_same_fe_values(kind, monkeypatch):
    """Without gradients the FE functions come from the reference element
    (no mapping): the FE values, and so the particle functions and residuals
    of the value-only solve, equal those from the mapped FE functions to the
    last bit; the FE gradients are NaN, so that nothing can read them as if
    computed."""
    m = with_zones(make_mesh(kind, 4, 0.2))
    el = {"quad": skfem.ElementQuad1(), "tri": skfem.ElementTriP1(),
          "hex": skfem.ElementHex1(), "tet": skfem.ElementTetP1()}[kind]
    b = MeshfreeBasis(m, el, elements="mf", order=1)
    x = m.p[:, m.t[:, b.tind]].mean(axis=1).T
    x = np.vstack([x, 0.7 * x + 0.3 * m.p[:, m.t[0, b.tind]].T])
    cells, local = b.zone.locate(x)
    vals = b.shape.solve(x, cells, local, gradient=False)
    mapped = b.shape.fe_terms

    def with_gradients(cells, local, gradient=True):
        return mapped(cells, local, True)

    monkeypatch.setattr(b.shape, "fe_terms", with_gradients)
    ref = b.shape.solve(x, cells, local, gradient=False)
    assert len(ref.fnod) > 0
    for k in ("pptr", "pnbr", "fptr", "fnod", "fphi", "psi", "rank", "resid"):
        assert np.array_equal(getattr(vals, k), getattr(ref, k)), k
    assert np.isnan(vals.fdphi).all() and np.isfinite(ref.fdphi).all()


def test_facet_basis_is_a_sibling_holding_the_parent_shape_functions(mf):
    fb = MeshfreeFacetBasis(mf)
    assert isinstance(fb, LayoutBasis) and not isinstance(fb, MeshfreeBasis)
    assert fb.shape is mf.shape and fb.parent is mf
    assert not hasattr(fb, "particles")  # nothing of the parent leaks in
    assert fb.layout is not mf.layout


def test_layout_is_read_only_and_the_pattern_cache_lives_in_assembly():
    m = make_mesh("quad", 6)
    mf = MeshfreeBasis(m, skfem.ElementQuad1())
    with pytest.raises(AttributeError):
        mf.layout = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        mf.layout.V = None
    skfem.asm(laplace, mf)
    assert mf.layout in A._PATTERNS and "_pattern" not in vars(mf)
    gc.collect()  # bases of earlier tests held only by reference cycles
    n = len(A._PATTERNS)
    del mf
    gc.collect()
    assert len(A._PATTERNS) == n - 1


# -- the zone's own facets and edges (no whole-mesh topology) --------------------

@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
def test_zone_topology_numbers_the_zone_entities_as_the_mesh_does(kind):
    from skfem_meshfree.neighbours import mesh_edges
    from skfem_meshfree.zones import ZoneTopology
    m = make_mesh(kind, n=6, jitter=0.2)
    rng = np.random.default_rng(1)
    tind = np.sort(rng.choice(m.nelements, m.nelements // 3, replace=False))
    top = ZoneTopology(m, tind)
    # the facets of tind, in the mesh's order: ranks within any subset agree
    used = np.unique(m.t2f[:, tind])
    # nodes ascending (scikit-fem lists a hexahedron's facet in cycle order)
    assert np.array_equal(top.facets, np.sort(m.facets[:, used], axis=0))
    assert np.array_equal(top.t2f(), np.searchsorted(used, m.t2f[:, tind]))
    sub = tind[::3]
    assert np.array_equal(used[top.t2f(sub)], m.t2f[:, sub])
    if m.dim() > 1:
        e = mesh_edges(m)
        if m.dim() == 3:
            e = m.edges[:, np.unique(m.t2e[:, tind])]
        else:
            e = e[:, used]
        assert np.array_equal(np.unique(top.edges, axis=1), np.unique(e, axis=1))
    with pytest.raises(ValueError, match="not one of its elements"):
        top.positions(np.setdiff1d(np.arange(m.nelements), tind)[:1])


def test_unique_edges_is_numpys_unique_of_the_edge_keys():
    """The linear-time edge numbering (a counting sort by the low node)
    gives np.unique's order and inverse, also for a node of many edges (its
    own sort past 32) and for no edges."""
    from skfem_meshfree.zones import unique_edges
    rng = np.random.default_rng(3)
    n = 60
    a = np.concatenate([rng.integers(0, n, 4000), np.zeros(200, dtype=np.int64)])
    b = np.concatenate([rng.integers(0, n, 4000), rng.integers(0, n, 200)])
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    e, inv = unique_edges(lo, hi, n)
    u, ref = np.unique(lo * n + hi, return_inverse=True)
    assert np.array_equal(e, np.array([u // n, u % n])) and np.array_equal(inv, ref.ravel())
    assert (lo == 0).sum() > 32  # node 0's bucket took the sort
    e0, inv0 = unique_edges(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), 5)
    assert e0.shape == (2, 0) and inv0.shape == (0,)
    with pytest.raises(ValueError, match=r"node numbers must lie in \[0, 60\)"):
        unique_edges(lo, hi + 1, n)


@pytest.mark.parametrize("boundary", ["fe", "interface"])
@pytest.mark.parametrize("kind", ["tri", "quad", "hex"])
def test_a_zone_builds_no_facets_of_the_whole_mesh(kind, boundary):
    """A meshfree zone's set-up reads its own elements' facets and edges:
    scikit-fem's ``mesh.facets`` (built over the whole mesh) stay unbuilt, and
    the particles, FE nodes, spacings, supports and layout are those built
    with the mesh's facets, to the last bit."""
    from skfem_meshfree.zones import ZoneTopology

    def build(m):
        el = {"tri": skfem.ElementTriP1, "quad": skfem.ElementQuad1,
              "hex": skfem.ElementHex1}[kind]()
        zone = m.p[0, m.t].mean(axis=0) < 0.4
        return MeshfreeBasis(m, el, elements=np.nonzero(zone)[0], boundary=boundary)

    m = make_mesh(kind, n=8 if kind != "hex" else 4, jitter=0.2)
    b = build(m)
    assert getattr(m, "_facets", None) is None and getattr(m, "_edges", None) is None
    m.t2f  # noqa: B018 - the mesh's own facets, for the reference
    ref_top = ZoneTopology(m, b.tind)
    assert np.array_equal(np.sort(m.facets[:, np.unique(m.t2f[:, b.tind])], axis=0),
                          ref_top.facets)
    # the same basis with the mesh's facets present
    b2 = build(m)
    for name in ("particles", "fe_nodes", "h", "a", "interface"):
        assert np.array_equal(getattr(b.zone, name), getattr(b2.zone, name))
    for name in ("loc_nodes", "V", "G", "counts"):
        assert np.array_equal(getattr(b.layout, name), getattr(b2.layout, name))
