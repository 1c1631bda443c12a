r"""The scatter :math:`f_J \mathrel{+}= \sum_g (P_g dx_g) \nabla\Psi_J(X_g)` (eq. 21).

By points, or by nodes over the transposed table (:func:`node_table`: each
node's entries in ascending order, so every :math:`f_J` sums the same terms in
the same order: the same bits), in ranges of nodes that threads write apart.
The scatters use fused multiply-adds (``fastmath`` contract only: no
reassociation), as :func:`~.plane.plane_stresses` and
:func:`~.solid.solid_stresses`.
"""
import numba
import numpy as np

from ..._csr import counting_sort


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def scatter_forces(Pw, ptr, nodes, grad, f):
    """2D scatter by points: ``f[n] += Pw[g] . grad[p]`` for the entries ``p``
    of every point ``g`` in order (fused multiply-adds)."""
    for g in range(len(ptr) - 1):
        p00, p01, p10, p11 = Pw[g, 0], Pw[g, 1], Pw[g, 2], Pw[g, 3]
        for p in range(ptr[g], ptr[g + 1]):
            n = nodes[p]
            gx, gy = grad[p, 0], grad[p, 1]
            f[n, 0] += p00 * gx + p01 * gy
            f[n, 1] += p10 * gx + p11 * gy


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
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
