r"""Smoothing cells and their boundary quadrature (the strain smoothing of SCNI/LBI).

The smoothed gradient of a shape function over a cell C is

.. math::

    \tilde b_I(C) = \frac{1}{|C|} \oint_{\partial C} \Psi_I \mathbf{n} \, d\Gamma ,

and with conforming cells whose shared faces use the *same* quadrature points
(with opposite normals) the sum over cells telescopes, so the first
integration constraint (eq. 15), :math:`\sum_C \tilde b_I(C) |C| = 0` for a
function that vanishes on the zone boundary, holds to round-off whatever the
quadrature order.

Every zone element is cut into *pieces*, one per vertex: the part of the
element nearer that vertex, bounded by the element's edges (faces) and the
lines (planes) through its centre and its edge midpoints (face centres):

- 1D: the two halves of a segment;
- triangles and quadrilaterals: four-sided polygons (vertex, edge midpoint,
  centre, edge midpoint) with straight sides;
- hexahedra: eight sub-hexahedra with bilinear faces (the images of the
  reference cube's octants under the trilinear map);
- tetrahedra: four hexahedra through the centroid, the face centroids and
  the edge midpoints (faces bilinear patches on those corners).

Each piece holds exactly one point of the element's low-order Gauss rule
(the LBI sub-cell of METHOD.md), and the pieces around a node form its
median-dual cell (the SCNI cell).  Shared sub-faces are built once, from
canonical corner coordinates, and referenced by each side with a sign, so
telescoping is exact.  Segments get 2 Gauss points (or the midpoint, see
:func:`segment_rule`), bilinear faces 2 x 2;
a piece's measure is computed from the same boundary quadrature,
:math:`|C| = \frac{1}{d}\oint \mathbf{x}\cdot\mathbf{n}`, which is exact for
these shapes, so linear fields have exact smoothed gradients.
"""
from dataclasses import dataclass

import numba
import numpy as np

G2 = np.array([0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0)])
G1 = np.array([0.5])
#: Gauss points on [0, 1] for the straight sides of 2D pieces, by count
SEGMENT_RULES = {1: G1, 2: G2}


def segment_rule(npoints):
    """Points on [0, 1] of the ``npoints``-point Gauss rule for 2D piece sides.

    Both rules integrate a linear function exactly on a straight side, so the
    smoothed gradient of a linear field is exact with either; 2 points
    (METHOD.md) also integrate the quadratics of n = 2 exactly.
    """
    try:
        if isinstance(npoints, (bool, np.bool_)) or npoints not in SEGMENT_RULES:
            raise KeyError(npoints)  # 1.5 is refused, not truncated to 1
        return SEGMENT_RULES[int(npoints)]
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"segment_points={npoints!r}; use 2 (the 2-point Gauss "
                         "rule, METHOD.md), 1 (the midpoint rule: also linearly "
                         "exact, about 40% fewer shape function evaluations).") from None


@dataclass
class Pieces:
    """Sub-cells of the zone elements, one per (element, local vertex).

    Attributes
    ----------
    elem, local, node : ndarray, (npieces,)
        Element, local vertex index and global node of each piece; piece
        ``e_index * nv + k`` is vertex ``k`` of the ``e_index``-th zone element.
    face_ptr, face_id, face_sign : ndarray
        Sub-faces of piece ``i``: ``face_id[face_ptr[i]:face_ptr[i+1]]`` with the
        sign that makes their stored normal outward.
    xb : ndarray, (nsub, nqb, dim)
        Quadrature points of each sub-face.
    nw : ndarray, (nsub, nqb, dim)
        Normal times weight (canonical orientation) at those points.
    owner : ndarray, (nsub,)
        A zone element containing each sub-face (where its points are evaluated).
    vol : ndarray, (npieces,)
        Measure of each piece.
    lb : ndarray or None, (nsub, nqb, dim)
        Reference coordinates of the quadrature points in the owner element
        (known from the construction in 1D and 2D; None: map them back).
    """

    elem: np.ndarray
    local: np.ndarray
    node: np.ndarray
    face_ptr: np.ndarray
    face_id: np.ndarray
    face_sign: np.ndarray
    xb: np.ndarray
    nw: np.ndarray
    owner: np.ndarray
    vol: np.ndarray
    lb: np.ndarray | None = None


def _midpoint(p, a, b):
    """Edge midpoint from the canonical (sorted) node order."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return 0.5 * (p[:, lo] + p[:, hi])


def _unique_rows(keys):
    """First occurrence and inverse of the distinct rows (one void key a row)."""
    k = np.ascontiguousarray(keys, dtype=np.int64)
    v = k.view(np.dtype((np.void, k.dtype.itemsize * k.shape[1]))).ravel()
    _, first, inv = np.unique(v, return_index=True, return_inverse=True)
    return first, inv.ravel()


def _finish(elem, local, node, fid, fsign, xb_all, nw_all, owner_all, first, nfaces_per,
            lb_all=None):
    """Keep the first occurrence of every sub-face (``first``; None: the arrays
    hold one row per sub-face already); volumes from the boundary."""
    if first is None:  # already one row per distinct sub-face
        lb, xb, nw, owner = lb_all, xb_all, nw_all, owner_all
    else:
        lb = None if lb_all is None else lb_all[first]
        xb = xb_all[first]
        nw = nw_all[first]
        owner = owner_all[first]
    npieces = len(elem)
    face_ptr = np.arange(npieces + 1) * nfaces_per
    dim = xb.shape[-1]
    # |C| = (1/d) sum_faces sign * sum_q x . nw
    flux = np.einsum("sqd,sqd->s", xb, nw)
    vol = (fsign * flux[fid]).reshape(npieces, nfaces_per).sum(axis=1) / dim
    return Pieces(elem, local, node, face_ptr, fid, fsign, xb, nw, owner, vol, lb)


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
        mid = _midpoint(p, v, other)[0]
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
    first, inv = _unique_rows(K)
    xb_all = X[:, None, None]
    nw_all = np.ones_like(xb_all)
    ref = mesh.init_refdom().p[0]  # reference coordinates of the two vertices
    L = np.stack([np.full(ne, ref[0]), np.full(ne, 0.5), np.full(ne, ref[1]),
                  np.full(ne, 0.5)]).reshape(2, 2, ne).transpose(2, 0, 1).ravel()
    return _finish(elem, local, node, inv, S, xb_all, nw_all, O, first, 2,
                   L[:, None, None])


@numba.njit(cache=True, nogil=True)
def _sides_2d(p, t):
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
def _side_points_2d(A, d, first, G, RA, RB):
    """Quadrature of the distinct sides ``first`` (rows of :func:`_sides_2d`'s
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
    A, d, S = _sides_2d(np.ascontiguousarray(p), np.ascontiguousarray(t))
    ik = _edge_keys_2d(mesh, tind, topology)
    if ik is None:  # canonical node keys, matched by sorting
        keys = []
        for k in range(nv):
            v, vn, vp = t[k], t[(k + 1) % nv], t[(k - 1) % nv]
            keys += [np.c_[np.zeros(ne, int), v, vn], np.c_[np.zeros(ne, int), v, vp],
                     np.c_[np.ones(ne, int), tind, np.full(ne, k)],
                     np.c_[np.ones(ne, int), tind, np.full(ne, (k - 1) % nv)]]
        K = np.stack(keys).reshape(nv, nf, ne, 3).transpose(2, 0, 1, 3).reshape(-1, 3)
        first, inv = _unique_rows(K)
    else:
        first, inv = _dedup_keys(ik.reshape(nv, nf, ne).transpose(2, 0, 1).ravel())
    # quadrature of the distinct sides only (straight lines of the reference
    # element map to the physical sides linearly in the parameter, for
    # triangles and bilinear quads, so the reference points follow the same rule)
    X, N, R = _side_points_2d(A, d, np.ascontiguousarray(first, dtype=np.int64), G,
                              RA.reshape(-1, 2), RB.reshape(-1, 2))
    O = np.asarray(tind, dtype=np.int64)[first // (nv * nf)]
    elem = np.repeat(tind, nv)
    local = np.tile(np.arange(nv), ne)
    node = t.T.ravel()
    return _finish(elem, local, node, inv, S, X, N, O, None, nf, R)


def _dedup_keys(keys):
    """:func:`_unique_rows` for non-negative integer keys, without sorting."""
    n = int(keys.max(initial=-1)) + 1
    pos = np.full(n, -1, dtype=np.int64)
    pos[keys] = np.arange(len(keys))
    present = pos >= 0
    rank = np.cumsum(present) - 1
    return pos[present], rank[keys]


def _compact_ids(ids):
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


def _edge_keys_2d(mesh, tind, topology=None):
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
    if not _facets_follow_cells(t, t2f, fac):
        return None
    # the facets of these cells, numbered from 0 in ascending order (keys stay
    # small for a block of cells)
    lf, nfac = _compact_ids(t2f)
    return _side_keys_2d(t, t2f, fac, np.ascontiguousarray(lf, dtype=np.int64), nfac)


@numba.njit(cache=True, nogil=True)
def _facets_follow_cells(t, t2f, fac):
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
    """The keys of :func:`_edge_keys_2d`, ``(4 nv, ne)``: rows ``4 k + j``."""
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


def _bilinear_face(C):
    """2 x 2 Gauss on bilinear patches with corners C (4, 3, n) in cycle order."""
    pts, nws = [], []
    for a in G2:
        for b in G2:
            x = ((1 - a) * (1 - b) * C[0] + a * (1 - b) * C[1] + a * b * C[2]
                 + (1 - a) * b * C[3])
            xa = (1 - b) * (C[1] - C[0]) + b * (C[2] - C[3])
            xb = (1 - a) * (C[3] - C[0]) + a * (C[2] - C[1])
            pts.append(x)
            nws.append(0.25 * _cross(xa, xb))
    return np.transpose(np.array(pts), (2, 0, 1)), np.transpose(np.array(nws), (2, 0, 1))


def _cross(a, b):
    """Cross product of (3, n) arrays (what ``np.cross(a, b, axis=0)`` gives,
    without its per-call overhead: the 3D pieces call it per face of a block)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


#: Reference-cell corners and quadrature of every (cell type, vertex, face) of
#: :func:`_subhex_pieces`: the same for every block of cells, computed once.
_REFERENCE_FACES = {}


def _subhex_pieces(mesh, tind, faces_of_vertex):
    """Pieces whose faces are bilinear quadrilaterals (hexahedra and tetrahedra).

    ``faces_of_vertex(k)`` lists, for local vertex k, its 6 faces as
    ``(kind, data, corners)``: kind 0 a part of an element face (data: the
    local vertices of that face), kind 1 an internal face shared with the piece
    of local vertex ``data``; ``corners`` are 4 callables giving a corner from
    (physical coordinates ``P``, node array ``t``) so that the same formula
    serves reference coordinates.
    """
    p = mesh.p
    t = mesh.t[:, tind]
    ne = len(tind)
    ref = mesh.init_refdom().p  # (3, nv)
    nv = t.shape[0]
    nf = 6
    faces = [faces_of_vertex(k) for k in range(nv)]
    # every face of every piece at once, (vertex k, face j) major, cells minor:
    # the same numbers, per element, as one face at a time
    C = np.array([[c(p, t) for c in corners] for fk in faces for _, _, corners in fk])
    F = len(C)  # nv * nf faces of (4 corners, 3, ne)
    x, nw = _bilinear_face(C.transpose(1, 2, 0, 3).reshape(4, 3, F * ne))
    nqb = x.shape[1]
    centre = p[:, t].mean(axis=1)
    pc = 0.5 * (p[:, t] + centre[:, None])  # (3, nv, ne), inside each piece
    n0 = nw.sum(axis=1).reshape(nv, nf, ne, 3)
    mid = C.mean(axis=1).reshape(nv, nf, 3, ne)
    out = np.einsum("kjdn,kjnd->kjn", mid - pc.transpose(1, 0, 2)[:, None], n0)
    signs = np.where(out > 0, 1.0, -1.0)  # (nv, nf, ne)
    K = np.zeros((nv, nf, ne, 6), dtype=np.int64)
    xr_all = []
    for k in range(nv):
        for j, (kind, data, corners) in enumerate(faces[k]):
            rkey = (type(mesh).__name__, k, j)
            if rkey not in _REFERENCE_FACES:
                Cr = np.array([c(ref, np.arange(nv)[:, None]) for c in corners])[:, :, 0]
                _REFERENCE_FACES[rkey] = _bilinear_face(
                    np.broadcast_to(Cr[:, :, None], (4, 3, 1)))[0]
            xr_all.append(_REFERENCE_FACES[rkey][0])
            if kind == 0:  # [0, the face's nodes sorted, zero padding, the vertex]
                K[k, j, :, 1:1 + len(data)] = np.sort(t[list(data)], axis=0).T
                K[k, j, :, 5] = t[k]
            else:  # [1, the element, the two local vertices sharing the face, 0, 0]
                K[k, j, :, 0] = 1
                K[k, j, :, 1] = tind
                K[k, j, :, 2], K[k, j, :, 3] = min(k, data), max(k, data)
    K = K.transpose(2, 0, 1, 3).reshape(-1, 6)

    def arrange(a):  # (nv * nf * ne, nqb, 3) -> cell, vertex, face major
        return a.reshape(nv, nf, ne, nqb, 3).transpose(2, 0, 1, 3, 4).reshape(-1, nqb, 3)

    refs = np.broadcast_to(np.array(xr_all)[:, None], (nv * nf, ne, nqb, 3))
    S = signs.transpose(2, 0, 1).ravel()
    O = np.repeat(tind, nv * nf)
    first, inv = _unique_rows(K)
    return _finish(np.repeat(tind, nv), np.tile(np.arange(nv), ne), t.T.ravel(), inv, S,
                   arrange(x), arrange(nw), O, first, nf, arrange(refs.reshape(-1, nqb, 3)))


def _mid(a, b):
    """Corner: midpoint of the edge between local vertices a and b."""
    return lambda P, t: _midpoint(P, t[a], t[b])


def _centroid(verts):
    """Corner: centroid of local vertices (canonical: sorted global nodes)."""
    def corner(P, t):
        nodes = np.sort(t[list(verts)], axis=0)
        return P[:, nodes].sum(axis=1) / len(verts)
    return corner


def _vertex(a):
    return lambda P, t: P[:, t[a]]


def pieces_hex(mesh, tind):
    """Octants of hexahedra: 3 quarter faces on the element's faces, 3 inside."""
    from skfem import MeshHex1
    r = MeshHex1.init_refdom().p.T.round().astype(int)  # (8, 3) reference vertices

    def flip(k, d):
        q = r[k].copy()
        q[d] = 1 - q[d]
        return int(np.nonzero((r == q).all(axis=1))[0][0])

    def face_nodes(k, d):
        return tuple(j for j in range(8) if r[j, d] == r[k, d])

    def faces(k):
        out = []
        for d in range(3):
            d1, d2 = [x for x in range(3) if x != d]
            out.append((0, face_nodes(k, d), [_vertex(k), _mid(k, flip(k, d1)),
                                              _centroid(face_nodes(k, d)),
                                              _mid(k, flip(k, d2))]))
            out.append((1, flip(k, d), [_mid(k, flip(k, d)), _centroid(face_nodes(k, d2)),
                                        _centroid(range(8)), _centroid(face_nodes(k, d1))]))
        return out

    return _subhex_pieces(mesh, tind, faces)


def pieces_tet(mesh, tind):
    """Tetrahedra cut into 4 hexahedra through the centroid, face centroids and
    edge midpoints: per vertex 3 faces on the tetrahedron's faces, 3 inside."""
    def faces(k):
        others = [j for j in range(4) if j != k]
        out = []
        for j1, j2 in ((others[0], others[1]), (others[1], others[2]),
                       (others[0], others[2])):
            out.append((0, (k, j1, j2), [_vertex(k), _mid(k, j1), _centroid((k, j1, j2)),
                                         _mid(k, j2)]))
        for j in others:
            l1, l2 = [x for x in others if x != j]
            out.append((1, j, [_mid(k, j), _centroid((k, j, l1)), _centroid(range(4)),
                               _centroid((k, j, l2))]))
        return out

    return _subhex_pieces(mesh, tind, faces)


def zone_pieces(mesh, tind, segment_points=2, topology=None):
    """The pieces of the zone elements ``tind`` (1D, triangles, quads, hexes,
    tetrahedra); ``segment_points`` per straight side in 2D (3D faces keep
    2 x 2 points: one point is not linearly exact on a bilinear face);
    ``topology``: the zone's :class:`~skfem_meshfree.zones.ZoneTopology` (2D
    side keys from the zone's facets, not the whole mesh's)."""
    from skfem import MeshHex1, MeshLine1, MeshQuad1, MeshTet1, MeshTri1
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


@numba.njit(cache=True, nogil=True)
def _cell_nodes(g, npts, pptr, pidx, particles, fptr, fnodes, sptr, sidx, slot, out, base):
    """Distinct nodes seen by value point g and its cell's boundary points, in
    order of appearance: written to ``out[base:]``, numbered in ``slot``;
    returns their count."""
    c = 0
    for e in range(sptr[g] - 1, sptr[g + 1]):  # e = sptr[g] - 1: the point itself
        r = g if e < sptr[g] else npts + sidx[e]
        for p in range(pptr[r], pptr[r + 1]):
            n = particles[pidx[p]]
            if slot[n] < 0:
                slot[n] = c
                out[base + c] = n
                c += 1
        for p in range(fptr[r], fptr[r + 1]):
            n = fnodes[p]
            if slot[n] < 0:
                slot[n] = c
                out[base + c] = n
                c += 1
    return c


@numba.njit(cache=True, nogil=True)
def smoothed_gradients(npts, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr, sidx,
                       snw, vol, nnodes):
    """Values at the points and gradients smoothed over their cells.

    The shape functions come as two CSR tables over ``npts`` value points
    followed by the boundary points: particle entries (``pidx`` indexes
    ``particles``, the global nodes) and FE-node entries (``fnodes`` global).
    ``s*``: boundary entries of each value point's cell (``sidx`` numbers the
    boundary points from 0).  The gradient of node J at point g is
    ``sum_e Psi_J(xb_e) nw_e / vol_g``.  Returns the merged CSR table
    ``(ptr, nodes, val, grad)`` of the value points.
    """
    dim = snw.shape[1]
    slot = np.full(nnodes, -1, dtype=np.int64)
    ptr = np.zeros(npts + 1, dtype=np.int64)
    # one pass, into arrays grown by doubling: a point's entries are at most
    # the lengths of its lists (the point's and its boundary points')
    cap = 32 * npts + 64
    nodes = np.empty(cap, dtype=np.int64)
    val = np.empty(cap)
    grad = np.empty((cap, dim))
    for g in range(npts):
        base = ptr[g]
        bound = pptr[g + 1] - pptr[g] + fptr[g + 1] - fptr[g]
        for e in range(sptr[g], sptr[g + 1]):
            r = npts + sidx[e]
            bound += pptr[r + 1] - pptr[r] + fptr[r + 1] - fptr[r]
        if base + bound > cap:
            cap = max(2 * cap, base + bound)
            n2 = np.empty(cap, dtype=np.int64)
            v2 = np.empty(cap)
            g2 = np.empty((cap, dim))
            n2[:base] = nodes[:base]
            v2[:base] = val[:base]
            g2[:base] = grad[:base]
            nodes, val, grad = n2, v2, g2
        c = _cell_nodes(g, npts, pptr, pidx, particles, fptr, fnodes, sptr, sidx, slot,
                        nodes, base)
        for i in range(base, base + c):
            val[i] = 0.0
            for d in range(dim):
                grad[i, d] = 0.0
        for p in range(pptr[g], pptr[g + 1]):
            val[base + slot[particles[pidx[p]]]] += pval[p]
        for p in range(fptr[g], fptr[g + 1]):
            val[base + slot[fnodes[p]]] += fval[p]
        inv = 1.0 / vol[g]
        for e in range(sptr[g], sptr[g + 1]):
            r = npts + sidx[e]
            for p in range(pptr[r], pptr[r + 1]):
                q = base + slot[particles[pidx[p]]]
                for d in range(dim):
                    grad[q, d] += pval[p] * snw[e, d] * inv
            for p in range(fptr[r], fptr[r + 1]):
                q = base + slot[fnodes[p]]
                for d in range(dim):
                    grad[q, d] += fval[p] * snw[e, d] * inv
        for i in range(c):
            slot[nodes[base + i]] = -1
        ptr[g + 1] = base + c
    n = ptr[npts]
    if 4 * n < 3 * cap:  # more than a third spare: do not keep it
        return ptr, nodes[:n].copy(), val[:n].copy(), grad[:n].copy()
    nodes, val, grad = nodes[:n], val[:n], grad[:n]
    return ptr, nodes, val, grad


@numba.njit(cache=True, inline="always")
def _add_node(n, slot, un, c):
    """Append node ``n`` at ``un[c]`` unless marked in ``slot``; the new count."""
    if slot[n] < 0:
        slot[n] = 0
        un[c] = n
        return c + 1
    return c


@numba.njit(cache=True, nogil=True)
def _smoothed_cell_unions(ncells, nq, pptr, pidx, particles, fptr, fnodes, sptr, sidx,
                          nnodes):
    """Pass 1 of :func:`smoothed_cell_layout`: each cell's distinct nodes (over
    its distinct points, the value points and their boundary points),
    ascending.  Returns the particles' global nodes ``nod``, the lowest and
    highest node seen (a slot table over that range is all a block needs, not
    one over the whole mesh), the unions ``un`` (CSR by cell, ``uptr``) and
    the counts."""
    npts = ncells * nq
    nall = len(pptr) - 1
    nod = np.empty(len(pidx), dtype=np.int64)  # the particles' global nodes
    lo, hi = nnodes, -1
    for p in range(len(pidx)):
        v = particles[pidx[p]]
        nod[p] = v
        lo, hi = min(lo, v), max(hi, v)
    for p in range(len(fnodes)):
        lo, hi = min(lo, fnodes[p]), max(hi, fnodes[p])
    if hi < lo:
        lo = hi = 0
    slot = np.full(hi - lo + 1, -1, dtype=np.int64)
    seen = np.full(nall, -1, dtype=np.int64)  # boundary point visited by cell e
    counts = np.zeros(ncells, dtype=np.int64)
    uptr = np.zeros(ncells + 1, dtype=np.int64)
    cap = 48 * ncells + 64  # grown by doubling where the cells see more
    un = np.empty(cap, dtype=np.int64)
    for e in range(ncells):
        base = uptr[e]
        c = base
        for g in range(e * nq, (e + 1) * nq):
            for j in range(sptr[g] - 1, sptr[g + 1]):  # j = sptr[g] - 1: the point itself
                r = g if j < sptr[g] else npts + sidx[j]
                if seen[r] == e:
                    continue
                seen[r] = e
                if c + (pptr[r + 1] - pptr[r]) + (fptr[r + 1] - fptr[r]) > cap:
                    cap = 2 * cap + (pptr[r + 1] - pptr[r]) + (fptr[r + 1] - fptr[r])
                    u2 = np.empty(cap, dtype=np.int64)
                    u2[:c] = un[:c]
                    un = u2
                for p in range(pptr[r], pptr[r + 1]):
                    c = _add_node(nod[p] - lo, slot, un, c)
                for p in range(fptr[r], fptr[r + 1]):
                    c = _add_node(fnodes[p] - lo, slot, un, c)
        un[base:c].sort()
        for i in range(base, c):
            slot[un[i]] = -1
            un[i] += lo
        counts[e] = c - base
        uptr[e + 1] = c
    return nod, lo, hi, un, uptr, counts


@numba.njit(cache=True, nogil=True)
def _smoothed_cell_fill(ncells, nq, pptr, nod, lo, hi, un, uptr, counts, pval, fptr, fnodes,
                        fval, sptr, sidx, snw, vol, loc, V, G):
    """Pass 2 of :func:`smoothed_cell_layout`: the sums of
    :func:`smoothed_gradients`, in its order, into each cell's slots of
    ``loc (>= rows, ncells)``, ``V (>= rows, ncells, nq)``, ``G (>= rows,
    dim, ncells, nq)``, which may be views of a larger layout (rows past a
    cell's count are left untouched).  A cell's sums go to small buffers
    first and are written once (the layout's rows lie a power of two apart, the
    same cache sets), and the directions are written out for 2D and 3D (the
    two branches differ only in that: a loop over ``dim`` inside the
    innermost one ran 2.7x slower; 1D takes that loop)."""
    npts = ncells * nq
    dim = snw.shape[1]
    rows = 1
    for e in range(ncells):
        rows = max(rows, counts[e])
    slot = np.full(hi - lo + 1, -1, dtype=np.int64)
    av = np.zeros((rows, nq))
    ag = np.zeros((rows, dim, nq))
    for e in range(ncells):
        c = counts[e]
        for i in range(uptr[e], uptr[e + 1]):
            slot[un[i] - lo] = i - uptr[e]
        for q in range(nq):
            g = e * nq + q
            for p in range(pptr[g], pptr[g + 1]):
                av[slot[nod[p] - lo], q] += pval[p]
            for p in range(fptr[g], fptr[g + 1]):
                av[slot[fnodes[p] - lo], q] += fval[p]
            inv = 1.0 / vol[g]
            for s in range(sptr[g], sptr[g + 1]):
                r = npts + sidx[s]
                if dim == 2:
                    n0, n1 = snw[s, 0], snw[s, 1]
                    for p in range(pptr[r], pptr[r + 1]):
                        k = slot[nod[p] - lo]
                        ag[k, 0, q] += pval[p] * n0 * inv
                        ag[k, 1, q] += pval[p] * n1 * inv
                    for p in range(fptr[r], fptr[r + 1]):
                        k = slot[fnodes[p] - lo]
                        ag[k, 0, q] += fval[p] * n0 * inv
                        ag[k, 1, q] += fval[p] * n1 * inv
                elif dim == 3:
                    n0, n1, n2 = snw[s, 0], snw[s, 1], snw[s, 2]
                    for p in range(pptr[r], pptr[r + 1]):
                        k = slot[nod[p] - lo]
                        ag[k, 0, q] += pval[p] * n0 * inv
                        ag[k, 1, q] += pval[p] * n1 * inv
                        ag[k, 2, q] += pval[p] * n2 * inv
                    for p in range(fptr[r], fptr[r + 1]):
                        k = slot[fnodes[p] - lo]
                        ag[k, 0, q] += fval[p] * n0 * inv
                        ag[k, 1, q] += fval[p] * n1 * inv
                        ag[k, 2, q] += fval[p] * n2 * inv
                else:
                    for p in range(pptr[r], pptr[r + 1]):
                        k = slot[nod[p] - lo]
                        for d in range(dim):
                            ag[k, d, q] += pval[p] * snw[s, d] * inv
                    for p in range(fptr[r], fptr[r + 1]):
                        k = slot[fnodes[p] - lo]
                        for d in range(dim):
                            ag[k, d, q] += fval[p] * snw[s, d] * inv
        for k in range(c):
            loc[k, e] = un[uptr[e] + k]
            for q in range(nq):
                V[k, e, q] = av[k, q]
                av[k, q] = 0.0
            for d in range(dim):
                for q in range(nq):
                    G[k, d, e, q] = ag[k, d, q]
                    ag[k, d, q] = 0.0
        for i in range(uptr[e], uptr[e + 1]):
            slot[un[i] - lo] = -1


class SmoothedCells:
    """The cells' layout from smoothed shape functions, planned (each cell's
    local functions known) and written on demand (:meth:`fill`): the two
    passes of :func:`smoothed_cell_layout`, so that a block can be written
    straight into a larger layout once its row count is known.

    Attributes
    ----------
    counts : ndarray, (ncells,)
        Local functions of each cell.
    rows : int
        The largest count (at least 1).
    """

    def __init__(self, ncells, nq, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr,
                 sidx, snw, vol, nnodes):
        self.ncells, self.nq = int(ncells), int(nq)
        self._nod, self._lo, self._hi, self._un, self._uptr, self.counts = \
            _smoothed_cell_unions(ncells, nq, pptr, pidx, particles, fptr, fnodes, sptr,
                                  sidx, nnodes)
        self.rows = max(1, int(self.counts.max(initial=0)))
        self._rest = (pptr, pval, fptr, fnodes, fval, sptr, sidx, snw, vol)

    def fill(self, loc, V, G):
        """Write the cells into ``loc (>= rows, ncells)``, ``V (>= rows, ncells,
        nq)``, ``G (>= rows, dim, ncells, nq)`` (views of a larger layout
        allowed; rows past a cell's count are left as they are)."""
        pptr, pval, fptr, fnodes, fval, sptr, sidx, snw, vol = self._rest
        _smoothed_cell_fill(self.ncells, self.nq, pptr, self._nod, self._lo, self._hi,
                            self._un, self._uptr, self.counts, pval, fptr, fnodes, fval,
                            sptr, sidx, snw, vol, loc, V, G)


def smoothed_cell_layout(ncells, nq, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr,
                         sidx, snw, vol, nnodes):
    """:func:`smoothed_gradients` written straight into a cell layout (eq. 15).

    The value points are ``nq`` per cell, cell by cell (``ncells * nq`` of
    them, then the boundary points, as in :func:`smoothed_gradients`).  Each
    cell's local functions are the distinct nodes seen by its value points and
    their boundary points, in ascending order (the slots of
    :func:`~skfem_meshfree.layout.cell_unions`); each value and gradient is
    summed in the order :func:`smoothed_gradients` sums it, so the layout is
    the one :func:`smoothed_gradients`, ``cell_unions`` and ``fill_entries``
    build, to the last bit, without the table by point in between.

    Returns ``loc_nodes (rows, ncells)``, ``V (rows, ncells, nq)``, ``G
    (rows, dim, ncells, nq)`` and ``counts (ncells,)``, ``rows`` the largest
    count; padding is zero.  :class:`SmoothedCells` is the same in two steps.
    """
    plan = SmoothedCells(ncells, nq, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr,
                         sidx, snw, vol, nnodes)
    dim = snw.shape[1]
    loc = np.zeros((plan.rows, ncells), dtype=np.int64)
    V = np.zeros((plan.rows, ncells, nq))
    G = np.zeros((plan.rows, dim, ncells, nq))
    plan.fill(loc, V, G)
    return loc, V, G, plan.counts
