r"""Rigid tools and penalty (node-to-surface or facet-integrated) or kinematic
contact with Coulomb friction.

A tool is a rigid surface that translates with a prescribed velocity
``velocity(t)`` (a vector; :func:`~skfem_meshfree.explicit.smooth_ramp` times
a speed is the usual choice).  Its :meth:`gap` gives, for current node
positions, the signed distance :math:`g` (negative: penetration) and the unit
normal :math:`n` pointing out of the tool.

Contact acts on FE-type nodes only, whose coefficients are true nodal values:
with ``boundary="fe"`` every meshfree-zone boundary node is one (the paper
extends its interface constraint to contact for exactly this).  Per node in
contact, each step:

- normal force :math:`f_n = k\,\max(-g, 0)\, n`, with the penalty
  :math:`k_I = \beta (\lambda + 2\mu) A_I / h_I` (:math:`A_I` the node's share
  of the contact facets, :math:`h_I` the size of its elements, default
  :math:`\beta = 0.1`: penetration stays about p/(β(λ+2μ)) h, below 1% of h
  for metal-forming pressures; at impact pressures raise β or use
  ``method="constraint"``: the Taylor bar's p ≈ 9 GPa gives about 0.5 h at
  β = 0.1 and still 1.5% of h at β = 10, so its example uses the constraint);
- tangential force by a regularized stick law with a return map for slip:
  trial :math:`f_t^{tr} = f_t - k\,\Delta u_t` (:math:`\Delta u_t` the
  tangential motion of the node relative to the tool over the step), then
  :math:`f_t = f_t^{tr}` if :math:`|f_t^{tr}| \le \mu |f_n|` (stick), else
  :math:`\mu |f_n|\, f_t^{tr} / |f_t^{tr}|` (slip).

The forces enter the balance as the contact work (normal penalty energy and
friction dissipation, and the tool's work); the stable step counts the
penalty springs.

``method="segment"`` (2D) evaluates the same penalty pressure and friction
traction at Gauss points of the contact facets (the boundary edges with both
nodes in the contact) instead of at the nodes: with :math:`k_p =
\beta(\lambda + 2\mu)/h_f` per unit area (:math:`h_f` the mean size of the
facet's nodes),

.. math::  f_a = \sum_f \sum_q w_q L_f\, N_a(\xi_q)\,
           \bigl(k_p \max(-g_q, 0)\, n_q + t_q\bigr),

:math:`L_f` the facet's current length, :math:`N_a` its linear functions,
:math:`t_q` the friction traction of the point (trial :math:`t_q - k_p \Delta
u_{t,q}`, capped at :math:`\mu p_q`).  The contact edge then moves through a
facet point by point instead of jumping from node to node, so a coarse mesh's
force does not step by a node's share each time its outermost node comes into
or out of contact, and a facet whose nodes lie outside a curved tool while its
middle cuts into it (a stretched facet under a punch) is pushed out.  The
penetration is gauged at the Gauss points (over :math:`h_f`) and at the nodes;
``Result.contact_nodes`` counts the nodes of the facets that carry pressure
(both ends of each, so usually one more than the nodes that penetrate);
the stable step counts each node's row sum :math:`\sum_f k_p L_f / 2`, an
upper bound of the consistent penalty and stick stiffness (the terms from
the facets' current lengths, of relative size penetration / :math:`L_f`,
are not counted), which grows as the facets stretch: a new estimate is due
once a node's has grown by 5% since the last.  The booked contact work is
the work of these forces (with current lengths they are not the gradient of
a penalty potential; the difference is of relative size penetration /
:math:`2 L_f`).  With ``boundary="fe"`` the meshfree functions vanish on a
zone's boundary (n = 1), so the facets' linear interpolation of the nodal
values is the body's surface there too (other orders are warned about).  A
limit: Gauss points never sit at a facet's ends, so a node at the end of the
contact set (a body corner) that meets a tool face at an angle is held only
once the tool reaches the first Gauss point: include the facets beyond the
expected contact, as the forging example does, or use nodal springs there.

``method="constraint"`` (lumped mass only) replaces the springs by the force
that puts each node exactly on the tool at the end of the step, the
kinematic contact of LS-DYNA's rigid walls (a forward-increment Lagrange
multiplier, Carpenter, Taylor and Katona 1991, which for a rigid tool and a
diagonal mass is one scalar per node): with the trial half-step velocity
:math:`\tilde v^{n+1/2}` (all other forces applied) the predicted gap is
:math:`\tilde g = g(x^n + \Delta t\, \tilde v^{n+1/2})` against the tool at
:math:`t^{n+1}`, and where :math:`\tilde g < 0`

.. math::  f_n = \frac{m_I\,(-\tilde g)}{\Delta t_{1/2}\, \Delta t\, |n_f|^2}\, n,

(:math:`n_f` the normal's free components, :math:`\Delta t_{1/2}` the
velocity update's step), friction by the force that stops the tangential
slip over the step, capped at :math:`\mu |f_n|`.  No penetration beyond the
curvature of the tool over one step, no spring in the stable step; the
kinetic energy the wall takes from the nodes it stops is contact work, as
with the springs.  A node in two kinematic contacts at once (a corner
between two tools) is corrected by each in turn, in the order they were
added; the later one can push it back into the earlier one's tool.
"""
import logging
import time as _time

import numba
import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["RigidPlane", "RigidCircle", "RigidSphere", "RigidCylinder", "RigidPolyline"]


def _vector(v, dim, name):
    v = np.asarray(v, dtype=np.float64).ravel()
    if v.shape != (dim,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite vector of length {dim}, got {v!r}.")
    return v


def _radius(radius):
    r = float(radius)
    if not (np.isfinite(r) and r > 0):
        raise ValueError(f"radius={radius!r} must be positive.")
    return r


def _radial_gap(r, radius):
    """Distance beyond ``radius`` and unit direction of the vectors r (npts, dim)."""
    dist = np.linalg.norm(r, axis=1)
    return dist - radius, r / np.where(dist > 0, dist, 1.0)[:, None]


class RigidTool:
    """Base class: a rigid surface translating with ``velocity(t)``."""

    dim = None

    def __init__(self, velocity=None):
        if velocity is not None and not callable(velocity):
            v = _vector(velocity, self.dim, "velocity")

            def velocity(t, v=v):  # a constant velocity
                return v
        self.velocity = velocity
        self._t = 0.0
        self.offset = np.zeros(self.dim)

    def advance(self, t):
        """Move the tool to time t (midpoint rule on its velocity)."""
        if self.velocity is not None and t > self._t:
            v = np.asarray(self.velocity(0.5 * (self._t + t)), dtype=np.float64)
            self.offset = self.offset + v * (t - self._t)
        self._t = max(self._t, t)

    def position(self, t=None):
        """Current position of the tool's reference point."""
        return self.reference + self.offset

    def gap(self, x):
        """Signed distance (npts,) and unit outward normals (npts, dim) of
        points x (npts, dim); negative distance is penetration."""
        raise NotImplementedError


class RigidPlane(RigidTool):
    """A rigid plane (a line in 2D) through ``point`` with unit ``normal``
    pointing toward the body."""

    def __init__(self, point, normal, velocity=None):
        point = np.asarray(point, dtype=np.float64).ravel()
        self.dim = len(point)
        self.reference = _vector(point, self.dim, "point")
        n = _vector(normal, self.dim, "normal")
        if not np.linalg.norm(n) > 0:
            raise ValueError("normal must be nonzero.")
        self.normal = n / np.linalg.norm(n)
        super().__init__(velocity)

    def gap(self, x):
        g = (x - self.position()) @ self.normal
        return g, np.broadcast_to(self.normal, x.shape)


class _Round(RigidTool):
    def __init__(self, center, radius, velocity=None, dim=None):
        center = np.asarray(center, dtype=np.float64).ravel()
        self.dim = len(center)
        if dim is not None and self.dim != dim:
            raise ValueError(f"{type(self).__name__} is a {dim}D tool: center needs "
                             f"{dim} coordinates, got {self.dim}.")
        self.reference = _vector(center, self.dim, "center")
        self.radius = _radius(radius)
        super().__init__(velocity)

    def gap(self, x):
        return _radial_gap(x - self.position(), self.radius)


class RigidCircle(_Round):
    """A rigid circle (2D: a cylinder's section), ``center``, ``radius``."""

    def __init__(self, center, radius, velocity=None):
        super().__init__(center, radius, velocity, dim=2)


class RigidSphere(_Round):
    """A rigid sphere (3D), ``center``, ``radius``."""

    def __init__(self, center, radius, velocity=None):
        super().__init__(center, radius, velocity, dim=3)


class RigidCylinder(RigidTool):
    """An infinite rigid cylinder (3D) of ``radius`` about the line through
    ``point`` along ``axis``."""

    def __init__(self, point, axis, radius, velocity=None):
        self.dim = 3
        self.reference = _vector(point, 3, "point")
        a = _vector(axis, 3, "axis")
        self.axis = a / np.linalg.norm(a)
        self.radius = _radius(radius)
        super().__init__(velocity)

    def gap(self, x):
        r = x - self.position()
        return _radial_gap(r - np.outer(r @ self.axis, self.axis), self.radius)


class RigidPolyline(RigidTool):
    """A rigid 2D tool bounded by a polyline, its corners rounded by ``fillet``.

    ``points`` (npts, 2) run with the tool on their *left* (counter-clockwise
    about the tool: a punch above the work piece is traced down its left
    flank, along its face from left to right, up its right flank).  The tool is the
    set of points within ``fillet`` of the polyline offset inward by
    ``fillet``: convex corners become arcs of radius ``fillet``.
    """

    def __init__(self, points, fillet=0.0, velocity=None):
        P = np.asarray(points, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 2 or len(P) < 2 or not np.all(np.isfinite(P)):
            raise ValueError("points must be a finite (npts >= 2, 2) array.")
        self.dim = 2
        self.fillet = float(fillet)
        if not (np.isfinite(self.fillet) and self.fillet >= 0):
            raise ValueError(f"fillet={fillet!r} must be >= 0.")
        seg = np.diff(P, axis=0)
        L = np.linalg.norm(seg, axis=1)
        if not np.all(L > 0):
            raise ValueError("points must not repeat.")
        t = seg / L[:, None]
        nout = np.c_[t[:, 1], -t[:, 0]]  # right normal: out of the tool
        # offset every segment into the tool by the fillet, corners by intersection
        Q = P.copy()
        Q[0] -= self.fillet * nout[0]
        Q[-1] -= self.fillet * nout[-1]
        for k in range(1, len(P) - 1):
            nb = nout[k - 1] + nout[k]
            c = 1.0 + nout[k - 1] @ nout[k]
            Q[k] = P[k] - self.fillet * nb / max(c, 1e-12)
        self.reference = np.zeros(2)
        self._Q, self._t, self._n = Q, t, nout
        super().__init__(velocity)

    def gap(self, x):
        Q = self._Q + self.offset
        a, b = Q[:-1], Q[1:]
        ab = b - a
        best = np.full(len(x), np.inf)
        sign = np.ones(len(x))
        normal = np.zeros_like(x)
        for k in range(len(ab)):
            s = np.clip(((x - a[k]) @ ab[k]) / (ab[k] @ ab[k]), 0.0, 1.0)
            r = x - (a[k] + s[:, None] * ab[k])
            d = np.linalg.norm(r, axis=1)
            closer = d < best
            best = np.where(closer, d, best)
            side = np.where(r @ self._n[k] >= 0, 1.0, -1.0)
            sign = np.where(closer, side, sign)
            nk = r / np.where(d > 0, d, 1.0)[:, None]
            nk = np.where((d > 0)[:, None], nk * side[:, None], self._n[k])
            normal = np.where(closer[:, None], nk, normal)
        return sign * best - self.fillet, normal


METHODS = ("penalty", "segment", "constraint")

#: Gauss points per contact facet of ``method="segment"`` (default).
FACET_POINTS = 4


class Contact:
    """Contact of one tool with a set of FE-type nodes (see module doc):
    penalty springs at the nodes, ``method="segment"`` the penalty pressure
    integrated over the contact facets, or ``method="constraint"`` kinematic."""

    def __init__(self, model, tool, nodes, friction, penalty, name, method="penalty",
                 facet_points=None):
        self.model, self.tool, self.name = model, tool, name
        if method not in METHODS:
            raise ValueError(f"add_contact: method={method!r}; use 'penalty' (springs at "
                             "the nodes), 'segment' (penalty pressure integrated over the "
                             "contact facets) or 'constraint' (kinematic: the nodes are put "
                             "on the tool).")
        if facet_points is not None and method != "segment":
            raise ValueError(f"add_contact: facet_points is for method='segment', not "
                             f"{method!r}.")
        self.method = method
        if method == "constraint":
            if penalty is not None:
                raise ValueError("add_contact: method='constraint' has no penalty; give "
                                 "penalty=None or method='penalty'.")
            if model.mass_kind != "lumped":
                raise ValueError("add_contact: method='constraint' needs the lumped mass "
                                 "(one scalar per node); use mass='lumped' or "
                                 "method='penalty'.")
        self.nodes = np.unique(np.asarray(nodes, dtype=np.int64).ravel())
        self.mu = float(friction)
        dim = model.dim
        if tool.dim != dim:
            raise ValueError(f"add_contact: {type(tool).__name__} is a {tool.dim}D tool, "
                             f"the model is {dim}D.")
        if not (np.isfinite(self.mu) and self.mu >= 0):
            raise ValueError(f"friction={friction!r} must be >= 0 (Coulomb coefficient).")
        if len(self.nodes) == 0:
            raise ValueError("add_contact: no nodes given.")
        if self.nodes.min() < 0 or self.nodes.max() >= model.nnodes:
            raise ValueError(f"add_contact: node indices must lie in [0, {model.nnodes}).")
        part = model._is_particle[self.nodes]
        if part.any():
            raise ValueError(
                f"add_contact: node {self.nodes[part][0]} is a particle of a meshfree zone "
                "(its coefficient is not a nodal value); contact acts on FE-type nodes "
                "only. With boundary='fe' every zone-boundary node is FE-type.")
        if not model.active[self.nodes].all():
            raise ValueError("add_contact: some nodes belong to no basis of the model.")
        self.h, self.area = _node_size_and_area(model, self.nodes)
        if method == "segment":
            self._init_segments(model, facet_points)
        if method in ("penalty", "segment"):
            self.beta = 0.1 if penalty is None else float(penalty)
            if not (np.isfinite(self.beta) and self.beta > 0):
                raise ValueError(f"penalty={penalty!r} must be positive (the factor beta "
                                 "of beta (lambda + 2 mu) A / h per node, or of beta "
                                 "(lambda + 2 mu) / h per unit area with 'segment').")
            mod = max(m.lam + 2 * m.mu for m in model.materials)
            if method == "segment":  # per unit area, per facet; the nodes' row sums
                self._kp = self.beta * mod / self._hf
                self.k = self._row_sums(model)
            else:
                self.k = self.beta * mod * self.area / self.h
        else:  # kinematic: no springs
            self.beta = None
            self.k = np.zeros(len(self.nodes))
        self._k_est = self.k.copy()  # the springs the last stable-step estimate saw
        self.ft = np.zeros((len(self.nodes), dim))  # tangential forces
        self.x_prev = None
        self.tool_prev = tool.offset.copy()
        self.force_on_tool = np.zeros(dim)
        self.max_penetration = 0.0  # over h
        self.penetration = 0.0  # over h, the largest at the last step
        self.touching = 0  # nodes in contact at the last step
        self.seconds = 0.0  # wall time spent in add_force

    def add_force(self, model, t, dt, f):
        """Contact forces at time t into f (nnodes, dim); updates the friction
        state (called once per step)."""
        t0 = _time.perf_counter()
        self.tool.advance(t)
        X = model.mesh.p[:, self.nodes].T
        x = X + model.d[self.nodes]
        if self.method == "segment":
            self._add_segment_force(x, f)
            self.seconds += _time.perf_counter() - t0
            return
        g, n = self.tool.gap(x)
        pen = np.maximum(-g, 0.0)
        on = pen > 0
        self._gauge(pen, on)
        if self.method == "constraint":  # the force comes in add_constraint
            self.force_on_tool = np.zeros(len(self.tool.offset))
            self.seconds += _time.perf_counter() - t0
            return
        fn = (self.k * pen)[:, None] * n
        if self.x_prev is None:  # no slip before the first call
            self.x_prev = x.copy()
            self.tool_prev = self.tool.offset.copy()
        du = (x - self.x_prev) - (self.tool.offset - self.tool_prev)
        self.x_prev = x.copy()
        self.tool_prev = self.tool.offset.copy()
        if self.mu > 0:
            ft = self.ft - (du * self.k[:, None])
            ft -= np.sum(ft * n, axis=1)[:, None] * n  # onto the current tangent plane
            lim = self.mu * self.k * pen
            mag = np.linalg.norm(ft, axis=1)
            slip = mag > lim
            ft[slip] *= (lim[slip] / mag[slip])[:, None]
            ft[~on] = 0.0
            self.ft = ft
        else:
            ft = 0.0
        fc = fn + ft
        f[self.nodes] += fc
        self.force_on_tool = -fc.sum(axis=0)
        self.seconds += _time.perf_counter() - t0

    def _init_segments(self, model, npts):
        """The contact facets of ``method="segment"`` (2D: boundary edges
        with both ends in the node set), their Gauss points and weights."""
        mesh = model.mesh
        if mesh.dim() != 2:
            raise ValueError(f"add_contact: method='segment' is built for 2D meshes (line "
                             f"facets), got a {mesh.dim()}D mesh; use method='penalty' or "
                             "'constraint'.")
        npts = FACET_POINTS if npts is None else npts
        if isinstance(npts, bool) or not (isinstance(npts, (int, np.integer))
                                          and 1 <= npts <= 16):
            raise ValueError(f"facet_points={npts!r} must be an integer in [1, 16] "
                             f"(Gauss points per facet; default {FACET_POINTS}).")
        bf, _, own = _own_facets(mesh, self.nodes)
        bf = bf[own]
        fv = mesh.facets[:, bf]
        for b in model.bases:  # the facets' linear interpolation is the surface for n = 1
            if hasattr(b, "particles") and b.order != 1 and \
                    np.isin(mesh.f2t[0, bf], b.tind).any():
                logger.warning(
                    "add_contact: method='segment' interpolates the nodal values linearly "
                    "along the facets, but the meshfree zone on them has order %d, whose "
                    "functions need not vanish on its boundary (they do for order 1): the "
                    "contact sees the FE interpolation, not the body's surface there.",
                    b.order)
        covered = np.zeros(mesh.nvertices, dtype=bool)
        covered[fv.ravel()] = True
        if not covered[self.nodes].all():
            lone = self.nodes[~covered[self.nodes]][0]
            raise ValueError(f"add_contact: node {lone} is on no boundary facet whose "
                             "nodes are all in the contact; method='segment' integrates "
                             "over such facets: add the facet's other node, or use "
                             "method='penalty' (nodal springs).")
        local = np.searchsorted(self.nodes, fv)  # (2, nf) into self.nodes
        xi, w = np.polynomial.legendre.leggauss(int(npts))
        xi, w = 0.5 * (xi + 1.0), 0.5 * w  # on [0, 1]
        self._fl = local
        self._N = np.stack([1.0 - xi, xi])  # (2, nq): the facet's linear functions
        self._w = w  # (nq,): the weights on [0, 1], times each facet's current length
        self._hf = 0.5 * (self.h[local[0]] + self.h[local[1]])  # (nf,)
        self._tt = np.zeros((fv.shape[1], len(xi), model.dim))  # tangential tractions
        self._xq_prev = None

    def _add_segment_force(self, x, f):
        r"""``method="segment"``: the penalty pressure :math:`p = k_p
        \max(-g, 0)`, :math:`k_p = \beta(\lambda + 2\mu)/h_f` per unit
        area, and the friction traction (the same stick/slip return map as
        the nodal springs', per Gauss point) integrated over each contact
        facet with the facet's linear functions: :math:`f_a = \sum_q w_q L_f
        N_a(\xi_q)\, t_q` (current length :math:`L_f`)."""
        fl, N = self._fl, self._N
        xq = _facet_points(x, fl, N)
        g, n = _checked_gap(self.tool, xq)
        if self._xq_prev is None:  # no slip before the first call
            self._xq_prev = xq.copy()
            self.tool_prev = self.tool.offset.copy()
        dtool = self.tool.offset - self.tool_prev
        fc = np.zeros_like(x)
        touched = np.zeros(len(x), dtype=np.bool_)
        k = np.zeros(len(x))
        pq = _segment_forces(x, xq, g, n, self._xq_prev, dtool, self._kp, self._w, self._hf,
                             fl, N, self.mu, self._tt, fc, touched, k)
        self.k = k
        self._xq_prev = xq
        self.tool_prev = self.tool.offset.copy()
        f[self.nodes] += fc
        self.force_on_tool = -fc.sum(axis=0)
        # the gauge: the Gauss points' penetration over their facet's size and
        # the nodes', the nodes of facets that carry pressure
        gn, _ = self.tool.gap(x)
        self.touching = int(touched.sum())
        self.penetration = float(max(pq, (np.maximum(-gn, 0.0) / self.h).max()))
        self.max_penetration = max(self.max_penetration, self.penetration)

    def contact_points(self, d=None):
        """Current positions (npts, dim) of the points at which the contact
        acts, for the nodal displacements d (nnodes, dim; default the
        model's): the nodes, or with ``method="segment"`` the Gauss points of
        the contact facets (facet by facet)."""
        d = self.model.d if d is None else np.asarray(d, dtype=np.float64)
        x = self.model.mesh.p[:, self.nodes].T + d[self.nodes]
        return _facet_points(x, self._fl, self._N) if self.method == "segment" else x

    def _gauge(self, pen, on):
        """The penetration (over h) and the nodes in contact at this step, and
        the largest penetration so far."""
        self.touching = int(on.sum())
        self.penetration = float((pen / self.h).max()) if self.touching else 0.0
        self.max_penetration = max(self.max_penetration, self.penetration)

    def add_constraint(self, model, t, vh, a, hh, dt, f, inv_m):
        """Kinematic contact (``method="constraint"``, module doc): the force
        that puts the nodes on the tool at t + dt, added to f (nnodes, dim)
        and, through the inverse lumped mass inv_m (nnodes, dim; zero on fixed
        DOFs), to the accelerations a; vh is the half-step velocity that a
        updates over hh."""
        t0 = _time.perf_counter()
        nodes = self.nodes
        X = model.mesh.p[:, nodes].T
        x = X + model.d[nodes]
        v_trial = vh[nodes] + hh * a[nodes]
        vt = self.tool.velocity(t + 0.5 * dt) if self.tool.velocity is not None else None
        vt = np.zeros(x.shape[1]) if vt is None else np.asarray(vt, dtype=np.float64)
        # the tool at t + dt: it translates, so shift the points back instead
        g, n = self.tool.gap(x + dt * v_trial - dt * vt)
        on = g < 0
        self.touching = int(on.sum())  # the nodes the correction holds on the tool
        fc = np.zeros_like(x)
        if on.any():
            im = inv_m[nodes[on]]  # (non, dim): 1/m on free DOFs, 0 on fixed
            no = n[on]
            nf2 = np.sum(no * no * im, axis=1)  # |n_f|^2 / m
            ok = nf2 > 0
            lam = np.where(ok, -g[on] / (hh * dt * np.where(ok, nf2, 1.0)), 0.0)
            fn = lam[:, None] * no
            if self.mu > 0:
                # the tangential slip over the step after the normal correction
                vrel = v_trial[on] + hh * fn * im - vt
                vtan = vrel - np.sum(vrel * no, axis=1)[:, None] * no
                with np.errstate(divide="ignore", invalid="ignore"):
                    ft = -np.where(im > 0, vtan / (hh * im), 0.0)
                ft -= np.sum(ft * no, axis=1)[:, None] * no
                mag = np.linalg.norm(ft, axis=1)
                lim = self.mu * lam
                slip = mag > lim
                ft[slip] *= (lim[slip] / mag[slip])[:, None]
                fn = fn + ft
            fc[on] = fn
            f[nodes] += fc
            a[nodes] += fc * inv_m[nodes]
        self.force_on_tool = self.force_on_tool - fc.sum(axis=0)
        self.seconds += _time.perf_counter() - t0

    def stiffness_times(self, model, v):
        """Penalty springs times v (nnodes, dim), isotropic (an upper bound of
        the contact stiffness, for the stable step; ``"segment"``: each node's
        row sum of the consistent facet stiffness, which bounds it since the
        facet functions are nonnegative and sum to one; recomputed at the
        model's current displacements)."""
        if self.method == "segment":
            self.k = self._row_sums(model)
        out = np.zeros_like(v)
        out[self.nodes] = self.k[:, None] * v[self.nodes]
        self._k_est = self.k.copy()
        return out

    def stiffened(self, tol=0.05):
        """Whether a node's spring has grown by more than ``tol`` since the
        last stable-step estimate (``"segment"``: the springs follow the
        facets' current lengths), so that a new estimate is due.  The other
        methods' springs are fixed: never (checked once per step)."""
        return self.method == "segment" and bool(np.any(self.k > (1.0 + tol) * self._k_est))

    def _row_sums(self, model):
        """``"segment"``: each node's row sum of the facet stiffness at the
        model's current displacements."""
        k = np.zeros(len(self.nodes))
        _facet_row_sums(model.mesh.p[:, self.nodes].T + model.d[self.nodes], self._fl,
                        self._kp, k)
        return k


def _checked_gap(tool, x):
    """The tool's gap and normals at x as float64 arrays of the right shape
    (what the numba kernels read without bounds checks)."""
    g, n = tool.gap(x)
    g = np.ascontiguousarray(g, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    if g.shape != (len(x),) or n.shape != x.shape:
        raise ValueError(f"{type(tool).__name__}.gap returned shapes {g.shape} and "
                         f"{n.shape} for {len(x)} points; it must return the signed "
                         f"distances ({len(x)},) and the unit normals {x.shape}.")
    return g, n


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


def _own_facets(mesh, nodes):
    """The mesh's boundary facets, the node set as a mask over the vertices,
    and which of those facets have every vertex in the set."""
    bf = mesh.boundary_facets()
    inset = np.zeros(mesh.nvertices, dtype=bool)
    inset[nodes] = True
    return bf, inset, inset[mesh.facets[:, bf]].all(axis=0)


def _node_size_and_area(model, nodes):
    """Element size h_I (mean of sqrt[d](|element|) over the node's elements)
    and contact area A_I (half of each boundary facet at the node; in 2D a
    length per unit thickness)."""
    mesh = model.mesh
    dim = mesh.dim()
    vol = np.zeros(mesh.nelements)
    for tb in model.tables:
        vol += np.bincount(tb.cell, weights=tb.dx, minlength=mesh.nelements)
    size = np.abs(vol) ** (1.0 / dim)
    hs = np.zeros(mesh.nvertices)
    cnt = np.zeros(mesh.nvertices)
    for k in range(mesh.t.shape[0]):
        np.add.at(hs, mesh.t[k], size)
        np.add.at(cnt, mesh.t[k], 1.0)
    h = hs[nodes] / np.maximum(cnt[nodes], 1)
    area = np.zeros(mesh.nvertices)
    fv = None
    if dim == 1:
        area[:] = 1.0
    else:
        # the contact facets: boundary facets with every vertex in the node set
        # (all boundary facets at nodes that have none, e.g. a single node)
        bf, inset, own = _own_facets(mesh, nodes)
        covered = np.zeros(mesh.nvertices, dtype=bool)
        covered[mesh.facets[:, bf[own]].ravel()] = True
        lone = inset & ~covered
        bf = bf[own | lone[mesh.facets[:, bf]].any(axis=0)]
        fv = mesh.facets[:, bf]
        pts = mesh.p[:, fv]  # (dim, nfv, nbf)
        if dim == 2:
            meas = np.linalg.norm(pts[:, 1] - pts[:, 0], axis=0)
        else:  # quadrilateral or triangular facets: area by the fan from vertex 0
            meas = np.zeros(len(bf))
            for k in range(1, fv.shape[0] - 1):
                meas += 0.5 * np.linalg.norm(np.cross(pts[:, k] - pts[:, 0],
                                                      pts[:, k + 1] - pts[:, 0], axis=0),
                                             axis=0)
        for k in range(fv.shape[0]):
            np.add.at(area, fv[k], meas / fv.shape[0])
        if not np.all(area[nodes] > 0) or not np.isin(nodes, mesh.boundary_nodes()).all():
            area[~np.isin(np.arange(mesh.nvertices), mesh.boundary_nodes())] = 0.0
    a = area[nodes]
    if not np.all(a > 0):
        bad = nodes[~(a > 0)][0]
        raise ValueError(f"add_contact: node {bad} is not on the boundary of the mesh; "
                         "contact nodes must lie on the boundary.")
    return h, a
