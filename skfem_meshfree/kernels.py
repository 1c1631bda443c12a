"""Deprecated alias of :mod:`skfem_meshfree.shape.windows`, kept for one release."""
# ruff: noqa: F401
from .shape.windows import (
    FASTMATH,
    KERNELS,
    _directional_window_and_gradient,
    _directional_window_value,
    _iso_window_and_gradient,
    _iso_window_value,
    _window_many,
    parse_kernel,
    spline,
    window,
    window_and_gradient,
    window_value,
)
