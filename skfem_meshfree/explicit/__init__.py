"""Explicit dynamics of coupled FE / meshfree models (paper, eq. 18-21).

Total Lagrangian, Lagrangian kernels, central differences with the row-sum
lumped mass; finite-strain materials; energies, stable step, ParaView output.
See :class:`Model` and the README section "Explicit dynamics".
"""
from .contact import RigidCircle, RigidCylinder, RigidPlane, RigidPolyline, RigidSphere
from .materials import (
    J2Plasticity,
    LinearElastic,
    Material,
    NeoHookean,
    StVenantKirchhoff,
)
from .model import (
    InvertedElementError,
    Model,
    Result,
    SimulationError,
    StableStepCollapseError,
    smooth_ramp,
)

__all__ = ["Model", "Result", "Material", "LinearElastic", "StVenantKirchhoff", "NeoHookean",
           "J2Plasticity", "SimulationError", "InvertedElementError", "StableStepCollapseError",
           "smooth_ramp",
           "RigidPlane", "RigidCircle", "RigidSphere", "RigidCylinder", "RigidPolyline"]
