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
def sym_eig3_closed(a00, a11, a22, a01, a12, a02):
    """Closed-form eigen-decomposition of the symmetric 3 x 3 matrix
    ``[[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]]``, robust for
    repeated and nearly repeated eigenvalues.

    Returns ``(l0, l1, l2, v0x, v0y, v0z, v1x, ..., v2z)``: eigenvalues
    (unordered) and unit eigenvectors, orthonormal to rounding.  The
    trace-free part ``S`` is scaled by its largest entry; Cardano's formula
    (with ``atan2``, not ``acos``) picks the eigenvalue farthest from the
    other two, whose eigenvector, the largest cross product of two rows of
    ``S - l I``, is accurate (its gap is at least half the spread); the other
    two come from the exact 2 x 2 problem in the complement, so a nearly
    repeated pair is split to rounding (Kopp 2008, hybrid; no iteration).  A
    test checks it against ``numpy.linalg.eigh`` to 1e-12 on random,
    diagonal, repeated, nearly repeated and scaled matrices.
    """
    m = (a00 + a11 + a22) / 3.0
    s00, s11, s22 = a00 - m, a11 - m, a22 - m
    sc = max(abs(s00), abs(s11), abs(s22), abs(a01), abs(a12), abs(a02))
    if not sc > 0.0:
        return m, m, m, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    isc = 1.0 / sc
    s00 *= isc
    s11 *= isc
    s22 *= isc
    s01, s12, s02 = a01 * isc, a12 * isc, a02 * isc
    m2 = (s00 + s11 + s22) / 3.0  # rounding: make the scaled matrix trace-free
    s00 -= m2
    s11 -= m2
    s22 -= m2
    m += sc * m2
    j2 = 0.5 * (s00 * s00 + s11 * s11 + s22 * s22) + s01 * s01 + s12 * s12 + s02 * s02
    j3 = (s00 * (s11 * s22 - s12 * s12) - s01 * (s01 * s22 - s12 * s02)
          + s02 * (s01 * s12 - s11 * s02))
    disc = 4.0 * j2 * j2 * j2 - 27.0 * j3 * j3
    th = math.atan2(math.sqrt(max(disc, 0.0)), 5.196152422706632 * j3) / 3.0
    r2 = 2.0 * math.sqrt(j2 / 3.0)
    if j3 >= 0.0:
        lf = r2 * math.cos(th)  # the largest eigenvalue is the far one
    else:
        lf = r2 * math.cos(th + 2.0943951023931957)  # the smallest
    # far eigenvector: the largest cross product of two rows of S - lf I
    r00, r11, r22 = s00 - lf, s11 - lf, s22 - lf
    # rows: (r00, s01, s02), (s01, r11, s12), (s02, s12, r22)
    c0x = s01 * s12 - s02 * r11
    c0y = s02 * s01 - r00 * s12
    c0z = r00 * r11 - s01 * s01
    n0 = c0x * c0x + c0y * c0y + c0z * c0z
    c1x = s01 * r22 - s02 * s12
    c1y = s02 * s02 - r00 * r22
    c1z = r00 * s12 - s01 * s02
    n1 = c1x * c1x + c1y * c1y + c1z * c1z
    c2x = r11 * r22 - s12 * s12
    c2y = s12 * s02 - s01 * r22
    c2z = s01 * s12 - r11 * s02
    n2 = c2x * c2x + c2y * c2y + c2z * c2z
    if n0 >= n1 and n0 >= n2:
        vx, vy, vz, nn = c0x, c0y, c0z, n0
    elif n1 >= n2:
        vx, vy, vz, nn = c1x, c1y, c1z, n1
    else:
        vx, vy, vz, nn = c2x, c2y, c2z, n2
    if not nn > 0.0:
        vx, vy, vz, nn = 1.0, 0.0, 0.0, 1.0
    inv = 1.0 / math.sqrt(nn)
    vx *= inv
    vy *= inv
    vz *= inv
    # an orthonormal basis (u, w) of the complement
    if abs(vx) > abs(vy):
        inv = 1.0 / math.sqrt(vx * vx + vz * vz)
        ux, uy, uz = -vz * inv, 0.0, vx * inv
    else:
        inv = 1.0 / math.sqrt(vy * vy + vz * vz)
        ux, uy, uz = 0.0, vz * inv, -vy * inv
    wx = vy * uz - vz * uy
    wy = vz * ux - vx * uz
    wz = vx * uy - vy * ux
    # S u, S w and the 2 x 2 block
    sux = s00 * ux + s01 * uy + s02 * uz
    suy = s01 * ux + s11 * uy + s12 * uz
    suz = s02 * ux + s12 * uy + s22 * uz
    swx = s00 * wx + s01 * wy + s02 * wz
    swy = s01 * wx + s11 * wy + s12 * wz
    swz = s02 * wx + s12 * wy + s22 * wz
    p00 = ux * sux + uy * suy + uz * suz
    p01 = wx * sux + wy * suy + wz * suz
    p11 = wx * swx + wy * swy + wz * swz
    mm = 0.5 * (p00 + p11)
    hd = 0.5 * (p00 - p11)
    rr = math.sqrt(hd * hd + p01 * p01)
    if rr == 0.0:
        ex, ey = 1.0, 0.0
    elif hd >= 0.0:
        ex, ey = hd + rr, p01
        inv = 1.0 / math.sqrt(ex * ex + ey * ey)
        ex *= inv
        ey *= inv
    else:
        ex, ey = p01, rr - hd
        inv = 1.0 / math.sqrt(ex * ex + ey * ey)
        ex *= inv
        ey *= inv
    l1, l2 = mm + rr, mm - rr
    n1x, n1y, n1z = ex * ux + ey * wx, ex * uy + ey * wy, ex * uz + ey * wz
    n2x, n2y, n2z = -ey * ux + ex * wx, -ey * uy + ex * wy, -ey * uz + ex * wz
    # the far eigenvalue: Rayleigh quotient
    svx = s00 * vx + s01 * vy + s02 * vz
    svy = s01 * vx + s11 * vy + s12 * vz
    svz = s02 * vx + s12 * vy + s22 * vz
    l0 = vx * svx + vy * svy + vz * svz
    return (m + sc * l0, m + sc * l1, m + sc * l2,
            vx, vy, vz, n1x, n1y, n1z, n2x, n2y, n2z)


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


@numba.njit(cache=True, inline="always")
def principal_return(e0, e1, e2, ep, mu, sy0, H, probe):
    """The radial return of J2 on the principal logarithmic elastic strains
    (box 14.3): the deviatoric principal Kirchhoff stresses ``t0, t1, t2`` and
    their von Mises measure ``q`` after the return, the volumetric strain ``tr``,
    whether the point yielded and the plastic strain increment ``dg`` (0 if not;
    linear hardening ``H``, yield stress ``sy0 + H ep``; ``probe``: elastic).
    One function for the generic, plane-strain and 3D scalar updates."""
    tr = e0 + e1 + e2
    t0 = 2.0 * mu * (e0 - tr / 3.0)
    t1 = 2.0 * mu * (e1 - tr / 3.0)
    t2 = 2.0 * mu * (e2 - tr / 3.0)
    q = math.sqrt(1.5 * (t0 * t0 + t1 * t1 + t2 * t2))
    sy = sy0 + H * ep
    if q > sy and not probe:
        dg = (q - sy) / (3.0 * mu + H)
        fac = 1.0 - 3.0 * mu * dg / q
        return t0 * fac, t1 * fac, t2 * fac, tr, q * fac, True, dg
    return t0, t1, t2, tr, q, False, 0.0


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
            e[i] = t[i] / (2.0 * mu) + tr / 3.0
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
    t1, t2, t3, tr, q, yielded, dg = principal_return(
        0.5 * math.log(mm + r), 0.5 * math.log(mm - r), 0.5 * math.log(czz), hist[g, 6],
        mu, sy0, H, probe)
    if yielded:
        hist[g, 6] += dg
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


# -- 3D, scalar form (the 3D hot path: no arrays per point) -----------------------

@numba.njit(cache=True, inline="always")
def _vm6(sxx, syy, szz, sxy, syz, sxz):
    m = (sxx + syy + szz) / 3.0
    a, b, c = sxx - m, syy - m, szz - m
    return math.sqrt(1.5 * (a * a + b * b + c * c) + 3.0 * (sxy * sxy + syz * syz + sxz * sxz))


@numba.njit(cache=True, inline="always")
def cofactor(f00, f01, f02, f10, f11, f12, f20, f21, f22):
    """Cofactor matrix :math:`J F^{-T}` of F (row-major, 9 values)."""
    return (f11 * f22 - f12 * f21, f12 * f20 - f10 * f22, f10 * f21 - f11 * f20,
            f02 * f21 - f01 * f22, f00 * f22 - f02 * f20, f01 * f20 - f00 * f21,
            f01 * f12 - f02 * f11, f02 * f10 - f00 * f12, f00 * f11 - f01 * f10)


@numba.njit(cache=True, inline="always")
def solid_stress_update(kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                        hist, g, probe):
    """:func:`point_stress` in 3D with scalars: ``F`` row-major, determinant
    ``J``.  Returns the first Piola stress (9 values, row-major) and the von
    Mises stress; ``hist[g]`` is updated unless ``probe``.  Same laws, same
    results as :func:`point_stress` (a test checks it)."""
    lam, mu = prm[0], prm[1]
    if kind == J2:
        return _j2_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J, hist, g,
                         probe)
    if kind == LINEAR:
        tr = f00 + f11 + f22 - 3.0
        d0 = lam * tr + 2.0 * mu * (f00 - 1.0)
        d1 = lam * tr + 2.0 * mu * (f11 - 1.0)
        d2 = lam * tr + 2.0 * mu * (f22 - 1.0)
        sxy, syz, sxz = mu * (f01 + f10), mu * (f12 + f21), mu * (f02 + f20)
        return (d0, sxy, sxz, sxy, d1, syz, sxz, syz, d2, _vm6(d0, d1, d2, sxy, syz, sxz))
    if kind == SVK:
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
    else:  # NEOHOOKE
        c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
            f00, f01, f02, f10, f11, f12, f20, f21, f22)
        k = (lam * math.log(J) - mu) / J  # P = mu F + k J F^{-T}
        p00, p01, p02 = mu * f00 + k * c00, mu * f01 + k * c01, mu * f02 + k * c02
        p10, p11, p12 = mu * f10 + k * c10, mu * f11 + k * c11, mu * f12 + k * c12
        p20, p21, p22 = mu * f20 + k * c20, mu * f21 + k * c21, mu * f22 + k * c22
    # von Mises of sigma = P F^T / J
    iJ = 1.0 / J
    sxx = (p00 * f00 + p01 * f01 + p02 * f02) * iJ
    syy = (p10 * f10 + p11 * f11 + p12 * f12) * iJ
    szz = (p20 * f20 + p21 * f21 + p22 * f22) * iJ
    sxy = (p00 * f10 + p01 * f11 + p02 * f12) * iJ
    syz = (p10 * f20 + p11 * f21 + p12 * f22) * iJ
    sxz = (p00 * f20 + p01 * f21 + p02 * f22) * iJ
    return (p00, p01, p02, p10, p11, p12, p20, p21, p22, _vm6(sxx, syy, szz, sxy, syz, sxz))


@numba.njit(cache=True, inline="always")
def _j2_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J, hist, g, probe):
    """3D return map of :func:`_j2` with scalars and :func:`sym_eig3_closed`,
    history ``hist[g]``."""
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
    t0, t1, t2, tr, q, yielded, dg = principal_return(
        0.5 * math.log(l0), 0.5 * math.log(l1), 0.5 * math.log(l2), hist[g, 6], mu, sy0, H,
        probe)
    iJ = 1.0 / J
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
        f00, f01, f02, f10, f11, f12, f20, f21, f22)
    i00, i01, i02 = c00 * iJ, c01 * iJ, c02 * iJ  # F^{-T}
    i10, i11, i12 = c10 * iJ, c11 * iJ, c12 * iJ
    i20, i21, i22 = c20 * iJ, c21 * iJ, c22 * iJ
    if yielded:
        hist[g, 6] += dg
        x0 = math.exp(2.0 * (t0 / (2.0 * mu) + tr / 3.0))
        x1 = math.exp(2.0 * (t1 / (2.0 * mu) + tr / 3.0))
        x2 = math.exp(2.0 * (t2 / (2.0 * mu) + tr / 3.0))
        # new b^e = sum x_k n_k n_k^T
        a00 = x0 * n0x * n0x + x1 * n1x * n1x + x2 * n2x * n2x
        a11 = x0 * n0y * n0y + x1 * n1y * n1y + x2 * n2y * n2y
        a22 = x0 * n0z * n0z + x1 * n1z * n1z + x2 * n2z * n2z
        a01 = x0 * n0x * n0y + x1 * n1x * n1y + x2 * n2x * n2y
        a12 = x0 * n0y * n0z + x1 * n1y * n1z + x2 * n2y * n2z
        a02 = x0 * n0x * n0z + x1 * n1x * n1z + x2 * n2x * n2z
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
        hist[g, 0] = i00 * g00 + i10 * g10 + i20 * g20
        hist[g, 1] = i01 * g01 + i11 * g11 + i21 * g21
        hist[g, 2] = i02 * g02 + i12 * g12 + i22 * g22
        hist[g, 3] = i00 * g01 + i10 * g11 + i20 * g21
        hist[g, 4] = i01 * g02 + i11 * g12 + i21 * g22
        hist[g, 5] = i00 * g02 + i10 * g12 + i20 * g22
    p = K * tr
    y0, y1, y2 = p + t0, p + t1, p + t2
    # Kirchhoff stress tau = sum y_k n_k n_k^T, then P = tau F^{-T}
    k00 = y0 * n0x * n0x + y1 * n1x * n1x + y2 * n2x * n2x
    k11 = y0 * n0y * n0y + y1 * n1y * n1y + y2 * n2y * n2y
    k22 = y0 * n0z * n0z + y1 * n1z * n1z + y2 * n2z * n2z
    k01 = y0 * n0x * n0y + y1 * n1x * n1y + y2 * n2x * n2y
    k12 = y0 * n0y * n0z + y1 * n1y * n1z + y2 * n2y * n2z
    k02 = y0 * n0x * n0z + y1 * n1x * n1z + y2 * n2x * n2z
    return (k00 * i00 + k01 * i10 + k02 * i20, k00 * i01 + k01 * i11 + k02 * i21,
            k00 * i02 + k01 * i12 + k02 * i22,
            k01 * i00 + k11 * i10 + k12 * i20, k01 * i01 + k11 * i11 + k12 * i21,
            k01 * i02 + k11 * i12 + k12 * i22,
            k02 * i00 + k12 * i10 + k22 * i20, k02 * i01 + k12 * i11 + k22 * i21,
            k02 * i02 + k12 * i12 + k22 * i22, q * iJ)


# -- the stable-step proxy (frequencies between estimates, .stable.StepFollower) ---

@numba.njit(cache=True, inline="always")
def frequency_proxy(kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                    g00, g11, g22, g01, g12, g02):
    r"""A point's frequency-proxy tensor (6 components, xx yy zz xy yz xz): with
    :math:`\Gamma = \sum_J \nabla_X\Psi_J \nabla_X\Psi_J^T` (``g..``, from the
    reference gradients of the point's shape functions) its push-forward
    :math:`F^{-T}\Gamma F^{-1}` (the inverse squared current size of the
    point's support, by direction) for Hencky J2, whose Kirchhoff moduli stay
    constant; :math:`\Gamma` for linear elasticity (constant total-Lagrangian
    stiffness); the push-forward times the stiffening of the law in
    compression and stretch for neo-Hooke; :math:`\Gamma` times a bound of
    :math:`\lambda_{max}(C)` plus the stress term for St. Venant-Kirchhoff.
    The cell's proxy (the force kernels) is the largest eigenvalue of the
    cell's mean: its squared frequency up to a constant.  Plane strain and 1D
    pass :math:`F_{33} = 1` (and :math:`F_{22} = 1`) and zero gradient
    components."""
    lam, mu = prm[0], prm[1]
    if kind == LINEAR:
        return g00, g11, g22, g01, g12, g02
    if kind == SVK:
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
    # F^{-T} Gamma F^{-1} = cof Gamma cof^T / J^2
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
    k = 1.0 / (J * J)
    if kind == NEOHOOKE:
        trc = (f00 * f00 + f01 * f01 + f02 * f02 + f10 * f10 + f11 * f11 + f12 * f12
               + f20 * f20 + f21 * f21 + f22 * f22)
        k *= 1.0 + (3.0 * lam * abs(math.log(J)) + mu * max(trc - 3.0, 0.0)) / (lam + 2.0 * mu)
    return (k * (w00 * c00 + w01 * c01 + w02 * c02), k * (w10 * c10 + w11 * c11 + w12 * c12),
            k * (w20 * c20 + w21 * c21 + w22 * c22), k * (w00 * c10 + w01 * c11 + w02 * c12),
            k * (w10 * c20 + w11 * c21 + w12 * c22), k * (w00 * c20 + w01 * c21 + w02 * c22))


@numba.njit(cache=True, inline="always")
def sym_eig3_max(a00, a11, a22, a01, a12, a02):
    """The largest eigenvalue of a symmetric 3 x 3 matrix (Cardano, as in
    :func:`sym_eig3_closed`)."""
    m = (a00 + a11 + a22) / 3.0
    s00, s11, s22 = a00 - m, a11 - m, a22 - m
    j2 = 0.5 * (s00 * s00 + s11 * s11 + s22 * s22) + a01 * a01 + a12 * a12 + a02 * a02
    if not j2 > 0.0:
        return m
    j3 = (s00 * (s11 * s22 - a12 * a12) - a01 * (a01 * s22 - a12 * a02)
          + a02 * (a01 * a12 - s11 * a02))
    disc = 4.0 * j2 * j2 * j2 - 27.0 * j3 * j3
    th = math.atan2(math.sqrt(max(disc, 0.0)), 5.196152422706632 * j3) / 3.0
    return m + 2.0 * math.sqrt(j2 / 3.0) * math.cos(th)
