r"""Pieces of 1D and 2D zone elements, and :func:`zone_pieces` for every cell type.

A piece is the part of an element nearer one of its vertices (see
:mod:`.pieces_base`): halves of segments in 1D, four-sided polygons (vertex,
edge midpoint, centre, edge midpoint) in 2D.  Shared sides are found from the
zone's facets (:func:`edge_keys_2d`) or, where a mesh's ``t2f`` does not
follow its cells, by sorting canonical node keys.
"""
import numba
import numpy as np
from skfem import MeshHex1, MeshLine1, MeshQuad1, MeshTet1, MeshTri1

from .pieces_3d import pieces_hex, pieces_tet
from .pieces_base import (  # noqa: F401  (Pieces, segment_rule: the module's face)
    G1,
    G2,
    SEGMENT_RULES,
    Pieces,
    finish_pieces,
    midpoint,
    segment_rule,
    unique_rows,
)


def _segment(A, B, G=G2):
    """Gauss rule ``G`` on segments A->B (dim=2): points and rot(B - A) w."""
    d = B - A  # (2, n)
    x = A[None] + G[:, None, None] * d[None]  # (q, 2, n)
    n = np.array([d[1], -d[0]])  # outward for a counter-clockwise boundary
    nw = np.broadcast_to(n[None] / len(G), x.shape)
    return np.transpose(x, (2, 0, 1)), np.transpose(nw, (2, 0, 1)).copy()


def pieces_1d(mesh, tind):
    p = mesh.p
    t = mesh.t[:, tind]
    ne = len(tind)
    elem = np.repeat(tind, 2)
    local = np.tile([0, 1], ne)
    node = t.T.ravel()
    # piece k of element e spans [vertex k, midpoint]; "faces" are points
    # keys: vertex points [0, node], midpoints [1, e]
    keys, xs, sgn, own = [], [], [], []
    for k in (0, 1):
        v = t[k]
        other = t[1 - k]
        mid = midpoint(p, v, other)[0]
        right_is_v = p[0, v] > p[0, other]
        # vertex end: outward normal +1 if the vertex is the right end
        keys.append(np.c_[np.zeros(ne, int), v])
        xs.append(p[0, v])
        sgn.append(np.where(right_is_v, 1.0, -1.0))
        own.append(tind)
        keys.append(np.c_[np.ones(ne, int), tind])
        xs.append(mid)
        sgn.append(np.where(right_is_v, -1.0, 1.0))
        own.append(tind)
    # order faces piece by piece: piece (e, k) has faces 2k, 2k+1 of each list
    K = np.stack(keys).reshape(2, 2, ne, 2).transpose(2, 0, 1, 3).reshape(-1, 2)
    X = np.stack(xs).reshape(2, 2, ne).transpose(2, 0, 1).ravel()
    S = np.stack(sgn).reshape(2, 2, ne).transpose(2, 0, 1).ravel()
    O = np.stack(own).reshape(2, 2, ne).transpose(2, 0, 1).ravel()
    first, inv = unique_rows(K)
    xb_all = X[:, None, None]
    nw_all = np.ones_like(xb_all)
    ref = mesh.init_refdom().p[0]  # reference coordinates of the two vertices
    L = np.stack([np.full(ne, ref[0]), np.full(ne, 0.5), np.full(ne, ref[1]),
                  np.full(ne, 0.5)]).reshape(2, 2, ne).transpose(2, 0, 1).ravel()
    return finish_pieces(elem, local, node, inv, S, xb_all, nw_all, O, first, 2,
                   L[:, None, None])


@numba.njit(cache=True, nogil=True)
def sides_2d(p, t):
    """Start point A, direction B - A and outward sign of the four sides of
    every piece (e, k) of 2D cells ``t`` (nv, ne), rows ``(e * nv + k) * 4 + j``:
    j = 0, 1 the halves of edges (k, k+1) and (k-1, k) from vertex k to their
    (canonical) midpoints, j = 2, 3 from those midpoints to the cell's centre
    (the vertex mean: the centroid of a triangle, the bilinear centre of a
    quadrilateral).  The sign is +1 where the side's normal rot(B - A) points
    out of the piece (away from the mean of its four corners)."""
    nv, ne = t.shape
    A = np.empty((ne * nv * 4, 2))
    D = np.empty((ne * nv * 4, 2))
    S = np.empty(ne * nv * 4)
    c = np.empty(2)
    mn = np.empty(2)
    mp = np.empty(2)
    pc = np.empty(2)
    B = np.empty(2)
    for e in range(ne):
        for i in range(2):
            acc = p[i, t[0, e]]
            for k in range(1, nv):
                acc += p[i, t[k, e]]
            c[i] = acc / nv
        for k in range(nv):
            v, vn, vp = t[k, e], t[(k + 1) % nv, e], t[(k - 1 + nv) % nv, e]
            for i in range(2):
                mn[i] = 0.5 * (p[i, min(v, vn)] + p[i, max(v, vn)])
                mp[i] = 0.5 * (p[i, min(v, vp)] + p[i, max(v, vp)])
                pc[i] = (p[i, v] + mn[i] + c[i] + mp[i]) / 4
            r = (e * nv + k) * 4
            for j in range(4):
                for i in range(2):
                    a = p[i, v] if j < 2 else (mn[i] if j == 2 else mp[i])
                    b = mn[i] if j == 0 else (mp[i] if j == 1 else c[i])
                    A[r + j, i] = a
                    D[r + j, i] = b - a
                    B[i] = b
                out = (((A[r + j, 0] + B[0]) / 2 - pc[0]) * D[r + j, 1]
                       + ((A[r + j, 1] + B[1]) / 2 - pc[1]) * -D[r + j, 0])
                S[r + j] = 1.0 if out > 0 else -1.0
    return A, D, S


@numba.njit(cache=True, nogil=True)
def side_points_2d(A, d, first, G, RA, RB):
    """Quadrature of the distinct sides ``first`` (rows of :func:`sides_2d`'s
    ``A``, ``d``) by the segment rule ``G``: points ``A + G d``, normals times
    weights ``rot(d) / len(G)`` and the reference points ``RA + G (RB - RA)``
    of the side's place in its piece (row ``first % len(RA)``), each
    ``(nsides, len(G), 2)``."""
    ns, nq, nr = len(first), len(G), RA.shape[0]
    X = np.empty((ns, nq, 2))
    N = np.empty((ns, nq, 2))
    R = np.empty((ns, nq, 2))
    for s in range(ns):
        f = first[s]
        r = f % nr
        n0, n1 = d[f, 1] / nq, -d[f, 0] / nq
        for q in range(nq):
            for i in range(2):
                X[s, q, i] = A[f, i] + G[q] * d[f, i]
                R[s, q, i] = RA[r, i] + G[q] * (RB[r, i] - RA[r, i])
            N[s, q, 0] = n0
            N[s, q, 1] = n1
    return X, N, R


def pieces_2d(mesh, tind, segment_points=2, topology=None):
    """The pieces of the 2D elements ``tind`` (triangles, quadrilaterals);
    ``topology``: a :class:`~skfem_meshfree.zones.ZoneTopology` holding
    ``tind`` whose facets name the sides (default the mesh's own facets)."""
    G = segment_rule(segment_points)
    p = mesh.p
    t = mesh.t[:, tind]
    nv, ne = t.shape
    nf = 4
    ref = mesh.init_refdom().p  # (2, nv): reference vertices
    rc = ref.mean(axis=1)
    # the sides of piece (e, k), in order: halves of edges (k, k+1) and (k-1, k)
    # at vertex k, then the internal sides from those edge midpoints to the centre
    RA = np.empty((nv, nf, 2))
    RB = np.empty((nv, nf, 2))
    for k in range(nv):
        rn = 0.5 * (ref[:, k] + ref[:, (k + 1) % nv])
        rp = 0.5 * (ref[:, k] + ref[:, (k - 1) % nv])
        RA[k, 0], RB[k, 0] = ref[:, k], rn
        RA[k, 1], RB[k, 1] = ref[:, k], rp
        RA[k, 2], RB[k, 2] = rn, rc
        RA[k, 3], RB[k, 3] = rp, rc
    A, d, S = sides_2d(np.ascontiguousarray(p), np.ascontiguousarray(t))
    ik = edge_keys_2d(mesh, tind, topology)
    if ik is None:  # canonical node keys, matched by sorting
        keys = []
        for k in range(nv):
            v, vn, vp = t[k], t[(k + 1) % nv], t[(k - 1) % nv]
            keys += [np.c_[np.zeros(ne, int), v, vn], np.c_[np.zeros(ne, int), v, vp],
                     np.c_[np.ones(ne, int), tind, np.full(ne, k)],
                     np.c_[np.ones(ne, int), tind, np.full(ne, (k - 1) % nv)]]
        K = np.stack(keys).reshape(nv, nf, ne, 3).transpose(2, 0, 1, 3).reshape(-1, 3)
        first, inv = unique_rows(K)
    else:
        first, inv = _dedup_keys(ik.reshape(nv, nf, ne).transpose(2, 0, 1).ravel())
    # quadrature of the distinct sides only (straight lines of the reference
    # element map to the physical sides linearly in the parameter, for
    # triangles and bilinear quads, so the reference points follow the same rule)
    X, N, R = side_points_2d(A, d, np.ascontiguousarray(first, dtype=np.int64), G,
                              RA.reshape(-1, 2), RB.reshape(-1, 2))
    O = np.asarray(tind, dtype=np.int64)[first // (nv * nf)]
    elem = np.repeat(tind, nv)
    local = np.tile(np.arange(nv), ne)
    node = t.T.ravel()
    return finish_pieces(elem, local, node, inv, S, X, N, O, None, nf, R)


def _dedup_keys(keys):
    """:func:`unique_rows` for non-negative integer keys, without sorting."""
    n = int(keys.max(initial=-1)) + 1
    pos = np.full(n, -1, dtype=np.int64)
    pos[keys] = np.arange(len(keys))
    present = pos >= 0
    rank = np.cumsum(present) - 1
    return pos[present], rank[keys]


def compact_ids(ids):
    """Rank of every id among the distinct ones (ascending), and their number:
    ``np.unique(ids, return_inverse=True)`` without sorting when the ids span a
    range of at most a few times their count (a block of cells' facets)."""
    if ids.size == 0:
        return ids.copy(), 0
    lo, hi = int(ids.min()), int(ids.max())
    if hi - lo > 8 * ids.size:
        u, inv = np.unique(ids, return_inverse=True)
        return inv.reshape(ids.shape), len(u)
    present = np.zeros(hi - lo + 1, dtype=bool)
    present[ids - lo] = True
    rank = np.cumsum(present) - 1
    return rank[ids - lo], int(rank[-1]) + 1


def edge_keys_2d(mesh, tind, topology=None):
    """Integer keys of the 2D piece sides, in the order pieces_2d lists them
    (per vertex k: the halves of edges (k, k+1) and (k-1, k) at vertex k, then
    the two internal sides): ``2 f + end`` for the half of facet ``f`` (numbered
    among the facets of these cells) at its ``end`` node, ``2 nfacets + e nv + k``
    for internal side k of zone element e.
    None where the mesh's ``t2f`` does not list edge k as (t[k], t[k+1]).
    The facets are ``topology``'s (a :class:`~skfem_meshfree.zones.ZoneTopology`
    holding ``tind``, numbered in the mesh's order: the same keys) or, without
    one, the mesh's own."""
    t = np.ascontiguousarray(mesh.t[:, tind], dtype=np.int64)
    if topology is None:
        t2f = mesh.t2f[:, tind]
        fac = mesh.facets
    else:
        t2f = topology.t2f(tind)
        fac = topology.facets
    t2f = np.ascontiguousarray(t2f, dtype=np.int64)
    fac = np.ascontiguousarray(fac, dtype=np.int64)
    if not facets_follow_cells(t, t2f, fac):
        return None
    # the facets of these cells, numbered from 0 in ascending order (keys stay
    # small for a block of cells)
    lf, nfac = compact_ids(t2f)
    return _side_keys_2d(t, t2f, fac, np.ascontiguousarray(lf, dtype=np.int64), nfac)


@numba.njit(cache=True, nogil=True)
def facets_follow_cells(t, t2f, fac):
    """Whether facet ``t2f[k, e]`` has the nodes ``t[k, e]``, ``t[k+1, e]``
    (in either order) for every cell ``e`` and vertex ``k`` (2D)."""
    nv, ne = t.shape
    for e in range(ne):
        for k in range(nv):
            a, b = t[k, e], t[(k + 1) % nv, e]
            f0, f1 = fac[0, t2f[k, e]], fac[1, t2f[k, e]]
            if not ((f0 == a and f1 == b) or (f0 == b and f1 == a)):
                return False
    return True


@numba.njit(cache=True, nogil=True)
def _side_keys_2d(t, t2f, fac, lf, nfac):
    """The keys of :func:`edge_keys_2d`, ``(4 nv, ne)``: rows ``4 k + j``."""
    nv, ne = t.shape
    keys = np.empty((4 * nv, ne), dtype=np.int64)
    for k in range(nv):
        kp = (k - 1 + nv) % nv
        for e in range(ne):
            v = t[k, e]
            keys[4 * k, e] = 2 * lf[k, e] + (1 if fac[1, t2f[k, e]] == v else 0)
            keys[4 * k + 1, e] = 2 * lf[kp, e] + (1 if fac[1, t2f[kp, e]] == v else 0)
            keys[4 * k + 2, e] = 2 * nfac + e * nv + k
            keys[4 * k + 3, e] = 2 * nfac + e * nv + kp
    return keys


def zone_pieces(mesh, tind, segment_points=2, topology=None):
    """The pieces of the zone elements ``tind`` (1D, triangles, quads, hexes,
    tetrahedra); ``segment_points`` per straight side in 2D (3D faces keep
    2 x 2 points: one point is not linearly exact on a bilinear face);
    ``topology``: the zone's :class:`~skfem_meshfree.zones.ZoneTopology` (2D
    side keys from the zone's facets, not the whole mesh's)."""
    if isinstance(mesh, MeshLine1):
        return pieces_1d(mesh, tind)
    if isinstance(mesh, (MeshTri1, MeshQuad1)):
        return pieces_2d(mesh, tind, segment_points, topology)
    if isinstance(mesh, MeshHex1):
        return pieces_hex(mesh, tind)
    if isinstance(mesh, MeshTet1):
        return pieces_tet(mesh, tind)
    raise NotImplementedError(
        f"Smoothed integration is implemented on MeshLine1, MeshTri1, MeshQuad1, "
        f"MeshTet1 and MeshHex1, not {type(mesh).__name__}; use integration='gauss'.")
