"""Deprecated alias of :mod:`skfem_meshfree.assembly.coo`, kept for one release."""
from .assembly.coo import BlockCOO, COOSum, PatternCOO

__all__ = ["BlockCOO", "COOSum", "PatternCOO"]
