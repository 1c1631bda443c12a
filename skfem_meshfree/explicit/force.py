r"""The fused internal-force kernel: gather, stress update, scatter.

For the points of one basis (a :class:`~skfem_meshfree.tables.PointTable`),
in one pass over memory:

.. math::

    F_g = I + \sum_J u_J \otimes \nabla_X \Psi_J(X_g), \qquad
    P_g = P(F_g, \text{history}_g), \qquad
    f_J \mathrel{+}= \sum_g P_g \nabla_X \Psi_J(X_g)\, dx_g ,

which is :math:`f = \sum_d B_d^T (P_{:,d}\, dx)` with the gradient operators
of :mod:`skfem_meshfree.operators` (eq. 20-21 in total-Lagrangian form; a
test checks the two agree).  Points come cell by cell, ``nq`` per cell, so the
F-bar average over the points of one background element is local to the
loop.

F-bar (de Souza Neto et al. 1996): :math:`\bar F_g = (\bar J / J_g)^{1/d} F_g`
with :math:`\bar J = \sum_g J_g dx_g / \sum_g dx_g` over the cell's points
(FE Gauss points and LBI sub-cells alike; plane strain scales the in-plane
block).  The force is the exact variation of :math:`\sum_g W(\bar F_g) dx_g`:

.. math::

    P^{\mathrm{eff}}_g = \alpha_g \bar P_g - \frac{s_g}{dx_g} F_g^{-T}
    + \frac{\sum_h s_h}{\bar J V} J_g F_g^{-T}, \qquad
    s_g = \frac{\alpha_g}{d} (\bar P_g : F_g)\, dx_g,\quad
    \alpha_g = (\bar J / J_g)^{1/d},

so the energy balance and the stable-step estimate stay consistent with it.
"""
import math

import numba
import numpy as np

from .._csr import counting_sort
from .materials import (
    NSCRATCH,
    cofactor,
    frequency_proxy,
    inv_transpose,
    plane_stress_update,
    point_stress,
    solid_stress_update,
    sym_eig3_max,
)


@numba.njit(cache=True)
def internal_force(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f,
                   gamma=None, omega=None):
    """Add the internal force of one point table to ``f`` (nnodes, dim).

    ``u`` (nnodes, dim) are the coefficients (displacements), ``hist``
    (npoints, NHIST) and ``vm`` (npoints,) the history and von Mises stress of
    the points (written unless ``probe``).  With ``gamma`` (:func:`gamma_table`)
    and ``omega`` (ncells,), ``omega`` receives each cell's frequency proxy, the
    largest eigenvalue of the mean of its points'
    :func:`~.materials.frequency_proxy` (unless ``probe``; for the stable step
    between estimates).  Returns -1, or the first point where
    :math:`\\det F \\le 0` or is not finite (nothing is scattered then).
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
    inv_d = 1.0 / dim
    for e in range(ng):
        vol = 0.0
        jv = 0.0
        o0 = o1 = o2 = o3 = o4 = o5 = 0.0
        for q in range(nq):
            g = e * nq + q
            F = Fq[q]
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
            J = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
                 - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
                 + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
            if not (J > 0.0 and J < np.inf):
                return g
            Jq[q] = J
            vol += dx[g]
            jv += J * dx[g]
            if omega is not None and not probe:
                g00, g11, g22, g01, g12, g02 = _gamma6(gamma, g, dim)
                m00, m11, m22, m01, m12, m02 = frequency_proxy(
                    kind, prm, F[0, 0], F[0, 1], F[0, 2], F[1, 0], F[1, 1], F[1, 2], F[2, 0],
                    F[2, 1], F[2, 2], J, g00, g11, g22, g01, g12, g02)
                w = dx[g]
                o0, o1, o2 = o0 + w * m00, o1 + w * m11, o2 + w * m22
                o3, o4, o5 = o3 + w * m01, o4 + w * m12, o5 + w * m02
        if omega is not None and not probe:
            omega[e] = sym_eig3_max(o0, o1, o2, o3, o4, o5) / vol if vol > 0.0 else 0.0
        if fbar:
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
        else:
            for q in range(nq):
                g = e * nq + q
                v = point_stress(kind, prm, Fq[q], hist[g], probe, Pq[q], S)
                if not probe:
                    vm[g] = v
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


@numba.njit(cache=True, nogil=True)
def plane_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, e0, e1,
                   Pw, gamma=None, omega=None):
    """The gather and stress update of :func:`internal_force_plane` for the
    cells ``e0 <= e < e1``: ``Pw[g] = P_g dx_g`` (row-major 2 x 2), for
    :func:`scatter_forces`.  Returns the first point with det F <= 0 (or not
    finite), -1 if none; cells are independent, so ranges of them run in
    threads (:func:`cell_ranges`)."""
    Fq = np.empty((nq, 4))
    Pq = np.empty((nq, 4))
    Jq = np.empty(nq)
    for e in range(e0, e1):
        vol = 0.0
        jv = 0.0
        o0 = o1 = o3 = 0.0
        for q in range(nq):
            g = e * nq + q
            a, b, c, d = 1.0, 0.0, 0.0, 1.0
            for p in range(ptr[g], ptr[g + 1]):
                n = nodes[p]
                gx, gy = grad[p, 0], grad[p, 1]
                ux, uy = u[n, 0], u[n, 1]
                a += ux * gx
                b += ux * gy
                c += uy * gx
                d += uy * gy
            J = a * d - b * c
            if not (J > 0.0 and J < np.inf):
                return g
            Fq[q, 0], Fq[q, 1], Fq[q, 2], Fq[q, 3] = a, b, c, d
            Jq[q] = J
            vol += dx[g]
            jv += J * dx[g]
            if omega is not None and not probe:
                m00, m11, _, m01, _, _ = frequency_proxy(
                    kind, prm, a, b, 0.0, c, d, 0.0, 0.0, 0.0, 1.0, J, gamma[g, 0],
                    gamma[g, 1], 0.0, gamma[g, 2], 0.0, 0.0)
                w = dx[g]
                o0, o1, o3 = o0 + w * m00, o1 + w * m11, o3 + w * m01
        if omega is not None and not probe:  # the largest eigenvalue of the 2 x 2 mean
            hm, hd = 0.5 * (o0 + o1), 0.5 * (o0 - o1)
            omega[e] = (hm + math.sqrt(hd * hd + o3 * o3)) / vol if vol > 0.0 else 0.0
        if fbar:
            Jbar = jv / vol if vol > 0.0 else 1.0
            ssum = 0.0
            for q in range(nq):
                g = e * nq + q
                a, b, c, d = Fq[q, 0], Fq[q, 1], Fq[q, 2], Fq[q, 3]
                al = math.sqrt(Jbar / Jq[q])
                p00, p01, p10, p11, v = plane_stress_update(
                    kind, prm, al * a, al * b, al * c, al * d, hist, g, probe)
                if not probe:
                    vm[g] = v
                s = 0.5 * al * (p00 * a + p01 * b + p10 * c + p11 * d)
                ssum += s * dx[g]
                iJ = 1.0 / Jq[q]  # F^{-T} = [[d, -c], [-b, a]] / J
                Pq[q, 0] = al * p00 - s * d * iJ
                Pq[q, 1] = al * p01 + s * c * iJ
                Pq[q, 2] = al * p10 + s * b * iJ
                Pq[q, 3] = al * p11 - s * a * iJ
            coef = ssum / (Jbar * vol) if vol > 0.0 else 0.0
            for q in range(nq):  # + coef J F^{-T} = coef [[d, -c], [-b, a]]
                Pq[q, 0] += coef * Fq[q, 3]
                Pq[q, 1] -= coef * Fq[q, 2]
                Pq[q, 2] -= coef * Fq[q, 1]
                Pq[q, 3] += coef * Fq[q, 0]
        else:
            for q in range(nq):
                g = e * nq + q
                p00, p01, p10, p11, v = plane_stress_update(
                    kind, prm, Fq[q, 0], Fq[q, 1], Fq[q, 2], Fq[q, 3], hist, g, probe)
                if not probe:
                    vm[g] = v
                Pq[q, 0], Pq[q, 1], Pq[q, 2], Pq[q, 3] = p00, p01, p10, p11
        for q in range(nq):
            g = e * nq + q
            w = dx[g]
            Pw[g, 0], Pw[g, 1] = Pq[q, 0] * w, Pq[q, 1] * w
            Pw[g, 2], Pw[g, 3] = Pq[q, 2] * w, Pq[q, 3] * w
    return -1


@numba.njit(cache=True)
def internal_force_plane(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f,
                         gamma=None, omega=None):
    """:func:`internal_force` for plane strain, with scalar stress updates
    (:func:`~.materials.plane_stress_update`): the 2D hot path, in one thread
    (:func:`plane_stresses` over all cells, then :func:`scatter_forces`)."""
    Pw = np.empty((len(dx), 4))
    bad = plane_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, 0,
                         len(dx) // nq, Pw, gamma, omega)
    if bad < 0:
        scatter_forces(Pw, ptr, nodes, grad, f)
    return bad




@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def solid_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, e0, e1,
                   Pw, gamma=None, omega=None):
    """The gather and stress update of :func:`internal_force_solid` for the
    cells ``e0 <= e < e1``: ``Pw[g] = P_g dx_g`` (row-major 3 x 3), for
    :func:`scatter_solid`; returns the first point with det F <= 0 (or not
    finite), -1 if none."""
    Fq = np.empty((nq, 9))
    Pq = np.empty((nq, 9))
    Cq = np.empty((nq, 9))
    Jq = np.empty(nq)
    third = 1.0 / 3.0
    for e in range(e0, e1):
        vol = 0.0
        jv = 0.0
        o0 = o1 = o2 = o3 = o4 = o5 = 0.0
        for q in range(nq):
            g = e * nq + q
            f00, f01, f02 = 1.0, 0.0, 0.0
            f10, f11, f12 = 0.0, 1.0, 0.0
            f20, f21, f22 = 0.0, 0.0, 1.0
            for p in range(ptr[g], ptr[g + 1]):
                n = nodes[p]
                gx, gy, gz = grad[p, 0], grad[p, 1], grad[p, 2]
                ux, uy, uz = u[n, 0], u[n, 1], u[n, 2]
                f00 += ux * gx
                f01 += ux * gy
                f02 += ux * gz
                f10 += uy * gx
                f11 += uy * gy
                f12 += uy * gz
                f20 += uz * gx
                f21 += uz * gy
                f22 += uz * gz
            c00, c01, c02, c10, c11, c12, c20, c21, c22 = cofactor(
                f00, f01, f02, f10, f11, f12, f20, f21, f22)
            J = f00 * c00 + f01 * c01 + f02 * c02
            if not (J > 0.0 and J < np.inf):
                return g
            Fq[q, 0], Fq[q, 1], Fq[q, 2] = f00, f01, f02
            Fq[q, 3], Fq[q, 4], Fq[q, 5] = f10, f11, f12
            Fq[q, 6], Fq[q, 7], Fq[q, 8] = f20, f21, f22
            Cq[q, 0], Cq[q, 1], Cq[q, 2] = c00, c01, c02
            Cq[q, 3], Cq[q, 4], Cq[q, 5] = c10, c11, c12
            Cq[q, 6], Cq[q, 7], Cq[q, 8] = c20, c21, c22
            Jq[q] = J
            vol += dx[g]
            jv += J * dx[g]
            if omega is not None and not probe:
                m00, m11, m22, m01, m12, m02 = frequency_proxy(
                    kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J, gamma[g, 0],
                    gamma[g, 1], gamma[g, 2], gamma[g, 3], gamma[g, 4], gamma[g, 5])
                w = dx[g]
                o0, o1, o2 = o0 + w * m00, o1 + w * m11, o2 + w * m22
                o3, o4, o5 = o3 + w * m01, o4 + w * m12, o5 + w * m02
        if omega is not None and not probe:
            omega[e] = sym_eig3_max(o0, o1, o2, o3, o4, o5) / vol if vol > 0.0 else 0.0
        if fbar:
            Jbar = jv / vol if vol > 0.0 else 1.0
            ssum = 0.0
            for q in range(nq):
                g = e * nq + q
                J = Jq[q]
                al = np.cbrt(Jbar / J)
                f00, f01, f02 = Fq[q, 0], Fq[q, 1], Fq[q, 2]
                f10, f11, f12 = Fq[q, 3], Fq[q, 4], Fq[q, 5]
                f20, f21, f22 = Fq[q, 6], Fq[q, 7], Fq[q, 8]
                (p00, p01, p02, p10, p11, p12, p20, p21, p22, v) = solid_stress_update(
                    kind, prm, al * f00, al * f01, al * f02, al * f10, al * f11, al * f12,
                    al * f20, al * f21, al * f22, Jbar, hist, g, probe)
                if not probe:
                    vm[g] = v
                s = third * al * (p00 * f00 + p01 * f01 + p02 * f02 + p10 * f10 + p11 * f11
                                  + p12 * f12 + p20 * f20 + p21 * f21 + p22 * f22)
                ssum += s * dx[g]
                sj = s / J  # s F^{-T} = (s / J) cof F
                Pq[q, 0] = al * p00 - sj * Cq[q, 0]
                Pq[q, 1] = al * p01 - sj * Cq[q, 1]
                Pq[q, 2] = al * p02 - sj * Cq[q, 2]
                Pq[q, 3] = al * p10 - sj * Cq[q, 3]
                Pq[q, 4] = al * p11 - sj * Cq[q, 4]
                Pq[q, 5] = al * p12 - sj * Cq[q, 5]
                Pq[q, 6] = al * p20 - sj * Cq[q, 6]
                Pq[q, 7] = al * p21 - sj * Cq[q, 7]
                Pq[q, 8] = al * p22 - sj * Cq[q, 8]
            coef = ssum / (Jbar * vol) if vol > 0.0 else 0.0
            for q in range(nq):  # + coef J F^{-T} = coef cof F
                for i in range(9):
                    Pq[q, i] += coef * Cq[q, i]
        else:
            for q in range(nq):
                g = e * nq + q
                (p00, p01, p02, p10, p11, p12, p20, p21, p22, v) = solid_stress_update(
                    kind, prm, Fq[q, 0], Fq[q, 1], Fq[q, 2], Fq[q, 3], Fq[q, 4], Fq[q, 5],
                    Fq[q, 6], Fq[q, 7], Fq[q, 8], Jq[q], hist, g, probe)
                if not probe:
                    vm[g] = v
                Pq[q, 0], Pq[q, 1], Pq[q, 2] = p00, p01, p02
                Pq[q, 3], Pq[q, 4], Pq[q, 5] = p10, p11, p12
                Pq[q, 6], Pq[q, 7], Pq[q, 8] = p20, p21, p22
        for q in range(nq):
            g = e * nq + q
            w = dx[g]
            for i in range(9):
                Pw[g, i] = Pq[q, i] * w
    return -1


@numba.njit(cache=True)
def internal_force_solid(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f,
                         gamma=None, omega=None):
    """:func:`internal_force` in 3D, with scalar stress updates
    (:func:`~.materials.solid_stress_update`, closed-form eigenvalues for J2):
    the 3D hot path, in one thread (:func:`solid_stresses` over all cells,
    then :func:`scatter_solid`).  Both are compiled with fused multiply-adds
    (``fastmath`` contract only: no reassociation), which take 30% off the
    gather and scatter of meshfree points (72 nodes each at the Taylor bar's
    finest level)."""
    Pw = np.empty((len(dx), 9))
    bad = solid_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, 0,
                         len(dx) // nq, Pw, gamma, omega)
    if bad < 0:
        scatter_solid(Pw, ptr, nodes, grad, f)
    return bad




# -- the scatter f_J += sum_g (P_g dx_g) grad Psi_J(X_g) ---------------------------
#
# By points (the order of the fused kernels before), or by nodes over a
# transposed table (:func:`node_table`: each node's entries in ascending
# order, so every f_J sums the same terms in the same order: the same bits),
# in ranges of nodes that threads write apart.


@numba.njit(cache=True, nogil=True)
def scatter_forces(Pw, ptr, nodes, grad, f):
    """2D scatter by points: ``f[n] += Pw[g] . grad[p]`` for the entries ``p``
    of every point ``g`` in order."""
    for g in range(len(ptr) - 1):
        p00, p01, p10, p11 = Pw[g, 0], Pw[g, 1], Pw[g, 2], Pw[g, 3]
        for p in range(ptr[g], ptr[g + 1]):
            n = nodes[p]
            gx, gy = grad[p, 0], grad[p, 1]
            f[n, 0] += p00 * gx + p01 * gy
            f[n, 1] += p10 * gx + p11 * gy


@numba.njit(cache=True, nogil=True)
def scatter_forces_nodes(Pw, tptr, tent, tpt, grad, f, n0, n1):
    """2D scatter by nodes ``n0 <= n < n1`` (:func:`node_table`)."""
    for n in range(n0, n1):
        for k in range(tptr[n], tptr[n + 1]):
            p, g = tent[k], tpt[k]
            gx, gy = grad[p, 0], grad[p, 1]
            f[n, 0] += Pw[g, 0] * gx + Pw[g, 1] * gy
            f[n, 1] += Pw[g, 2] * gx + Pw[g, 3] * gy


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def scatter_solid(Pw, ptr, nodes, grad, f):
    """3D scatter by points (fused multiply-adds, as :func:`solid_stresses`)."""
    for g in range(len(ptr) - 1):
        p00, p01, p02 = Pw[g, 0], Pw[g, 1], Pw[g, 2]
        p10, p11, p12 = Pw[g, 3], Pw[g, 4], Pw[g, 5]
        p20, p21, p22 = Pw[g, 6], Pw[g, 7], Pw[g, 8]
        for p in range(ptr[g], ptr[g + 1]):
            n = nodes[p]
            gx, gy, gz = grad[p, 0], grad[p, 1], grad[p, 2]
            f[n, 0] += p00 * gx + p01 * gy + p02 * gz
            f[n, 1] += p10 * gx + p11 * gy + p12 * gz
            f[n, 2] += p20 * gx + p21 * gy + p22 * gz


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def scatter_solid_nodes(Pw, tptr, tent, tpt, grad, f, n0, n1):
    """3D scatter by nodes ``n0 <= n < n1`` (:func:`node_table`)."""
    for n in range(n0, n1):
        for k in range(tptr[n], tptr[n + 1]):
            p, g = tent[k], tpt[k]
            gx, gy, gz = grad[p, 0], grad[p, 1], grad[p, 2]
            f[n, 0] += Pw[g, 0] * gx + Pw[g, 1] * gy + Pw[g, 2] * gz
            f[n, 1] += Pw[g, 3] * gx + Pw[g, 4] * gy + Pw[g, 5] * gz
            f[n, 2] += Pw[g, 6] * gx + Pw[g, 7] * gy + Pw[g, 8] * gz


def node_table(ptr, nodes, nnodes):
    """The point table transposed: ``tptr (nnodes + 1)``, and for each node its
    entries ``tent`` (ascending: a stable counting sort,
    :func:`~skfem_meshfree._csr.counting_sort`) and their points ``tpt``."""
    nodes = np.asarray(nodes, dtype=np.int64)
    tptr, tent = counting_sort(nodes, np.arange(len(nodes), dtype=np.int64), int(nnodes))
    tpt = np.repeat(np.arange(len(ptr) - 1, dtype=np.int64), np.diff(ptr))[tent]
    return tptr, tent, tpt


@numba.njit(cache=True, inline="always")
def _gamma6(gamma, g, dim):
    """The (xx, yy, zz, xy, yz, xz) components of a :func:`gamma_table` row."""
    if dim == 1:
        return gamma[g, 0], 0.0, 0.0, 0.0, 0.0, 0.0
    if dim == 2:
        return gamma[g, 0], gamma[g, 1], 0.0, gamma[g, 2], 0.0, 0.0
    return gamma[g, 0], gamma[g, 1], gamma[g, 2], gamma[g, 3], gamma[g, 4], gamma[g, 5]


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
