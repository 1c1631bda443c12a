"""Shape functions of a meshfree zone: eq. (3) at points (:mod:`.coupled`).

Bottom first: the windows (:mod:`.windows`), monomials and moment solves
(:mod:`.moments`), the particle functions of eq. (4) (:mod:`.rk`, general;
:mod:`.rk_linear`, the written-out value kernels of n = 1), smoothed
gradients over integration cells, eq. (15) (:mod:`.smoothed`), and the
coupled FE / RK functions of a zone (:mod:`.coupled`).
"""
from ..errors import InconsistentMomentError, SupportTooLargeError
from ..neighbours import (
    estimate_kept_pairs,
    estimate_neighbour_memory,
    find_neighbours_in_cells,
    memory_limit,
)
from ..tables import merge_by_point
from .coupled import (
    CONSISTENCY_TOL,
    GRADIENT_TOL,
    KEPT_BYTES,
    CoupledShapeFunctions,
    CoupledTerms,
    Eq3Terms,
)
from .moments import PIVOT_TOL, monomial_exponents, solve_moment_system
from .rk import coupled_shape_functions, radii_table
from .smoothed import SmoothedCells, smoothed_cell_layout, smoothed_gradients
from .windows import FASTMATH, KERNELS, parse_kernel, window

__all__ = [
    "CONSISTENCY_TOL", "FASTMATH", "GRADIENT_TOL", "KEPT_BYTES", "KERNELS", "PIVOT_TOL",
    "CoupledShapeFunctions", "CoupledTerms", "Eq3Terms", "InconsistentMomentError",
    "SmoothedCells", "SupportTooLargeError", "coupled_shape_functions",
    "estimate_kept_pairs", "estimate_neighbour_memory", "find_neighbours_in_cells",
    "memory_limit", "merge_by_point", "monomial_exponents", "parse_kernel", "radii_table",
    "smoothed_cell_layout", "smoothed_gradients", "solve_moment_system", "window",
]
