"""Uniform bucket grids over groups of particles (numba): candidate pairs and
ball counts, free of the GIL, for isotropic supports."""
from typing import NamedTuple

import numba
import numpy as np

from .._csr import counting_sort, pairs_csr
from .trees import GRIDS, support_groups

__all__ = ["GRID_BUCKETS_PER_PARTICLE", "GRID_WIDTH", "GRID_CROWDING", "CANDIDATE_SLACK",
           "BucketGrid", "bucket_grid", "group_grids", "grid_candidates", "grid_count"]

#: Buckets of a group's grid per particle, at most: where a group's particles
#: are sparse over a wide box, its buckets grow wider than below.
GRID_BUCKETS_PER_PARTICLE = 4
#: Width of a grid's buckets, in the group's largest radius.
GRID_WIDTH = 0.5
#: Largest crowding (the mean, over a grid's particles, of the count of their
#: bucket) of a grid whose buckets had to be widened more than twice beyond
#: :data:`GRID_WIDTH` (particles clustered in a wide box, e.g. a refined spot:
#: most of a query's scan would be wasted); such grids are not used, the trees
#: search instead.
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
    ptr, order = counting_sort(key, np.argsort(ids, kind="stable"), int(total))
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
    grids = [bucket_grid(xp[g], ap[g], g) for g in support_groups(ap)]
    if any(g is None or g.crowded for g in grids):
        return None
    return grids


def group_grids(xp, ap):
    """:func:`bucket_grid` of each group of similar support (isotropic radii),
    cached as :func:`~.trees.group_trees` is (in :data:`~.trees.GRIDS`);
    None where a coordinate or radius is not finite, or a grid would be
    crowded (:attr:`BucketGrid.crowded`): the trees' search takes those."""
    return GRIDS.get(xp, ap, _build_grids)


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
    """The candidates of :func:`~.search.find_neighbours_in_cells` (CSR by row
    of ``y``, particles ascending), for isotropic radii, from the groups'
    bucket grids (:func:`bucket_grid`) in numba, free of the GIL.

    With ``edge = 0`` the pairs of :func:`~.search.grouped_pairs` with
    ``shrink = 1`` (row i of ``y``, particle I with ``|y_i - x_I| < a_I +
    reach[i]``); with ``edge`` (the cell search passes
    :data:`~.boxes.EDGE_TOL`, each cell's reach grown to its farthest point)
    the tight test of :func:`_grid_pairs`, which still holds every particle
    that sees a point within ``reach`` of the row as the point search does
    (``|x - x_I| < a_I (1 - EDGE_TOL)``, by the triangle inequality, with
    round-off allowed for) but leaves out those exactly at ``a_I + reach``
    (on grids, a whole layer).  None where the grids do not apply (radii per
    coordinate, coordinates that are not finite, crowded grids)."""
    if ap.ndim != 1 or not np.isfinite(y).all() or not np.isfinite(reach).all():
        return None
    grids = group_grids(xp, ap)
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
    return pairs_csr(rows, parts, n, len(y))


@numba.njit(cache=True, nogil=True)
def grid_count(y, r, spherical, lo, H, nb, stride, ptr, xs):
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
