"""The modified local boundary integration (LBI), see docs/method.md.

Each background element is cut through its centre into sub-cells, one per
point of its low-order Gauss rule (line 2, triangle 3, quadrilateral 4,
tetrahedron 4, hexahedron 8 points; :mod:`.pieces`).  An integration point's value is the
shape function at that Gauss point, its weight the sub-cell's measure and its
gradient the smoothed gradient over the sub-cell's boundary (1 or 2 Gauss
points per side, ``segment_points``; 2 x 2 per face).  The points coincide with a Q1 FE zone's Gauss
points, so stresses and internal variables live on the same points on both
sides of an interface.

Points and local coordinates point-major, ``(npoints, dim)``.
"""
import numba
import numpy as np
from skfem.quadrature import get_quadrature

from .gauss import cell_points
from .pieces import zone_pieces
from .points import IntegrationPoints, Smoothing


def _low_order_rule(mesh):
    """Line 2, triangle 3, quadrilateral 2 x 2, tetrahedron 4, hexahedron 2 x 2 x 2
    points."""
    from skfem.refdom import RefHex, RefLine, RefQuad, RefTet, RefTri
    order = {RefLine: 3, RefTri: 2, RefQuad: 3, RefTet: 2, RefHex: 3}[mesh.refdom]
    return get_quadrature(mesh.refdom, order)


def cell_entries(pieces, piece_of_point):
    """Boundary entries of the smoothing cells ``piece_of_point`` (one piece
    each): ``ptr``, ``idx`` (into the boundary points, sub-face by sub-face)
    and the outward normals times weights ``nw (nentries, dim)``."""
    nf = int(pieces.face_ptr[1] - pieces.face_ptr[0])
    return _cell_entries(np.ascontiguousarray(pieces.face_id, dtype=np.int64),
                         np.ascontiguousarray(pieces.face_sign, dtype=np.float64),
                         np.ascontiguousarray(pieces.nw, dtype=np.float64),
                         np.ascontiguousarray(piece_of_point, dtype=np.int64), nf)


@numba.njit(cache=True, nogil=True)
def _cell_entries(face_id, face_sign, nw, piece, nf):
    """:func:`cell_entries` for pieces of ``nf`` sub-faces each."""
    npts, nqb, dim = len(piece), nw.shape[1], nw.shape[2]
    n = npts * nf * nqb
    ptr = np.arange(npts + 1) * (nf * nqb)
    idx = np.empty(n, dtype=np.int64)
    out = np.empty((n, dim))
    for g in range(npts):
        for j in range(nf):
            f = face_id[piece[g] * nf + j]
            s = face_sign[piece[g] * nf + j]
            for q in range(nqb):
                r = (g * nf + j) * nqb + q
                idx[r] = f * nqb + q
                for i in range(dim):
                    out[r, i] = s * nw[f, q, i]
    return ptr, idx, out


def boundary_points(pieces):
    """Boundary points (nb, dim), their elements and reference coordinates
    (nb, dim) where known."""
    nqb, dim = pieces.xb.shape[1:]
    lb = None if pieces.lb is None else pieces.lb.reshape(-1, dim)
    return pieces.xb.reshape(-1, dim), np.repeat(pieces.owner, nqb), lb


def lbi_points(zone, segment_points=2, tind=None):
    """Integration points of ``integration="lbi"`` on the zone cells ``tind``
    (default all).  Sub-faces shared with cells outside ``tind`` are built
    from the same canonical corners, so blocks of cells telescope like the
    whole zone."""
    mesh = zone.mesh
    tind = zone.tind if tind is None else np.asarray(tind, dtype=np.int64)
    P = zone_pieces(mesh, tind, segment_points, getattr(zone, "topology", None))
    X, W = _low_order_rule(mesh)
    ref = mesh.init_refdom().p  # (dim, nv) reference vertices
    nv = ref.shape[1]
    # the piece of each Gauss point: its nearest reference vertex
    k_of_q = np.argmin(((X[:, :, None] - ref[:, None, :]) ** 2).sum(axis=0), axis=1)
    if len(set(k_of_q.tolist())) != X.shape[1] or X.shape[1] != nv:
        raise RuntimeError("LBI: the low-order Gauss rule does not put one point in "
                           "each vertex sub-cell.")
    ne = len(tind)
    piece = (np.arange(ne)[:, None] * nv + k_of_q[None, :]).ravel()
    x, local = cell_points(zone, X, tind)
    dx = P.vol[piece].reshape(ne, X.shape[1])
    xb, cb, lb = boundary_points(P)
    ptr, idx, nw = cell_entries(P, piece)
    return IntegrationPoints(X=X, W=W, x=x, dx=dx, local=local,
                             cells=np.repeat(tind, X.shape[1]),
                             smoothing=Smoothing(xb, cb, ptr, idx, nw, lb))
