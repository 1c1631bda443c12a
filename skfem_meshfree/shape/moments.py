r"""Monomials and the small moment solves of eq. (4).

The monomials :math:`\mathbf{H}` of total degree :math:`\le n`
(:func:`monomial_exponents`, :func:`monomials`), the pivoted Cholesky
factorization that solves the moment system :math:`\mathbf{M}\mathbf{c} =
\mathbf{b}` exactly on its range (:func:`pivoted_cholesky`,
:func:`solve_basic`, :func:`solve_moment_system`), and the written-out
:math:`LDL^T` solves of the 3 x 3 and 4 x 4 systems of n = 1 (:func:`ldl3`,
:func:`ldl4`) that the unrolled value kernels take where the matrix is clearly
of full rank.
"""
import numba
import numpy as np

from .windows import FASTMATH

#: Pivots below ``PIVOT_TOL * max(diag M)`` are treated as zero.
PIVOT_TOL = 1e-12


def monomial_exponents(dim, order):
    """Exponents of the monomials of total degree ``<= order`` in ``dim`` variables.

    Ordered by degree, e.g. 2D, order 2: 1, x, y, x², xy, y².

    >>> monomial_exponents(2, 1).tolist()
    [[0, 0], [1, 0], [0, 1]]
    """
    out = []
    for deg in range(order + 1):
        if dim == 1:
            out.append((deg,))
        elif dim == 2:
            for j in range(deg + 1):
                out.append((deg - j, j))
        elif dim == 3:
            for j in range(deg + 1):
                for k in range(deg - j + 1):
                    out.append((deg - j - k, k, j))
        else:
            raise ValueError(f"dim must be 1, 2 or 3, got {dim}")
    return np.array(out, dtype=np.int64)


@numba.njit(cache=True, inline="always")
def _ipow(v, e):
    out = 1.0
    for _ in range(e):
        out *= v
    return out


@numba.njit(cache=True, fastmath=FASTMATH)
def monomial_values(s, exps, H):
    """Monomials ``H (m,)`` of exponents ``exps (m, dim)`` at scaled offsets
    ``s (dim,)``: H_k(s) = prod_d s_d^e_kd."""
    m, dim = exps.shape
    for k in range(m):
        v = 1.0
        for d in range(dim):
            v *= _ipow(s[d], exps[k, d])
        H[k] = v


@numba.njit(cache=True, fastmath=FASTMATH)
def monomials(s, exps, inv_scale, H, dH):
    """Monomials ``H (m,)`` and their gradients ``dH (dim, m)`` at scaled
    offsets ``s (dim,)``: H_k(s) = prod_d s_d^e_kd and dH_k/dx_d =
    (dH_k/ds_d) / scale_d (``inv_scale[d] = 1 / scale_d``)."""
    m, dim = exps.shape
    monomial_values(s, exps, H)
    for k in range(m):
        for d in range(dim):
            e = exps[k, d]
            if e == 0:
                dH[d, k] = 0.0
                continue
            g = e * _ipow(s[d], e - 1) * inv_scale[d]
            for dd in range(dim):
                if dd != d:
                    g *= _ipow(s[dd], exps[k, dd])
            dH[d, k] = g



@numba.njit(cache=True, nogil=True)
def pivoted_cholesky(M, L, piv, tol):
    """Pivoted Cholesky of a PSD matrix, ``M[piv][:, piv] = L L^T`` on its rank.

    Returns the numerical rank r (pivots below ``tol * max diag`` stop it).
    """
    m = M.shape[0]
    for i in range(m):
        piv[i] = i
        for j in range(m):
            L[i, j] = M[i, j]
    maxd = 0.0
    for i in range(m):
        if M[i, i] > maxd:
            maxd = M[i, i]
    if maxd <= 0.0:
        return 0
    for k in range(m):
        j = k
        for i in range(k + 1, m):
            if L[i, i] > L[j, j]:
                j = i
        if L[j, j] <= tol * maxd:
            return k
        if j != k:
            for i in range(m):
                t = L[k, i]
                L[k, i] = L[j, i]
                L[j, i] = t
            for i in range(m):
                t = L[i, k]
                L[i, k] = L[i, j]
                L[i, j] = t
            t = piv[k]
            piv[k] = piv[j]
            piv[j] = t
        L[k, k] = np.sqrt(L[k, k])
        for i in range(k + 1, m):
            L[i, k] /= L[k, k]
        for jj in range(k + 1, m):
            for i in range(k + 1, m):
                L[i, jj] -= L[i, k] * L[jj, k]
    return m


@numba.njit(cache=True, nogil=True)
def solve_basic(L, piv, r, b, c, tmp):
    """Basic solution of M c = b on the pivoted rank-r factor (others zero)."""
    m = b.shape[0]
    for i in range(r):
        v = b[piv[i]]
        for j in range(i):
            v -= L[i, j] * tmp[j]
        tmp[i] = v / L[i, i]
    for i in range(r - 1, -1, -1):
        v = tmp[i]
        for j in range(i + 1, r):
            v -= L[j, i] * tmp[j]
        tmp[i] = v / L[i, i]
    for i in range(m):
        c[i] = 0.0
    for i in range(r):
        c[piv[i]] = tmp[i]


def solve_moment_system(M, b, tol=PIVOT_TOL):
    """Solve ``M c = b`` exactly on the range of a PSD moment matrix.

    A Python entry point to the factorization used per point in
    :func:`~skfem_meshfree.shape.rk.coupled_shape_functions`.

    Returns
    -------
    c : ndarray
        A solution (zero on the non-pivot entries).
    rank : int
        Numerical rank.
    residual : float
        :math:`\\|M c - b\\|_\\infty`; large means inconsistent.
    """
    M = np.ascontiguousarray(M, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    m = len(b)
    L = np.empty((m, m))
    piv = np.empty(m, dtype=np.int64)
    c = np.empty(m)
    r = _factor_and_solve(M, L, piv, tol, b, c, np.empty(m))
    return c, r, float(np.max(np.abs(M @ c - b), initial=0.0))


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _factor_and_solve(M, L, piv, tol, b, c, tmp):
    """:func:`pivoted_cholesky` and :func:`solve_basic` for
    :func:`solve_moment_system`, under the kernels' flags: numba compiles a
    callee once per signature with its first caller's fastmath and error model,
    so the kernels' results do not depend on which is called first."""
    r = pivoted_cholesky(M, L, piv, tol)
    solve_basic(L, piv, r, b, c, tmp)
    return r


@numba.njit(cache=True, inline="always")
def solve_moments(M, L, piv, tol, b, c, tmp):
    r"""Solve the moment system M c = b of eq. (4) by pivoted Cholesky (the basic
    solution where M is singular): its numerical rank and the residual
    :math:`\|M c - b\|_\infty` (the unrolled value kernels' common tail)."""
    rk = pivoted_cholesky(M, L, piv, tol)
    solve_basic(L, piv, rk, b, c, tmp)
    res = 0.0
    for i in range(M.shape[0]):
        v = 0.0
        for j in range(M.shape[1]):
            v += M[i, j] * c[j]
        v -= b[i]
        if abs(v) > res:
            res = abs(v)
    return rk, res


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def ldl3(m00, m01, m02, m11, m12, m22, b0, b1, b2, tol, c):
    r"""Eq. (4) for a 3 x 3 moment matrix, written out: :math:`LDL^T` without
    pivoting, solution into ``c``.  Returns False (``c`` untouched) unless the
    matrix is clearly of full rank: every pivot positive and
    :math:`\det M > 10\,\mathrm{tol}\,\max(\mathrm{diag}\,M)^3`.  Then
    :func:`pivoted_cholesky` would find rank 3 as well (its last pivot is at
    least :math:`\det M / \max(\mathrm{diag})^2`), so the result differs from
    :func:`solve_moments`' by round-off only; otherwise the caller falls back
    to it (singular and near-singular systems keep their pivoted solution)."""
    maxd = max(m00, max(m11, m22))
    if not m00 > 0.0:
        return False
    l10 = m01 / m00
    l20 = m02 / m00
    d1 = m11 - l10 * m01
    if not d1 > 0.0:
        return False
    s12 = m12 - l20 * m01
    l21 = s12 / d1
    d2 = m22 - l20 * m02 - l21 * s12
    if not (d2 > 0.0 and m00 * d1 * d2 > 10.0 * tol * maxd * maxd * maxd):
        return False
    y1 = b1 - l10 * b0
    y2 = b2 - l20 * b0 - l21 * y1
    c2 = y2 / d2
    c1 = y1 / d1 - l21 * c2
    c[0] = b0 / m00 - l10 * c1 - l20 * c2
    c[1] = c1
    c[2] = c2
    return True


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def ldl4(M, b, tol, c):
    r""":func:`ldl3` for the 4 x 4 moment matrix of 3D, n = 1 (``M``, ``b``
    arrays): False unless every pivot is positive and :math:`\det M > 10\,
    \mathrm{tol}\,\max(\mathrm{diag}\,M)^4` (then the pivoted factorization's
    last pivot, at least :math:`\det M / \max(\mathrm{diag})^3`, is above its
    cut-off too)."""
    maxd = max(max(M[0, 0], M[1, 1]), max(M[2, 2], M[3, 3]))
    d0 = M[0, 0]
    if not d0 > 0.0:
        return False
    l10 = M[1, 0] / d0
    l20 = M[2, 0] / d0
    l30 = M[3, 0] / d0
    d1 = M[1, 1] - l10 * M[1, 0]
    if not d1 > 0.0:
        return False
    s21 = M[2, 1] - l20 * M[1, 0]
    s31 = M[3, 1] - l30 * M[1, 0]
    l21 = s21 / d1
    l31 = s31 / d1
    d2 = M[2, 2] - l20 * M[2, 0] - l21 * s21
    if not d2 > 0.0:
        return False
    s32 = M[3, 2] - l30 * M[2, 0] - l31 * s21
    l32 = s32 / d2
    d3 = M[3, 3] - l30 * M[3, 0] - l31 * s31 - l32 * s32
    if not (d3 > 0.0 and d0 * d1 * d2 * d3 > 10.0 * tol * maxd * maxd * maxd * maxd):
        return False
    y0 = b[0]
    y1 = b[1] - l10 * y0
    y2 = b[2] - l20 * y0 - l21 * y1
    y3 = b[3] - l30 * y0 - l31 * y1 - l32 * y2
    c3 = y3 / d3
    c2 = y2 / d2 - l32 * c3
    c1 = y1 / d1 - l21 * c2 - l31 * c3
    c[0] = y0 / d0 - l10 * c1 - l20 * c2 - l30 * c3
    c[1] = c1
    c[2] = c2
    c[3] = c3
    return True

