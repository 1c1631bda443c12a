r"""``method="segment"`` (2D): the penalty pressure and friction traction
integrated over the contact facets (boundary edges with both nodes in the
contact) at Gauss points, with :math:`k_p = \beta(\lambda + 2\mu)/h_f` per unit
area (:math:`h_f` the mean size of the facet's nodes):

.. math::  f_a = \sum_f \sum_q w_q L_f\, N_a(\xi_q)\,
           \bigl(k_p \max(-g_q, 0)\, n_q + t_q\bigr),

:math:`L_f` the facet's current length, :math:`N_a` its linear functions,
:math:`t_q` the friction traction (trial :math:`t_q - k_p \Delta u_{t,q}`,
capped at :math:`\mu p_q`).  The stable step counts each node's row sum
:math:`\sum_f k_p L_f / 2`.  On particles the facets join the nodal
positions :math:`X_c + A_c d` (the transformation method, :mod:`.base`):
straight between the nodes, where the meshfree field itself is not.  See
docs/design.md for the design.
"""
import logging

import numba
import numpy as np

from .base import ContactMethod, own_facets, penalty_factor
from .tools import checked_gap

logger = logging.getLogger(__name__)

__all__ = ["SegmentContact", "FACET_POINTS"]

#: Gauss points per contact facet of ``method="segment"`` (default).
FACET_POINTS = 4


class SegmentContact(ContactMethod):
    """Facet-integrated penalty contact (module doc).  ``facet_nodes`` (2, nf)
    index ``nodes``; ``facet_functions`` (2, nq) and ``facet_weights`` (nq,)
    are the linear functions and weights at the Gauss points on [0, 1];
    ``facet_size`` (nf,) is :math:`h_f`, ``facet_penalty`` (nf,) :math:`k_p`,
    ``facet_tractions`` (nf, nq, dim) the friction tractions; ``k`` the
    nodes' row sums."""

    method = "segment"

    def _check_options(self, view, penalty, facet_points):
        pass

    def _setup(self, view, penalty, facet_points):
        self._init_facets(view, facet_points)
        beta = penalty_factor(penalty)
        # per unit area, per facet; the nodes' row sums
        self.facet_penalty = beta * view.wave_modulus / self.facet_size
        return beta, self.springs(np.zeros((view.nnodes, view.dim)))

    def _init_facets(self, view, npts):
        """The contact facets (2D: boundary edges with both ends in the node
        set), their Gauss points and weights."""
        mesh = view.mesh
        if mesh.dim() != 2:
            raise ValueError(f"add_contact: method='segment' is built for 2D meshes (line "
                             f"facets), got a {mesh.dim()}D mesh; use method='penalty' or "
                             "'constraint'.")
        npts = FACET_POINTS if npts is None else npts
        if isinstance(npts, bool) or not (isinstance(npts, (int, np.integer))
                                          and 1 <= npts <= 16):
            raise ValueError(f"facet_points={npts!r} must be an integer in [1, 16] "
                             f"(Gauss points per facet; default {FACET_POINTS}).")
        bf, _, own = own_facets(mesh, self.nodes)
        bf = bf[own]
        facet_vertices = mesh.facets[:, bf]
        _warn_order(view, mesh, bf)
        covered = np.zeros(mesh.nvertices, dtype=bool)
        covered[facet_vertices.ravel()] = True
        if not covered[self.nodes].all():
            lone = self.nodes[~covered[self.nodes]][0]
            raise ValueError(f"add_contact: node {lone} is on no boundary facet whose "
                             "nodes are all in the contact; method='segment' integrates "
                             "over such facets: add the facet's other node, or use "
                             "method='penalty' (nodal springs).")
        local = np.searchsorted(self.nodes, facet_vertices)  # (2, nf) into self.nodes
        xi, w = np.polynomial.legendre.leggauss(int(npts))
        xi, w = 0.5 * (xi + 1.0), 0.5 * w  # on [0, 1]
        self.facet_nodes = local
        self.facet_functions = np.stack([1.0 - xi, xi])  # (2, nq)
        self.facet_weights = w  # (nq,): on [0, 1], times each facet's current length
        self.facet_size = 0.5 * (self.h[local[0]] + self.h[local[1]])  # (nf,)
        self.facet_tractions = np.zeros((facet_vertices.shape[1], len(xi), view.dim))
        self._points_prev = None  # the Gauss points' positions at the last step

    def springs(self, d):
        """Each node's row sum of the facet stiffness at coefficients d."""
        k = np.zeros(len(self.nodes))
        _facet_row_sums(self._positions(d), self.facet_nodes, self.facet_penalty, k)
        return k

    def needs_reestimate(self, tol=0.05):
        """Whether a node's spring has grown by more than ``tol`` since the
        last :meth:`estimated` (the springs follow the facets' current
        lengths)."""
        return _grown(self.k, self.k_estimated, 1.0 + tol)

    def _points(self, x):
        return _facet_points(x, self.facet_nodes, self.facet_functions)

    def _force(self, x, t, dt):
        r"""The penalty pressure :math:`p = k_p \max(-g, 0)` and the friction
        traction (stick/slip per Gauss point) integrated over each contact
        facet, as nodal forces (nodes, dim) at node positions x, the tool at
        t; updates the tractions (once per step)."""
        xq = self._points(x)
        g, n = checked_gap(self.tool, xq)
        if self._points_prev is None:  # no slip before the first call
            self._points_prev = xq.copy()
            self.tool_prev = self.tool.offset.copy()
        dtool = self.tool.offset - self.tool_prev
        fc = np.zeros_like(x)
        touched = np.zeros(len(x), dtype=np.bool_)
        k = np.zeros(len(x))
        pq = _segment_forces(x, xq, g, n, self._points_prev, dtool, self.facet_penalty,
                             self.facet_weights, self.facet_size, self.facet_nodes,
                             self.facet_functions, self.mu, self.facet_tractions, fc,
                             touched, k)
        self.k = k
        self._points_prev = xq
        self.tool_prev = self.tool.offset.copy()
        self.force_on_tool = -fc.sum(axis=0)
        # the gauge: the Gauss points' penetration over their facet's size and
        # the nodes', the nodes of facets that carry pressure
        gn, _ = self.tool.gap(x)
        self.touching = int(np.count_nonzero(touched))
        self.penetration = max(float(pq), _worst_over(gn, self.h))
        self.max_penetration = max(self.max_penetration, self.penetration)
        return fc


def _warn_order(view, mesh, bf):
    """Warn where a meshfree zone of order != 1 is on the facets bf: the
    facets' linear interpolation is the body's surface only for order 1."""
    for b in view.bases:
        if hasattr(b, "particles") and b.order != 1 and \
                np.isin(mesh.f2t[0, bf], b.tind).any():
            logger.warning(
                "add_contact: method='segment' interpolates the nodal values linearly "
                "along the facets, but the meshfree zone on them has order %d, whose "
                "functions need not vanish on its boundary (they do for order 1): the "
                "contact sees the FE interpolation, not the body's surface there.",
                b.order)


@numba.njit(cache=True)
def _grown(k, k_estimated, factor):
    """Whether some ``k[i] > factor * k_estimated[i]``."""
    for i in range(len(k)):
        if k[i] > factor * k_estimated[i]:
            return True
    return False


@numba.njit(cache=True)
def _worst_over(g, h):
    """The largest ``max(-g, 0) / h``."""
    worst = 0.0
    for i in range(len(g)):
        worst = max(worst, max(-g[i], 0.0) / h[i])
    return worst


@numba.njit(cache=True)
def _facet_points(x, fl, N):
    """The Gauss points (nf * nq, dim) of the facets fl (2, nf) on the node
    positions x (nn, dim): x_q = N_0(xi_q) x_a + N_1(xi_q) x_b."""
    nf, nq, dim = fl.shape[1], N.shape[1], x.shape[1]
    xq = np.empty((nf * nq, dim))
    for f in range(nf):
        a, b = fl[0, f], fl[1, f]
        for q in range(nq):
            for d in range(dim):
                xq[f * nq + q, d] = N[0, q] * x[a, d] + N[1, q] * x[b, d]
    return xq


@numba.njit(cache=True)
def _facet_row_sums(x, fl, kp, k):
    r"""Each node's row sum of the facet contact stiffness into k (nn,):
    :math:`\sum_f k_p L_f / 2` with the facets' current lengths."""
    for f in range(fl.shape[1]):
        a, b = fl[0, f], fl[1, f]
        L = 0.0
        for d in range(x.shape[1]):
            L += (x[b, d] - x[a, d]) ** 2
        half = 0.5 * kp[f] * np.sqrt(L)
        k[a] += half
        k[b] += half


@numba.njit(cache=True)
def _segment_forces(x, xq, g, n, xq_prev, dtool, kp, w, hf, fl, N, mu, tt, fc, touched, k):
    """The facet-integrated contact forces of ``method="segment"`` into fc
    (nn, dim): per Gauss point the penalty pressure p = k_p max(-g, 0) along
    n and the friction traction tt (nf, nq, dim; updated in place: trial
    tt - k_p du_t on the tangent plane, capped at mu p), times w_q L_f
    N_a(xi_q) (L_f the facet's current length) to each of the facet's nodes;
    the nodes' row sums into k (nn,); marks the nodes of facets that carry
    pressure in touched and returns the largest penetration over h_f."""
    nf, nq, dim = fl.shape[1], w.shape[0], x.shape[1]
    _facet_row_sums(x, fl, kp, k)
    worst = 0.0
    tr = np.empty(dim)
    for f in range(nf):
        L = 0.0
        for d in range(dim):
            L += (x[fl[1, f], d] - x[fl[0, f], d]) ** 2
        L = np.sqrt(L)
        active = False
        for q in range(nq):
            i = f * nq + q
            pen = -g[i]
            if pen > 0:
                active = True
                worst = max(worst, pen / hf[f])
                p = kp[f] * pen
                for d in range(dim):
                    tr[d] = p * n[i, d]
                if mu > 0:
                    tn = 0.0
                    for d in range(dim):
                        tt[f, q, d] -= kp[f] * ((xq[i, d] - xq_prev[i, d]) - dtool[d])
                        tn += tt[f, q, d] * n[i, d]
                    mag2 = 0.0
                    for d in range(dim):
                        tt[f, q, d] -= tn * n[i, d]
                        mag2 += tt[f, q, d] ** 2
                    lim = mu * p
                    if mag2 > lim * lim:
                        scale = lim / np.sqrt(mag2)
                        for d in range(dim):
                            tt[f, q, d] *= scale
                    for d in range(dim):
                        tr[d] += tt[f, q, d]
                for j in range(2):
                    wj = w[q] * L * N[j, q]
                    for d in range(dim):
                        fc[fl[j, f], d] += wj * tr[d]
            else:
                for d in range(dim):
                    tt[f, q, d] = 0.0
        if active:
            touched[fl[0, f]] = True
            touched[fl[1, f]] = True
    return worst
