r"""Rigid tools and node-to-surface penalty contact with Coulomb friction.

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
import time as _time

import numpy as np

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


METHODS = ("penalty", "constraint")


class Contact:
    """Contact of one tool with a set of FE-type nodes (see module doc):
    penalty springs or, ``method="constraint"``, kinematic."""

    def __init__(self, model, tool, nodes, friction, penalty, name, method="penalty"):
        self.model, self.tool, self.name = model, tool, name
        if method not in METHODS:
            raise ValueError(f"add_contact: method={method!r}; use 'penalty' (springs) or "
                             "'constraint' (kinematic: the nodes are put on the tool).")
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
        if method == "penalty":
            self.beta = 0.1 if penalty is None else float(penalty)
            if not (np.isfinite(self.beta) and self.beta > 0):
                raise ValueError(f"penalty={penalty!r} must be positive (the factor beta "
                                 "of beta (lambda + 2 mu) A / h).")
            mod = max(m.lam + 2 * m.mu for m in model.materials)
            self.k = self.beta * mod * self.area / self.h
        else:  # kinematic: no springs
            self.beta = None
            self.k = np.zeros(len(self.nodes))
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
        g, n = self.tool.gap(x)
        pen = np.maximum(-g, 0.0)
        on = pen > 0
        self._gauge(pen, on)
        if self.method == "constraint":  # the force comes in add_constraint
            self.force_on_tool = np.zeros(len(self.tool.offset))
            self.seconds += _time.perf_counter() - t0
            return
        fn = (self.k * pen)[:, None] * n
        if self.x_prev is None:
            self.x_prev = x.copy()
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
        the contact stiffness, for the stable step)."""
        out = np.zeros_like(v)
        out[self.nodes] = self.k[:, None] * v[self.nodes]
        return out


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
        bf = mesh.boundary_facets()
        # the contact facets: boundary facets with every vertex in the node set
        # (all boundary facets at nodes that have none, e.g. a single node)
        inset = np.zeros(mesh.nvertices, dtype=bool)
        inset[nodes] = True
        own = inset[mesh.facets[:, bf]].all(axis=0)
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
