"""The meshfree zone (zones.py): node classification, point location, the
overlap measure, and the old names kept importable."""
import warnings

import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis, SupportOverlapWarning
from skfem_meshfree import zones as Z
from skfem_meshfree.topology import ZoneTopology

from .helpers import make_mesh


def test_classify_nodes_fe_and_interface_modes():
    """``"interface"``: FE nodes are the interface only; ``"fe"``: the whole
    zone boundary; particles are the rest of the zone's nodes."""
    m = make_mesh("quad", 6, jitter=0.1)
    tind = np.flatnonzero(m.p[0, m.t].mean(axis=0) > 0.5)
    nodes = np.unique(m.t[:, tind])
    iface = Z.interface_nodes(m, tind)
    p_i, fe_i = Z.classify_nodes(m, tind, "interface")
    p_f, fe_f = Z.classify_nodes(m, tind, "fe", ZoneTopology(m, tind), iface)
    assert np.array_equal(fe_i, iface)
    assert np.array_equal(fe_f, Z.zone_boundary_nodes(m, tind))
    for p, fe in ((p_i, fe_i), (p_f, fe_f)):
        assert np.array_equal(np.union1d(p, fe), nodes) and not np.intersect1d(p, fe).size
    with pytest.raises(ValueError, match="boundary='both'"):
        Z.classify_nodes(m, tind, "both")


def test_locate_finds_the_cell_and_refuses_points_outside():
    m = make_mesh("tri", 6, jitter=0.2)
    mf = MeshfreeBasis(m, skfem.ElementTriP1(), elements=lambda x: x[0] > 0.3)
    zone = mf.zone
    rng = np.random.default_rng(2)
    x = m.p[:, m.t[:, zone.tind]].mean(axis=1).T + 1e-3 * rng.normal(size=(len(zone.tind), 2))
    cells, local = zone.locate(x)
    assert np.isin(cells, zone.tind).all() and local.shape == x.shape
    back = zone.in_cells(x, cells, "test")[1]
    assert np.allclose(back, local, atol=1e-12)
    with pytest.raises(ValueError, match="outside the meshfree zone"):
        zone.locate(np.array([[0.05, 0.5]]))


def test_overlap_sample_is_read_from_zones(monkeypatch):
    """``zones.OVERLAP_SAMPLE`` bounds the particles that ``Zone.overlap``
    measures (set on this module, it takes effect)."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 21), np.linspace(0, 1, 21))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SupportOverlapWarning)
        zone = MeshfreeBasis(m, skfem.ElementQuad1()).zone
    full = zone.overlap()
    calls = []
    real = Z.support_overlap
    monkeypatch.setattr(Z, "support_overlap",
                        lambda *a, sample=None: calls.append(sample) or real(*a, sample=sample))
    monkeypatch.setattr(Z, "OVERLAP_SAMPLE", 50)
    assert np.allclose(zone.overlap(), full, rtol=1e-12) and calls == [50]
    assert zone.overlap_warning(1) is None


def test_old_names_stay_importable():
    """Names that moved to geometry, topology, supports and the neighbours
    package stay importable from their old modules for one release."""
    from skfem_meshfree import checks, geometry, neighbours, supports, topology
    for name in ("ZoneTopology", "unique_edges", "zone_nodes", "interface_nodes",
                 "zone_boundary_nodes"):
        assert getattr(Z, name) is getattr(topology, name)
    for name in ("DEFAULT_SUPPORT", "SUPPORT_SHAPES", "OVERLAP_ROWS", "normalized_support",
                 "check_support_shape", "nodal_lengths", "support_rows", "nodal_spacing",
                 "nodal_extent"):
        assert getattr(Z, name) is getattr(supports, name)
    assert checks.inverse_map is geometry.inverse_map
    assert checks.diameters is geometry.diameters
    assert neighbours.mesh_edges is topology.mesh_edges
    assert neighbours.nodal_spacing is supports.nodal_spacing
    assert neighbours._radii is supports.support_radii
    for old in ("_filter_candidates", "_grouped_pairs", "_support_groups", "_group_trees",
                "_cell_boxes", "_ball_counts", "_grid_count"):
        assert getattr(neighbours, old) is getattr(neighbours, old[1:])
