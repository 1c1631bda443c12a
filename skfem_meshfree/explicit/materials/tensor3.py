r"""3 x 3 algebra of the stress updates: determinants, products, inverse
transposes, cofactors, von Mises measures and symmetric eigen-solvers
(iterative :func:`sym_eig3`, closed form :func:`sym_eig3_closed`,
:func:`sym_eig3_max`).  All numba, cached; the scalar forms inline.  Thirds
are products with :data:`THIRD` (no division).
"""
import math

import numba

#: 1/3, a product where a division by 3 would be.
THIRD = 1.0 / 3.0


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


@numba.njit(cache=True, inline="always")
def cofactor(f00, f01, f02, f10, f11, f12, f20, f21, f22):
    """Cofactor matrix :math:`J F^{-T}` of F (row-major, 9 values)."""
    return (f11 * f22 - f12 * f21, f12 * f20 - f10 * f22, f10 * f21 - f11 * f20,
            f02 * f21 - f01 * f22, f00 * f22 - f02 * f20, f01 * f20 - f00 * f21,
            f01 * f12 - f02 * f11, f02 * f10 - f00 * f12, f00 * f11 - f01 * f10)


@numba.njit(cache=True, inline="always")
def _von_mises(s):
    """Von Mises stress of a symmetric 3 x 3 stress."""
    m = (s[0, 0] + s[1, 1] + s[2, 2]) * THIRD
    d0, d1, d2 = s[0, 0] - m, s[1, 1] - m, s[2, 2] - m
    j2 = 0.5 * (d0 * d0 + d1 * d1 + d2 * d2) + s[0, 1] ** 2 + s[1, 2] ** 2 + s[0, 2] ** 2
    return math.sqrt(3.0 * j2)


@numba.njit(cache=True, inline="always")
def _vm4(sxx, syy, szz, sxy):
    m = (sxx + syy + szz) * THIRD
    a, b, c = sxx - m, syy - m, szz - m
    return math.sqrt(1.5 * (a * a + b * b + c * c) + 3.0 * sxy * sxy)


@numba.njit(cache=True, inline="always")
def _vm6(sxx, syy, szz, sxy, syz, sxz):
    m = (sxx + syy + szz) * THIRD
    a, b, c = sxx - m, syy - m, szz - m
    return math.sqrt(1.5 * (a * a + b * b + c * c) + 3.0 * (sxy * sxy + syz * syz + sxz * sxz))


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
def _far_eigenvalue(s00, s11, s22, s01, s12, s02):
    """Cardano's eigenvalue (``atan2`` form) of the scaled trace-free ``S``
    farthest from the other two: the largest if :math:`J_3 \\ge 0`, else the
    smallest."""
    j2 = 0.5 * (s00 * s00 + s11 * s11 + s22 * s22) + s01 * s01 + s12 * s12 + s02 * s02
    j3 = (s00 * (s11 * s22 - s12 * s12) - s01 * (s01 * s22 - s12 * s02)
          + s02 * (s01 * s12 - s11 * s02))
    disc = 4.0 * j2 * j2 * j2 - 27.0 * j3 * j3
    th = math.atan2(math.sqrt(max(disc, 0.0)), 5.196152422706632 * j3) * THIRD
    r2 = 2.0 * math.sqrt(j2 * THIRD)
    if j3 >= 0.0:
        return r2 * math.cos(th)  # the largest eigenvalue is the far one
    return r2 * math.cos(th + 2.0943951023931957)  # the smallest


@numba.njit(cache=True, inline="always")
def _far_eigenvector(s00, s11, s22, s01, s12, s02, lf):
    """The unit eigenvector of ``lf``: the largest cross product of two rows of
    ``S - lf I``."""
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
    return vx, vy, vz


@numba.njit(cache=True, inline="always")
def _complement_pair(s00, s11, s22, s01, s12, s02, vx, vy, vz):
    """The two eigenpairs of ``S`` in the plane normal to ``v``: the exact
    2 x 2 problem in an orthonormal basis ``(u, w)`` of it.  Returns
    ``(l1, l2, n1x, n1y, n1z, n2x, n2y, n2z)``."""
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
    n1x, n1y, n1z = ex * ux + ey * wx, ex * uy + ey * wy, ex * uz + ey * wz
    n2x, n2y, n2z = -ey * ux + ex * wx, -ey * uy + ex * wy, -ey * uz + ex * wz
    return mm + rr, mm - rr, n1x, n1y, n1z, n2x, n2y, n2z


@numba.njit(cache=True, inline="always")
def sym_eig3_closed(a00, a11, a22, a01, a12, a02):
    """Closed-form eigen-decomposition of the symmetric 3 x 3 matrix
    ``[[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]]``, robust for
    repeated and nearly repeated eigenvalues.

    Returns ``(l0, l1, l2, v0x, v0y, v0z, v1x, ..., v2z)``: eigenvalues
    (unordered) and unit eigenvectors, orthonormal to rounding.  The
    trace-free part ``S``, scaled by its largest entry, gives the eigenvalue
    farthest from the other two (:func:`_far_eigenvalue`), its eigenvector
    (:func:`_far_eigenvector`: its gap is at least half the spread) and the
    exact 2 x 2 problem in the complement (:func:`_complement_pair`), which
    splits a nearly repeated pair to rounding (Kopp 2008, hybrid; no
    iteration).
    """
    m = (a00 + a11 + a22) * THIRD
    s00, s11, s22 = a00 - m, a11 - m, a22 - m
    sc = max(abs(s00), abs(s11), abs(s22), abs(a01), abs(a12), abs(a02))
    if not sc > 0.0:
        return m, m, m, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    isc = 1.0 / sc
    s00 *= isc
    s11 *= isc
    s22 *= isc
    s01, s12, s02 = a01 * isc, a12 * isc, a02 * isc
    m2 = (s00 + s11 + s22) * THIRD  # rounding: make the scaled matrix trace-free
    s00 -= m2
    s11 -= m2
    s22 -= m2
    m += sc * m2
    lf = _far_eigenvalue(s00, s11, s22, s01, s12, s02)
    vx, vy, vz = _far_eigenvector(s00, s11, s22, s01, s12, s02, lf)
    l1, l2, n1x, n1y, n1z, n2x, n2y, n2z = _complement_pair(
        s00, s11, s22, s01, s12, s02, vx, vy, vz)
    # the far eigenvalue: Rayleigh quotient
    svx = s00 * vx + s01 * vy + s02 * vz
    svy = s01 * vx + s11 * vy + s12 * vz
    svz = s02 * vx + s12 * vy + s22 * vz
    l0 = vx * svx + vy * svy + vz * svz
    return (m + sc * l0, m + sc * l1, m + sc * l2,
            vx, vy, vz, n1x, n1y, n1z, n2x, n2y, n2z)


@numba.njit(cache=True, inline="always")
def sym_eig3_max(a00, a11, a22, a01, a12, a02):
    """The largest eigenvalue of a symmetric 3 x 3 matrix (Cardano, as in
    :func:`sym_eig3_closed`)."""
    m = (a00 + a11 + a22) * THIRD
    s00, s11, s22 = a00 - m, a11 - m, a22 - m
    j2 = 0.5 * (s00 * s00 + s11 * s11 + s22 * s22) + a01 * a01 + a12 * a12 + a02 * a02
    if not j2 > 0.0:
        return m
    j3 = (s00 * (s11 * s22 - a12 * a12) - a01 * (a01 * s22 - a12 * a02)
          + a02 * (a01 * a12 - s11 * a02))
    disc = 4.0 * j2 * j2 * j2 - 27.0 * j3 * j3
    th = math.atan2(math.sqrt(max(disc, 0.0)), 5.196152422706632 * j3) * THIRD
    return m + 2.0 * math.sqrt(j2 * THIRD) * math.cos(th)
