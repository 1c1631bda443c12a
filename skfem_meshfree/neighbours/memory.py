"""Memory estimates of the neighbour search, and the limit they are held to.

The limit is the package attribute ``skfem_meshfree.neighbours.MEMORY_LIMIT``
(bytes; None: half the physical memory), read at each call of
:func:`memory_limit`, so setting it on the package takes effect everywhere.
"""
import os
import sys

import numpy as np

from ..supports import support_radii
from .boxes import EDGE_TOL, cell_boxes
from .grid import grid_count, group_grids
from .trees import group_trees, scaled_query_radius

__all__ = ["CANDIDATE_BYTES", "memory_limit", "ball_counts", "estimate_pairs",
           "estimate_neighbour_memory", "estimate_kept_pairs"]

#: Bytes per point-particle pair downstream of the search (neighbour index,
#: value, gradient and their merged copies), per dimension ``d``: 8 (4 + 2 d).
#: Bytes per candidate (cell, particle) pair of the search itself: 48.
CANDIDATE_BYTES = 48


def memory_limit():
    """``skfem_meshfree.neighbours.MEMORY_LIMIT``, or half the physical memory
    (8 GB if unknown)."""
    limit = getattr(sys.modules[__package__], "MEMORY_LIMIT", None)
    if limit is not None:
        return float(limit)
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX
        return 8e9


def ball_counts(y, reach, xp, ap, spherical, shrink):
    """For each row of ``y``, the particles of each support group within the
    group's largest radius plus the largest ``reach`` (times ``shrink``),
    summed over the groups: counted in the bucket grids for isotropic radii
    (no trees built), in the trees (scaled by the group's radii) otherwise."""
    p = 2 if spherical else np.inf
    counts = np.zeros(len(y))
    grids = group_grids(xp, ap) if ap.ndim == 1 and np.isfinite(y).all() else None
    if grids is not None:
        rmax = float(reach.max(initial=0.0))
        for grid in grids:
            r = shrink * float(grid.amax + rmax)
            counts += grid_count(np.ascontiguousarray(y, dtype=np.float64), r,
                                  bool(spherical), *grid[:6])
        return counts
    for grp, R, sub, _ in group_trees(xp, ap):
        if R is not None:  # in coordinates divided by the group's radii
            counts += sub.query_ball_point(y / R,
                                           shrink * scaled_query_radius(reach / R, spherical),
                                           p=p, return_length=True)
            continue
        counts += sub.query_ball_point(y, shrink * float(ap[grp].max() + reach.max()),
                                       p=p, return_length=True)
    return counts


def estimate_pairs(npts, cell_slot, centre, reach, xp, ap, spherical, sample=1000, shrink=1.0):
    """Estimated candidate pairs, point-particle pairs and bytes of
    :func:`find_neighbours_in_cells`, from ball counts around at most
    ``sample`` cells (an upper bound: each group counts at its largest radius;
    ``shrink`` < 1 leaves out the particles exactly on the cells' reach,
    whose windows are zero there)."""
    nc, dim = centre.shape[1], centre.shape[0]
    w = np.bincount(cell_slot, minlength=nc).astype(np.float64)  # points per cell
    idx = np.unique(np.linspace(0, nc - 1, min(nc, sample)).astype(np.int64))
    counts = ball_counts(centre[:, idx].T, reach, xp, ap, spherical, shrink)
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
    ap = support_radii(ap, len(xp), x.shape[1])
    _, cell_slot, centre, reach = cell_boxes(mesh, cells, spherical, ap.ndim == 2)
    return estimate_pairs(len(x), cell_slot, centre, reach, xp, ap, spherical)[2]


def estimate_kept_pairs(ncells, points_per_cell, cells, mesh, xp, ap, spherical=False):
    """Estimated (point, local function) pairs of the cell layout that a basis
    keeps for ``points_per_cell`` points in each of ``cells``: points times
    the particles that can reach each cell (sampled, those exactly on the
    reach left out), an upper bound of a cell's local functions."""
    if len(xp) == 0 or ncells == 0:
        return 0.0
    ap = support_radii(ap, len(xp), mesh.dim())
    _, cell_slot, centre, reach = cell_boxes(mesh, cells, spherical, ap.ndim == 2)
    return estimate_pairs(int(ncells), cell_slot, centre, reach, xp, ap, spherical,
                     shrink=1.0 - EDGE_TOL)[1] * points_per_cell
