"""A zone's facets, edges and node sets from its own elements (topology.py)."""
import numpy as np
import pytest

from skfem_meshfree.topology import (
    ZoneTopology,
    interface_nodes,
    mesh_edges,
    unique_edges,
    zone_boundary_nodes,
    zone_f2t,
    zone_nodes,
)

from .helpers import make_mesh


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
def test_zone_topology_numbers_the_zone_entities_as_the_mesh_does(kind):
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
    with pytest.raises(ValueError, match="1D of one length"):
        unique_edges(lo, hi[:-1], n)


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
def test_zone_f2t_is_the_meshs_f2t_for_the_zone(kind):
    """Elements on either side of each facet of the zone: scikit-fem's
    ``mesh.f2t`` restricted to the zone (a neighbour outside it reads -1)."""
    m = make_mesh(kind, n=5, jitter=0.2)
    tind = np.flatnonzero(m.p[0, m.t].mean(axis=0) < 0.5)
    top = ZoneTopology(m, tind)
    f2t = zone_f2t(top)
    used = np.unique(m.t2f[:, tind])
    ref = m.f2t[:, used].copy()
    inside = np.isin(ref, tind)
    ref[~inside] = -1
    ref = np.sort(ref, axis=0)[::-1]  # the zone element first, -1 last
    assert np.array_equal(np.sort(f2t, axis=0)[::-1], ref)
    assert (f2t[0] >= 0).all()


@pytest.mark.parametrize("kind", ["tri", "quad", "hex"])
def test_node_sets_of_a_zone(kind):
    """Zone nodes, interface nodes (shared with elements outside) and boundary
    nodes (on facets seen once, interface included), from the zone's own
    facets, against the whole mesh's."""
    m = make_mesh(kind, n=4 if kind == "hex" else 6, jitter=0.1)
    inside = m.p[0, m.t].mean(axis=0) < 0.5
    tind = np.flatnonzero(inside)
    nodes = zone_nodes(m, tind)
    assert np.array_equal(nodes, np.unique(m.t[:, tind]))
    iface = interface_nodes(m, tind)
    assert np.array_equal(iface, np.intersect1d(nodes, np.unique(m.t[:, ~inside])))
    once = np.bincount(m.t2f[:, tind].ravel(), minlength=m.nfacets) == 1
    ref = np.union1d(np.unique(m.facets[:, once]), iface)
    assert np.array_equal(zone_boundary_nodes(m, tind), ref)
    assert np.array_equal(zone_boundary_nodes(m, tind, ZoneTopology(m, tind), iface), ref)
    assert zone_boundary_nodes(m, np.zeros(0, dtype=np.int64)).size == 0
