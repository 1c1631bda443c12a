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


def test_boundary_node_selection():
    """A node selection keeps FE functions on the interface and the selected
    zone-boundary nodes: a callable on coordinates, node indices (nodes off
    the zone ignored, inside it refused) and a boolean mask select alike;
    ``boundary`` reads ``"interface+nodes"``, copies keep the selection, and
    the coupled functions still reproduce linear fields (nodal values and
    integration points)."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 2, 9), np.linspace(0, 1, 5))
    m = m.with_subdomains({"mf": lambda x: x[0] < 1.0, "fe": lambda x: x[0] > 1.0})
    tind = m.subdomains["mf"]
    edges = lambda x: np.isclose(x[0], 0.0) | np.isclose(x[1], 0.0)  # noqa: E731
    by_call = Z.selected_boundary_nodes(m, tind, edges)
    assert np.array_equal(by_call, np.flatnonzero(edges(m.p) & (m.p[0] < 1.0)))
    everywhere = np.flatnonzero(edges(m.p))  # some in the FE zone: ignored
    assert np.array_equal(Z.selected_boundary_nodes(m, tind, everywhere), by_call)
    assert np.array_equal(Z.selected_boundary_nodes(m, tind, edges(m.p)), by_call)
    p, fe = Z.classify_nodes(m, tind, edges)
    assert np.array_equal(fe, np.union1d(Z.interface_nodes(m, tind), by_call))
    top = np.isclose(m.p[1], 1.0) & (m.p[0] > 0) & (m.p[0] < 1.0)
    assert np.isin(np.flatnonzero(top), p).all()  # the free surface: particles
    inner = np.flatnonzero((m.p[0] == 0.5) & (m.p[1] == 0.5))
    for bad, match in ((inner, "inside the meshfree zone"), ([99], r"in \[0, 45\)"),
                       (np.ones(3, dtype=bool), "one entry per mesh node"),
                       (lambda x: x[0], "one bool per point"), ([0.5], "node selection")):
        with pytest.raises(ValueError, match=match):
            Z.classify_nodes(m, tind, bad)
    e = skfem.ElementVector(skfem.ElementQuad1())
    mf = MeshfreeBasis(m, e, elements="mf", support=2.0, boundary=edges)
    assert mf.boundary == "interface+nodes"
    assert np.array_equal(mf.selected_nodes, by_call)
    assert np.array_equal(mf.fe_nodes, fe)
    sc = mf.with_element(skfem.ElementQuad1())
    assert sc.boundary == mf.boundary and np.array_equal(sc.particles, mf.particles)
    assert np.array_equal(MeshfreeBasis(m, skfem.ElementQuad1(), elements="mf",
                                        boundary="fe").selected_nodes,
                          np.setdiff1d(Z.zone_boundary_nodes(m, tind),
                                       Z.interface_nodes(m, tind)))
    # linear reproduction: coefficients = a linear field's nodal values
    lin = 0.3 + 0.7 * m.p[0] - 0.2 * m.p[1]
    assert np.abs(sc.nodal_values(lin) - lin).max() < 1e-12
    x = sc.global_coordinates()
    assert np.abs(np.asarray(sc.interpolate(lin)) - (0.3 + 0.7 * x[0] - 0.2 * x[1])).max() < 1e-12
