"""Pieces of hexahedra and tetrahedra: sub-hexahedra with bilinear faces.

Hexahedra: the eight images of the reference cube's octants under the
trilinear map; tetrahedra: four hexahedra through the centroid, the face
centroids and the edge midpoints.  Faces carry 2 x 2 Gauss points.
"""
import numpy as np
from skfem import MeshHex1

from .pieces_base import G2, finish_pieces, midpoint, unique_rows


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
    first, inv = unique_rows(K)
    return finish_pieces(np.repeat(tind, nv), np.tile(np.arange(nv), ne), t.T.ravel(), inv, S,
                   arrange(x), arrange(nw), O, first, nf, arrange(refs.reshape(-1, nqb, 3)))


def _mid(a, b):
    """Corner: midpoint of the edge between local vertices a and b."""
    return lambda P, t: midpoint(P, t[a], t[b])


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

