r"""Smoothing cells (pieces) and their boundary quadrature: the record and the rules.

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
(the LBI sub-cell, see docs/method.md), and the pieces around a node form its
median-dual cell (the SCNI cell).  Shared sub-faces are built once, from
canonical corner coordinates, and referenced by each side with a sign, so
telescoping is exact.  Segments get 2 Gauss points (or the midpoint, see
:func:`segment_rule`), bilinear faces 2 x 2;
a piece's measure is computed from the same boundary quadrature,
:math:`|C| = \frac{1}{d}\oint \mathbf{x}\cdot\mathbf{n}`, which is exact for
these shapes, so linear fields have exact smoothed gradients.

This module holds what every dimension shares: :class:`Pieces`, the segment
rules and the sub-face bookkeeping (:func:`finish_pieces`); the cuts are in
:mod:`.pieces` (1D, 2D, the dispatch :func:`~.pieces.zone_pieces`) and
:mod:`.pieces_3d` (hexahedra, tetrahedra).
"""
from dataclasses import dataclass

import numpy as np

G2 = np.array([0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0)])
G1 = np.array([0.5])
#: Gauss points on [0, 1] for the straight sides of 2D pieces, by count
SEGMENT_RULES = {1: G1, 2: G2}


def segment_rule(npoints):
    """Points on [0, 1] of the ``npoints``-point Gauss rule for 2D piece sides.

    Both rules integrate a linear function exactly on a straight side, so the
    smoothed gradient of a linear field is exact with either; 2 points
    (see docs/method.md) also integrate the quadratics of n = 2 exactly.
    """
    try:
        if isinstance(npoints, (bool, np.bool_)) or npoints not in SEGMENT_RULES:
            raise KeyError(npoints)  # 1.5 is refused, not truncated to 1
        return SEGMENT_RULES[int(npoints)]
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"segment_points={npoints!r}; use 2 (the 2-point Gauss "
                         "rule), 1 (the midpoint rule: also linearly "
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


def midpoint(p, a, b):
    """Edge midpoint from the canonical (sorted) node order."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return 0.5 * (p[:, lo] + p[:, hi])


def unique_rows(keys):
    """First occurrence and inverse of the distinct rows (one void key a row)."""
    k = np.ascontiguousarray(keys, dtype=np.int64)
    v = k.view(np.dtype((np.void, k.dtype.itemsize * k.shape[1]))).ravel()
    _, first, inv = np.unique(v, return_index=True, return_inverse=True)
    return first, inv.ravel()


def finish_pieces(elem, local, node, fid, fsign, xb_all, nw_all, owner_all, first, nfaces_per,
                  lb_all=None):
    """:class:`Pieces` from the sub-faces of every piece (``fid``, ``fsign``
    ``(npieces * nfaces_per,)``), keeping the first occurrence of every
    sub-face (``first``; None: the arrays hold one row per sub-face already);
    volumes from the boundary."""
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
