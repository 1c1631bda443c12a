r"""Finite-strain materials of the explicit solver.

Each material class holds its parameters (declared with their ranges,
:mod:`.base`); its stress update is a numba function of the deformation
gradient at a point, which the fused force kernels
(:mod:`skfem_meshfree.explicit.force`) call point by point.  Every update works
on a 3 x 3 deformation gradient: plane strain keeps :math:`F_{33} = 1` (2D),
uniaxial strain keeps :math:`F_{22} = F_{33} = 1` (1D).  It returns the first
Piola stress :math:`P = J \sigma F^{-T}` (eq. 20-21), the von Mises stress of
the Cauchy stress, and updates the point's history.

- :class:`LinearElastic`, :class:`StVenantKirchhoff`, :class:`NeoHookean`
  (:mod:`.elastic`); :class:`J2Plasticity` (:mod:`.j2`);
- the frequency proxy of the stable step (:mod:`.proxy`), the 3 x 3 algebra
  (:mod:`.tensor3`), and the one switch over the laws (:mod:`.dispatch`).

A new law is a :class:`Material` subclass with a numba-jitted point update
``stress(prm, F, hist, probe, P) -> von_mises`` (see :class:`Material`).

Examples
--------
>>> import numpy as np
>>> from skfem_meshfree.explicit import J2Plasticity
>>> from skfem_meshfree.explicit.materials import stress_at
>>> mat = J2Plasticity(E=200e3, nu=0.3, yield_stress=250.0)
>>> F = np.diag([1.5, 1.5 ** -0.5, 1.5 ** -0.5])      # isochoric stretch
>>> sigma, eps_p = stress_at(mat, F)
>>> bool(abs(sigma[0, 0] - sigma[1, 1] - 250.0) < 1e-8)
True
"""
from .base import (
    J2,
    LINEAR,
    NEOHOOKE,
    NHIST,
    NO_LAW,
    NSCRATCH,
    SVK,
    Material,
    Range,
    initial_history,
)
from .dispatch import (
    LAWS,
    LawUpdates,
    check_law,
    frequency_proxy,
    law_updates,
    plane_stress_update,
    point_stress,
    solid_stress_update,
    stress_at,
)
from .elastic import LinearElastic, NeoHookean, StVenantKirchhoff
from .j2 import J2Plasticity, principal_return
from .proxy import push_forward
from .tensor3 import cofactor, inv_transpose, sym_eig3, sym_eig3_closed, sym_eig3_max

__all__ = ["Material", "LinearElastic", "StVenantKirchhoff", "NeoHookean", "J2Plasticity",
           "Range", "LAWS", "LawUpdates", "check_law", "law_updates", "initial_history",
           "stress_at", "point_stress", "plane_stress_update", "solid_stress_update",
           "frequency_proxy", "push_forward", "principal_return", "inv_transpose",
           "cofactor", "sym_eig3", "sym_eig3_closed", "sym_eig3_max",
           "NHIST", "NSCRATCH", "NO_LAW", "LINEAR", "SVK", "NEOHOOKE", "J2"]
