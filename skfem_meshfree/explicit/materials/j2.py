r"""Finite-strain J2 (von Mises) plasticity with Hencky elasticity.

Multiplicative split :math:`F = F^eF^p`, Hencky law on the principal
logarithmic elastic stretches, radial return on the deviatoric Kirchhoff
stress, exponential update of :math:`b^e` (Simo 1992; de Souza Neto, Peric,
Owen, box 14.3); perfect plasticity or linear isotropic hardening.  History
per point: :math:`C_p^{-1}` (6 components) and the effective plastic strain.
The return (:func:`radial_return`) is shared by the generic (:func:`_j2`,
through :func:`principal_return`), plane-strain (:func:`_j2_plane`) and 3D
(:func:`_j2_solid`) updates.
"""
import math

import numba
import numpy as np

from .base import J2, Material, Range
from .tensor3 import THIRD, _matmul3, cofactor, inv_transpose, sym_eig3, sym_eig3_closed


class J2Plasticity(Material):
    r"""Finite-strain J2 (von Mises) plasticity with Hencky elasticity.

    Parameters
    ----------
    E, nu : float
        Young's modulus and Poisson's ratio.
    yield_stress : float
        Initial yield stress :math:`\sigma_y` (Kirchhoff; Cauchy at J = 1).
    hardening : float
        Linear isotropic hardening modulus H:
        :math:`\sigma_y(\bar\varepsilon^p) = \sigma_y + H\bar\varepsilon^p`.
    """

    law_id = J2
    plastic = True
    PARAMETERS = {**Material.PARAMETERS,
                  "yield_stress": Range("the initial yield stress", gt=0.0),
                  "hardening": Range("the hardening modulus", ge=0.0,
                                     note="linear isotropic hardening modulus; 0 is "
                                          "perfect plasticity")}

    def __init__(self, E, nu, yield_stress, hardening=0.0):
        super().__init__(E, nu)
        self.yield_stress, self.hardening = self.checked(yield_stress=yield_stress,
                                                         hardening=hardening)

    def params(self):
        return np.array([self.lam, self.mu, self.bulk, self.yield_stress, self.hardening])


@numba.njit(cache=True, inline="always")
def radial_return(e0, e1, e2, ep, mu, sy0, H, probe):
    r"""The radial return of J2 on the principal logarithmic elastic strains
    (box 14.3) with one division: the volumetric strain ``tr``, the
    deviatoric strains ``d0, d1, d2`` (trial), the trial von Mises measure
    ``q`` (Kirchhoff), the return factor ``fac`` (1.0 where the point stays
    elastic or ``probe``) and the plastic strain increment ``dg``.  After the
    return the deviatoric Kirchhoff stresses are :math:`2\mu\, fac\, d_i`,
    their measure :math:`fac\, q`, and the elastic strains :math:`tr/3 +
    fac\, d_i` (no division by :math:`2\mu`); linear hardening ``H``, yield
    stress ``sy0 + H ep``."""
    tr = e0 + e1 + e2
    m = tr * THIRD
    d0, d1, d2 = e0 - m, e1 - m, e2 - m
    q = 2.0 * mu * math.sqrt(1.5 * (d0 * d0 + d1 * d1 + d2 * d2))
    sy = sy0 + H * ep
    if q > sy and not probe:
        z = (q - sy) / ((3.0 * mu + H) * q)  # dg / q
        return tr, d0, d1, d2, q, 1.0 - 3.0 * mu * z, z * q
    return tr, d0, d1, d2, q, 1.0, 0.0


@numba.njit(cache=True, inline="always")
def principal_return(e0, e1, e2, ep, mu, sy0, H, probe):
    """The radial return of J2 on the principal logarithmic elastic strains
    (box 14.3): the deviatoric principal Kirchhoff stresses ``t0, t1, t2`` and
    their von Mises measure ``q`` after the return, the volumetric strain ``tr``,
    whether the point yielded and the plastic strain increment ``dg`` (0 if not;
    linear hardening ``H``, yield stress ``sy0 + H ep``; ``probe``: elastic).
    :func:`radial_return` in stresses (the generic update's form)."""
    tr, d0, d1, d2, q, fac, dg = radial_return(e0, e1, e2, ep, mu, sy0, H, probe)
    k = 2.0 * mu * fac
    return k * d0, k * d1, k * d2, tr, q * fac, dg > 0.0, dg


@numba.njit(cache=True)
def _j2(prm, F, J, hist, probe, P, S):
    """Return map of finite-strain J2 with Hencky elasticity (box 14.3)."""
    mu, K, sy0, H = prm[1], prm[2], prm[3], prm[4]
    W, C, b, Q, a = S[0], S[1], S[2], S[3], S[4]
    lamb, e, t = S[5, 0], S[5, 1], S[5, 2]
    # Cp^{-1} and b_trial = F Cp^{-1} F^T
    C[0, 0], C[1, 1], C[2, 2] = hist[0], hist[1], hist[2]
    C[0, 1] = C[1, 0] = hist[3]
    C[1, 2] = C[2, 1] = hist[4]
    C[0, 2] = C[2, 0] = hist[5]
    for i in range(3):
        for j in range(3):
            c = 0.0
            for k in range(3):
                c += C[i, k] * F[j, k]
            W[i, j] = c  # Cp^{-1} F^T
    _matmul3(F, W, b)
    if b[0, 2] == 0.0 and b[1, 2] == 0.0:  # plane strain / 1D: a 2 x 2 block
        m = 0.5 * (b[0, 0] + b[1, 1])
        hd = 0.5 * (b[0, 0] - b[1, 1])
        r = math.sqrt(hd * hd + b[0, 1] * b[0, 1])
        lamb[0], lamb[1], lamb[2] = m + r, m - r, b[2, 2]
        if r > 0.0:
            c2, s2 = hd / r, b[0, 1] / r  # cos 2θ, sin 2θ
            cs = math.sqrt(0.5 * (1.0 + c2))
            sn = math.sqrt(max(0.5 * (1.0 - c2), 0.0))
            if s2 < 0.0:
                sn = -sn
        else:
            cs, sn = 1.0, 0.0
        Q[0, 0], Q[1, 0], Q[2, 0] = cs, sn, 0.0
        Q[0, 1], Q[1, 1], Q[2, 1] = -sn, cs, 0.0
        Q[0, 2], Q[1, 2], Q[2, 2] = 0.0, 0.0, 1.0
    else:
        sym_eig3(b, lamb, Q, a)
    t[0], t[1], t[2], tr, q, yielded, dg = principal_return(
        0.5 * math.log(lamb[0]), 0.5 * math.log(lamb[1]), 0.5 * math.log(lamb[2]),
        hist[6], mu, sy0, H, probe)
    if yielded:
        for i in range(3):
            e[i] = t[i] / (2.0 * mu) + tr * THIRD
        hist[6] += dg
        # b^e = sum exp(2 e_i) n_i n_i^T, then Cp^{-1} = F^{-1} b^e F^{-T}
        for i in range(3):
            for j in range(3):
                c = 0.0
                for k in range(3):
                    c += Q[i, k] * math.exp(2.0 * e[k]) * Q[j, k]
                b[i, j] = c
        inv_transpose(F, J, W)  # W = F^{-T}
        _matmul3(b, W, C)  # b F^{-T}
        for i in range(3):
            for j in range(i, 3):
                c = 0.0
                for k in range(3):
                    c += W[k, i] * C[k, j]  # F^{-1} (b F^{-T})
                b[i, j] = c
        hist[0], hist[1], hist[2] = b[0, 0], b[1, 1], b[2, 2]
        hist[3], hist[4], hist[5] = b[0, 1], b[1, 2], b[0, 2]
    else:
        inv_transpose(F, J, W)
    p = K * tr
    for i in range(3):  # tau = sum (p + t_i) n_i n_i^T, then P = tau F^{-T}
        for j in range(3):
            c = 0.0
            for k in range(3):
                c += Q[i, k] * (p + t[k]) * Q[j, k]
            b[i, j] = c
    _matmul3(b, W, P)
    return q / J


@numba.njit(cache=True, inline="always")
def _j2_plane(prm, a, b, c, d, J, hist, g, probe):
    """Plane-strain return map of :func:`_j2`, history ``hist[g]`` (rewritten
    with its own values where the point stays elastic or ``probe``): two
    reciprocals (:math:`1/J`, :math:`1/r`) and the return's one division."""
    mu, K, sy0, H = prm[1], prm[2], prm[3], prm[4]
    cxx, cyy, czz, cxy = hist[g, 0], hist[g, 1], hist[g, 2], hist[g, 3]
    # b_trial = F Cp^{-1} F^T (in-plane block) and b_zz = Cp^{-1}_zz
    w00, w01 = cxx * a + cxy * b, cxx * c + cxy * d
    w10, w11 = cxy * a + cyy * b, cxy * c + cyy * d
    b00 = a * w00 + b * w10
    b01 = a * w01 + b * w11
    b11 = c * w01 + d * w11
    mm = 0.5 * (b00 + b11)
    hd = 0.5 * (b00 - b11)
    r = math.sqrt(hd * hd + b01 * b01)
    if r > 0.0:
        ir = 1.0 / r
        c2, s2 = hd * ir, b01 * ir  # cos 2θ, sin 2θ
    else:
        c2, s2 = 1.0, 0.0
    tr, d1, d2, d3, q, fac, dg = radial_return(
        0.5 * math.log(mm + r), 0.5 * math.log(mm - r), 0.5 * math.log(czz), hist[g, 6],
        mu, sy0, H, probe)
    iJ = 1.0 / J
    ep = hist[g, 6]
    if dg > 0.0:
        ep += dg
        m2 = 2.0 * tr * THIRD
        f2 = 2.0 * fac
        x1 = math.exp(m2 + f2 * d1)  # the new principal b^e
        x2 = math.exp(m2 + f2 * d2)
        czz = math.exp(m2 + f2 * d3)
        hm, hdd = 0.5 * (x1 + x2), 0.5 * (x1 - x2)
        n00, n01, n11 = hm + hdd * c2, hdd * s2, hm - hdd * c2  # new b^e
        # Cp^{-1} = F^{-1} b^e F^{-T} = A b^e A^T / J^2, A = [[d, -b], [-c, a]]
        u00, u01 = d * n00 - b * n01, d * n01 - b * n11
        u10, u11 = a * n01 - c * n00, a * n11 - c * n01
        iJ2 = iJ * iJ
        cxx = (u00 * d - u01 * b) * iJ2
        cyy = (u11 * a - u10 * c) * iJ2
        cxy = (u01 * a - u00 * c) * iJ2
    # written back in one place, the values read where the point stays elastic:
    # numba then counts no reference to hist per point
    hist[g, 0], hist[g, 1], hist[g, 2], hist[g, 3], hist[g, 6] = cxx, cyy, czz, cxy, ep
    k = 2.0 * mu * fac
    p = K * tr
    tm, tdd = p + 0.5 * k * (d1 + d2), 0.5 * k * (d1 - d2)
    k00, k01, k11 = tm + tdd * c2, tdd * s2, tm - tdd * c2  # Kirchhoff, in-plane
    # P = tau F^{-T}, F^{-T} = [[d, -c], [-b, a]] / J
    return ((k00 * d - k01 * b) * iJ, (k01 * a - k00 * c) * iJ,
            (k01 * d - k11 * b) * iJ, (k11 * a - k01 * c) * iJ, q * fac * iJ)


@numba.njit(cache=True, inline="always")
def _spectral(x0, x1, x2, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z):
    r"""The (xx, yy, zz, xy, yz, xz) components of :math:`\sum_k x_k n_k n_k^T`."""
    return (x0 * n0x * n0x + x1 * n1x * n1x + x2 * n2x * n2x,
            x0 * n0y * n0y + x1 * n1y * n1y + x2 * n2y * n2y,
            x0 * n0z * n0z + x1 * n1z * n1z + x2 * n2z * n2z,
            x0 * n0x * n0y + x1 * n1x * n1y + x2 * n2x * n2y,
            x0 * n0y * n0z + x1 * n1y * n1z + x2 * n2y * n2z,
            x0 * n0x * n0z + x1 * n1x * n1z + x2 * n2x * n2z)


@numba.njit(cache=True, inline="always")
def _j2_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J, hist, g, probe):
    """3D return map of :func:`_j2` with scalars and :func:`sym_eig3_closed`,
    history ``hist[g]`` (rewritten with its own values where the point stays
    elastic or ``probe``)."""
    mu, K, sy0, H = prm[1], prm[2], prm[3], prm[4]
    cxx, cyy, czz = hist[g, 0], hist[g, 1], hist[g, 2]
    cxy, cyz, cxz = hist[g, 3], hist[g, 4], hist[g, 5]
    # b_trial = F Cp^{-1} F^T: W = F Cp^{-1}, b = W F^T
    w00 = f00 * cxx + f01 * cxy + f02 * cxz
    w01 = f00 * cxy + f01 * cyy + f02 * cyz
    w02 = f00 * cxz + f01 * cyz + f02 * czz
    w10 = f10 * cxx + f11 * cxy + f12 * cxz
    w11 = f10 * cxy + f11 * cyy + f12 * cyz
    w12 = f10 * cxz + f11 * cyz + f12 * czz
    w20 = f20 * cxx + f21 * cxy + f22 * cxz
    w21 = f20 * cxy + f21 * cyy + f22 * cyz
    w22 = f20 * cxz + f21 * cyz + f22 * czz
    b00 = w00 * f00 + w01 * f01 + w02 * f02
    b01 = w00 * f10 + w01 * f11 + w02 * f12
    b02 = w00 * f20 + w01 * f21 + w02 * f22
    b11 = w10 * f10 + w11 * f11 + w12 * f12
    b12 = w10 * f20 + w11 * f21 + w12 * f22
    b22 = w20 * f20 + w21 * f21 + w22 * f22
    (l0, l1, l2, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z) = sym_eig3_closed(
        b00, b11, b22, b01, b12, b02)
    tr, d0, d1, d2, q, fac, dg = radial_return(
        0.5 * math.log(l0), 0.5 * math.log(l1), 0.5 * math.log(l2), hist[g, 6], mu, sy0, H,
        probe)
    iJ = 1.0 / J
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
        f00, f01, f02, f10, f11, f12, f20, f21, f22)
    i00, i01, i02 = c00 * iJ, c01 * iJ, c02 * iJ  # F^{-T}
    i10, i11, i12 = c10 * iJ, c11 * iJ, c12 * iJ
    i20, i21, i22 = c20 * iJ, c21 * iJ, c22 * iJ
    ep = hist[g, 6]
    if dg > 0.0:
        ep += dg
        m2 = 2.0 * tr * THIRD
        f2 = 2.0 * fac
        x0 = math.exp(m2 + f2 * d0)
        x1 = math.exp(m2 + f2 * d1)
        x2 = math.exp(m2 + f2 * d2)
        a00, a11, a22, a01, a12, a02 = _spectral(  # new b^e = sum x_k n_k n_k^T
            x0, x1, x2, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z)
        # Cp^{-1} = F^{-1} b^e F^{-T}: G = b^e F^{-T}, Cp^{-1}_ij = sum_k I_ki G_kj
        g00 = a00 * i00 + a01 * i10 + a02 * i20
        g01 = a00 * i01 + a01 * i11 + a02 * i21
        g02 = a00 * i02 + a01 * i12 + a02 * i22
        g10 = a01 * i00 + a11 * i10 + a12 * i20
        g11 = a01 * i01 + a11 * i11 + a12 * i21
        g12 = a01 * i02 + a11 * i12 + a12 * i22
        g20 = a02 * i00 + a12 * i10 + a22 * i20
        g21 = a02 * i01 + a12 * i11 + a22 * i21
        g22 = a02 * i02 + a12 * i12 + a22 * i22
        cxx = i00 * g00 + i10 * g10 + i20 * g20
        cyy = i01 * g01 + i11 * g11 + i21 * g21
        czz = i02 * g02 + i12 * g12 + i22 * g22
        cxy = i00 * g01 + i10 * g11 + i20 * g21
        cyz = i01 * g02 + i11 * g12 + i21 * g22
        cxz = i00 * g02 + i10 * g12 + i20 * g22
    # written back in one place (as _j2_plane)
    hist[g, 0], hist[g, 1], hist[g, 2] = cxx, cyy, czz
    hist[g, 3], hist[g, 4], hist[g, 5], hist[g, 6] = cxy, cyz, cxz, ep
    p = K * tr
    k = 2.0 * mu * fac
    y0, y1, y2 = p + k * d0, p + k * d1, p + k * d2
    k00, k11, k22, k01, k12, k02 = _spectral(  # Kirchhoff tau = sum y_k n_k n_k^T
        y0, y1, y2, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z)  # then P = tau F^{-T}
    return (k00 * i00 + k01 * i10 + k02 * i20, k00 * i01 + k01 * i11 + k02 * i21,
            k00 * i02 + k01 * i12 + k02 * i22,
            k01 * i00 + k11 * i10 + k12 * i20, k01 * i01 + k11 * i11 + k12 * i21,
            k01 * i02 + k11 * i12 + k12 * i22,
            k02 * i00 + k12 * i10 + k22 * i20, k02 * i01 + k12 * i11 + k22 * i21,
            k02 * i02 + k12 * i12 + k22 * i22, q * fac * iJ)
