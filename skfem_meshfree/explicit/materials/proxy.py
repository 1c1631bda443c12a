r"""The stable-step frequency proxy of each law (:class:`.stable.StepFollower`).

With :math:`\Gamma = \sum_J \nabla_X\Psi_J \nabla_X\Psi_J^T` (``g..``, from the
reference gradients of the point's shape functions), a point's proxy tensor
(6 components, xx yy zz xy yz xz) is

- :math:`\Gamma` for linear elasticity (constant total-Lagrangian stiffness);
- :math:`k\,\Gamma`, :math:`k` a bound of :math:`\lambda_{max}(C)` plus the
  stress term, for St. Venant-Kirchhoff;
- the push-forward :math:`F^{-T}\Gamma F^{-1}` (the inverse squared current
  size of the point's support, by direction) for Hencky J2, whose Kirchhoff
  moduli stay constant (:func:`push_forward`; also the default of a law
  defined outside the package);
- the push-forward times the stiffening of the law in compression and
  stretch for neo-Hooke.

The cell's proxy (the force kernels) is the largest eigenvalue of the cell's
mean: its squared frequency up to a constant.  Plane strain and 1D pass
:math:`F_{33} = 1` (and :math:`F_{22} = 1`) and zero gradient components.
"""
import math

import numba

from .tensor3 import cofactor


@numba.njit(cache=True, inline="always")
def _pushed(k, f00, f01, f02, f10, f11, f12, f20, f21, f22, g00, g11, g22, g01, g12, g02):
    """:math:`k J^2 F^{-T}\\Gamma F^{-1} = k\\, \\mathrm{cof}\\,\\Gamma\\,
    \\mathrm{cof}^T` (6 components).  Plane strain (:math:`F_{33} = 1`, no
    out-of-plane terms in F or :math:`\\Gamma`: the plane kernels pass these
    as constants, so the test folds away there) takes the 2 x 2 block
    alone, the same values."""
    if (f02 == 0.0 and f12 == 0.0 and f20 == 0.0 and f21 == 0.0 and f22 == 1.0
            and g22 == 0.0 and g12 == 0.0 and g02 == 0.0):
        # cof F = [[f11, -f10, 0], [-f01, f00, 0], [0, 0, J]]
        w00 = f11 * g00 - f10 * g01
        w01 = f11 * g01 - f10 * g11
        w10 = f00 * g01 - f01 * g00
        w11 = f00 * g11 - f01 * g01
        return (k * (w00 * f11 - w01 * f10), k * (w11 * f00 - w10 * f01), 0.0,
                k * (w01 * f00 - w00 * f01), 0.0, 0.0)
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
        f00, f01, f02, f10, f11, f12, f20, f21, f22)
    w00 = c00 * g00 + c01 * g01 + c02 * g02  # W = cof Gamma
    w01 = c00 * g01 + c01 * g11 + c02 * g12
    w02 = c00 * g02 + c01 * g12 + c02 * g22
    w10 = c10 * g00 + c11 * g01 + c12 * g02
    w11 = c10 * g01 + c11 * g11 + c12 * g12
    w12 = c10 * g02 + c11 * g12 + c12 * g22
    w20 = c20 * g00 + c21 * g01 + c22 * g02
    w21 = c20 * g01 + c21 * g11 + c22 * g12
    w22 = c20 * g02 + c21 * g12 + c22 * g22
    return (k * (w00 * c00 + w01 * c01 + w02 * c02), k * (w10 * c10 + w11 * c11 + w12 * c12),
            k * (w20 * c20 + w21 * c21 + w22 * c22), k * (w00 * c10 + w01 * c11 + w02 * c12),
            k * (w10 * c20 + w11 * c21 + w12 * c22), k * (w00 * c20 + w01 * c21 + w02 * c22))


@numba.njit(cache=True, inline="always")
def push_forward(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                 g00, g11, g22, g01, g12, g02):
    """:math:`F^{-T}\\Gamma F^{-1}` (J2; the default proxy of a law)."""
    return _pushed(1.0 / (J * J), f00, f01, f02, f10, f11, f12, f20, f21, f22,
                   g00, g11, g22, g01, g12, g02)


@numba.njit(cache=True, inline="always")
def svk_proxy(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
              g00, g11, g22, g01, g12, g02):
    """:math:`k\\Gamma`, :math:`k` a Gershgorin bound of :math:`\\lambda_{max}(C)`
    plus the stress term (St. Venant-Kirchhoff)."""
    lam, mu = prm[0], prm[1]
    c00 = f00 * f00 + f10 * f10 + f20 * f20
    c11 = f01 * f01 + f11 * f11 + f21 * f21
    c22 = f02 * f02 + f12 * f12 + f22 * f22
    c01 = abs(f00 * f01 + f10 * f11 + f20 * f21)
    c12 = abs(f01 * f02 + f11 * f12 + f21 * f22)
    c02 = abs(f00 * f02 + f10 * f12 + f20 * f22)
    cmax = max(c00 + c01 + c02, c01 + c11 + c12, c02 + c12 + c22)  # Gershgorin
    emax = 0.5 * max(abs(c00 - 1.0) + c01 + c02, c01 + abs(c11 - 1.0) + c12,
                     c02 + c12 + abs(c22 - 1.0))
    tre = 0.5 * (c00 + c11 + c22 - 3.0)
    k = cmax + (lam * abs(tre) + 2.0 * mu * emax) / (lam + 2.0 * mu)
    return k * g00, k * g11, k * g22, k * g01, k * g12, k * g02


@numba.njit(cache=True, inline="always")
def neohooke_proxy(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                   g00, g11, g22, g01, g12, g02):
    """The push-forward times the stiffening of neo-Hooke."""
    lam, mu = prm[0], prm[1]
    k = 1.0 / (J * J)
    trc = (f00 * f00 + f01 * f01 + f02 * f02 + f10 * f10 + f11 * f11 + f12 * f12
           + f20 * f20 + f21 * f21 + f22 * f22)
    k *= 1.0 + (3.0 * lam * abs(math.log(J)) + mu * max(trc - 3.0, 0.0)) / (lam + 2.0 * mu)
    return _pushed(k, f00, f01, f02, f10, f11, f12, f20, f21, f22,
                   g00, g11, g22, g01, g12, g02)
