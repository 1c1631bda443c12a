"""The particle neighbour search (the package's face; old names re-exported).

- :mod:`.search`: :func:`find_neighbours` (per point) and
  :func:`find_neighbours_in_cells` (per cell, then per point);
- :mod:`.grid`: bucket grids (:func:`bucket_grid`, :func:`grid_candidates`,
  :func:`grid_count`);
- :mod:`.boxes`: cell bounding boxes, :data:`EDGE_TOL`;
- :mod:`.trees`: support groups, their trees, the caches (:func:`release_trees`);
- :mod:`.memory`: the estimates and :func:`memory_limit`.

Supports are built once, in the reference configuration (Lagrangian kernels).
Spacings and radii are :mod:`skfem_meshfree.supports`'s, ``mesh_edges``
:mod:`skfem_meshfree.topology`'s (re-exported here).
"""
from .._csr import scatter_max, scatter_min
from ..errors import SupportTooLargeError
from ..supports import nodal_extent, nodal_spacing, support_radii
from ..topology import mesh_edges
from .boxes import EDGE_TOL, cell_boxes
from .grid import (
    CANDIDATE_SLACK,
    GRID_BUCKETS_PER_PARTICLE,
    GRID_CROWDING,
    GRID_WIDTH,
    BucketGrid,
    bucket_grid,
    grid_candidates,
    grid_count,
    group_grids,
)
from .memory import (
    CANDIDATE_BYTES,
    ball_counts,
    estimate_kept_pairs,
    estimate_neighbour_memory,
    estimate_pairs,
    memory_limit,
)
from .search import filter_candidates, find_neighbours, find_neighbours_in_cells, grouped_pairs
from .trees import group_trees, release_trees, support_groups

#: Memory (bytes) that the neighbour lists of one search and the shape
#: functions built on them may take; None: half the physical memory.  Read
#: here by :func:`memory_limit` at each call (set it on this package).
MEMORY_LIMIT = None

# the old private names, kept for one release
_ball_counts = ball_counts
_cell_boxes = cell_boxes
_estimate = estimate_pairs
_filter_candidates = filter_candidates
_grid_count = grid_count
_group_grids = group_grids
_group_trees = group_trees
_grouped_pairs = grouped_pairs
_radii = support_radii
_support_groups = support_groups

__all__ = [
    "BucketGrid", "CANDIDATE_BYTES", "CANDIDATE_SLACK", "EDGE_TOL", "GRID_BUCKETS_PER_PARTICLE",
    "GRID_CROWDING", "GRID_WIDTH", "MEMORY_LIMIT", "SupportTooLargeError", "ball_counts",
    "bucket_grid", "cell_boxes", "estimate_kept_pairs", "estimate_neighbour_memory",
    "estimate_pairs", "filter_candidates", "find_neighbours", "find_neighbours_in_cells",
    "grid_candidates", "grid_count", "group_grids", "group_trees", "grouped_pairs",
    "memory_limit", "mesh_edges", "nodal_extent", "nodal_spacing", "release_trees",
    "scatter_max", "scatter_min", "support_groups", "support_radii",
]
