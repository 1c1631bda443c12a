"""Nodal spacings, support radii and the particle neighbour search.

Kernels are Lagrangian: supports and neighbour lists are built once, in the
reference configuration: per cell of the mesh in uniform bucket grids
(:func:`bucket_grid`, numba) for isotropic supports, with
:class:`scipy.spatial.cKDTree` otherwise (supports per coordinate, crowded
grids) and for searches per point.
"""
import os
import threading
import weakref
from typing import NamedTuple

import numba
import numpy as np
from scipy.spatial import cKDTree

from ._csr import counting_sort as _counting_sort
from ._csr import csr_from_keys as _csr_from_keys
from ._csr import pairs_csr as _pairs_csr
from ._csr import scatter_max, scatter_min  # noqa: F401
from .errors import SupportTooLargeError  # noqa: F401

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


def nodal_spacing(mesh, nodes=None, edges=None):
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
    edges : ndarray, optional
        ``(2, n)`` edges to use instead of :func:`mesh_edges` (any set that
        holds every edge at ``nodes`` gives the same result, e.g. those of the
        elements around them: :class:`~skfem_meshfree.zones.ZoneTopology`).
    """
    e = mesh_edges(mesh) if edges is None else edges
    length = np.linalg.norm(mesh.p[:, e[0]] - mesh.p[:, e[1]], axis=0)
    h = np.zeros(mesh.nvertices)
    scatter_max(h, np.ascontiguousarray(e[0]), length)
    scatter_max(h, np.ascontiguousarray(e[1]), length)
    return h if nodes is None else h[nodes]


def nodal_extent(mesh, nodes=None, edges=None):
    r"""Per-direction nodal spacing :math:`h_{I,d}`: the largest extent
    :math:`|x_{J,d} - x_{I,d}|` along axis d of the mesh edges IJ at node I.

    The lengths that directional supports multiply,
    :math:`a_{I,d} = c\,h_{I,d}` (``support_shape="directional"``).  On a
    grid of ``hx`` by ``hy`` cells (quadrilaterals, or triangles made by
    splitting them: the diagonals add nothing) it is ``(hx, hy)`` at every
    node, so a support spans ``c`` node rows in each direction whatever the
    aspect ratio.  It never exceeds :func:`nodal_spacing`; on cells rotated
    against the axes it is the edges' projections (on a uniform grid rotated by
    45 degrees :math:`h/\sqrt 2` per axis, the spacing of the node rows along
    each axis), so the axis-aligned windows follow stretched cells only as far
    as they are aligned with the axes.

    Parameters
    ----------
    mesh : skfem.Mesh
    nodes : ndarray, optional
        Node indices; all nodes if omitted.
    edges : ndarray, optional
        As :func:`nodal_spacing`'s.

    Returns
    -------
    ndarray, (nnodes, dim)
    """
    e = mesh_edges(mesh) if edges is None else edges
    ext = np.abs(mesh.p[:, e[0]] - mesh.p[:, e[1]]).T  # (nedges, dim)
    h = np.zeros((mesh.nvertices, mesh.dim()))
    scatter_max(h, np.ascontiguousarray(e[0]), np.ascontiguousarray(ext))
    scatter_max(h, np.ascontiguousarray(e[1]), np.ascontiguousarray(ext))
    return h if nodes is None else h[nodes]


def _support_groups(ap, ratio=1.5):
    """Particles in groups whose support radii differ by at most ``ratio``
    (per direction for radii of shape ``(npart, dim)``)."""
    if ap.ndim == 2:  # split by the first radius, each part by the next, ...
        groups = [np.arange(len(ap))]
        for d in range(ap.shape[1]):
            groups = [g[sub] for g in groups for sub in _support_groups(ap[g, d], ratio)]
        return groups
    order = np.argsort(ap, kind="stable")
    sorted_ap = ap[order]
    groups, start = [], 0
    while start < len(order):  # a group: up to ratio times its smallest radius
        end = int(np.searchsorted(sorted_ap, ratio * sorted_ap[start], side="right"))
        groups.append(order[start:end])
        start = end
    return groups


#: The groups and trees of the last few particle sets searched (see
#: :func:`_group_trees`), most recent last; the same for the bucket grids
#: (:func:`_group_grids`).
_TREES = []
_GRIDS = []
_TREES_LOCK = threading.Lock()
_TREES_KEPT = 4


def _cached(store, xp, ap, build):
    """``build(xp, ap)``, kept in ``store`` for the last ``_TREES_KEPT``
    particle sets (by identity of ``xp`` and ``ap``, weakly)."""
    with _TREES_LOCK:
        store[:] = [e for e in store if e[0]() is not None and e[1]() is not None]
        for entry in store:
            if entry[0]() is xp and entry[1]() is ap:
                return entry[2]
        built = build(xp, ap)
        try:
            store.append((weakref.ref(xp), weakref.ref(ap), built))
        except TypeError:  # not weakly referable (not an ndarray): not cached
            return built
        del store[:-_TREES_KEPT]
        return built


def _build_trees(xp, ap):
    groups = []
    for grp in _support_groups(ap):
        xg, ag = xp[grp], ap[grp]
        R = ag.max(axis=0) if ap.ndim == 2 else None
        tree = cKDTree(xg / R) if R is not None else cKDTree(xg)
        box = ((xg - ag).min(axis=0), (xg + ag).max(axis=0)) if R is not None else None
        groups.append((grp, R, tree, box))
    return groups


def _group_trees(xp, ap):
    """Groups of similar support (:func:`_support_groups`) with, for each, the
    largest radii ``R`` (per coordinate for ``(npart, dim)`` radii, else None),
    the tree of its particles (in coordinates divided by ``R`` where per
    coordinate) and their bounding box grown by the radii.

    Built once for given arrays ``xp`` and ``ap`` (by identity, weakly: they
    must not be changed in place afterwards) and kept for the last
    ``_TREES_KEPT`` of them: a basis built in blocks of cells searches the same
    particles once per block (:func:`release_trees` drops them).
    """
    return _cached(_TREES, xp, ap, _build_trees)


#: Buckets of a group's grid per particle, at most: where a group's particles
#: are sparse over a wide box, its buckets grow wider than below.
GRID_BUCKETS_PER_PARTICLE = 4
#: Width of a grid's buckets, in the group's largest radius (half: on a
#: uniform 2D grid with ``c = 2`` a block's search took 2.3 ms against 2.8 ms
#: with buckets as wide as the radius).
GRID_WIDTH = 0.5
#: Largest crowding (the mean, over a grid's particles, of the count of their
#: bucket) of a grid whose buckets had to be widened more than twice beyond
#: :data:`GRID_WIDTH` (particles clustered in a wide box, e.g. a refined spot:
#: most of a query's scan would be wasted); such grids are not used, the trees
#: search instead.  Uniform and graded meshes give 1-5 where widened.
GRID_CROWDING = 16.0


class BucketGrid(NamedTuple):
    """A uniform grid of buckets over a group of particles (:func:`bucket_grid`).
    The first six fields are what the numba kernels take, in that order."""

    lo: np.ndarray  #: the grid's origin (dim,)
    H: float  #: bucket width
    nb: np.ndarray  #: buckets per coordinate (dim,)
    stride: np.ndarray  #: bucket strides per coordinate, the first one's 1
    ptr: np.ndarray  #: CSR pointer of the particles by bucket
    xs: np.ndarray  #: the particles' coordinates, sorted by bucket, then index (n, dim)
    a_s: np.ndarray  #: their radii, in that order
    ids: np.ndarray  #: their indices, in that order
    amax: float  #: the largest radius
    crowding: float  #: the mean over particles of their bucket's count
    xabs: float  #: the largest coordinate magnitude

    @property
    def crowded(self):
        """Buckets widened more than twice beyond :data:`GRID_WIDTH` times the
        largest radius, and crowded beyond :data:`GRID_CROWDING`."""
        return self.H > 2.0 * GRID_WIDTH * self.amax and self.crowding > GRID_CROWDING


#: Most widenings of a grid's buckets before :func:`bucket_grid` gives up.
_GRID_WIDENINGS = 200


def bucket_grid(xg, ag, ids):
    """A uniform grid of buckets over particles ``xg (n, dim)`` of radii ``ag
    (n,)`` and indices ``ids``: buckets :data:`GRID_WIDTH` times the largest
    radius wide (wider where that would give more than
    :data:`GRID_BUCKETS_PER_PARTICLE` per particle), particles sorted by
    bucket, then by index.

    Returns a :class:`BucketGrid`, or None where the particles' extent is not
    finite (coordinates near the float range's ends) or the widening does not
    settle.
    """
    n, dim = xg.shape
    lo = xg.min(axis=0)
    ext = xg.max(axis=0) - lo
    if not np.isfinite(ext).all():
        return None
    amax = float(ag.max())
    # a floor for the width: buckets of zero-extent or zero-radius groups
    H = max(GRID_WIDTH * amax, float(ext.max()) * 1e-12,
            1e-300 + 1e-15 * float(np.abs(lo).max(initial=0.0)))
    limit = GRID_BUCKETS_PER_PARTICLE * n + 64
    for _ in range(_GRID_WIDENINGS):
        nb = np.floor(ext / H).astype(np.int64) + 1
        total = float(np.prod(nb.astype(np.float64)))
        if total <= limit:
            break
        H *= 1.01 * (total / limit) ** (1.0 / dim)
    else:
        return None
    idx = np.minimum(((xg - lo) / H).astype(np.int64), nb - 1)
    stride = np.cumprod(np.concatenate([[1], nb[:-1]])).astype(np.int64)
    key = idx @ stride
    ptr, order = _counting_sort(key, np.argsort(ids, kind="stable"), int(total))
    count = np.diff(ptr)
    crowding = float((count * count).sum()) / max(n, 1)
    return BucketGrid(lo.astype(np.float64), float(H), nb, stride, ptr,
                      np.ascontiguousarray(xg[order]),
                      np.ascontiguousarray(ag[order], dtype=np.float64),
                      ids[order].astype(np.int64), amax, crowding,
                      float(np.abs(xg).max(initial=0.0)))


def _build_grids(xp, ap):
    if not (np.isfinite(xp).all() and np.isfinite(ap).all()):
        return None
    xp = np.asarray(xp, dtype=np.float64)
    grids = [bucket_grid(xp[g], ap[g], g) for g in _support_groups(ap)]
    if any(g is None or g.crowded for g in grids):
        return None
    return grids


def _group_grids(xp, ap):
    """:func:`bucket_grid` of each group of similar support (isotropic radii),
    cached as :func:`_group_trees`; None where a coordinate or radius is not
    finite, or a grid would be crowded (:attr:`BucketGrid.crowded`): the
    trees' search takes those."""
    return _cached(_GRIDS, xp, ap, _build_grids)


def release_trees(xp=None):
    """Drop the cached search trees and grids of particles ``xp`` (all if None)."""
    with _TREES_LOCK:
        for store in (_TREES, _GRIDS):
            store[:] = [e for e in store if xp is not None and e[0]() is not xp]


def _radii(ap, npart, dim):
    """Support radii ``(npart,)`` (isotropic) or ``(npart, dim)`` (one per
    coordinate), checked; a one-column table is isotropic."""
    ap = np.asarray(ap, dtype=np.float64)
    if ap.ndim == 2 and ap.shape[1] == 1:
        ap = ap[:, 0]
    if ap.shape not in ((npart,), (npart, dim)):
        raise ValueError(f"support radii of shape {ap.shape}: expected ({npart},) or "
                         f"({npart}, {dim}).")
    return ap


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
    ap = _radii(ap, npart, x.shape[1])
    return _grouped_pairs(x, xp, ap, spherical, 1.0 - EDGE_TOL, 0.0)


def _grouped_pairs(y, xp, ap, spherical, shrink, reach):
    """CSR by row of the pairs (row i of ``y``, particle I) with
    ``|y_i - x_I| < ap[I] * shrink + reach[i]``, particles ascending per row;
    searched with one tree per group of similar support (:func:`_support_groups`).
    Radii per coordinate (``ap`` of shape ``(npart, dim)``): :func:`_directional_pairs`."""
    if ap.ndim == 2:
        return _directional_pairs(y, xp, ap, spherical, shrink, reach)
    npart = len(xp)
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (len(y),))
    p = 2 if spherical else np.inf
    tree = cKDTree(y)
    keys = []
    for grp, _, sub, _ in _group_trees(xp, ap):
        S = tree.sparse_distance_matrix(sub, float(ap[grp].max() + reach.max()), p=p,
                                        output_type="ndarray")
        part = grp[S["j"]]
        keep = S["v"] < ap[part] * shrink + reach[S["i"]]
        keys.append(S["i"][keep].astype(np.int64) * npart + part[keep])
    return _csr_from_keys(keys, len(y), npart)


@numba.njit(cache=True, inline="always")
def _bucket_range(yi, r, lo, H, nb, blo, bhi, cur):
    """The buckets of a :func:`bucket_grid` that a box of half-width ``r``
    around ``yi`` meets, per coordinate into ``blo``, ``bhi`` (and ``cur`` set
    to ``blo``); False where it meets none.  The bounds are padded for their
    round-off, so no particle within ``r`` is missed."""
    for d in range(len(yi)):
        pad = 1e-9 * r + 1e-15 * (abs(yi[d]) + abs(lo[d]) + r)
        b0 = np.floor((yi[d] - r - pad - lo[d]) / H)
        b1 = np.floor((yi[d] + r + pad - lo[d]) / H)
        if b1 < 0 or b0 > nb[d] - 1:
            return False
        blo[d] = int(max(b0, 0.0))  # clamped before the cast: no overflow
        bhi[d] = int(min(b1, nb[d] - 1.0))
        cur[d] = blo[d]
    return True


@numba.njit(cache=True, inline="always")
def _next_run(cur, blo, bhi):
    """Step ``cur`` over the coordinates past the first (whose buckets lie side
    by side, one run of particles); False after the last run."""
    d = 1
    while d < len(cur):
        cur[d] += 1
        if cur[d] <= bhi[d]:
            return True
        cur[d] = blo[d]
        d += 1
    return False


@numba.njit(cache=True, inline="always")
def _run_key(cur, stride):
    """The bucket of ``cur`` with the first coordinate at 0."""
    key = 0
    for d in range(1, len(cur)):
        key += cur[d] * stride[d]
    return key


@numba.njit(cache=True, inline="always")
def _gap(y, i, xs, p, spherical):
    """``max_d |y_id - x_pd|`` (box), or ``sum_d (y_id - x_pd)^2`` (spherical:
    squared, as the trees compare it)."""
    v = 0.0
    if spherical:
        for d in range(y.shape[1]):
            v += (y[i, d] - xs[p, d]) ** 2
    else:
        for d in range(y.shape[1]):
            v = max(v, abs(y[i, d] - xs[p, d]))
    return v


#: Round-off allowance of the tight candidate test (:func:`grid_candidates`
#: with ``edge``), in units of the float epsilon times the coordinates' size.
CANDIDATE_SLACK = 16.0
_EPS = float(np.finfo(np.float64).eps)


@numba.njit(cache=True, nogil=True)
def _grid_pairs(y, reach, spherical, lo, H, nb, stride, ptr, xs, a_s, ids, amax, xabs,
                edge, rows, parts, n):
    """Append to ``rows``, ``parts`` (``n`` used) the pairs (row i of ``y``,
    particle I) of one :func:`bucket_grid` with ``|y_i - x_I| < a_I +
    reach[i]`` (max norm, or Euclidean with ``spherical``), or with ``edge >
    0`` the tight test ``|y_i - x_I| < a_I (1 - edge) + reach[i] + s_i``,
    ``s_i`` the round-off allowance :data:`CANDIDATE_SLACK` ``eps (|y_i| +
    |x| + a + reach[i])``; returns the arrays (grown by doubling) and the new
    count."""
    nrows, dim = y.shape
    blo = np.empty(dim, dtype=np.int64)
    bhi = np.empty(dim, dtype=np.int64)
    cur = np.empty(dim, dtype=np.int64)
    shrink = 1.0 - edge
    for i in range(nrows):
        slack = 0.0
        if edge > 0.0:
            ymax = 0.0
            for d in range(dim):
                ymax = max(ymax, abs(y[i, d]))
            slack = CANDIDATE_SLACK * _EPS * (ymax + xabs + amax + reach[i])
        if not _bucket_range(y[i], amax + reach[i] + slack, lo, H, nb, blo, bhi, cur):
            continue
        while True:
            key = _run_key(cur, stride)
            for p in range(ptr[key + blo[0]], ptr[key + bhi[0] + 1]):
                v = _gap(y, i, xs, p, spherical)
                if spherical:
                    v = np.sqrt(v)
                if (v < a_s[p] + reach[i] if edge == 0.0
                        else v < a_s[p] * shrink + reach[i] + slack):
                    if n == len(rows):
                        r2 = np.empty(2 * n + 1024, dtype=np.int64)
                        p2 = np.empty(2 * n + 1024, dtype=np.int64)
                        r2[:n] = rows[:n]
                        p2[:n] = parts[:n]
                        rows, parts = r2, p2
                    rows[n] = i
                    parts[n] = ids[p]
                    n += 1
            if not _next_run(cur, blo, bhi):
                break
    return rows, parts, n


def grid_candidates(y, xp, ap, spherical, reach, edge=0.0):
    """The candidates of :func:`find_neighbours_in_cells`: the pairs of
    :func:`_grouped_pairs` with ``shrink = 1`` (row i of ``y``, particle I
    with ``|y_i - x_I| < a_I + reach[i]``), or with ``edge`` (the cell search
    passes :data:`EDGE_TOL`, with each cell's reach grown to its farthest
    point) the tight test of :func:`_grid_pairs`, which still holds every
    particle that sees a point within ``reach`` of the row as the point search
    does (``|x - x_I| < a_I (1 - EDGE_TOL)``; by the
    triangle inequality, with round-off allowed for) but leaves out those
    exactly at ``a_I + reach`` (on grids, a whole layer: 3D hexahedra with
    ``c = 2`` had 125 candidates per cell, now 64); for isotropic radii, searched in
    the groups' bucket grids (:func:`bucket_grid`) in numba, free of the GIL
    (a 2D block of 4096 cells: 2.3-2.8 ms in the kernel, 5 ms in all, against
    11-12 ms for the trees' ``sparse_distance_matrix``).  None
    where the grids do not apply (radii per coordinate, or coordinates that
    are not finite)."""
    if ap.ndim != 1 or not np.isfinite(y).all() or not np.isfinite(reach).all():
        return None
    grids = _group_grids(xp, ap)
    if grids is None:
        return None
    y = np.ascontiguousarray(y, dtype=np.float64)
    reach = np.ascontiguousarray(np.broadcast_to(np.asarray(reach, dtype=np.float64),
                                                 (len(y),)))
    cap = 32 * len(y) + 1024
    rows, parts, n = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), 0
    for g in grids:
        rows, parts, n = _grid_pairs(y, reach, bool(spherical), *g[:6], g.a_s, g.ids,
                                     g.amax, g.xabs, float(edge), rows, parts, n)
    return _pairs_csr(rows, parts, n, len(y))


def _scaled_query_radius(rs, spherical):
    """Query radius, in coordinates divided by a group's largest radii, that
    holds every pair a row with scaled reach ``rs`` (nrows, dim) may keep."""
    if rs.size == 0:
        return 1.0
    r = np.sqrt((rs * rs).sum(axis=1)).max() if spherical else rs.max()
    return (1.0 + float(r)) * (1.0 + 1e-9)  # + round-off of the scaled coordinates


def _group_rows(y, reach, box):
    """Rows of ``y`` whose box (half-widths ``reach``) may meet the box ``(lo,
    hi)`` of a group's supports: a cheap bounding-box cut."""
    lo, hi = box
    pad = 1e-9 * (hi - lo)
    return np.flatnonzero(np.all((y + reach >= lo - pad) & (y - reach <= hi + pad), axis=1))


def _directional_pairs(y, xp, ap, spherical, shrink, reach):
    """:func:`_grouped_pairs` for radii per coordinate, ``ap`` (npart, dim), and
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
    for grp, R, sub, box in _group_trees(xp, ap):
        rows = _group_rows(y, reach, box)
        if len(rows) == 0:
            continue
        radius = _scaled_query_radius(reach[rows] / R, spherical)
        S = cKDTree(y[rows] / R).sparse_distance_matrix(sub, radius, p=p,
                                                        output_type="ndarray")
        i = rows[S["i"]].astype(np.int64)
        part = grp[S["j"]].astype(np.int64)
        keep = _keep_pairs(y, xp, ap, reach, i, part, float(shrink), bool(spherical))
        keys.append(i[keep] * npart + part[keep])
    return _csr_from_keys(keys, len(y), npart)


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
def _filter_candidates(x, cell_slot, cptr, cand, xp, ap, spherical):
    """Per point, the candidates of its cell that truly see it (CSR by point);
    ``ap`` is ``(npart, 1)`` (isotropic) or ``(npart, dim)``.  One pass over
    the candidates, into an output sized by their count (a view of it is
    returned).

    For one radius per particle the test of :func:`_inside` is written out on
    the candidates' coordinates gathered side by side, and without branches
    (each candidate is written, the count advanced by the test): 1.3-1.5x
    faster on 2D and 3D blocks, the same lists."""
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
    grids, :func:`grid_candidates`, or where those do not apply by
    :meth:`cKDTree.sparse_distance_matrix` between cell centres and
    particles), then filtered point by point in numba: about ten times fewer
    pairs than a search per point.  Same result and ordering as :func:`find_neighbours`; ``ap``
    as there, ``(npart,)`` or ``(npart, dim)``.
    """
    npts = x.shape[0]
    npart = len(xp)
    if npart == 0 or npts == 0:
        return np.zeros(npts + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ap = _radii(ap, npart, x.shape[1])
    ucells, cell_slot, centre, reach = _cell_boxes(mesh, cells, spherical, ap.ndim == 2)
    ncand, npairs, nbytes = _estimate(npts, cell_slot, centre, reach, xp, ap, spherical,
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
    cptr, cand = found if found is not None else _grouped_pairs(
        centre.T, xp, ap, spherical, 1.0, reach)
    return _filter_candidates(np.ascontiguousarray(x, dtype=np.float64),
                              slot, cptr, cand,
                              np.ascontiguousarray(xp, dtype=np.float64),
                              np.ascontiguousarray(ap.reshape(npart, -1)), bool(spherical))


@numba.njit(cache=True, nogil=True)
def _bounding_boxes(p, t):
    """Lowest and highest vertex coordinates ``(dim, ne)`` of the cells ``t``
    (nv, ne) of the points ``p`` (dim, n); NaN where a vertex has one."""
    dim = p.shape[0]
    nv, ne = t.shape
    lo = np.empty((dim, ne))
    hi = np.empty((dim, ne))
    for e in range(ne):
        for d in range(dim):
            a = b = p[d, t[0, e]]
            for v in range(1, nv):
                c = p[d, t[v, e]]
                if c < a or np.isnan(c):  # NaN propagates, as numpy's min and max
                    a = c
                if c > b or np.isnan(c):
                    b = c
            lo[d, e], hi[d, e] = a, b
    return lo, hi


def _cell_boxes(mesh, cells, spherical, directional=False):
    """Distinct cells, the slot of each point's cell, their bounding-box
    centres (dim, nc) and reach (half diagonal or half width; with
    ``directional`` the half widths per coordinate, (nc, dim))."""
    cells = np.asarray(cells, dtype=np.int64)
    # distinct cells without sorting, over the range the cells span (a block of
    # a zone: not the whole mesh)
    lo = int(cells.min()) if cells.size else 0
    hi = int(cells.max()) + 1 if cells.size else 0
    present = np.zeros(hi - lo, dtype=bool)
    present[cells - lo] = True
    ucells = np.flatnonzero(present) + lo
    cell_slot = (np.cumsum(present) - 1)[cells - lo]
    lo, hi = _bounding_boxes(np.ascontiguousarray(mesh.p, dtype=np.float64),
                             np.ascontiguousarray(mesh.t[:, ucells], dtype=np.int64))
    centre = 0.5 * (lo + hi)
    half = (0.5 * (hi - lo)).T  # (nc, dim)
    if directional:
        return ucells, cell_slot, centre, half
    reach = np.linalg.norm(half, axis=1) if spherical else half.max(axis=1)
    return ucells, cell_slot, centre, reach


@numba.njit(cache=True, nogil=True)
def _grid_count(y, r, spherical, lo, H, nb, stride, ptr, xs):
    """Particles of one :func:`bucket_grid` within ``r`` of each row of ``y``
    (distance at most ``r``, max norm or Euclidean: what
    ``cKDTree.query_ball_point(..., return_length=True)`` counts, the
    Euclidean distance compared squared, as there)."""
    nrows, dim = y.shape
    counts = np.zeros(nrows)
    blo = np.empty(dim, dtype=np.int64)
    bhi = np.empty(dim, dtype=np.int64)
    cur = np.empty(dim, dtype=np.int64)
    r2 = r * r
    for i in range(nrows):
        if not _bucket_range(y[i], r, lo, H, nb, blo, bhi, cur):
            continue
        c = 0
        while True:
            key = _run_key(cur, stride)
            for p in range(ptr[key + blo[0]], ptr[key + bhi[0] + 1]):
                c += _gap(y, i, xs, p, spherical) <= (r2 if spherical else r)
            if not _next_run(cur, blo, bhi):
                break
        counts[i] = c
    return counts


def _ball_counts(y, reach, xp, ap, spherical, shrink):
    """For each row of ``y``, the particles of each support group within the
    group's largest radius plus the largest ``reach`` (times ``shrink``),
    summed over the groups: counted in the bucket grids for isotropic radii
    (no trees built), in the trees (scaled by the group's radii) otherwise."""
    p = 2 if spherical else np.inf
    counts = np.zeros(len(y))
    grids = _group_grids(xp, ap) if ap.ndim == 1 and np.isfinite(y).all() else None
    if grids is not None:
        rmax = float(reach.max(initial=0.0))
        for grid in grids:
            r = shrink * float(grid.amax + rmax)
            counts += _grid_count(np.ascontiguousarray(y, dtype=np.float64), r,
                                  bool(spherical), *grid[:6])
        return counts
    for grp, R, sub, _ in _group_trees(xp, ap):
        if R is not None:  # in coordinates divided by the group's radii
            counts += sub.query_ball_point(y / R,
                                           shrink * _scaled_query_radius(reach / R, spherical),
                                           p=p, return_length=True)
            continue
        counts += sub.query_ball_point(y, shrink * float(ap[grp].max() + reach.max()),
                                       p=p, return_length=True)
    return counts


def _estimate(npts, cell_slot, centre, reach, xp, ap, spherical, sample=1000, shrink=1.0):
    """Estimated candidate pairs, point-particle pairs and bytes of
    :func:`find_neighbours_in_cells`, from ball counts around at most
    ``sample`` cells (an upper bound: each group counts at its largest radius;
    ``shrink`` < 1 leaves out the particles exactly on the cells' reach,
    whose windows are zero there)."""
    nc, dim = centre.shape[1], centre.shape[0]
    w = np.bincount(cell_slot, minlength=nc).astype(np.float64)  # points per cell
    idx = np.unique(np.linspace(0, nc - 1, min(nc, sample)).astype(np.int64))
    counts = _ball_counts(centre[:, idx].T, reach, xp, ap, spherical, shrink)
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
    ap = _radii(ap, len(xp), x.shape[1])
    _, cell_slot, centre, reach = _cell_boxes(mesh, cells, spherical, ap.ndim == 2)
    return _estimate(len(x), cell_slot, centre, reach, xp, ap, spherical)[2]


def estimate_kept_pairs(ncells, points_per_cell, cells, mesh, xp, ap, spherical=False):
    """Estimated (point, local function) pairs of the cell layout that a basis
    keeps for ``points_per_cell`` points in each of ``cells``: points times
    the particles that can reach each cell (sampled, those exactly on the
    reach left out), an upper bound of a cell's local functions."""
    if len(xp) == 0 or ncells == 0:
        return 0.0
    ap = _radii(ap, len(xp), mesh.dim())
    _, cell_slot, centre, reach = _cell_boxes(mesh, cells, spherical, ap.ndim == 2)
    return _estimate(int(ncells), cell_slot, centre, reach, xp, ap, spherical,
                     shrink=1.0 - EDGE_TOL)[1] * points_per_cell
