"""Deprecated alias of :mod:`skfem_meshfree.shape.rk` (with
:mod:`~skfem_meshfree.shape.rk_linear` and :mod:`~skfem_meshfree.shape.moments`),
kept for one release."""
# ruff: noqa: F401
from ._csr import max_row_length as _max_row_length
from .shape.moments import PIVOT_TOL, _ipow, monomial_exponents, solve_moment_system
from .shape.moments import ldl3 as _ldl3
from .shape.moments import ldl4 as _ldl4
from .shape.moments import monomial_values as _monomial_values
from .shape.moments import monomials as _monomials
from .shape.moments import pivoted_cholesky as _pivoted_cholesky
from .shape.moments import solve_basic as _solve_basic
from .shape.moments import solve_moments as _solve_moments
from .shape.rk import _direction_scale, coupled_shape_functions
from .shape.rk import coupled_kernel as _coupled_kernel
from .shape.rk_linear import values_2d_linear as _values_2d_linear
from .shape.rk_linear import values_3d_linear as _values_3d_linear
from .shape.windows import FASTMATH, spline, window_and_gradient, window_value
from .supports import radii_table
