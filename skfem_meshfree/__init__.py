"""skfem-meshfree: coupled finite element / meshfree (RKPM) bases for scikit-fem.

An implementation of the coupled FE / mesh-free method of Wu, Botkin and Wang
(LS-DYNA) as a scikit-fem basis.  See :class:`MeshfreeBasis`.
"""
from .assembly import set_fast_assembly
from .basis import InconsistentMomentError, MeshfreeBasis, Order2BoundaryWarning
from .constraints import condense_nodal
from .facet import MeshfreeFacetBasis

__all__ = ["MeshfreeBasis", "MeshfreeFacetBasis", "InconsistentMomentError",
           "Order2BoundaryWarning", "condense_nodal", "set_fast_assembly"]
__version__ = "0.1.0"
