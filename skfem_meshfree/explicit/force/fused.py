r"""The fused internal force in any dimension, with 3 x 3 arrays per point
(the 1D path; 2D and 3D have scalar kernels, :mod:`.plane`, :mod:`.solid`),
and the point tables of the kernels (:func:`gamma_table`,
:func:`deformation_gradients`).

numba's disk cache keys a kernel by the source of its own file: the kernels
here and in :mod:`.plane` and :mod:`.solid` inline the point updates of
:mod:`~skfem_meshfree.explicit.materials`, so a change there is compiled only
where the kernel's file changes too, or with its cache files removed
(``__pycache__/*.nbi``, ``*.nbc``)."""
import math

import numba
import numpy as np

from ..materials import NSCRATCH, frequency_proxy, inv_transpose, point_stress, sym_eig3_max


@numba.njit(cache=True, inline="always")
def _gather_point(u, ptr, nodes, grad, g, dim, F):
    """:math:`F_g = I + \\sum_J u_J \\otimes \\nabla_X \\Psi_J(X_g)` into ``F``
    (3 x 3); returns :math:`\\det F_g`."""
    for i in range(3):
        for j in range(3):
            F[i, j] = 0.0
        F[i, i] = 1.0
    for p in range(ptr[g], ptr[g + 1]):
        n = nodes[p]
        for c in range(dim):
            uc = u[n, c]
            for d in range(dim):
                F[c, d] += uc * grad[p, d]
    return (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
            - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
            + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))


@numba.njit(cache=True, inline="always")
def _gamma6(gamma, g, dim):
    """The (xx, yy, zz, xy, yz, xz) components of a :func:`gamma_table` row."""
    if dim == 1:
        return gamma[g, 0], 0.0, 0.0, 0.0, 0.0, 0.0
    if dim == 2:
        return gamma[g, 0], gamma[g, 1], 0.0, gamma[g, 2], 0.0, 0.0
    return gamma[g, 0], gamma[g, 1], gamma[g, 2], gamma[g, 3], gamma[g, 4], gamma[g, 5]


@numba.njit(cache=True, inline="always")
def _point_proxy(kind, prm, F, J, gamma, g, dim):
    """The frequency proxy of point ``g`` at ``F`` (:func:`frequency_proxy`)."""
    g00, g11, g22, g01, g12, g02 = _gamma6(gamma, g, dim)
    return frequency_proxy(
        kind, prm, F[0, 0], F[0, 1], F[0, 2], F[1, 0], F[1, 1], F[1, 2], F[2, 0],
        F[2, 1], F[2, 2], J, g00, g11, g22, g01, g12, g02)


@numba.njit(cache=True, inline="always")
def _fbar_cell(kind, prm, hist, vm, probe, dx, nq, e, dim, vol, jv, Fq, Pq, Iq, Jq, Fb, S):
    """The F-bar stresses :math:`P^{\\mathrm{eff}}_g` of cell ``e`` into ``Pq``
    (the package docstring's equation)."""
    inv_d = 1.0 / dim
    Jbar = jv / vol if vol > 0.0 else 1.0
    ssum = 0.0
    for q in range(nq):
        g = e * nq + q
        F = Fq[q]
        P = Pq[q]
        r = Jbar / Jq[q]
        if dim == 2:
            alpha = math.sqrt(r)
        elif dim == 3:
            alpha = r ** (1.0 / 3.0)
        else:
            alpha = r
        for i in range(3):
            for j in range(3):
                Fb[i, j] = F[i, j]
        for i in range(dim):
            for j in range(dim):
                Fb[i, j] *= alpha
        v = point_stress(kind, prm, Fb, hist[g], probe, P, S)
        if not probe:
            vm[g] = v
        pf = 0.0
        for i in range(dim):
            for j in range(dim):
                pf += P[i, j] * F[i, j]
        s = alpha * inv_d * pf
        ssum += s * dx[g]
        inv_transpose(F, Jq[q], Iq[q])
        for i in range(dim):
            for j in range(dim):
                P[i, j] = alpha * P[i, j] - s * Iq[q, i, j]
    coef = ssum / (Jbar * vol) if vol > 0.0 else 0.0
    for q in range(nq):
        for i in range(dim):
            for j in range(dim):
                Pq[q, i, j] += coef * Jq[q] * Iq[q, i, j]


@numba.njit(cache=True, inline="always")
def _scatter_cell(ptr, nodes, grad, dx, nq, e, dim, Pq, f):
    """:math:`f_J \\mathrel{+}= \\sum_g P_g \\nabla_X\\Psi_J(X_g)\\, dx_g` over
    the points of cell ``e``."""
    for q in range(nq):
        g = e * nq + q
        w = dx[g]
        P = Pq[q]
        for p in range(ptr[g], ptr[g + 1]):
            n = nodes[p]
            for c in range(dim):
                acc = 0.0
                for d in range(dim):
                    acc += P[c, d] * grad[p, d]
                f[n, c] += acc * w


@numba.njit(cache=True, error_model="numpy")
def internal_force(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f,
                   gamma=None, omega=None):
    """Add the internal force of one point table to ``f`` (nnodes, dim).

    ``u`` (nnodes, dim) are the coefficients (displacements), ``hist``
    (npoints, NHIST) and ``vm`` (npoints,) the history and von Mises stress of
    the points (written unless ``probe``).  With ``gamma`` (:func:`gamma_table`)
    and ``omega`` (ncells,), ``omega`` receives each cell's frequency proxy, the
    largest eigenvalue of the mean of its points'
    :func:`~skfem_meshfree.explicit.materials.frequency_proxy` (unless
    ``probe``).  Returns -1, or the first point where :math:`\\det F \\le 0` or
    is not finite (nothing is scattered then).
    """
    dim = grad.shape[1]
    npts = len(dx)
    ng = npts // nq
    Fq = np.empty((nq, 3, 3))
    Pq = np.empty((nq, 3, 3))
    Iq = np.empty((nq, 3, 3))
    Jq = np.empty(nq)
    Fb = np.empty((3, 3))
    S = np.empty((NSCRATCH, 3, 3))
    for e in range(ng):
        vol = 0.0
        jv = 0.0
        o0 = o1 = o2 = o3 = o4 = o5 = 0.0
        for q in range(nq):
            g = e * nq + q
            J = _gather_point(u, ptr, nodes, grad, g, dim, Fq[q])
            if not (J > 0.0 and J < np.inf):
                return g
            Jq[q] = J
            vol += dx[g]
            jv += J * dx[g]
            if omega is not None and not probe:
                m00, m11, m22, m01, m12, m02 = _point_proxy(kind, prm, Fq[q], J, gamma, g, dim)
                w = dx[g]
                o0, o1, o2 = o0 + w * m00, o1 + w * m11, o2 + w * m22
                o3, o4, o5 = o3 + w * m01, o4 + w * m12, o5 + w * m02
        if omega is not None and not probe:
            omega[e] = sym_eig3_max(o0, o1, o2, o3, o4, o5) / vol if vol > 0.0 else 0.0
        if fbar:
            _fbar_cell(kind, prm, hist, vm, probe, dx, nq, e, dim, vol, jv, Fq, Pq, Iq, Jq,
                       Fb, S)
        else:
            for q in range(nq):
                g = e * nq + q
                v = point_stress(kind, prm, Fq[q], hist[g], probe, Pq[q], S)
                if not probe:
                    vm[g] = v
        _scatter_cell(ptr, nodes, grad, dx, nq, e, dim, Pq, f)
    return -1


@numba.njit(cache=True)
def deformation_gradients(u, ptr, nodes, grad, npts):
    """Displacement gradients :math:`H_g = \\sum_J u_J \\otimes \\nabla\\Psi_J`,
    (npoints, dim, dim) (for output and checks)."""
    dim = grad.shape[1]
    H = np.zeros((npts, dim, dim))
    for g in range(npts):
        for p in range(ptr[g], ptr[g + 1]):
            n = nodes[p]
            for c in range(dim):
                for d in range(dim):
                    H[g, c, d] += u[n, c] * grad[p, d]
    return H


@numba.njit(cache=True)
def gamma_table(ptr, grad):
    r""":math:`\Gamma_g = \sum_J \nabla_X\Psi_J \nabla_X\Psi_J^T` per point, the
    symmetric components (1D: xx; 2D: xx, yy, xy; 3D: xx, yy, zz, xy, yz, xz)."""
    npts = len(ptr) - 1
    dim = grad.shape[1]
    ncomp = 1 if dim == 1 else (3 if dim == 2 else 6)
    out = np.zeros((npts, ncomp))
    for g in range(npts):
        for p in range(ptr[g], ptr[g + 1]):
            if dim == 1:
                out[g, 0] += grad[p, 0] * grad[p, 0]
            elif dim == 2:
                gx, gy = grad[p, 0], grad[p, 1]
                out[g, 0] += gx * gx
                out[g, 1] += gy * gy
                out[g, 2] += gx * gy
            else:
                gx, gy, gz = grad[p, 0], grad[p, 1], grad[p, 2]
                out[g, 0] += gx * gx
                out[g, 1] += gy * gy
                out[g, 2] += gz * gz
                out[g, 3] += gx * gy
                out[g, 4] += gy * gz
                out[g, 5] += gx * gz
    return out
