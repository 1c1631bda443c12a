r"""The internal-force kernels: gather, stress update, scatter, fused.

For the points of one basis (a :class:`~skfem_meshfree.tables.PointTable`),
in one pass over memory:

.. math::

    F_g = I + \sum_J u_J \otimes \nabla_X \Psi_J(X_g), \qquad
    P_g = P(F_g, \text{history}_g), \qquad
    f_J \mathrel{+}= \sum_g P_g \nabla_X \Psi_J(X_g)\, dx_g ,

which is :math:`f = \sum_d B_d^T (P_{:,d}\, dx)` with the gradient operators
of :mod:`skfem_meshfree.operators` (eq. 20-21 in total-Lagrangian form; a
test checks the two agree).  Points come cell by cell, ``nq`` per cell, so the
F-bar average over the points of one background element is local to the
loop.

F-bar (de Souza Neto et al. 1996): :math:`\bar F_g = (\bar J / J_g)^{1/d} F_g`
with :math:`\bar J = \sum_g J_g dx_g / \sum_g dx_g` over the cell's points
(FE Gauss points and LBI sub-cells alike; plane strain scales the in-plane
block).  The force is the exact variation of :math:`\sum_g W(\bar F_g) dx_g`:

.. math::

    P^{\mathrm{eff}}_g = \alpha_g \bar P_g - \frac{s_g}{dx_g} F_g^{-T}
    + \frac{\sum_h s_h}{\bar J V} J_g F_g^{-T}, \qquad
    s_g = \frac{\alpha_g}{d} (\bar P_g : F_g)\, dx_g,\quad
    \alpha_g = (\bar J / J_g)^{1/d},

so the energy balance and the stable-step estimate stay consistent with it.

Modules: :mod:`.fused` (any dimension, 3 x 3 arrays), :mod:`.plane` (2D) and
:mod:`.solid` (3D) with scalar updates, :mod:`.scatter`, and :mod:`.kernels`
(:func:`zone_kernels`: the kernels of one law and dimension).
"""
from ..materials import (  # noqa: F401 - names this module re-exported
    NSCRATCH,
    cofactor,
    frequency_proxy,
    inv_transpose,
    plane_stress_update,
    point_stress,
    solid_stress_update,
    sym_eig3_max,
)
from .fused import deformation_gradients, gamma_table, internal_force
from .kernels import ZoneKernels, zone_kernels
from .plane import internal_force_plane, plane_stresses
from .scatter import (
    node_table,
    scatter_forces,
    scatter_forces_nodes,
    scatter_solid,
    scatter_solid_nodes,
)
from .solid import internal_force_solid, solid_stresses

__all__ = ["ZoneKernels", "zone_kernels", "internal_force", "internal_force_plane",
           "internal_force_solid", "plane_stresses", "solid_stresses", "scatter_forces",
           "scatter_forces_nodes", "scatter_solid", "scatter_solid_nodes", "node_table",
           "gamma_table", "deformation_gradients"]
