r"""The elastic laws: classes and their generic, plane-strain and 3D updates.

- :class:`LinearElastic`: small strain, :math:`P = \sigma = \lambda\,\mathrm{tr}
  \varepsilon\, I + 2\mu\varepsilon`, :math:`\varepsilon = \mathrm{sym}(F - I)`
  (1; for verification: not objective).
- :class:`StVenantKirchhoff`: :math:`S = \lambda\,\mathrm{tr}E\, I + 2\mu E`,
  :math:`E = (F^TF - I)/2`, :math:`P = FS` (2).
- :class:`NeoHookean`: :math:`\psi = \mu/2\,(I_1 - 3) - \mu \ln J + \lambda/2
  (\ln J)^2`, :math:`P = \mu(F - F^{-T}) + \lambda \ln J\, F^{-T}` (3).

Each update returns the first Piola stress and the von Mises stress of the
Cauchy stress :math:`\sigma = P F^T / J` (4).  ``*_point``: 3 x 3 arrays
(:func:`.dispatch.point_stress`); ``*_plane``: scalars, plane strain
:math:`F_{33} = 1`; ``*_solid``: scalars, 3D, row-major.
"""
import math

import numba

from .base import LINEAR, NEOHOOKE, SVK, Material
from .tensor3 import _matmul3, _vm4, _vm6, _von_mises, cofactor, inv_transpose


class LinearElastic(Material):
    """Small-strain isotropic elasticity (verification only: not objective)."""

    law_id = LINEAR


class StVenantKirchhoff(Material):
    """St. Venant-Kirchhoff hyperelasticity (Green strain, linear law)."""

    law_id = SVK


class NeoHookean(Material):
    """Compressible neo-Hookean hyperelasticity."""

    law_id = NEOHOOKE


# -- generic: 3 x 3 arrays ---------------------------------------------------------

@numba.njit(cache=True, inline="always")
def _cauchy_von_mises(P, F, J, W):
    """Von Mises stress of :math:`\\sigma = P F^T / J` (4); ``W`` is scratch."""
    iJ = 1.0 / J
    for i in range(3):
        for j in range(3):
            c = 0.0
            for k in range(3):
                c += P[i, k] * F[j, k]
            W[i, j] = c * iJ
    return _von_mises(W)


@numba.njit(cache=True, inline="always")
def linear_point(prm, F, P):
    """Eq. (1) into ``P``; returns the von Mises stress."""
    lam, mu = prm[0], prm[1]
    tr = F[0, 0] + F[1, 1] + F[2, 2] - 3.0
    for i in range(3):
        for j in range(3):
            P[i, j] = mu * (F[i, j] + F[j, i])
        P[i, i] += lam * tr - 2.0 * mu
    return _von_mises(P)


@numba.njit(cache=True, inline="always")
def svk_point(prm, F, J, P, W):
    """Eq. (2) into ``P`` (``W``: scratch); returns the von Mises stress."""
    lam, mu = prm[0], prm[1]
    for i in range(3):  # W = E
        for j in range(3):
            c = 0.0
            for k in range(3):
                c += F[k, i] * F[k, j]
            W[i, j] = 0.5 * c
        W[i, i] -= 0.5
    tr = W[0, 0] + W[1, 1] + W[2, 2]
    for i in range(3):
        for j in range(3):
            W[i, j] *= 2.0 * mu
        W[i, i] += lam * tr
    _matmul3(F, W, P)
    return _cauchy_von_mises(P, F, J, W)


@numba.njit(cache=True, inline="always")
def neohooke_point(prm, F, J, P, W):
    """Eq. (3) into ``P`` (``W``: scratch); returns the von Mises stress."""
    lam, mu = prm[0], prm[1]
    inv_transpose(F, J, W)
    lj = math.log(J)
    for i in range(3):
        for j in range(3):
            P[i, j] = mu * (F[i, j] - W[i, j]) + lam * lj * W[i, j]
    return _cauchy_von_mises(P, F, J, W)


# -- plane strain: F = [[a, b], [c, d]], F33 = 1 -----------------------------------

@numba.njit(cache=True, inline="always")
def _plane_out(p00, p01, p10, p11, p33, a, b, c, d, J):
    """``(P00, P01, P10, P11, von Mises)`` with the Cauchy stress (4)."""
    iJ = 1.0 / J
    sxx = (p00 * a + p01 * b) * iJ
    syy = (p10 * c + p11 * d) * iJ
    sxy = (p00 * c + p01 * d) * iJ
    return p00, p01, p10, p11, _vm4(sxx, syy, p33 * iJ, sxy)


@numba.njit(cache=True, inline="always")
def linear_plane(prm, a, b, c, d):
    """Eq. (1) in plane strain."""
    lam, mu = prm[0], prm[1]
    tr = a + d - 2.0
    sxx = lam * tr + 2.0 * mu * (a - 1.0)
    syy = lam * tr + 2.0 * mu * (d - 1.0)
    sxy = mu * (b + c)
    return sxx, sxy, sxy, syy, _vm4(sxx, syy, lam * tr, sxy)


@numba.njit(cache=True, inline="always")
def svk_plane(prm, a, b, c, d, J):
    """Eq. (2) in plane strain."""
    lam, mu = prm[0], prm[1]
    e00 = 0.5 * (a * a + c * c - 1.0)
    e01 = 0.5 * (a * b + c * d)
    e11 = 0.5 * (b * b + d * d - 1.0)
    tr = e00 + e11
    s00 = lam * tr + 2.0 * mu * e00
    s11 = lam * tr + 2.0 * mu * e11
    s01 = 2.0 * mu * e01
    p00, p01 = a * s00 + b * s01, a * s01 + b * s11
    p10, p11 = c * s00 + d * s01, c * s01 + d * s11
    return _plane_out(p00, p01, p10, p11, lam * tr, a, b, c, d, J)


@numba.njit(cache=True, inline="always")
def neohooke_plane(prm, a, b, c, d, J):
    """Eq. (3) in plane strain."""
    lam, mu = prm[0], prm[1]
    lj = math.log(J)
    k = (lam * lj - mu) / J
    p00, p01 = mu * a + k * d, mu * b - k * c
    p10, p11 = mu * c - k * b, mu * d + k * a
    return _plane_out(p00, p01, p10, p11, lam * lj, a, b, c, d, J)


# -- 3D: F row-major ---------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def _solid_out(p00, p01, p02, p10, p11, p12, p20, p21, p22,
               f00, f01, f02, f10, f11, f12, f20, f21, f22, J):
    """``P`` (9 values) and the von Mises stress of the Cauchy stress (4)."""
    iJ = 1.0 / J
    sxx = (p00 * f00 + p01 * f01 + p02 * f02) * iJ
    syy = (p10 * f10 + p11 * f11 + p12 * f12) * iJ
    szz = (p20 * f20 + p21 * f21 + p22 * f22) * iJ
    sxy = (p00 * f10 + p01 * f11 + p02 * f12) * iJ
    syz = (p10 * f20 + p11 * f21 + p12 * f22) * iJ
    sxz = (p00 * f20 + p01 * f21 + p02 * f22) * iJ
    return (p00, p01, p02, p10, p11, p12, p20, p21, p22, _vm6(sxx, syy, szz, sxy, syz, sxz))


@numba.njit(cache=True, inline="always")
def linear_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22):
    """Eq. (1) in 3D."""
    lam, mu = prm[0], prm[1]
    tr = f00 + f11 + f22 - 3.0
    d0 = lam * tr + 2.0 * mu * (f00 - 1.0)
    d1 = lam * tr + 2.0 * mu * (f11 - 1.0)
    d2 = lam * tr + 2.0 * mu * (f22 - 1.0)
    sxy, syz, sxz = mu * (f01 + f10), mu * (f12 + f21), mu * (f02 + f20)
    return (d0, sxy, sxz, sxy, d1, syz, sxz, syz, d2, _vm6(d0, d1, d2, sxy, syz, sxz))


@numba.njit(cache=True, inline="always")
def svk_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J):
    """Eq. (2) in 3D."""
    lam, mu = prm[0], prm[1]
    e00 = 0.5 * (f00 * f00 + f10 * f10 + f20 * f20 - 1.0)
    e11 = 0.5 * (f01 * f01 + f11 * f11 + f21 * f21 - 1.0)
    e22 = 0.5 * (f02 * f02 + f12 * f12 + f22 * f22 - 1.0)
    e01 = 0.5 * (f00 * f01 + f10 * f11 + f20 * f21)
    e12 = 0.5 * (f01 * f02 + f11 * f12 + f21 * f22)
    e02 = 0.5 * (f00 * f02 + f10 * f12 + f20 * f22)
    tr = e00 + e11 + e22
    s00, s11, s22 = lam * tr + 2.0 * mu * e00, lam * tr + 2.0 * mu * e11, \
        lam * tr + 2.0 * mu * e22
    s01, s12, s02 = 2.0 * mu * e01, 2.0 * mu * e12, 2.0 * mu * e02
    p00 = f00 * s00 + f01 * s01 + f02 * s02
    p01 = f00 * s01 + f01 * s11 + f02 * s12
    p02 = f00 * s02 + f01 * s12 + f02 * s22
    p10 = f10 * s00 + f11 * s01 + f12 * s02
    p11 = f10 * s01 + f11 * s11 + f12 * s12
    p12 = f10 * s02 + f11 * s12 + f12 * s22
    p20 = f20 * s00 + f21 * s01 + f22 * s02
    p21 = f20 * s01 + f21 * s11 + f22 * s12
    p22 = f20 * s02 + f21 * s12 + f22 * s22
    return _solid_out(p00, p01, p02, p10, p11, p12, p20, p21, p22,
                      f00, f01, f02, f10, f11, f12, f20, f21, f22, J)


@numba.njit(cache=True, inline="always")
def neohooke_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J):
    """Eq. (3) in 3D."""
    lam, mu = prm[0], prm[1]
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
        f00, f01, f02, f10, f11, f12, f20, f21, f22)
    k = (lam * math.log(J) - mu) / J  # P = mu F + k J F^{-T}
    p00, p01, p02 = mu * f00 + k * c00, mu * f01 + k * c01, mu * f02 + k * c02
    p10, p11, p12 = mu * f10 + k * c10, mu * f11 + k * c11, mu * f12 + k * c12
    p20, p21, p22 = mu * f20 + k * c20, mu * f21 + k * c21, mu * f22 + k * c22
    return _solid_out(p00, p01, p02, p10, p11, p12, p20, p21, p22,
                      f00, f01, f02, f10, f11, f12, f20, f21, f22, J)
