"""The split of MeshfreeBasis: zone, shape functions, layout, nodal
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

@pytest.mark.parametrize("boundary", ["fe", "interface"])
@pytest.mark.parametrize("kind", ["tri", "quad", "hex"])
def test_a_zone_builds_no_facets_of_the_whole_mesh(kind, boundary):
    """A meshfree zone's set-up reads its own elements' facets and edges:
    scikit-fem's ``mesh.facets`` (built over the whole mesh) stay unbuilt, and
    the particles, FE nodes, spacings, supports and layout are those built
    with the mesh's facets, to the last bit."""
    from skfem_meshfree.topology import ZoneTopology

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
