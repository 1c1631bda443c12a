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
particle and scaled by *one* length :math:`a` per evaluation point (see
docs/method.md), so that the reproducing conditions hold with varying supports.

The moment system may be rank deficient yet consistent next to FE nodes; it is
solved exactly on its range by a pivoted Cholesky factorization with a
relative cut-off (:func:`~.moments.solve_moment_system`), and the residual
:math:`\|\mathbf{M}\mathbf{c} - \mathbf{b}\|_\infty` is returned so that the
caller can refuse inconsistent systems.  Derivatives differentiate the moment
system, :math:`\mathbf{M}\mathbf{c}_{,k} = \mathbf{b}_{,k} - \mathbf{M}_{,k}\mathbf{c}`,
with the same factorization.

:func:`coupled_shape_functions` normalizes the arrays and evaluates with the
general kernel :func:`coupled_kernel` (any dimension, order, window, with
gradients), or, for values only with n = 1 and box windows in 2D and 3D, with
the written-out kernels of :mod:`.rk_linear`.
"""
import numba
import numpy as np

from .._csr import max_row_length
from ..supports import radii_table
from .moments import (
    PIVOT_TOL,
    monomial_exponents,
    monomial_values,
    monomials,
    pivoted_cholesky,
    solve_basic,
)
from .rk_linear import values_2d_linear, values_3d_linear
from .windows import FASTMATH, window_and_gradient, window_value


# The per-point helpers of the kernels are inlined by LLVM (forceinline) and take
# no reference counts (_nrt=False: they allocate nothing); numba's own inlining
# (inline="always") would incref and decref every array argument at every point.
@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH,
            forceinline=True, _nrt=False)
def _moment_matrix(g, x, inv, p0, n, m, dim, nbr, xp, ap, exps, kind, spherical, need_grad,
                   M, Wv, GW, HH, DH, H, dH, s, dxv, gw):
    """Pass 1 of :func:`coupled_kernel` at point ``g`` (particles
    ``nbr[p0:p0 + n]``): windows ``Wv``, their gradients ``GW``, monomials
    ``HH`` and their gradients ``DH`` (kept per particle), and the symmetric
    moment matrix ``M`` of eq. (4)."""
    for i in range(m):
        for j in range(m):
            M[i, j] = 0.0
    for q in range(n):
        I = nbr[p0 + q]
        for d in range(dim):
            dxv[d] = x[g, d] - xp[I, d]
            s[d] = dxv[d] * inv[d]
        if need_grad:
            w = window_and_gradient(dxv, ap[I], kind, spherical, gw)
            monomials(s, exps, inv, H, dH)
            for d in range(dim):
                GW[q, d] = gw[d]
            for i in range(m):
                for d in range(dim):
                    DH[q, d, i] = dH[d, i]
        else:
            w = window_value(dxv, ap[I], kind, spherical)
            monomial_values(s, exps, H)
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


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH,
            forceinline=True, _nrt=False)
def _fe_rhs(g, x, inv, m, dim, fptr, fnod, xf, phi, dphi, exps, need_grad, b, db, s, H, dH):
    """Right-hand side ``b`` (and its gradient ``db``) at point ``g``: H(0)
    minus what the FE nodes reproduce, eq. (2)."""
    for i in range(m):
        b[i] = 0.0
        for d in range(dim):
            db[d, i] = 0.0
    b[0] = 1.0
    for q in range(fptr[g], fptr[g + 1]):
        J = fnod[q]
        for d in range(dim):
            s[d] = (x[g, d] - xf[J, d]) * inv[d]
        monomials(s, exps, inv, H, dH)
        for i in range(m):
            b[i] -= phi[q] * H[i]
            if need_grad:
                for d in range(dim):
                    db[d, i] -= dphi[q, d] * H[i] + phi[q] * dH[d, i]


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH,
            forceinline=True, _nrt=False)
def _values_pass(p0, n, m, dim, c, Wv, GW, HH, DH, need_grad, r, psi, dpsi):
    """Pass 2: values ``psi``, the first part of ``dpsi`` and r_k = M_{,k} c
    accumulated pair by pair (O(m) per pair instead of forming M_{,k})."""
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


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH,
            forceinline=True, _nrt=False)
def _gradient_pass(p0, n, m, dim, L, piv, rk, db, r, rhs, dc, tmp, Wv, HH, dpsi):
    """Pass 3: M c_{,k} = b_{,k} - r_k on the factor, then grad Psi =
    (c_k . H) w + c . (H w)_k completed in ``dpsi``."""
    for d in range(dim):
        for i in range(m):
            rhs[i] = db[d, i] - r[d, i]
        solve_basic(L, piv, rk, rhs, dc[d], tmp)
    for q in range(n):
        w = Wv[q]
        for d in range(dim):
            v = 0.0
            for i in range(m):
                v += dc[d, i] * HH[q, i]
            dpsi[p0 + q, d] += v * w


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def coupled_kernel(x, scale, ptr, nbr, xp, ap, fptr, fnod, xf, phi, dphi,
                   exps, kind, spherical, need_grad, tol,
                   psi, dpsi, rank, resid):
    """Eq. (4) at every point, in three passes over the point's particles:
    window, monomials and moment matrix M; after M c = b the values and
    r_k = M_{,k} c; after M c_{,k} = b_{,k} - r_k the gradients.

    Any dimension, order and window, with or without gradients (``need_grad``);
    the arrays as :func:`coupled_shape_functions` takes them, after
    normalization: ``scale`` ``(npts, 1)`` or ``(npts, dim)``, ``ap``
    ``(npart, 1)`` or ``(npart, dim)``, ``exps`` the monomial exponents.
    Writes ``psi``, ``dpsi``, ``rank`` and ``resid``.
    """
    npts, dim = x.shape
    m = exps.shape[0]
    ns = scale.shape[1]
    inv = np.empty(dim)
    maxn = max_row_length(ptr)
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
        _moment_matrix(g, x, inv, p0, n, m, dim, nbr, xp, ap, exps, kind, spherical,
                       need_grad, M, Wv, GW, HH, DH, H, dH, s, dxv, gw)
        _fe_rhs(g, x, inv, m, dim, fptr, fnod, xf, phi, dphi, exps, need_grad, b, db, s, H,
                dH)
        rk = pivoted_cholesky(M, L, piv, tol)
        rank[g] = rk
        solve_basic(L, piv, rk, b, c, tmp)
        res = 0.0
        for i in range(m):
            v = -b[i]
            for j in range(m):
                v += M[i, j] * c[j]
            if abs(v) > res:
                res = abs(v)
        resid[g] = res
        _values_pass(p0, n, m, dim, c, Wv, GW, HH, DH, need_grad, r, psi, dpsi)
        if not need_grad:
            continue
        _gradient_pass(p0, n, m, dim, L, piv, rk, db, r, rhs, dc, tmp, Wv, HH, dpsi)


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
        coordinate (any positive per-point scale keeps eq. (2) exact; it only
        conditions M).  With per-direction radii ``ap`` and a scale of shape
        ``(npts,)``, the scale along coordinate d is
        ``scale * max_I a_{I,d} / max_{I,k} a_{I,k}`` over the point's
        particles (scaled offsets of order one across stretched cells).
    ptr, nbr : ndarray
        Particles seen by point ``g``: ``nbr[ptr[g]:ptr[g+1]]`` (rows of ``xp``).
    xp, ap : ndarray
        Particle coordinates ``(npart, dim)`` and support radii: ``(npart,)``
        (isotropic) or ``(npart, dim)`` (one radius per coordinate, see
        :mod:`skfem_meshfree.shape.windows`).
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
        Window, see :func:`skfem_meshfree.shape.windows.parse_kernel`.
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
        values_2d_linear(*common, int(kind), float(tol), psi, rank, resid)
    elif not gradient and dim == 3 and order == 1 and not spherical:
        values_3d_linear(*common, int(kind), float(tol), psi, rank, resid)
    else:
        coupled_kernel(*common, np.ascontiguousarray(dphi, dtype=f8).reshape(-1, dim),
                       exps, int(kind), bool(spherical), bool(gradient), float(tol),
                       psi, dpsi, rank, resid)
    return psi, dpsi, rank, resid
