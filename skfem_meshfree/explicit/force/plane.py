r"""The plane-strain (2D) kernels with scalar stress updates
(:func:`~skfem_meshfree.explicit.materials.plane_stress_update`): the 2D hot path.

F-bar: with :math:`\mathrm{cof} F = J F^{-T} = [[d, -c], [-b, a]]`,
:math:`P^{\mathrm{eff}}_g = \alpha_g \bar P_g + (c_e - s_g / J_g)
\mathrm{cof} F_g`, :math:`c_e = \sum_h s_h / (\bar J V) = \sum_h s_h /
\sum_h J_h dx_h`: one reciprocal of :math:`J_g` per point, and every point's
:math:`\alpha_g` before the first update (independent of the updates, so the
processor overlaps them)."""
import math

import numba
import numpy as np

from ..materials import frequency_proxy, plane_stress_update
from .scatter import scatter_forces


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def plane_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, e0, e1,
                   Pw, gamma=None, omega=None):
    r"""The gather and stress update of :func:`internal_force_plane` for the
    cells ``e0 <= e < e1``: ``Pw[g] = P_g dx_g`` (row-major 2 x 2), for
    :func:`~.scatter.scatter_forces`.  Returns the first point with det F <= 0
    (or not finite), -1 if none; cells are independent, so ranges of them run
    in threads; F-bar as the module doc gives it."""
    Fq = np.empty((nq, 4))
    Pq = np.empty((nq, 4))
    Jq = np.empty(nq)
    Iq = np.empty(nq)
    Aq = np.empty(nq)
    Sq = np.empty(nq)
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
            w = dx[g]
            vol, jv = vol + w, jv + J * w
            if omega is not None and not probe:
                m00, m11, _, m01, _, _ = frequency_proxy(
                    kind, prm, a, b, 0.0, c, d, 0.0, 0.0, 0.0, 1.0, J, gamma[g, 0],
                    gamma[g, 1], 0.0, gamma[g, 2], 0.0, 0.0)
                o0, o1, o3 = o0 + w * m00, o1 + w * m11, o3 + w * m01
        if omega is not None and not probe:  # the largest eigenvalue of the 2 x 2 mean
            hm, hd = 0.5 * (o0 + o1), 0.5 * (o0 - o1)
            omega[e] = (hm + math.sqrt(hd * hd + o3 * o3)) / vol if vol > 0.0 else 0.0
        if fbar:
            Jbar = jv / vol if vol > 0.0 else 1.0
            ssum = 0.0
            for q in range(nq):  # alpha_g and 1/J_g of every point before any update
                iJ = Iq[q] = 1.0 / Jq[q]
                Aq[q] = math.sqrt(Jbar * iJ)
            for q in range(nq):
                g = e * nq + q
                a, b, c, d = Fq[q, 0], Fq[q, 1], Fq[q, 2], Fq[q, 3]
                al = Aq[q]
                p00, p01, p10, p11, v = plane_stress_update(
                    kind, prm, al * a, al * b, al * c, al * d, hist, g, probe)
                if not probe:
                    vm[g] = v
                s = 0.5 * al * (p00 * a + p01 * b + p10 * c + p11 * d)
                ssum += s * dx[g]
                Sq[q] = s * Iq[q]
                Pq[q, 0], Pq[q, 1], Pq[q, 2], Pq[q, 3] = al * p00, al * p01, al * p10, al * p11
            coef = ssum / jv if vol > 0.0 else 0.0
            for q in range(nq):
                g = e * nq + q
                w = dx[g]
                k = coef - Sq[q]
                Pw[g, 0] = (Pq[q, 0] + k * Fq[q, 3]) * w
                Pw[g, 1] = (Pq[q, 1] - k * Fq[q, 2]) * w
                Pw[g, 2] = (Pq[q, 2] - k * Fq[q, 1]) * w
                Pw[g, 3] = (Pq[q, 3] + k * Fq[q, 0]) * w
        else:
            for q in range(nq):
                g = e * nq + q
                p00, p01, p10, p11, v = plane_stress_update(
                    kind, prm, Fq[q, 0], Fq[q, 1], Fq[q, 2], Fq[q, 3], hist, g, probe)
                if not probe:
                    vm[g] = v
                w = dx[g]
                Pw[g, 0], Pw[g, 1], Pw[g, 2], Pw[g, 3] = p00 * w, p01 * w, p10 * w, p11 * w
    return -1


@numba.njit(cache=True, error_model="numpy")
def internal_force_plane(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f,
                         gamma=None, omega=None):
    """:func:`~.fused.internal_force` for plane strain, in one thread:
    :func:`plane_stresses` over all cells, then
    :func:`~.scatter.scatter_forces`."""
    Pw = np.empty((len(dx), 4))
    bad = plane_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, 0,
                         len(dx) // nq, Pw, gamma, omega)
    if bad < 0:
        scatter_forces(Pw, ptr, nodes, grad, f)
    return bad
