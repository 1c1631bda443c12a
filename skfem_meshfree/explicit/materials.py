r"""Finite-strain materials of the explicit solver, vectorized over points.

Each material class holds its parameters; its stress update is one numba
function of the deformation gradient at a point, :func:`point_stress`, which
the fused force kernel (:mod:`.force`) calls point by point.  Every update
works on a 3 x 3 deformation gradient: plane strain keeps :math:`F_{33} = 1`
(2D), uniaxial strain keeps :math:`F_{22} = F_{33} = 1` (1D).  It returns the
first Piola stress :math:`P = J \sigma F^{-T}` (eq. 20-21), the von Mises
stress of the Cauchy stress, and updates the point's history.

- :class:`LinearElastic`: small strain, :math:`P = \sigma = \lambda\,\mathrm{tr}
  \varepsilon\, I + 2\mu\varepsilon`, :math:`\varepsilon = \mathrm{sym}(F - I)`
  (for verification: not objective).
- :class:`StVenantKirchhoff`: :math:`S = \lambda\,\mathrm{tr}E\, I + 2\mu E`,
  :math:`E = (F^TF - I)/2`, :math:`P = FS`.
- :class:`NeoHookean`: :math:`\psi = \mu/2\,(I_1 - 3) - \mu \ln J + \lambda/2
  (\ln J)^2`, :math:`P = \mu(F - F^{-T}) + \lambda \ln J\, F^{-T}`.
- :class:`J2Plasticity`: multiplicative split :math:`F = F^eF^p`, Hencky law
  on the principal logarithmic elastic stretches, radial return on the
  deviatoric Kirchhoff stress, exponential update of :math:`b^e` (Simo 1992;
  de Souza Neto, Peric, Owen, box 14.3); perfect plasticity or linear
  isotropic hardening.  History per point: :math:`C_p^{-1}` (6 components)
  and the effective plastic strain.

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
import math

import numba
import numpy as np

#: Material ids of the numba kernels.
LINEAR, SVK, NEOHOOKE, J2 = 0, 1, 2, 3

#: History components per point: Cp^{-1} (xx, yy, zz, xy, yz, xz), eps_p.
NHIST = 7

#: 3 x 3 scratch matrices a stress update needs.
NSCRATCH = 6


class Material:
    """Base class: elastic constants from (E, nu) and a parameter vector."""

    kind = -1
    plastic = False

    def __init__(self, E, nu):
        E, nu = float(E), float(nu)
        if not (np.isfinite(E) and E > 0):
            raise ValueError(f"E={E!r}: Young's modulus must be a positive number.")
        if not (-1.0 < nu < 0.5):
            raise ValueError(f"nu={nu!r}: Poisson's ratio must lie in (-1, 0.5).")
        self.E, self.nu = E, nu
        self.lam = E * nu / ((1 + nu) * (1 - 2 * nu))
        self.mu = E / (2 * (1 + nu))

    @property
    def bulk(self):
        """Bulk modulus :math:`K = \\lambda + 2\\mu/3`."""
        return self.lam + 2.0 * self.mu / 3.0

    def params(self):
        """Parameter vector of the kernels: lam, mu, K, yield stress, H."""
        return np.array([self.lam, self.mu, self.bulk, np.inf, 0.0])

    def wave_modulus(self, dim):
        """P-wave modulus of the model (plane strain / uniaxial strain: λ + 2μ)."""
        return self.lam + 2.0 * self.mu

    def __repr__(self):
        return f"{type(self).__name__}(E={self.E:g}, nu={self.nu:g})"


class LinearElastic(Material):
    """Small-strain isotropic elasticity (verification only: not objective)."""

    kind = LINEAR


class StVenantKirchhoff(Material):
    """St. Venant-Kirchhoff hyperelasticity (Green strain, linear law)."""

    kind = SVK


class NeoHookean(Material):
    """Compressible neo-Hookean hyperelasticity."""

    kind = NEOHOOKE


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

    kind = J2
    plastic = True

    def __init__(self, E, nu, yield_stress, hardening=0.0):
        super().__init__(E, nu)
        sy, H = float(yield_stress), float(hardening)
        if not (np.isfinite(sy) and sy > 0):
            raise ValueError(f"yield_stress={yield_stress!r} must be a positive number.")
        if not (np.isfinite(H) and H >= 0):
            raise ValueError(f"hardening={hardening!r} must be >= 0 (linear isotropic "
                             "hardening modulus; 0 is perfect plasticity).")
        self.yield_stress, self.hardening = sy, H

    def params(self):
        return np.array([self.lam, self.mu, self.bulk, self.yield_stress, self.hardening])

    def __repr__(self):
        return (f"J2Plasticity(E={self.E:g}, nu={self.nu:g}, "
                f"yield_stress={self.yield_stress:g}, hardening={self.hardening:g})")


def initial_history(npoints):
    """History of virgin material: :math:`C_p^{-1} = I`, no plastic strain."""
    h = np.zeros((npoints, NHIST))
    h[:, :3] = 1.0
    return h


# -- numba kernels ---------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def _det3(F):
    return (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
            - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
            + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))


@numba.njit(cache=True, inline="always")
def _matmul3(A, B, out):
    """``out = A @ B`` for 3 x 3 matrices (out distinct from A and B)."""
    for i in range(3):
        for j in range(3):
            c = 0.0
            for k in range(3):
                c += A[i, k] * B[k, j]
            out[i, j] = c


@numba.njit(cache=True, inline="always")
def inv_transpose(F, J, out):
    """:math:`F^{-T}` of a 3 x 3 matrix with determinant J into ``out``."""
    out[0, 0] = (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]) / J
    out[0, 1] = (F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]) / J
    out[0, 2] = (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]) / J
    out[1, 0] = (F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]) / J
    out[1, 1] = (F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]) / J
    out[1, 2] = (F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]) / J
    out[2, 0] = (F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]) / J
    out[2, 1] = (F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]) / J
    out[2, 2] = (F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]) / J


@numba.njit(cache=True)
def sym_eig3(A, lam, Q, a):
    """Eigenvalues ``lam`` and eigenvectors (columns of ``Q``) of a symmetric
    3 x 3 matrix ``A`` (not modified), by cyclic Jacobi rotations; ``a`` is
    3 x 3 scratch."""
    for i in range(3):
        for j in range(3):
            a[i, j] = A[i, j]
            Q[i, j] = 1.0 if i == j else 0.0
    scale = abs(a[0, 0]) + abs(a[1, 1]) + abs(a[2, 2]) + 1e-300
    for _sweep in range(50):
        off = abs(a[0, 1]) + abs(a[0, 2]) + abs(a[1, 2])
        if off <= 1e-15 * scale:
            break
        for p in range(2):
            for q in range(p + 1, 3):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):  # A <- A J
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(3):  # A <- J^T A
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(3):
                    qkp, qkq = Q[k, p], Q[k, q]
                    Q[k, p] = c * qkp - s * qkq
                    Q[k, q] = s * qkp + c * qkq
    for i in range(3):
        lam[i] = a[i, i]


@numba.njit(cache=True, inline="always")
def _von_mises(s):
    """Von Mises stress of a symmetric 3 x 3 stress."""
    m = (s[0, 0] + s[1, 1] + s[2, 2]) / 3.0
    d0, d1, d2 = s[0, 0] - m, s[1, 1] - m, s[2, 2] - m
    j2 = 0.5 * (d0 * d0 + d1 * d1 + d2 * d2) + s[0, 1] ** 2 + s[1, 2] ** 2 + s[0, 2] ** 2
    return math.sqrt(3.0 * j2)


@numba.njit(cache=True)
def point_stress(kind, prm, F, hist, probe, P, S):
    """First Piola stress ``P`` (3 x 3) at deformation gradient ``F``.

    ``hist`` (NHIST,) is read and, unless ``probe``, updated; with ``probe``
    J2 returns its elastic trial response (the elastic tangent at the current
    plastic state, for the stable step).  ``S`` is (NSCRATCH, 3, 3) scratch
    (no allocation per point).  Returns the von Mises stress of the Cauchy
    stress.
    """
    lam, mu = prm[0], prm[1]
    W = S[0]
    J = _det3(F)
    if kind == LINEAR:
        tr = F[0, 0] + F[1, 1] + F[2, 2] - 3.0
        for i in range(3):
            for j in range(3):
                P[i, j] = mu * (F[i, j] + F[j, i])
            P[i, i] += lam * tr - 2.0 * mu
        return _von_mises(P)
    if kind == SVK:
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
    elif kind == NEOHOOKE:
        inv_transpose(F, J, W)
        lj = math.log(J)
        for i in range(3):
            for j in range(3):
                P[i, j] = mu * (F[i, j] - W[i, j]) + lam * lj * W[i, j]
    else:
        return _j2(prm, F, J, hist, probe, P, S)
    # von Mises of sigma = P F^T / J
    for i in range(3):
        for j in range(3):
            c = 0.0
            for k in range(3):
                c += P[i, k] * F[j, k]
            W[i, j] = c / J
    return _von_mises(W)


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
    for i in range(3):
        e[i] = 0.5 * math.log(lamb[i])
    tr = e[0] + e[1] + e[2]
    for i in range(3):
        t[i] = 2.0 * mu * (e[i] - tr / 3.0)
    q = math.sqrt(1.5 * (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]))
    ep = hist[6]
    sy = sy0 + H * ep
    if q > sy and not probe:
        dg = (q - sy) / (3.0 * mu + H)
        fac = 1.0 - 3.0 * mu * dg / q
        for i in range(3):
            t[i] *= fac
            e[i] = t[i] / (2.0 * mu) + tr / 3.0
        hist[6] = ep + dg
        q = q * fac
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


def stress_at(material, F, history=None, probe=False):
    """Cauchy stress and effective plastic strain of one material point.

    A convenience for material-level checks: ``F`` is a 3 x 3 deformation
    gradient; ``history`` (NHIST,) is updated in place when given.

    Returns
    -------
    sigma : ndarray, (3, 3)
    eps_p : float
    """
    F = np.ascontiguousarray(F, dtype=np.float64)
    h = initial_history(1)[0] if history is None else history
    P, S = np.empty((3, 3)), np.empty((NSCRATCH, 3, 3))
    point_stress(material.kind, material.params(), F, h, probe, P, S)
    sigma = P @ F.T / np.linalg.det(F)
    return sigma, float(h[6])


# -- plane strain, scalar form (the 2D hot path: no arrays per point) -------------

@numba.njit(cache=True, inline="always")
def _vm4(sxx, syy, szz, sxy):
    m = (sxx + syy + szz) / 3.0
    a, b, c = sxx - m, syy - m, szz - m
    return math.sqrt(1.5 * (a * a + b * b + c * c) + 3.0 * sxy * sxy)


@numba.njit(cache=True, inline="always")
def plane_stress_update(kind, prm, a, b, c, d, hist, g, probe):
    """:func:`point_stress` in plane strain with scalars: ``F = [[a, b], [c, d]]``,
    :math:`F_{33} = 1`.  Returns the in-plane first Piola stress
    ``(P00, P01, P10, P11)`` and the von Mises stress; ``hist[g]`` is updated
    unless ``probe``.  Same laws, same results as :func:`point_stress` (a test
    checks it)."""
    lam, mu = prm[0], prm[1]
    J = a * d - b * c
    if kind == LINEAR:
        tr = a + d - 2.0
        sxx = lam * tr + 2.0 * mu * (a - 1.0)
        syy = lam * tr + 2.0 * mu * (d - 1.0)
        sxy = mu * (b + c)
        return sxx, sxy, sxy, syy, _vm4(sxx, syy, lam * tr, sxy)
    if kind == SVK:
        e00 = 0.5 * (a * a + c * c - 1.0)
        e01 = 0.5 * (a * b + c * d)
        e11 = 0.5 * (b * b + d * d - 1.0)
        tr = e00 + e11
        s00 = lam * tr + 2.0 * mu * e00
        s11 = lam * tr + 2.0 * mu * e11
        s01 = 2.0 * mu * e01
        p00, p01 = a * s00 + b * s01, a * s01 + b * s11
        p10, p11 = c * s00 + d * s01, c * s01 + d * s11
        p33 = lam * tr
    elif kind == NEOHOOKE:
        lj = math.log(J)
        k = (lam * lj - mu) / J
        p00, p01 = mu * a + k * d, mu * b - k * c
        p10, p11 = mu * c - k * b, mu * d + k * a
        p33 = lam * lj
    else:
        return _j2_plane(prm, a, b, c, d, J, hist, g, probe)
    # Cauchy stress sigma = P F^T / J for the von Mises stress
    sxx = (p00 * a + p01 * b) / J
    syy = (p10 * c + p11 * d) / J
    sxy = (p00 * c + p01 * d) / J
    return p00, p01, p10, p11, _vm4(sxx, syy, p33 / J, sxy)


@numba.njit(cache=True, inline="always")
def _j2_plane(prm, a, b, c, d, J, hist, g, probe):
    """Plane-strain return map of :func:`_j2`, history ``hist[g]``."""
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
        c2, s2 = hd / r, b01 / r
    else:
        c2, s2 = 1.0, 0.0
    e1 = 0.5 * math.log(mm + r)
    e2 = 0.5 * math.log(mm - r)
    e3 = 0.5 * math.log(czz)
    tr = e1 + e2 + e3
    t1 = 2.0 * mu * (e1 - tr / 3.0)
    t2 = 2.0 * mu * (e2 - tr / 3.0)
    t3 = 2.0 * mu * (e3 - tr / 3.0)
    q = math.sqrt(1.5 * (t1 * t1 + t2 * t2 + t3 * t3))
    ep = hist[g, 6]
    sy = sy0 + H * ep
    if q > sy and not probe:
        dg = (q - sy) / (3.0 * mu + H)
        fac = 1.0 - 3.0 * mu * dg / q
        t1 *= fac
        t2 *= fac
        t3 *= fac
        q *= fac
        hist[g, 6] = ep + dg
        x1 = math.exp(2.0 * (t1 / (2.0 * mu) + tr / 3.0))
        x2 = math.exp(2.0 * (t2 / (2.0 * mu) + tr / 3.0))
        x3 = math.exp(2.0 * (t3 / (2.0 * mu) + tr / 3.0))
        hm, hdd = 0.5 * (x1 + x2), 0.5 * (x1 - x2)
        n00, n01, n11 = hm + hdd * c2, hdd * s2, hm - hdd * c2  # new b^e
        # Cp^{-1} = F^{-1} b^e F^{-T}, F^{-1} = [[d, -b], [-c, a]] / J
        i00, i01, i10, i11 = d / J, -b / J, -c / J, a / J
        u00, u01 = i00 * n00 + i01 * n01, i00 * n01 + i01 * n11
        u10, u11 = i10 * n00 + i11 * n01, i10 * n01 + i11 * n11
        hist[g, 0] = u00 * i00 + u01 * i01
        hist[g, 1] = u10 * i10 + u11 * i11
        hist[g, 3] = u00 * i10 + u01 * i11
        hist[g, 2] = x3
    p = K * tr
    tm, tdd = p + 0.5 * (t1 + t2), 0.5 * (t1 - t2)
    k00, k01, k11 = tm + tdd * c2, tdd * s2, tm - tdd * c2  # Kirchhoff, in-plane
    # P = tau F^{-T}, F^{-T} = [[d, -c], [-b, a]] / J
    p00 = (k00 * d - k01 * b) / J
    p01 = (-k00 * c + k01 * a) / J
    p10 = (k01 * d - k11 * b) / J
    p11 = (-k01 * c + k11 * a) / J
    return p00, p01, p10, p11, q / J
