"""Which nodes of a meshfree zone are particles and which keep FE functions.

Eq. (1)-(4): with ``boundary="interface"`` the FE nodes of a zone are those it
shares with elements outside it (the FE zone or another meshfree zone).
Eq. (17), ``boundary="fe"`` (the default): the FE nodes are all nodes on the
zone's boundary, interface and domain boundary alike.  Every other node of the
zone is a particle.
"""
import numpy as np

BOUNDARY_MODES = ("fe", "interface")


def zone_nodes(mesh, tind):
    """Nodes of the elements ``tind``, ascending."""
    return np.unique(mesh.t[:, tind])


def interface_nodes(mesh, tind):
    """Nodes of the zone ``tind`` that also belong to an element outside it."""
    inside = np.zeros(mesh.nelements, dtype=bool)
    inside[tind] = True
    outside_nodes = np.unique(mesh.t[:, ~inside])
    return np.intersect1d(zone_nodes(mesh, tind), outside_nodes)


def zone_boundary_nodes(mesh, tind):
    """Nodes on the boundary of the zone ``tind`` (its facets seen once)."""
    if len(tind) == 0:
        return np.zeros(0, dtype=np.int64)
    facets = mesh.t2f[:, tind].ravel()
    uniq, counts = np.unique(facets, return_counts=True)
    bfacets = uniq[counts == 1]
    return np.union1d(np.unique(mesh.facets[:, bfacets]),
                      interface_nodes(mesh, tind))


def classify_nodes(mesh, tind, boundary="fe"):
    """Split the nodes of a meshfree zone into particles and FE nodes.

    Parameters
    ----------
    mesh : skfem.Mesh
    tind : ndarray
        Elements of the zone.
    boundary : {"fe", "interface"}
        ``"fe"``: eq. (17), every zone-boundary node keeps its FE function;
        ``"interface"``: eq. (1)-(4), only nodes shared with other zones do.

    Returns
    -------
    particles, fe_nodes : ndarray
        Node indices, ascending.
    """
    if boundary not in BOUNDARY_MODES:
        raise ValueError(f"boundary={boundary!r}; use 'fe' (eq. 17, FE functions "
                         "on the whole zone boundary) or 'interface' (eq. 1-4).")
    nodes = zone_nodes(mesh, tind)
    if boundary == "fe":
        fe = zone_boundary_nodes(mesh, tind)
    else:
        fe = interface_nodes(mesh, tind)
    return np.setdiff1d(nodes, fe), fe
