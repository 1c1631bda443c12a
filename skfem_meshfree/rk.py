r"""Coupled reproducing kernel shape functions, eq. (1)-(4) and (17).

At an evaluation point :math:`\mathbf{x}` of a meshfree zone the
approximation is

.. math::

    u^h(\mathbf{x}) = \sum_I \tilde\Psi_I(\mathbf{x}) d_I
                    + \sum_J \Phi_J(\mathbf{x}) d_J

with particles :math:`I` and FE nodes :math:`J` (eq. 1, 3; eq. 17 when the FE
nodes include the essential boundary).  The particle functions (eq. 4) are

.. math::

    \tilde\Psi_I(\mathbf{x}) = \mathbf{c}(\mathbf{x})^T
        \mathbf{H}\big((\mathbf{x}-\mathbf{x}_I)/a\big) w_{a_I}(\mathbf{x}-\mathbf{x}_I),
    \qquad \mathbf{M}\mathbf{c} = \mathbf{b},

    \mathbf{M} = \sum_I \mathbf{H}_I \mathbf{H}_I^T w_{a_I}, \qquad
    \mathbf{b} = \mathbf{H}(\mathbf{0})
               - \sum_J \Phi_J(\mathbf{x}) \mathbf{H}\big((\mathbf{x}-\mathbf{x}_J)/a\big),

which is the reproducing condition eq. (2) written as a moment system.  Where
the FE functions alone reproduce degree n (on an edge or face whose nodes are
all FE nodes, n = m = 1), b = 0 and every particle function vanishes: the
interface constraint, eq. (5), holds by construction.  The
monomials :math:`\mathbf{H}` of total degree :math:`\le n` are shifted to the
particle and scaled by *one* length :math:`a` per evaluation point (METHOD.md
section 1), so that the reproducing conditions hold with varying supports.

The moment system may be rank deficient yet consistent next to FE nodes; it is
solved exactly on its range by a pivoted Cholesky factorization with a
relative cut-off (:func:`solve_moment_system`), and the residual
:math:`\|\mathbf{M}\mathbf{c} - \mathbf{b}\|_\infty` is returned so that the
caller can refuse inconsistent systems.  Derivatives differentiate the moment
system, :math:`\mathbf{M}\mathbf{c}_{,k} = \mathbf{b}_{,k} - \mathbf{M}_{,k}\mathbf{c}`,
with the same factorization.
"""
import numba
import numpy as np

from ._csr import max_row_length as _max_row_length
from .kernels import FASTMATH, spline, window_and_gradient, window_value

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
def _monomial_values(s, exps, H):
    m, dim = exps.shape
    for k in range(m):
        v = 1.0
        for d in range(dim):
            v *= _ipow(s[d], exps[k, d])
        H[k] = v


@numba.njit(cache=True, fastmath=FASTMATH)
def _monomials(s, exps, inv_scale, H, dH):
    """H_k(s) = prod_d s_d^e_kd and dH_k/dx_d = (dH_k/ds_d) / scale_d
    (``inv_scale[d] = 1 / scale_d``)."""
    m, dim = exps.shape
    _monomial_values(s, exps, H)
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
def _pivoted_cholesky(M, L, piv, tol):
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
def _solve_basic(L, piv, r, b, c, tmp):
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
    :func:`coupled_shape_functions`, for tests and for the curious.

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
    r = _pivoted_cholesky(M, L, piv, tol)
    c = np.empty(m)
    _solve_basic(L, piv, r, b, c, np.empty(m))
    return c, r, float(np.max(np.abs(M @ c - b), initial=0.0))


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _coupled_kernel(x, scale, ptr, nbr, xp, ap, fptr, fnod, xf, phi, dphi,
                    exps, kind, spherical, need_grad, tol,
                    psi, dpsi, rank, resid):
    """Eq. (4) at every point, in three passes over the point's particles.

    1. window, monomials (kept), moment matrix M (upper triangle);
    2. after M c = b: values, and r_k = M_{,k} c accumulated pair by pair
       (O(m) per pair instead of forming M_{,k});
    3. after M c_{,k} = b_{,k} - r_k: gradients.

    :func:`_values_2d_linear` implements the same eq. (4) for values only in 2D,
    n = 1, box window; the two are kept equal by
    ``tests/test_rk.py::test_2d_linear_values_path_equals_the_general_kernel``.
    Both exist because this kernel is the general one (any dimension, order,
    window, gradients) and the unrolled one is about 2.5x faster than it on the
    value-only points that dominate the smoothed schemes (SCNI, LBI).

    ``scale`` is ``(npts, 1)`` (one monomial scale per point) or ``(npts, dim)``
    (one per coordinate), ``ap`` ``(npart, 1)`` or ``(npart, dim)`` likewise.
    """
    npts, dim = x.shape
    m = exps.shape[0]
    ns = scale.shape[1]
    inv = np.empty(dim)
    maxn = _max_row_length(ptr)
    Wv = np.empty(maxn)
    GW = np.empty((maxn, dim))
    HH = np.empty((maxn, m))
    DH = np.empty((maxn, dim, m))
    M = np.empty((m, m))
    b = np.empty(m)
    db = np.empty((dim, m))
    r = np.empty((dim, m))
    L = np.empty((m, m))
    piv = np.empty(m, dtype=np.int64)
    c = np.empty(m)
    dc = np.empty((dim, m))
    rhs = np.empty(m)
    tmp = np.empty(m)
    H = np.empty(m)
    dH = np.empty((dim, m))
    s = np.empty(dim)
    dxv = np.empty(dim)
    gw = np.empty(dim)
    for g in range(npts):
        for d in range(dim):
            inv[d] = 1.0 / scale[g, d if ns > 1 else 0]
        p0 = ptr[g]
        n = ptr[g + 1] - p0
        for i in range(m):
            for j in range(m):
                M[i, j] = 0.0
        # pass 1: moment matrix, eq. (4)
        for q in range(n):
            I = nbr[p0 + q]
            for d in range(dim):
                dxv[d] = x[g, d] - xp[I, d]
                s[d] = dxv[d] * inv[d]
            if need_grad:
                w = window_and_gradient(dxv, ap[I], kind, spherical, gw)
                _monomials(s, exps, inv, H, dH)
                for d in range(dim):
                    GW[q, d] = gw[d]
                for i in range(m):
                    for d in range(dim):
                        DH[q, d, i] = dH[d, i]
            else:
                w = window_value(dxv, ap[I], kind, spherical)
                _monomial_values(s, exps, H)
            Wv[q] = w
            for i in range(m):
                HH[q, i] = H[i]
            for i in range(m):
                hw = H[i] * w
                for j in range(i, m):
                    M[i, j] += hw * H[j]
        for i in range(m):
            for j in range(i):
                M[i, j] = M[j, i]
        # right-hand side: H(0) minus what the FE nodes reproduce, eq. (2)
        for i in range(m):
            b[i] = 0.0
            for d in range(dim):
                db[d, i] = 0.0
        b[0] = 1.0
        for q in range(fptr[g], fptr[g + 1]):
            J = fnod[q]
            for d in range(dim):
                s[d] = (x[g, d] - xf[J, d]) * inv[d]
            _monomials(s, exps, inv, H, dH)
            for i in range(m):
                b[i] -= phi[q] * H[i]
                if need_grad:
                    for d in range(dim):
                        db[d, i] -= dphi[q, d] * H[i] + phi[q] * dH[d, i]
        rk = _pivoted_cholesky(M, L, piv, tol)
        rank[g] = rk
        _solve_basic(L, piv, rk, b, c, tmp)
        res = 0.0
        for i in range(m):
            v = -b[i]
            for j in range(m):
                v += M[i, j] * c[j]
            if abs(v) > res:
                res = abs(v)
        resid[g] = res
        # pass 2: values; r_k = M_{,k} c
        for d in range(dim):
            for i in range(m):
                r[d, i] = 0.0
        for q in range(n):
            w = Wv[q]
            cH = 0.0
            for i in range(m):
                cH += c[i] * HH[q, i]
            psi[p0 + q] = cH * w
            if need_grad:
                for d in range(dim):
                    cdH = 0.0
                    for i in range(m):
                        cdH += c[i] * DH[q, d, i]
                    a1 = cH * w
                    a2 = cdH * w
                    a3 = cH * GW[q, d]
                    for i in range(m):
                        r[d, i] += DH[q, d, i] * a1 + HH[q, i] * (a2 + a3)
                    dpsi[p0 + q, d] = a2 + a3  # completed in pass 3
        if not need_grad:
            continue
        for d in range(dim):
            for i in range(m):
                rhs[i] = db[d, i] - r[d, i]
            _solve_basic(L, piv, rk, rhs, dc[d], tmp)
        # pass 3: gradients, grad Psi = (c_k . H) w + c . (H w)_k
        for q in range(n):
            w = Wv[q]
            for d in range(dim):
                v = 0.0
                for i in range(m):
                    v += dc[d, i] * HH[q, i]
                dpsi[p0 + q, d] += v * w


@numba.njit(cache=True, inline="always")
def _solve_moments(M, L, piv, tol, b, c, tmp):
    r"""Solve the moment system M c = b of eq. (4) by pivoted Cholesky (the basic
    solution where M is singular): its numerical rank and the residual
    :math:`\|M c - b\|_\infty` (the unrolled value kernels' common tail)."""
    rk = _pivoted_cholesky(M, L, piv, tol)
    _solve_basic(L, piv, rk, b, c, tmp)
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
def _ldl3(m00, m01, m02, m11, m12, m22, b0, b1, b2, tol, c):
    r"""Eq. (4) for a 3 x 3 moment matrix, written out: :math:`LDL^T` without
    pivoting, solution into ``c``.  Returns False (``c`` untouched) unless the
    matrix is clearly of full rank: every pivot positive and
    :math:`\det M > 10\,\mathrm{tol}\,\max(\mathrm{diag}\,M)^3`.  Then
    :func:`_pivoted_cholesky` would find rank 3 as well (its last pivot is at
    least :math:`\det M / \max(\mathrm{diag})^2`), so the result differs from
    :func:`_solve_moments`' by round-off only; otherwise the caller falls back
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
def _ldl4(M, b, tol, c):
    r""":func:`_ldl3` for the 4 x 4 moment matrix of 3D, n = 1 (``M``, ``b``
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


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _values_2d_linear(x, scale, ptr, nbr, xp, ap, fptr, fnod, xf, phi, kind, tol,
                      psi, rank, resid):
    """Eq. (4), values only, 2D, n = 1, box window: :func:`_coupled_kernel`
    with the monomials (1, s_x, s_y) and the window written out (the
    smoothed schemes evaluate most of their points this way).

    Both this and :func:`_coupled_kernel` implement eq. (4); they are kept equal
    by ``tests/test_rk.py::test_2d_linear_values_path_equals_the_general_kernel``.
    Both exist because the general kernel serves every dimension, order, window
    and the gradients, while this unrolled one is about 2.5x faster than it
    (values only) on the points of the smoothed schemes' cell sides.  Its
    moment solve is written out too (:func:`_ldl3`, about half the kernel's
    time before), with the pivoted solve where the matrix is near singular.
    """
    npts = x.shape[0]
    s1 = scale.shape[1] - 1  # column of the y scale: 0 (one scale) or 1
    a1 = ap.shape[1] - 1  # column of the y radius: 0 (isotropic) or 1
    maxn = _max_row_length(ptr)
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
        if _ldl3(m00, m01, m02, m11, m12, m22, b[0], b[1], b[2], tol, c):
            rank[g] = 3  # full rank: the written-out solve, residual as _solve_moments
            res = 0.0
            for i in range(3):
                v = M[i, 0] * c[0] + M[i, 1] * c[1] + M[i, 2] * c[2] - b[i]
                if abs(v) > res:
                    res = abs(v)
            resid[g] = res
        else:
            rank[g], resid[g] = _solve_moments(M, L, piv, tol, b, c, tmp)
        c0, c1, c2 = c[0], c[1], c[2]
        for q in range(n):
            psi[p0 + q] = (c0 + c1 * Sx[q] + c2 * Sy[q]) * Wv[q]


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _values_3d_linear(x, scale, ptr, nbr, xp, ap, fptr, fnod, xf, phi, kind, tol,
                      psi, rank, resid):
    """Eq. (4), values only, 3D, n = 1, box window: :func:`_values_2d_linear` in
    3D, with the monomials (1, s_x, s_y, s_z).

    Kept equal to :func:`_coupled_kernel` by
    ``tests/test_rk.py::test_3d_linear_values_path_equals_the_general_kernel``;
    about 3x faster than it on the 3D smoothed schemes' face points, which
    are most of a 3D basis' evaluations.  The moment solve is written out
    (:func:`_ldl4`), pivoted where the matrix is near singular.
    """
    npts = x.shape[0]
    s1 = 1 if scale.shape[1] > 1 else 0  # 0: one scale; 1: one per coordinate
    a1 = 1 if ap.shape[1] > 1 else 0  # 0: isotropic; 1: one radius per coordinate
    maxn = _max_row_length(ptr)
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
        if _ldl4(M, b, tol, c):
            rank[g] = 4  # full rank: the written-out solve, residual as _solve_moments
            res = 0.0
            for i in range(4):
                v = M[i, 0] * c[0] + M[i, 1] * c[1] + M[i, 2] * c[2] + M[i, 3] * c[3] - b[i]
                if abs(v) > res:
                    res = abs(v)
            resid[g] = res
        else:
            rank[g], resid[g] = _solve_moments(M, L, piv, tol, b, c, tmp)
        c0, c1, c2, c3 = c[0], c[1], c[2], c[3]
        for q in range(n):
            psi[p0 + q] = (c0 + c1 * Sx[q] + c2 * Sy[q] + c3 * Sz[q]) * Wv[q]


@numba.njit(cache=True, nogil=True)
def _direction_scale(scale, ptr, nbr, ap):
    """Per-coordinate monomial scales ``(npts, dim)`` for per-direction radii
    ``ap`` ``(npart, dim)``: ``scale[g]`` along the direction of the widest
    supports the point sees, shrunk along the others in the ratio of the
    largest radius ``a_{I,d}`` among its particles (``scale[g]`` throughout
    where it sees none)."""
    npts = len(scale)
    dim = ap.shape[1]
    out = np.empty((npts, dim))
    mx = np.empty(dim)
    for g in range(npts):
        for d in range(dim):
            mx[d] = 0.0
        for q in range(ptr[g], ptr[g + 1]):
            I = nbr[q]
            for d in range(dim):
                if ap[I, d] > mx[d]:
                    mx[d] = ap[I, d]
        top = 0.0
        for d in range(dim):
            if mx[d] > top:
                top = mx[d]
        for d in range(dim):
            out[g, d] = scale[g] * (mx[d] / top) if top > 0.0 else scale[g]
    return out


def coupled_shape_functions(x, scale, ptr, nbr, xp, ap, fptr, fnod, xf, phi,
                            dphi, order, kind=0, spherical=False,
                            gradient=True, tol=PIVOT_TOL):
    r"""Particle shape functions :math:`\tilde\Psi_I` of eq. (4) at many points.

    All arrays are plain; neighbours are in CSR layout by point.

    Parameters
    ----------
    x : ndarray, (npts, dim)
        Evaluation points.
    scale : ndarray, (npts,) or (npts, dim)
        Length that scales the monomials at each point, or one length per
        coordinate.  Any positive per-point scale keeps eq. (2) exact (it is
        the same for every node in the sums); it only conditions the moment
        matrix.  With per-direction radii ``ap`` and a scale of shape
        ``(npts,)``, the scale along coordinate d is
        ``scale * max_I a_{I,d} / max_{I,k} a_{I,k}`` over the point's
        particles, so that the scaled offsets stay of order one across the
        short side of stretched cells (cond(M) would otherwise grow with the
        squared aspect ratio for n = 1, its fourth power for n = 2).
    ptr, nbr : ndarray
        Particles seen by point ``g``: ``nbr[ptr[g]:ptr[g+1]]`` (rows of ``xp``).
    xp, ap : ndarray
        Particle coordinates ``(npart, dim)`` and support radii: ``(npart,)``
        (isotropic) or ``(npart, dim)`` (one radius per coordinate, see
        :mod:`skfem_meshfree.kernels`).
    fptr, fnod : ndarray
        FE nodes at point ``g``: ``fnod[fptr[g]:fptr[g+1]]`` (rows of ``xf``).
    xf : ndarray, (nfe, dim)
        FE node coordinates.
    phi, dphi : ndarray
        :math:`\Phi_J(\mathbf{x}_g)` and its gradient for each FE entry,
        shapes ``(nfe_entries,)`` and ``(nfe_entries, dim)``.
    order : int
        Reproducing order n.
    kind, spherical
        Window, see :func:`skfem_meshfree.kernels.parse_kernel`.
    gradient : bool
        Also compute gradients.
    tol : float
        Relative pivot cut-off of the moment matrix.

    Returns
    -------
    psi : ndarray, (npairs,)
    dpsi : ndarray, (npairs, dim)
    rank : ndarray, (npts,)
        Numerical rank of each moment matrix.
    residual : ndarray, (npts,)
        :math:`\|\mathbf{M}\mathbf{c}-\mathbf{b}\|_\infty`, the violation of
        the reproducing conditions (0 up to round-off when consistent).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    dim = x.shape[1]
    exps = monomial_exponents(dim, order)
    npairs = len(nbr)
    psi = np.empty(npairs)
    dpsi = np.zeros((npairs, dim))
    rank = np.empty(x.shape[0], dtype=np.int64)
    resid = np.empty(x.shape[0])
    f8, i8 = np.float64, np.int64
    ptr = np.ascontiguousarray(ptr, dtype=i8)
    nbr = np.ascontiguousarray(nbr, dtype=i8)
    ap = radii_table(ap, len(xp), dim)
    scale = np.ascontiguousarray(scale, dtype=f8)
    if scale.ndim == 1:
        scale = (_direction_scale(scale, ptr, nbr, ap) if ap.shape[1] > 1
                 else scale.reshape(-1, 1))
    common = (x, scale, ptr, nbr, np.ascontiguousarray(xp, dtype=f8), ap,
              np.ascontiguousarray(fptr, dtype=i8), np.ascontiguousarray(fnod, dtype=i8),
              np.ascontiguousarray(xf, dtype=f8).reshape(-1, dim),
              np.ascontiguousarray(phi, dtype=f8))
    if not gradient and dim == 2 and order == 1 and not spherical:
        _values_2d_linear(*common, int(kind), float(tol), psi, rank, resid)
    elif not gradient and dim == 3 and order == 1 and not spherical:
        _values_3d_linear(*common, int(kind), float(tol), psi, rank, resid)
    else:
        _coupled_kernel(*common, np.ascontiguousarray(dphi, dtype=f8).reshape(-1, dim),
                        exps, int(kind), bool(spherical), bool(gradient), float(tol),
                        psi, dpsi, rank, resid)
    return psi, dpsi, rank, resid


def radii_table(ap, npart, dim):
    """Support radii as the kernels read them: a contiguous ``(npart, 1)``
    (isotropic, from ``(npart,)``) or ``(npart, dim)`` array (one radius per
    coordinate); a ``(npart, 1)`` table is isotropic too."""
    ap = np.ascontiguousarray(ap, dtype=np.float64)
    if ap.ndim == 1:
        return ap.reshape(-1, 1)
    if ap.ndim != 2 or ap.shape[0] != npart or ap.shape[1] not in (1, dim):
        raise ValueError(f"support radii of shape {ap.shape}: expected ({npart},) or "
                         f"({npart}, {dim}).")
    return ap
