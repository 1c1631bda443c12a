"""skfem-meshfree: coupled finite element / meshfree (RKPM) bases for scikit-fem.

An implementation of the coupled FE / mesh-free method of Wu, Botkin and Wang
(LS-DYNA) as a scikit-fem basis.  See :class:`MeshfreeBasis`.
"""
from .assembly import MeshfreeDerivativeError, NonBilinearFormWarning, set_fast_assembly
from .basis import (
    InconsistentMomentError,
    InterfaceOrderWarning,
    MeshfreeBasis,
    Order2BoundaryWarning,
)
from .checks import InvalidMeshError
from .constraints import condense_nodal
from .facet import MeshfreeFacetBasis
from .neighbours import SupportTooLargeError
from .solvers import SolverError, solver
from .zones import SupportOverlapWarning

__all__ = ["MeshfreeBasis", "MeshfreeFacetBasis", "InconsistentMomentError",
           "InvalidMeshError", "SupportTooLargeError", "Order2BoundaryWarning",
           "InterfaceOrderWarning", "NonBilinearFormWarning", "MeshfreeDerivativeError",
           "condense_nodal", "set_fast_assembly", "solver", "SolverError",
           "SupportOverlapWarning"]
__version__ = "0.1.0"
