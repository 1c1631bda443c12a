"""The particle neighbour search: particles whose support holds each point.

Per point (:func:`find_neighbours`, trees) or per cell of the mesh
(:func:`find_neighbours_in_cells`: candidates once per cell from the bucket
grids of :mod:`.grid` or the trees of :mod:`.trees`, then filtered point by
point in numba).
"""
import numba
import numpy as np
from scipy.spatial import cKDTree

from .._csr import csr_from_keys, scatter_max
from ..errors import SupportTooLargeError
from ..supports import support_radii
from .boxes import EDGE_TOL, cell_boxes
from .grid import grid_candidates
from .memory import estimate_pairs, memory_limit
from .trees import group_trees, scaled_query_radius

__all__ = ["find_neighbours", "find_neighbours_in_cells", "grouped_pairs",
           "filter_candidates"]


def find_neighbours(x, xp, ap, spherical=False):
    """Particles whose support contains each point, in CSR layout by point.

    A particle is a neighbour of ``x`` if ``|x - x_I| < a_I (1 - EDGE_TOL)``
    in the max norm (box support) or the Euclidean norm (spherical support);
    the window is zero on and beyond the support's edge and below 1e-26
    within ``EDGE_TOL`` of it, so such particles are left out.  With radii
    per coordinate the norms are those of :math:`((x_d - x_{Id}) / a_{I,d})_d`
    against ``1 - EDGE_TOL``.
    Particles are searched in groups of similar support radius (within a
    factor 1.5, per coordinate for per-coordinate radii), each with
    :meth:`scipy.spatial.cKDTree.sparse_distance_matrix` at the group's largest
    radius (in coordinates divided by the group's largest radii, per
    coordinate), so graded meshes and stretched cells cost little extra.

    Parameters
    ----------
    x : ndarray, (npts, dim)
        Points.
    xp : ndarray, (npart, dim)
        Particle coordinates.
    ap : ndarray, (npart,) or (npart, dim)
        Support radii, one per particle or one per particle and coordinate.
    spherical : bool
        Spherical (Euclidean) instead of box support.

    Returns
    -------
    ptr : ndarray, (npts + 1,)
    nbr : ndarray
        Particle indices; those of point g are ``nbr[ptr[g]:ptr[g + 1]]``,
        ascending.
    """
    npts = x.shape[0]
    npart = len(xp)
    if npart == 0 or npts == 0:
        return np.zeros(npts + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ap = support_radii(ap, npart, x.shape[1])
    return grouped_pairs(x, xp, ap, spherical, 1.0 - EDGE_TOL, 0.0)


def grouped_pairs(y, xp, ap, spherical, shrink, reach):
    """CSR by row of the pairs (row i of ``y``, particle I) with
    ``|y_i - x_I| < ap[I] * shrink + reach[i]``, particles ascending per row;
    searched with one tree per group of similar support (:func:`~.trees.support_groups`).
    Radii per coordinate (``ap`` of shape ``(npart, dim)``): :func:`_directional_pairs`."""
    if ap.ndim == 2:
        return _directional_pairs(y, xp, ap, spherical, shrink, reach)
    npart = len(xp)
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (len(y),))
    p = 2 if spherical else np.inf
    tree = cKDTree(y)
    keys = []
    for grp, _, sub, _ in group_trees(xp, ap):
        S = tree.sparse_distance_matrix(sub, float(ap[grp].max() + reach.max()), p=p,
                                        output_type="ndarray")
        part = grp[S["j"]]
        keep = S["v"] < ap[part] * shrink + reach[S["i"]]
        keys.append(S["i"][keep].astype(np.int64) * npart + part[keep])
    return csr_from_keys(keys, len(y), npart)


def _group_rows(y, reach, box):
    """Rows of ``y`` whose box (half-widths ``reach``) may meet the box ``(lo,
    hi)`` of a group's supports: a cheap bounding-box cut."""
    lo, hi = box
    pad = 1e-9 * (hi - lo)
    return np.flatnonzero(np.all((y + reach >= lo - pad) & (y - reach <= hi + pad), axis=1))


def _directional_pairs(y, xp, ap, spherical, shrink, reach):
    """:func:`grouped_pairs` for radii per coordinate, ``ap`` (npart, dim), and
    reach per row and coordinate (half-widths of the rows' boxes, 0 for points).

    A pair is kept if ``|y_d - x_Id| < a_Id shrink + reach_d`` along every d
    (box) or ``sum_d (max(|y_d - x_Id| - reach_d, 0) / a_Id)^2 < shrink^2``
    (spherical: the scaled distance; for points exactly :func:`_inside`).  Each
    group of similar radii is searched in coordinates divided by its largest
    radii, so a stretched support does not fetch the aspect ratio times too many
    candidates.
    """
    npart, dim = ap.shape
    y = np.ascontiguousarray(y, dtype=np.float64)
    xp = np.ascontiguousarray(xp, dtype=np.float64)
    ap = np.ascontiguousarray(ap)
    reach = np.ascontiguousarray(np.broadcast_to(np.asarray(reach, dtype=np.float64),
                                                 (len(y), dim)))
    p = 2 if spherical else np.inf
    keys = []
    for grp, R, sub, box in group_trees(xp, ap):
        rows = _group_rows(y, reach, box)
        if len(rows) == 0:
            continue
        radius = scaled_query_radius(reach[rows] / R, spherical)
        S = cKDTree(y[rows] / R).sparse_distance_matrix(sub, radius, p=p,
                                                        output_type="ndarray")
        i = rows[S["i"]].astype(np.int64)
        part = grp[S["j"]].astype(np.int64)
        keep = _keep_pairs(y, xp, ap, reach, i, part, float(shrink), bool(spherical))
        keys.append(i[keep] * npart + part[keep])
    return csr_from_keys(keys, len(y), npart)


@numba.njit(cache=True, nogil=True)
def _keep_pairs(y, xp, ap, reach, rows, part, shrink, spherical):
    """The pairs (rows[k], part[k]) that :func:`_directional_pairs` keeps."""
    dim = y.shape[1]
    keep = np.empty(len(rows), dtype=np.bool_)
    for k in range(len(rows)):
        i, I = rows[k], part[k]
        ok = True
        if spherical:
            r = 0.0
            for d in range(dim):
                t = max(abs(y[i, d] - xp[I, d]) - reach[i, d], 0.0) / ap[I, d]
                r += t * t
            ok = r < shrink * shrink
        else:
            for d in range(dim):
                if not abs(y[i, d] - xp[I, d]) < ap[I, d] * shrink + reach[i, d]:
                    ok = False
                    break
        keep[k] = ok
    return keep


@numba.njit(cache=True, nogil=True)
def filter_candidates(x, cell_slot, cptr, cand, xp, ap, spherical):
    """Per point, the candidates of its cell that truly see it (CSR by point);
    ``ap`` is ``(npart, 1)`` (isotropic) or ``(npart, dim)``.  One pass over
    the candidates, into an output sized by their count (a view of it is
    returned).  For one radius per particle the test of :func:`_inside` is
    written out on the candidates' coordinates gathered side by side, without
    branches (each candidate is written, the count advanced by the test)."""
    npts, dim = x.shape
    ptr = np.zeros(npts + 1, dtype=np.int64)
    cap = 0
    for g in range(npts):
        cap += cptr[cell_slot[g] + 1] - cptr[cell_slot[g]]
    out = np.empty(cap + 1, dtype=np.int64)
    o = 0
    if ap.shape[1] > 1:  # radii per coordinate
        for g in range(npts):
            c = cell_slot[g]
            for p in range(cptr[c], cptr[c + 1]):
                I = cand[p]
                if _inside(x[g], xp[I], ap[I], spherical):
                    out[o] = I
                    o += 1
            ptr[g + 1] = o
        return ptr, out[:o]
    shrink = 1.0 - EDGE_TOL
    nc = len(cand)
    cx = np.empty((nc, dim))
    ca = np.empty(nc)  # the shrunk radius (squared where spherical)
    for p in range(nc):
        I = cand[p]
        for d in range(dim):
            cx[p, d] = xp[I, d]
        ca[p] = ap[I, 0] * shrink
        if spherical:
            ca[p] = ca[p] * ca[p]
    for g in range(npts):
        c = cell_slot[g]
        if spherical:
            for p in range(cptr[c], cptr[c + 1]):
                r = 0.0
                for d in range(dim):
                    r += (x[g, d] - cx[p, d]) ** 2
                out[o] = cand[p]
                o += r < ca[p]
        elif dim == 2:  # out unless |x_d - x_Id| >= a along some d (NaN: in)
            x0, x1 = x[g, 0], x[g, 1]
            for p in range(cptr[c], cptr[c + 1]):
                a0 = ca[p]
                out_ = (abs(x0 - cx[p, 0]) >= a0) | (abs(x1 - cx[p, 1]) >= a0)
                out[o] = cand[p]
                o += 1 - out_
        elif dim == 3:
            x0, x1, x2 = x[g, 0], x[g, 1], x[g, 2]
            for p in range(cptr[c], cptr[c + 1]):
                a0 = ca[p]
                out_ = ((abs(x0 - cx[p, 0]) >= a0) | (abs(x1 - cx[p, 1]) >= a0)
                        | (abs(x2 - cx[p, 2]) >= a0))
                out[o] = cand[p]
                o += 1 - out_
        else:
            for p in range(cptr[c], cptr[c + 1]):
                out_ = False
                for d in range(dim):
                    out_ |= abs(x[g, d] - cx[p, d]) >= ca[p]
                out[o] = cand[p]
                o += 1 - out_
        ptr[g + 1] = o
    return ptr, out[:o]


@numba.njit(cache=True, inline="always")
def _inside(x, y, a, spherical):
    """Whether ``x`` lies inside the support of radii ``a`` (length 1: one
    radius, or dim) around ``y``, shrunk by ``EDGE_TOL``."""
    if a.shape[0] == 1:
        a0 = a[0]
        if spherical:
            r = 0.0
            for d in range(x.shape[0]):
                r += (x[d] - y[d]) ** 2
            return r < (a0 * (1.0 - EDGE_TOL)) ** 2
        for d in range(x.shape[0]):
            if abs(x[d] - y[d]) >= a0 * (1.0 - EDGE_TOL):
                return False
        return True
    if spherical:  # the scaled distance, as _directional_pairs
        r = 0.0
        for d in range(x.shape[0]):
            t = abs(x[d] - y[d]) / a[d]
            r += t * t
        return r < (1.0 - EDGE_TOL) * (1.0 - EDGE_TOL)
    for d in range(x.shape[0]):
        if abs(x[d] - y[d]) >= a[d] * (1.0 - EDGE_TOL):
            return False
    return True


def find_neighbours_in_cells(x, cells, mesh, xp, ap, spherical=False):
    """:func:`find_neighbours` for points that lie in known mesh cells.

    Candidates are found once per cell (particles whose support can reach the
    cell's bounding box, in groups of similar support: in the groups' bucket
    grids, :func:`~.grid.grid_candidates`, or where those do not apply by
    :meth:`cKDTree.sparse_distance_matrix` between cell centres and
    particles), then filtered point by point in numba.  Same result and
    ordering as :func:`find_neighbours`; ``ap`` as there, ``(npart,)`` or
    ``(npart, dim)``.  Raises :class:`~skfem_meshfree.errors.SupportTooLargeError`
    where the lists would exceed :func:`~.memory.memory_limit`.
    """
    npts = x.shape[0]
    npart = len(xp)
    if npart == 0 or npts == 0:
        return np.zeros(npts + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ap = support_radii(ap, npart, x.shape[1])
    ucells, cell_slot, centre, reach = cell_boxes(mesh, cells, spherical, ap.ndim == 2)
    ncand, npairs, nbytes = estimate_pairs(npts, cell_slot, centre, reach, xp, ap, spherical,
                                      sample=256)
    limit = memory_limit()
    if nbytes > limit:
        raise SupportTooLargeError(
            f"The neighbour lists of this support would take about {nbytes / 1e9:.3g} GB "
            f"({npairs:.3g} point-particle pairs for {npts} points, {npairs / npts:.0f} "
            f"particles per point), above the limit of {limit / 1e9:.3g} GB "
            "(skfem_meshfree.neighbours.MEMORY_LIMIT, default half the memory); use a "
            "smaller support.", estimate=nbytes, pairs=npairs, limit=limit)
    slot = cell_slot.astype(np.int64).ravel()
    if ap.ndim == 1:  # each cell's reach grown to its farthest point (a point
        # located in a cell up to a tolerance may lie just outside its box)
        off = np.ascontiguousarray(x, dtype=np.float64) - centre[:, cell_slot].T
        far = np.sqrt((off * off).sum(axis=1)) if spherical else np.abs(off).max(axis=1)
        reach = np.ascontiguousarray(reach, dtype=np.float64).copy()
        scatter_max(reach, slot, far)
    found = grid_candidates(centre.T, xp, ap, spherical, reach, edge=EDGE_TOL)
    cptr, cand = found if found is not None else grouped_pairs(
        centre.T, xp, ap, spherical, 1.0, reach)
    return filter_candidates(np.ascontiguousarray(x, dtype=np.float64),
                              slot, cptr, cand,
                              np.ascontiguousarray(xp, dtype=np.float64),
                              np.ascontiguousarray(ap.reshape(npart, -1)), bool(spherical))
