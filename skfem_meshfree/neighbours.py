"""Nodal spacings, support radii and the particle neighbour search.

Kernels are Lagrangian: supports and neighbour lists are built once, in the
reference configuration, with :class:`scipy.spatial.cKDTree`.
"""
import os

import numba
import numpy as np
from scipy.spatial import cKDTree

#: A particle sees a point if their distance is below ``a_I (1 - EDGE_TOL)``:
#: points that lie on a support's edge up to round-off (cell edges and nodes of
#: regular grids, where ``c h`` is a multiple of the step) would otherwise
#: keep particles whose window there is ~1e-30, which double the local
#: functions of smoothed schemes for nothing.
EDGE_TOL = 1e-9

#: Memory (bytes) that the neighbour lists of one search and the shape
#: functions built on them may take; None: half the physical memory.
MEMORY_LIMIT = None
#: Bytes per point-particle pair downstream of the search (neighbour index,
#: value, gradient and their merged copies), per dimension ``d``: 8 (4 + 2 d).
#: Bytes per candidate (cell, particle) pair of the search itself: 48.
CANDIDATE_BYTES = 48


class SupportTooLargeError(ValueError):
    """The neighbour lists of the requested support would not fit in memory.

    ``estimate`` (bytes), ``pairs`` (point-particle pairs) and ``limit``
    (bytes) hold the figures of the message.
    """

    def __init__(self, message, estimate=None, pairs=None, limit=None):
        super().__init__(message)
        self.estimate, self.pairs, self.limit = estimate, pairs, limit


def memory_limit():
    """:data:`MEMORY_LIMIT`, or half the physical memory (8 GB if unknown)."""
    if MEMORY_LIMIT is not None:
        return float(MEMORY_LIMIT)
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX
        return 8e9


def mesh_edges(mesh):
    """Edges of a scikit-fem mesh as a ``(2, nedges)`` node array."""
    dim = mesh.dim()
    if dim == 1:
        return mesh.t[:2]
    if dim == 2:
        return mesh.facets
    return mesh.edges


def nodal_spacing(mesh, nodes=None):
    r"""Nodal spacing :math:`h_I`: the longest mesh edge that ends at node I.

    This is the length that the normalized support multiplies,
    :math:`a_I = c\,h_I`.  On a uniform quadrilateral or hexahedral grid it is
    the grid step; on triangles and tetrahedra made by splitting a grid it is
    the longest (diagonal) edge, so a given ``c`` means a larger support there.

    Parameters
    ----------
    mesh : skfem.Mesh
    nodes : ndarray, optional
        Node indices; all nodes if omitted.
    """
    e = mesh_edges(mesh)
    length = np.linalg.norm(mesh.p[:, e[0]] - mesh.p[:, e[1]], axis=0)
    h = np.zeros(mesh.nvertices)
    np.maximum.at(h, e[0], length)
    np.maximum.at(h, e[1], length)
    return h if nodes is None else h[nodes]


def _support_groups(ap, ratio=1.5):
    """Particles in groups whose support radii differ by at most ``ratio``."""
    order = np.argsort(ap, kind="stable")
    groups, start = [], 0
    for k in range(1, len(order) + 1):
        if k == len(order) or ap[order[k]] > ratio * ap[order[start]]:
            groups.append(order[start:k])
            start = k
    return groups


def find_neighbours(x, xp, ap, spherical=False):
    """Particles whose support contains each point, in CSR layout by point.

    A particle is a neighbour of ``x`` if ``|x - x_I| < a_I (1 - EDGE_TOL)``
    in the max norm (box support) or the Euclidean norm (spherical support);
    the window is zero on and beyond the support's edge and below 1e-26
    within ``EDGE_TOL`` of it, so such particles are left out.
    Particles are searched in groups of similar support radius (within a
    factor 1.5), each with :meth:`scipy.spatial.cKDTree.sparse_distance_matrix`
    at the group's largest radius, so graded meshes cost little extra.

    Parameters
    ----------
    x : ndarray, (npts, dim)
        Points.
    xp : ndarray, (npart, dim)
        Particle coordinates.
    ap : ndarray, (npart,)
        Support radii.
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
    return _grouped_pairs(x, xp, ap, spherical, 1.0 - EDGE_TOL, 0.0)


def _grouped_pairs(y, xp, ap, spherical, shrink, reach):
    """CSR by row of the pairs (row i of ``y``, particle I) with
    ``|y_i - x_I| < ap[I] * shrink + reach[i]``, particles ascending per row;
    searched with one tree per group of similar support (:func:`_support_groups`)."""
    npart = len(xp)
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (len(y),))
    p = 2 if spherical else np.inf
    tree = cKDTree(y)
    keys = []
    for grp in _support_groups(ap):
        sub = cKDTree(xp[grp])
        S = tree.sparse_distance_matrix(sub, float(ap[grp].max() + reach.max()), p=p,
                                        output_type="ndarray")
        part = grp[S["j"]]
        keep = S["v"] < ap[part] * shrink + reach[S["i"]]
        keys.append(S["i"][keep].astype(np.int64) * npart + part[keep])
    key = np.sort(np.concatenate(keys))
    row, part = np.divmod(key, npart)
    ptr = np.zeros(len(y) + 1, dtype=np.int64)
    np.cumsum(np.bincount(row, minlength=len(y)), out=ptr[1:])
    return ptr, part


@numba.njit(cache=True)
def _filter_candidates(x, cell_slot, cptr, cand, xp, ap, spherical):
    """Per point, the candidates of its cell that truly see it (CSR by point)."""
    npts, dim = x.shape
    ptr = np.zeros(npts + 1, dtype=np.int64)
    for g in range(npts):
        c = cell_slot[g]
        n = 0
        for p in range(cptr[c], cptr[c + 1]):
            I = cand[p]
            if _inside(x[g], xp[I], ap[I], spherical):
                n += 1
        ptr[g + 1] = ptr[g] + n
    out = np.empty(ptr[npts], dtype=np.int64)
    for g in range(npts):
        c = cell_slot[g]
        o = ptr[g]
        for p in range(cptr[c], cptr[c + 1]):
            I = cand[p]
            if _inside(x[g], xp[I], ap[I], spherical):
                out[o] = I
                o += 1
    return ptr, out


@numba.njit(cache=True, inline="always")
def _inside(x, y, a, spherical):
    if spherical:
        r = 0.0
        for d in range(x.shape[0]):
            r += (x[d] - y[d]) ** 2
        return r < (a * (1.0 - EDGE_TOL)) ** 2
    for d in range(x.shape[0]):
        if abs(x[d] - y[d]) >= a * (1.0 - EDGE_TOL):
            return False
    return True


def find_neighbours_in_cells(x, cells, mesh, xp, ap, spherical=False):
    """:func:`find_neighbours` for points that lie in known mesh cells.

    Candidates are found once per cell (particles whose support can reach the
    cell's bounding box, by :meth:`cKDTree.sparse_distance_matrix` between
    cell centres and particles, in groups of similar support), then filtered
    point by point in numba: about ten times fewer tree pairs than a search
    per point.  Same result and ordering as :func:`find_neighbours`.
    """
    npts = x.shape[0]
    npart = len(xp)
    if npart == 0 or npts == 0:
        return np.zeros(npts + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ucells, cell_slot, centre, reach = _cell_boxes(mesh, cells, spherical)
    ncand, npairs, nbytes = _estimate(npts, cell_slot, centre, reach, xp, ap, spherical)
    limit = memory_limit()
    if nbytes > limit:
        raise SupportTooLargeError(
            f"The neighbour lists of this support would take about {nbytes / 1e9:.3g} GB "
            f"({npairs:.3g} point-particle pairs for {npts} points, {npairs / npts:.0f} "
            f"particles per point), above the limit of {limit / 1e9:.3g} GB "
            "(skfem_meshfree.neighbours.MEMORY_LIMIT, default half the memory); use a "
            "smaller support.", estimate=nbytes, pairs=npairs, limit=limit)
    cptr, cand = _grouped_pairs(centre.T, xp, ap, spherical, 1.0, reach)
    return _filter_candidates(np.ascontiguousarray(x, dtype=np.float64),
                              cell_slot.astype(np.int64).ravel(), cptr, cand,
                              np.ascontiguousarray(xp, dtype=np.float64),
                              np.ascontiguousarray(ap, dtype=np.float64), bool(spherical))


def _cell_boxes(mesh, cells, spherical):
    """Distinct cells, the slot of each point's cell, their bounding-box
    centres (dim, nc) and reach (half diagonal or half width)."""
    present = np.zeros(mesh.nelements, dtype=bool)  # distinct cells without sorting
    present[cells] = True
    ucells = np.flatnonzero(present)
    cell_slot = (np.cumsum(present) - 1)[cells]
    pv = mesh.p[:, mesh.t[:, ucells]]  # (dim, nv, nc)
    lo, hi = pv.min(axis=1), pv.max(axis=1)
    centre = 0.5 * (lo + hi)
    half = (0.5 * (hi - lo)).T  # (nc, dim)
    reach = np.linalg.norm(half, axis=1) if spherical else half.max(axis=1)
    return ucells, cell_slot, centre, reach


def _estimate(npts, cell_slot, centre, reach, xp, ap, spherical, sample=1000):
    """Estimated candidate pairs, point-particle pairs and bytes of
    :func:`find_neighbours_in_cells`, from ball counts around at most
    ``sample`` cells (an upper bound: each group counts at its largest radius)."""
    nc, dim = centre.shape[1], centre.shape[0]
    w = np.bincount(cell_slot, minlength=nc).astype(np.float64)  # points per cell
    idx = np.unique(np.linspace(0, nc - 1, min(nc, sample)).astype(np.int64))
    p = 2 if spherical else np.inf
    counts = np.zeros(len(idx))
    for grp in _support_groups(ap):
        sub = cKDTree(xp[grp])
        counts += sub.query_ball_point(centre[:, idx].T, float(ap[grp].max() + reach.max()),
                                       p=p, return_length=True)
    ncand = counts.mean() * nc
    ws = w[idx].sum()
    npairs = (w[idx] * counts).sum() / ws * npts if ws > 0 else 0.0
    nbytes = npairs * 8.0 * (4 + 2 * dim) + ncand * CANDIDATE_BYTES
    return float(ncand), float(npairs), float(nbytes)


def estimate_neighbour_memory(x, cells, mesh, xp, ap, spherical=False):
    """Estimated bytes of :func:`find_neighbours_in_cells` (and what is built
    on its pairs) for these arguments, without searching."""
    if len(xp) == 0 or len(x) == 0:
        return 0.0
    _, cell_slot, centre, reach = _cell_boxes(mesh, cells, spherical)
    return _estimate(len(x), cell_slot, centre, reach, xp, ap, spherical)[2]
