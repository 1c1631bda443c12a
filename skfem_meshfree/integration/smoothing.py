"""Deprecated alias of :mod:`skfem_meshfree.integration.pieces` (with
:mod:`~skfem_meshfree.integration.pieces_base`,
:mod:`~skfem_meshfree.integration.pieces_3d`) and
:mod:`skfem_meshfree.shape.smoothed`, kept for one release."""
# ruff: noqa: F401
from ..shape.smoothed import (
    SmoothedCells,
    _add_node,
    _cell_nodes,
    _smoothed_cell_fill,
    _smoothed_cell_unions,
    smoothed_cell_layout,
    smoothed_gradients,
)
from .pieces import (
    _dedup_keys,
    _segment,
    _side_keys_2d,
    pieces_1d,
    pieces_2d,
    zone_pieces,
)
from .pieces import compact_ids as _compact_ids
from .pieces import edge_keys_2d as _edge_keys_2d
from .pieces import facets_follow_cells as _facets_follow_cells
from .pieces import side_points_2d as _side_points_2d
from .pieces import sides_2d as _sides_2d
from .pieces_3d import (
    _REFERENCE_FACES,
    _bilinear_face,
    _centroid,
    _cross,
    _mid,
    _subhex_pieces,
    _vertex,
    pieces_hex,
    pieces_tet,
)
from .pieces_base import G1, G2, SEGMENT_RULES, Pieces, segment_rule
from .pieces_base import finish_pieces as _finish
from .pieces_base import midpoint as _midpoint
from .pieces_base import unique_rows as _unique_rows
