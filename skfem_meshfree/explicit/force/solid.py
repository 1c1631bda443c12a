r"""The 3D kernels with scalar stress updates
(:func:`~skfem_meshfree.explicit.materials.solid_stress_update`, closed-form
eigenvalues for J2): the 3D hot path, compiled with fused multiply-adds
(``fastmath`` contract only: no reassociation).

The F-bar cell's code is written out in :func:`solid_stresses`, not in
inlined helpers: numba counts a reference to each array a helper takes, once
per call; the cells without F-bar (elastic laws) take one such helper,
:func:`_plain_cell`, per cell."""
import numba
import numpy as np

from ..materials import cofactor, frequency_proxy, solid_stress_update, sym_eig3_max
from ..materials.tensor3 import THIRD
from .scatter import scatter_solid


@numba.njit(cache=True, inline="always")
def _gather_solid(u, ptr, nodes, grad, g):
    """:math:`F_g` of point ``g``, row-major (9 values)."""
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
    return f00, f01, f02, f10, f11, f12, f20, f21, f22


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def solid_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, e0, e1,
                   Pw, gamma=None, omega=None):
    r"""The gather and stress update of :func:`internal_force_solid` for the
    cells ``e0 <= e < e1``: ``Pw[g] = P_g dx_g`` (row-major 3 x 3), for
    :func:`~.scatter.scatter_solid`; returns the first point with det F <= 0
    (or not finite), -1 if none.  F-bar as in :mod:`.plane`; the F-bar cell's
    code is written out here (module doc)."""
    Fq = np.empty((nq, 9))
    Pq = np.empty((nq, 9))
    Cq = np.empty((nq, 9))
    Jq = np.empty(nq)
    Iq = np.empty(nq)
    Aq = np.empty(nq)
    Sq = np.empty(nq)
    for e in range(e0, e1):
        vol = 0.0
        jv = 0.0
        o0 = o1 = o2 = o3 = o4 = o5 = 0.0
        for q in range(nq):
            g = e * nq + q
            f00, f01, f02, f10, f11, f12, f20, f21, f22 = _gather_solid(u, ptr, nodes, grad, g)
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
            w = dx[g]
            vol, jv = vol + w, jv + J * w
            if omega is not None and not probe:
                m00, m11, m22, m01, m12, m02 = frequency_proxy(
                    kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J, gamma[g, 0],
                    gamma[g, 1], gamma[g, 2], gamma[g, 3], gamma[g, 4], gamma[g, 5])
                o0, o1, o2 = o0 + w * m00, o1 + w * m11, o2 + w * m22
                o3, o4, o5 = o3 + w * m01, o4 + w * m12, o5 + w * m02
        if omega is not None and not probe:
            omega[e] = sym_eig3_max(o0, o1, o2, o3, o4, o5) / vol if vol > 0.0 else 0.0
        if fbar:
            Jbar = jv / vol if vol > 0.0 else 1.0
            ssum = 0.0
            for q in range(nq):  # alpha_g and 1/J_g of every point before any update
                iJ = Iq[q] = 1.0 / Jq[q]
                Aq[q] = np.cbrt(Jbar * iJ)
            for q in range(nq):
                g = e * nq + q
                al = Aq[q]
                f00, f01, f02 = Fq[q, 0], Fq[q, 1], Fq[q, 2]
                f10, f11, f12 = Fq[q, 3], Fq[q, 4], Fq[q, 5]
                f20, f21, f22 = Fq[q, 6], Fq[q, 7], Fq[q, 8]
                (p00, p01, p02, p10, p11, p12, p20, p21, p22, v) = solid_stress_update(
                    kind, prm, al * f00, al * f01, al * f02, al * f10, al * f11, al * f12,
                    al * f20, al * f21, al * f22, Jbar, hist, g, probe)
                if not probe:
                    vm[g] = v
                s = THIRD * al * (p00 * f00 + p01 * f01 + p02 * f02 + p10 * f10 + p11 * f11
                                  + p12 * f12 + p20 * f20 + p21 * f21 + p22 * f22)
                ssum += s * dx[g]
                Sq[q] = s * Iq[q]  # s F^{-T} = (s / J) cof F
                Pq[q, 0], Pq[q, 1], Pq[q, 2] = al * p00, al * p01, al * p02
                Pq[q, 3], Pq[q, 4], Pq[q, 5] = al * p10, al * p11, al * p12
                Pq[q, 6], Pq[q, 7], Pq[q, 8] = al * p20, al * p21, al * p22
            coef = ssum / jv if vol > 0.0 else 0.0  # sum s / (Jbar V)
            for q in range(nq):  # + (coef - s / J) cof F
                g = e * nq + q
                w = dx[g]
                k = coef - Sq[q]
                for i in range(9):
                    Pw[g, i] = (Pq[q, i] + k * Cq[q, i]) * w
        else:
            _plain_cell(kind, prm, hist, vm, probe, dx, nq, e, Fq, Jq, Pw)
    return -1


@numba.njit(cache=True, inline="always")
def _plain_cell(kind, prm, hist, vm, probe, dx, nq, e, Fq, Jq, Pw):
    """The stresses of cell ``e`` without F-bar into ``Pw`` (:func:`solid_stresses`)."""
    for q in range(nq):
        g = e * nq + q
        (p00, p01, p02, p10, p11, p12, p20, p21, p22, v) = solid_stress_update(
            kind, prm, Fq[q, 0], Fq[q, 1], Fq[q, 2], Fq[q, 3], Fq[q, 4], Fq[q, 5],
            Fq[q, 6], Fq[q, 7], Fq[q, 8], Jq[q], hist, g, probe)
        if not probe:
            vm[g] = v
        w = dx[g]
        Pw[g, 0], Pw[g, 1], Pw[g, 2] = p00 * w, p01 * w, p02 * w
        Pw[g, 3], Pw[g, 4], Pw[g, 5] = p10 * w, p11 * w, p12 * w
        Pw[g, 6], Pw[g, 7], Pw[g, 8] = p20 * w, p21 * w, p22 * w


@numba.njit(cache=True, error_model="numpy")
def internal_force_solid(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, f,
                         gamma=None, omega=None):
    """:func:`~.fused.internal_force` in 3D, in one thread: :func:`solid_stresses`
    over all cells, then :func:`~.scatter.scatter_solid`."""
    Pw = np.empty((len(dx), 9))
    bad = solid_stresses(u, ptr, nodes, grad, dx, nq, kind, prm, hist, vm, fbar, probe, 0,
                         len(dx) // nq, Pw, gamma, omega)
    if bad < 0:
        scatter_solid(Pw, ptr, nodes, grad, f)
    return bad
