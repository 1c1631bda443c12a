"""Stabilized conforming nodal integration (SCNI), see docs/method.md.

One integration point per node of the zone, at the node; its cell is the
node's median-dual cell built from the background mesh (1D: half-way points;
2D: the polygon through the element centroids and edge midpoints around the
node, closed by the node itself on the boundary; 3D: the sub-hexahedra of :mod:`.pieces_3d`
around the node), restricted to the zone.  No
Voronoi clipping is needed.  Gradients are smoothed over the cell's boundary;
faces between two pieces of the same cell cancel and are dropped.

Known weaknesses, which the tests show rather than hide: spurious low-energy
modes with small supports or n = 2; at interface nodes shared with FE the
nodal cell holds only the meshfree side.

Points and local coordinates point-major, ``(npoints, dim)``.
"""
import numpy as np

from .lbi import boundary_points
from .pieces import zone_pieces
from .points import IntegrationPoints, Smoothing


def scni_points(zone, segment_points=2):
    """Integration points of ``integration="scni"`` (one per zone node)."""
    mesh, tind = zone.mesh, zone.tind
    P = zone_pieces(mesh, tind, segment_points, getattr(zone, "topology", None))
    nodes, cell_of_piece = np.unique(P.node, return_inverse=True)
    nn = len(nodes)
    nf = P.face_ptr[1] - P.face_ptr[0]
    nsub, nqb, dim = P.nw.shape
    # net sign of every face in every nodal cell (shared inner faces cancel)
    key = np.repeat(cell_of_piece, nf) * nsub + P.face_id
    uk, inv = np.unique(key, return_inverse=True)
    net = np.bincount(inv.ravel(), weights=P.face_sign, minlength=len(uk))
    keep = net != 0
    uk, net = uk[keep], net[keep]
    cell, face = np.divmod(uk, nsub)
    counts = np.bincount(cell, minlength=nn) * nqb
    ptr = np.concatenate(([0], np.cumsum(counts)))
    idx = (face[:, None] * nqb + np.arange(nqb)[None, :]).ravel()
    nw = (net[:, None, None] * P.nw[face]).reshape(-1, dim)
    vol = np.bincount(cell_of_piece.ravel(), weights=P.vol, minlength=nn)
    xb, cb, lb = boundary_points(P)
    cells, local = zone.node_cells(nodes)
    x = np.ascontiguousarray(mesh.p[:, nodes].T)  # (nn, dim)
    return IntegrationPoints(X=np.zeros((dim, 1)), W=np.ones(1), x=x,
                             dx=vol[:, None], local=local, cells=cells,
                             smoothing=Smoothing(xb, cb, ptr, idx, nw, lb))
