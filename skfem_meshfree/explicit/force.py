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

from .materials import NSCRATCH, inv_transpose, plane_stress_update, point_stress


@numba.njit(cache=True)
def internal_force(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f):
    """Add the internal force of one point table to ``f`` (nnodes, dim).

    ``u`` (nnodes, dim) are the coefficients (displacements), ``hist``
    (npoints, NHIST) and ``vm`` (npoints,) the history and von Mises stress of
    the points (written unless ``probe``).  Returns -1, or the first point
    where :math:`\\det F \\le 0` or is not finite (nothing is scattered then).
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


@numba.njit(cache=True)
def internal_force_plane(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f):
    """:func:`internal_force` for plane strain, with scalar stress updates
    (:func:`~.materials.plane_stress_update`): the 2D hot path."""
    npts = len(dx)
    ng = npts // nq
    Fq = np.empty((nq, 4))
    Pq = np.empty((nq, 4))
    Jq = np.empty(nq)
    for e in range(ng):
        vol = 0.0
        jv = 0.0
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
            p00, p01, p10, p11 = Pq[q, 0] * w, Pq[q, 1] * w, Pq[q, 2] * w, Pq[q, 3] * w
            for p in range(ptr[g], ptr[g + 1]):
                n = nodes[p]
                gx, gy = grad[p, 0], grad[p, 1]
                f[n, 0] += p00 * gx + p01 * gy
                f[n, 1] += p10 * gx + p11 * gy
    return -1
