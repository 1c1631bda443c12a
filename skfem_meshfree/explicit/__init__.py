"""Explicit dynamics of coupled FE / meshfree models (paper, eq. 18-21).

Total Lagrangian, Lagrangian kernels, central differences with the row-sum
lumped mass; finite-strain materials; energies, stable step, ParaView output.
See :class:`Model` and docs/explicit.md.

The parts a step loop of one's own is made of: :class:`CentralDifference`
(one step), :class:`State`, :class:`StepControl` and the ``ZoneForce`` of each
zone (``Model.zone_forces``); ``examples/step_loop.py`` drives them by hand.
Material laws: :class:`Material` subclasses (one with a numba ``stress``
function is a law of its own); contact methods: ``add_contact(method=...)``
with the classes of :mod:`.contact`.
"""
from .auto_zones import AutoZones, auto_zones
from .contact import (
    ContactMethod,
    ContactView,
    RigidCircle,
    RigidCylinder,
    RigidPlane,
    RigidPolyline,
    RigidSphere,
)
from .errors import (
    FoldWarning,
    InvertedElementError,
    SimulationError,
    StableStepCollapseError,
)
from .integrator import CentralDifference
from .kinematics import smooth_ramp
from .materials import (
    J2Plasticity,
    LinearElastic,
    Material,
    NeoHookean,
    StVenantKirchhoff,
)
from .model import Model
from .record import Result
from .run import StepControl
from .state import EnergyAccount, State

__all__ = ["Model", "Result", "Material", "LinearElastic", "StVenantKirchhoff", "NeoHookean",
           "J2Plasticity", "SimulationError", "InvertedElementError", "StableStepCollapseError",
           "FoldWarning",
           "smooth_ramp",
           "RigidPlane", "RigidCircle", "RigidSphere", "RigidCylinder", "RigidPolyline",
           "CentralDifference", "State", "EnergyAccount", "StepControl", "ContactMethod",
           "ContactView", "auto_zones", "AutoZones"]
