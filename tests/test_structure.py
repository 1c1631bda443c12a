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
