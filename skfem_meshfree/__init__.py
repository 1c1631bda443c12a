"""skfem-meshfree: coupled finite element / meshfree (RKPM) bases for scikit-fem.

An implementation of the coupled FE / mesh-free method of Wu, Botkin and Wang
(LS-DYNA) as a scikit-fem basis.  See :class:`MeshfreeBasis`; explicit dynamics
in :mod:`skfem_meshfree.explicit`.

Importing the package replaces five methods of scikit-fem for the whole process
(:mod:`skfem_meshfree._skfem_hooks`, the only module that does):
``BilinearForm._assemble``, ``BilinearForm.coo_data``, ``BilinearForm.assemble``,
``BilinearForm.elemental`` and ``LinearForm._assemble``.  On a meshfree trial
basis they take the fast path (the form called on unit jets, contracted in
numba); every other call goes to scikit-fem's own method unchanged.  The
installed scikit-fem is checked at import (``>=12,<13`` and the private API the
wrappers use); on a mismatch nothing is replaced and a
:class:`ScikitFemMismatchWarning` says so.  ``set_fast_assembly(False)`` (also a
context manager) sends meshfree bases to scikit-fem's generic path;
``skfem_meshfree._skfem_hooks.uninstall()`` puts the five methods back.

Every error the package raises on purpose derives from :class:`MeshfreeError`,
every warning from :class:`MeshfreeWarning`.
"""
from . import (  # noqa: F401  (in this order)
    _cache,  # first: makes sure numba can cache the kernels (skfem_meshfree._cache)
    _skfem_hooks,  # replaces five scikit-fem methods: see above
)
from .assembly import set_fast_assembly
from .basis import MeshfreeBasis
from .constraints import condense_nodal
from .errors import (
    InconsistentMomentError,
    InterfaceOrderWarning,
    InvalidMeshError,
    MeshfreeDerivativeError,
    MeshfreeError,
    MeshfreeWarning,
    NonBilinearFormWarning,
    Order2BoundaryWarning,
    ScikitFemMismatchWarning,
    SolverError,
    SupportOverlapWarning,
    SupportTooLargeError,
)
from .facet import MeshfreeFacetBasis
from .solvers import solver

__all__ = ["MeshfreeBasis", "MeshfreeFacetBasis", "InconsistentMomentError",
           "InvalidMeshError", "SupportTooLargeError", "Order2BoundaryWarning",
           "InterfaceOrderWarning", "NonBilinearFormWarning", "MeshfreeDerivativeError",
           "condense_nodal", "set_fast_assembly", "solver", "SolverError",
           "SupportOverlapWarning", "MeshfreeError", "MeshfreeWarning",
           "ScikitFemMismatchWarning"]
__version__ = "0.1.0"
