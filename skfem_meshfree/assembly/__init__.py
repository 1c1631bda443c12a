"""The assembly fast path that ``skfem.asm`` takes for a MeshfreeBasis.

scikit-fem's :class:`~skfem.BilinearForm` calls the form once per pair of
local functions of a cell; a meshfree cell has many (32 for a 2D vector field
with ``c = 2``, against 8 for Q1).  Here the form is called on the unit jets
only (``(ncomp (1 + dim))**2`` calls: 9 for a 2D scalar, 36 for 2D
elasticity) and the jets are contracted with the shape functions in numba,
straight into the matrix's node-pair pattern.

- :mod:`.jets`: unit jets, the form's jet tables, the linearity check;
- :mod:`.pattern`: the node-pair pattern and the contraction kernels;
- :mod:`.coo`: the COO blocks that keep their pattern, and their sums;
- :mod:`.derivatives`: the clear error for forms that read second derivatives;
- :mod:`.dispatch`: fast or generic, the one verdict cache, ``set_fast_assembly``.

The methods of scikit-fem that lead here are replaced in
:mod:`skfem_meshfree._skfem_hooks` (its docstring says which and how to
switch it off).  Forms must use ``u``, ``grad(u)`` (and helpers built on them,
``div``, ``sym_grad``, ...); a form that reads second or higher derivatives
raises :class:`~skfem_meshfree.errors.MeshfreeDerivativeError`, on either path.
"""
from .._csr import lower_bound, row_ranges, sort_run  # noqa: F401 - names this module had
from ..errors import MeshfreeDerivativeError, NonBilinearFormWarning
from ..layout import LayoutBasis
from .coo import BlockCOO, COOSum, PatternCOO
from .derivatives import HIGHER_DERIVATIVES, probe_arguments, raise_if_missing_derivatives
from .dispatch import (
    FastAssemblySetting,
    assemble_bilinear,
    cached_verdict,
    fast_assembly_enabled,
    set_fast_assembly,
)
from .jets import (
    BILINEAR_RTOL,
    check_bilinear,
    check_linear,
    check_linearity,
    form_parameters,
    jet_combination,
    jet_matrix,
    jet_vector,
    unit_jets,
)
from .pattern import _PATTERNS as _PATTERNS
from .pattern import (
    accumulate,
    contract_bilinear,
    contract_linear,
    incidence,
    node_pattern,
    pattern,
)

# old private names of skfem_meshfree.assembly, kept for one release
_accumulate = accumulate
_pattern = pattern
_incidence = incidence
_parameters = form_parameters
_contract = contract_bilinear
_jet_combination = jet_combination

__all__ = ["MeshfreeDerivativeError", "NonBilinearFormWarning", "LayoutBasis", "BlockCOO",
           "COOSum", "PatternCOO", "HIGHER_DERIVATIVES", "probe_arguments",
           "raise_if_missing_derivatives", "FastAssemblySetting", "assemble_bilinear",
           "cached_verdict", "fast_assembly_enabled", "set_fast_assembly", "BILINEAR_RTOL",
           "check_bilinear", "check_linear", "check_linearity", "form_parameters",
           "jet_combination", "jet_matrix", "jet_vector", "unit_jets", "accumulate",
           "contract_bilinear", "contract_linear", "incidence", "node_pattern", "pattern"]
