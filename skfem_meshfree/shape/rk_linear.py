r"""Eq. (4), values only, n = 1, box window, written out for 2D and 3D.

:func:`values_2d_linear` and :func:`values_3d_linear` compute what
:func:`~skfem_meshfree.shape.rk.coupled_kernel` computes for values only, with
the monomials (1, s_x, s_y[, s_z]), the window and the moment solve written
out (:func:`~.moments.ldl3`, :func:`~.moments.ldl4`; the pivoted solve where
the matrix is near singular).  They serve the points of the smoothed schemes'
cell sides and faces, most of a smoothed basis' evaluations; the tests keep
them equal to the general kernel.  Arguments as
:func:`~skfem_meshfree.shape.rk.coupled_kernel`.
"""
import numba
import numpy as np

from .._csr import max_row_length
from .moments import ldl3, ldl4, solve_moments
from .windows import FASTMATH, spline


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH,
            inline="always")
def _moments_2d(x0, x1, inv0, inv1, p0, n, nbr, xp, ap, a1, kind, Wv, Sx, Sy):
    """The window ``Wv`` and scaled offsets ``Sx``, ``Sy`` of a point's ``n``
    particles (``nbr[p0:p0 + n]``) and the upper triangle of its moment matrix
    (m00, m01, m02, m11, m12, m22); ``a1`` the column of the y radius."""
    m00 = m01 = m02 = m11 = m12 = m22 = 0.0
    if a1 == 0:  # one radius per particle
        for q in range(n):
            I = nbr[p0 + q]
            d0 = x0 - xp[I, 0]
            d1 = x1 - xp[I, 1]
            ia = 1.0 / ap[I, 0]
            w = spline(abs(d0) * ia, kind)[0] * spline(abs(d1) * ia, kind)[0]
            u0 = d0 * inv0
            u1 = d1 * inv1
            Wv[q] = w
            Sx[q] = u0
            Sy[q] = u1
            m00 += w
            m01 += w * u0
            m02 += w * u1
            m11 += w * u0 * u0
            m12 += w * u0 * u1
            m22 += w * u1 * u1
    else:  # one radius per coordinate
        for q in range(n):
            I = nbr[p0 + q]
            d0 = x0 - xp[I, 0]
            d1 = x1 - xp[I, 1]
            w = (spline(abs(d0) / ap[I, 0], kind)[0]
                 * spline(abs(d1) / ap[I, 1], kind)[0])
            u0 = d0 * inv0
            u1 = d1 * inv1
            Wv[q] = w
            Sx[q] = u0
            Sy[q] = u1
            m00 += w
            m01 += w * u0
            m02 += w * u1
            m11 += w * u0 * u0
            m12 += w * u0 * u1
            m22 += w * u1 * u1
    return m00, m01, m02, m11, m12, m22


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def values_2d_linear(x, scale, ptr, nbr, xp, ap, fptr, fnod, xf, phi, kind, tol,
                     psi, rank, resid):
    """Eq. (4), values only, 2D, n = 1, box window, into ``psi``, ``rank``,
    ``resid`` (the general kernel's outputs, without gradients)."""
    npts = x.shape[0]
    s1 = scale.shape[1] - 1  # column of the y scale: 0 (one scale) or 1
    a1 = ap.shape[1] - 1  # column of the y radius: 0 (isotropic) or 1
    maxn = max_row_length(ptr)
    Wv = np.empty(maxn)
    Sx = np.empty(maxn)
    Sy = np.empty(maxn)
    M = np.empty((3, 3))
    L = np.empty((3, 3))
    piv = np.empty(3, dtype=np.int64)
    b = np.empty(3)
    c = np.empty(3)
    tmp = np.empty(3)
    for g in range(npts):
        inv0 = 1.0 / scale[g, 0]
        inv1 = 1.0 / scale[g, s1]
        p0 = ptr[g]
        n = ptr[g + 1] - p0
        x0 = x[g, 0]
        x1 = x[g, 1]
        m00, m01, m02, m11, m12, m22 = _moments_2d(x0, x1, inv0, inv1, p0, n, nbr, xp, ap,
                                                   a1, kind, Wv, Sx, Sy)
        M[0, 0] = m00
        M[0, 1] = M[1, 0] = m01
        M[0, 2] = M[2, 0] = m02
        M[1, 1] = m11
        M[1, 2] = M[2, 1] = m12
        M[2, 2] = m22
        b[0] = 1.0
        b[1] = 0.0
        b[2] = 0.0
        for q in range(fptr[g], fptr[g + 1]):
            J = fnod[q]
            b[0] -= phi[q]
            b[1] -= phi[q] * (x0 - xf[J, 0]) * inv0
            b[2] -= phi[q] * (x1 - xf[J, 1]) * inv1
        if ldl3(m00, m01, m02, m11, m12, m22, b[0], b[1], b[2], tol, c):
            rank[g] = 3  # full rank: the written-out solve, residual as solve_moments
            res = 0.0
            for i in range(3):
                v = M[i, 0] * c[0] + M[i, 1] * c[1] + M[i, 2] * c[2] - b[i]
                if abs(v) > res:
                    res = abs(v)
            resid[g] = res
        else:
            rank[g], resid[g] = solve_moments(M, L, piv, tol, b, c, tmp)
        c0, c1, c2 = c[0], c[1], c[2]
        for q in range(n):
            psi[p0 + q] = (c0 + c1 * Sx[q] + c2 * Sy[q]) * Wv[q]


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH,
            inline="always")
def _moments_3d(x0, x1, x2, inv0, inv1, inv2, p0, n, nbr, xp, ap, a1, kind, Wv, Sx, Sy,
                Sz, M):
    """:func:`_moments_2d` in 3D: ``Wv``, ``Sx``, ``Sy``, ``Sz`` and the whole
    symmetric moment matrix ``M (4, 4)``."""
    m00 = m01 = m02 = m03 = m11 = m12 = m13 = m22 = m23 = m33 = 0.0
    for q in range(n):
        I = nbr[p0 + q]
        d0 = x0 - xp[I, 0]
        d1 = x1 - xp[I, 1]
        d2 = x2 - xp[I, 2]
        w = (spline(abs(d0) / ap[I, 0], kind)[0] * spline(abs(d1) / ap[I, a1], kind)[0]
             * spline(abs(d2) / ap[I, 2 * a1], kind)[0])
        u0 = d0 * inv0
        u1 = d1 * inv1
        u2 = d2 * inv2
        Wv[q] = w
        Sx[q] = u0
        Sy[q] = u1
        Sz[q] = u2
        m00 += w
        m01 += w * u0
        m02 += w * u1
        m03 += w * u2
        m11 += w * u0 * u0
        m12 += w * u0 * u1
        m13 += w * u0 * u2
        m22 += w * u1 * u1
        m23 += w * u1 * u2
        m33 += w * u2 * u2
    M[0, 0] = m00
    M[0, 1] = M[1, 0] = m01
    M[0, 2] = M[2, 0] = m02
    M[0, 3] = M[3, 0] = m03
    M[1, 1] = m11
    M[1, 2] = M[2, 1] = m12
    M[1, 3] = M[3, 1] = m13
    M[2, 2] = m22
    M[2, 3] = M[3, 2] = m23
    M[3, 3] = m33


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def values_3d_linear(x, scale, ptr, nbr, xp, ap, fptr, fnod, xf, phi, kind, tol,
                     psi, rank, resid):
    """:func:`values_2d_linear` in 3D, with the monomials (1, s_x, s_y, s_z)."""
    npts = x.shape[0]
    s1 = 1 if scale.shape[1] > 1 else 0  # 0: one scale; 1: one per coordinate
    a1 = 1 if ap.shape[1] > 1 else 0  # 0: isotropic; 1: one radius per coordinate
    maxn = max_row_length(ptr)
    Wv = np.empty(maxn)
    Sx = np.empty(maxn)
    Sy = np.empty(maxn)
    Sz = np.empty(maxn)
    M = np.empty((4, 4))
    L = np.empty((4, 4))
    piv = np.empty(4, dtype=np.int64)
    b = np.empty(4)
    c = np.empty(4)
    tmp = np.empty(4)
    for g in range(npts):
        inv0 = 1.0 / scale[g, 0]
        inv1 = 1.0 / scale[g, s1]
        inv2 = 1.0 / scale[g, 2 * s1]
        p0 = ptr[g]
        n = ptr[g + 1] - p0
        x0 = x[g, 0]
        x1 = x[g, 1]
        x2 = x[g, 2]
        _moments_3d(x0, x1, x2, inv0, inv1, inv2, p0, n, nbr, xp, ap, a1, kind, Wv, Sx, Sy,
                    Sz, M)
        b[0] = 1.0
        b[1] = 0.0
        b[2] = 0.0
        b[3] = 0.0
        for q in range(fptr[g], fptr[g + 1]):
            J = fnod[q]
            b[0] -= phi[q]
            b[1] -= phi[q] * (x0 - xf[J, 0]) * inv0
            b[2] -= phi[q] * (x1 - xf[J, 1]) * inv1
            b[3] -= phi[q] * (x2 - xf[J, 2]) * inv2
        if ldl4(M, b, tol, c):
            rank[g] = 4  # full rank: the written-out solve, residual as solve_moments
            res = 0.0
            for i in range(4):
                v = M[i, 0] * c[0] + M[i, 1] * c[1] + M[i, 2] * c[2] + M[i, 3] * c[3] - b[i]
                if abs(v) > res:
                    res = abs(v)
            resid[g] = res
        else:
            rank[g], resid[g] = solve_moments(M, L, piv, tol, b, c, tmp)
        c0, c1, c2, c3 = c[0], c[1], c[2], c[3]
        for q in range(n):
            psi[p0 + q] = (c0 + c1 * Sx[q] + c2 * Sy[q] + c3 * Sz[q]) * Wv[q]
