r"""What every contact method shares: the read-only :class:`ContactView` of the
model, the :class:`ContactMethod` interface and its validation, the nodes'
sizes and contact areas, the penetration gauge, the Coulomb return map and the
transformation method for particles.

A contact node may be a particle of a meshfree zone (its coefficient is not a
nodal value): a method sees the nodal positions :math:`X_c + \hat u_c`,
:math:`\hat u_c = A_c d` with :math:`A_c` the rows of eq. (13) at the contact
nodes, and its nodal forces :math:`f_c` act on the coefficients as
:math:`A_c^T f_c` (:meth:`ContactMethod.nodal`, :meth:`ContactMethod.spread`).
Their work on the coefficients' increments is :math:`f_c \cdot \Delta\hat u_c`,
so the energy account books it as it stands.  Where every contact node is
FE-type the rows are identity rows and neither is formed (the plain gather
and scatter, as before)."""
import functools
import time as _time
import warnings
from dataclasses import dataclass

import numba
import numpy as np
from scipy.sparse import csr_matrix

__all__ = ["ContactView", "ContactMethod", "node_size_and_area", "own_facets",
           "penalty_factor", "stick_slip", "timed"]


def _read_only(a, dtype):
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class ContactView:
    """What a contact method may read of the model (reference configuration).

    ``is_particle``, ``active`` (nnodes,) bool and ``cell_volume``
    (nelements,) float (each cell's volume, the sum of its integration
    weights over the model's point tables) are read-only copies;
    ``wave_modulus`` is the largest :math:`\\lambda + 2\\mu` of the model's
    materials; ``bases`` the model's bases; ``nodal_matrix`` the scalar
    :math:`A` of eq. (13), (nnodes, nnodes) sparse (``None``: the identity,
    no particles), whose rows at particle contact nodes the methods read."""

    mesh: object
    dim: int
    nnodes: int
    is_particle: np.ndarray
    active: np.ndarray
    mass_kind: str
    wave_modulus: float
    bases: tuple
    cell_volume: np.ndarray
    nodal_matrix: object = None

    @classmethod
    def of(cls, model):
        """The view of an explicit ``Model`` (its public attributes)."""
        mesh = model.mesh
        vol = np.zeros(mesh.nelements)
        for tb in model.tables:
            vol += np.bincount(tb.cell, weights=tb.dx, minlength=mesh.nelements)
        vol.flags.writeable = False
        return cls(mesh=mesh, dim=model.dim, nnodes=model.nnodes,
                   is_particle=_read_only(model.particle_mask, bool),
                   active=_read_only(model.active, bool), mass_kind=model.mass_kind,
                   wave_modulus=max(m.wave_modulus(model.dim) for m in model.materials),
                   bases=tuple(model.bases), cell_volume=vol, nodal_matrix=model.A)


def stick_slip(ft, n, lim):
    """The Coulomb return map, in place: the trial tangential forces ft
    (npts, dim) onto the tangent planes of the unit normals n (npts, dim),
    then those longer than lim (npts,) scaled back to it (slip); returns ft."""
    ft -= np.sum(ft * n, axis=1)[:, None] * n
    mag = np.linalg.norm(ft, axis=1)
    slip = mag > lim
    ft[slip] *= (lim[slip] / mag[slip])[:, None]
    return ft


def own_facets(mesh, nodes):
    """The mesh's boundary facets, the node set as a mask over the vertices,
    and which of those facets have every vertex in the set."""
    bf = mesh.boundary_facets()
    inset = np.zeros(mesh.nvertices, dtype=bool)
    inset[nodes] = True
    return bf, inset, inset[mesh.facets[:, bf]].all(axis=0)


def _facet_measures(pts):
    """Lengths (2D) or areas (3D, the fan from vertex 0) of facets with
    vertex coordinates pts (dim, nfv, nbf)."""
    if pts.shape[0] == 2:
        return np.linalg.norm(pts[:, 1] - pts[:, 0], axis=0)
    meas = np.zeros(pts.shape[2])
    for k in range(1, pts.shape[1] - 1):
        meas += 0.5 * np.linalg.norm(np.cross(pts[:, k] - pts[:, 0],
                                              pts[:, k + 1] - pts[:, 0], axis=0), axis=0)
    return meas


def node_size_and_area(view, nodes):
    """Element size h_I (mean of sqrt[d](|element|) over the node's elements)
    and contact area A_I (half of each boundary facet at the node; in 2D a
    length per unit thickness) of the contact nodes (sorted, unique)."""
    mesh = view.mesh
    dim = mesh.dim()
    size = np.abs(view.cell_volume) ** (1.0 / dim)
    hs = np.zeros(mesh.nvertices)
    cnt = np.zeros(mesh.nvertices)
    for k in range(mesh.t.shape[0]):
        np.add.at(hs, mesh.t[k], size)
        np.add.at(cnt, mesh.t[k], 1.0)
    h = hs[nodes] / np.maximum(cnt[nodes], 1)
    area = np.zeros(mesh.nvertices)
    if dim == 1:
        area[:] = 1.0
    else:
        # the contact facets: boundary facets with every vertex in the node set
        # (all boundary facets at nodes that have none, e.g. a single node)
        bf, inset, own = own_facets(mesh, nodes)
        covered = np.zeros(mesh.nvertices, dtype=bool)
        covered[mesh.facets[:, bf[own]].ravel()] = True
        lone = inset & ~covered
        bf = bf[own | lone[mesh.facets[:, bf]].any(axis=0)]
        facet_vertices = mesh.facets[:, bf]
        meas = _facet_measures(mesh.p[:, facet_vertices])
        for k in range(facet_vertices.shape[0]):
            np.add.at(area, facet_vertices[k], meas / facet_vertices.shape[0])
        if not np.all(area[nodes] > 0) or not np.isin(nodes, mesh.boundary_nodes()).all():
            area[~np.isin(np.arange(mesh.nvertices), mesh.boundary_nodes())] = 0.0
    a = area[nodes]
    if not np.all(a > 0):
        bad = nodes[~(a > 0)][0]
        raise ValueError(f"add_contact: node {bad} is not on the boundary of the mesh; "
                         "contact nodes must lie on the boundary.")
    return h, a


def penalty_factor(penalty):
    """The penalty factor beta (default 0.1), checked."""
    beta = 0.1 if penalty is None else float(penalty)
    if not (np.isfinite(beta) and beta > 0):
        raise ValueError(f"penalty={penalty!r} must be positive (the factor beta "
                         "of beta (lambda + 2 mu) A / h per node, or of beta "
                         "(lambda + 2 mu) / h per unit area with 'segment').")
    return beta


def _check_nodes(view, tool, nodes, mu, friction):
    if tool.dim != view.dim:
        raise ValueError(f"add_contact: {type(tool).__name__} is a {tool.dim}D tool, "
                         f"the model is {view.dim}D.")
    if not (np.isfinite(mu) and mu >= 0):
        raise ValueError(f"friction={friction!r} must be >= 0 (Coulomb coefficient).")
    if len(nodes) == 0:
        raise ValueError("add_contact: no nodes given.")
    if nodes.min() < 0 or nodes.max() >= view.nnodes:
        raise ValueError(f"add_contact: node indices must lie in [0, {view.nnodes}).")
    if not view.active[nodes].all():
        raise ValueError("add_contact: some nodes belong to no basis of the model.")


def nodal_rows(view, nodes):
    """The rows of the view's :math:`A` at ``nodes`` over the columns they
    touch, ``(rows (len(nodes), ncols) csr, columns)``; ``(None, None)`` when
    no node is a particle (identity rows)."""
    if not view.is_particle[nodes].any():
        return None, None
    if view.nodal_matrix is None:
        raise ValueError("add_contact: the contact nodes include particles, but the "
                         "ContactView has no nodal_matrix (use ContactView.of(model)).")
    rows = csr_matrix(view.nodal_matrix)[nodes]
    columns = np.unique(rows.indices)
    return rows[:, columns].tocsr(), columns


@numba.njit(cache=True)
def _rows_times(ptr, ind, val, d, columns):
    """``A_c @ d[columns]`` of the csr rows (ptr, ind, val): each row's sum in
    the order of its entries, as scipy's ``csr @ dense`` takes it."""
    dim = d.shape[1]
    out = np.zeros((len(ptr) - 1, dim))
    for i in range(len(ptr) - 1):
        for p in range(ptr[i], ptr[i + 1]):
            a, j = val[p], columns[ind[p]]
            for c in range(dim):
                out[i, c] += a * d[j, c]
    return out


@numba.njit(cache=True)
def _spread_rows(ptr, ind, val, fc, columns, f):
    """``f[columns] += A_c^T @ fc`` with ``(ptr, ind, val)`` the csr of
    :math:`A_c^T` (rows per column); each row's sum first, as scipy takes it."""
    dim = fc.shape[1]
    row = np.empty(dim)
    for i in range(len(ptr) - 1):
        row[:] = 0.0
        for p in range(ptr[i], ptr[i + 1]):
            a, j = val[p], ind[p]
            for c in range(dim):
                row[c] += a * fc[j, c]
        for c in range(dim):
            f[columns[i], c] += row[c]


def timed(method):
    """Add the wall time of a method's calls to ``self.seconds``."""
    @functools.wraps(method)
    def wrapper(self, *args):
        t0 = _time.perf_counter()
        out = method(self, *args)
        self.seconds += _time.perf_counter() - t0
        return out
    return wrapper


class ContactMethod:
    """Contact of one rigid ``tool`` with the mesh ``nodes`` (the package
    doc), Coulomb coefficient ``friction``.

    Per call it gets plain arrays: d (nnodes, dim) the coefficients (at
    FE-type nodes the nodal displacements), f (nnodes, dim) the forces on
    coefficients it adds to.  A method implements :meth:`_force` on the
    contact nodes' positions; the public :meth:`force` gathers them through
    :meth:`nodal` and spreads the nodal forces through :meth:`spread`.
    ``nodal_rows`` (len(nodes), len(nodal_columns)) csr are the rows
    :math:`A_c` of eq. (13) at the nodes over the columns ``nodal_columns``
    they touch, ``None`` (both) when every node is FE-type.  Recorded, per step:
    ``force_on_tool`` (dim,), ``penetration`` (largest over h),
    ``touching`` (nodes in contact), ``max_penetration`` (over the run),
    ``seconds`` (wall time spent).  ``k`` (len(nodes),) are its springs
    (the stable step's bound of its stiffness), taken in the reference
    configuration (:meth:`estimated` takes them at other displacements);
    ``h``, ``area`` (len(nodes),) the nodes' sizes and contact areas."""

    method = None
    kinematic = False  # True: the run calls correct() after all other forces

    def __init__(self, view, tool, nodes, friction, penalty, name, facet_points=None):
        self.tool, self.name, self.mesh = tool, name, view.mesh
        self._check_options(view, penalty, facet_points)
        self.nodes = np.unique(np.asarray(nodes, dtype=np.int64).ravel())
        self.mu = float(friction)
        _check_nodes(view, tool, self.nodes, self.mu, friction)
        self._reference = np.ascontiguousarray(self.mesh.p[:, self.nodes].T)  # (nodes, dim)
        self.nodal_rows, self.nodal_columns = nodal_rows(view, self.nodes)
        if self.nodal_rows is not None:
            self._check_particles(view)
        self.h, self.area = node_size_and_area(view, self.nodes)
        self.beta, self.k = self._setup(view, penalty, facet_points)
        self.k_estimated = self.k.copy()  # the springs the last stable-step estimate saw
        self.tool_prev = tool.offset.copy()
        self.force_on_tool = np.zeros(view.dim)
        self.max_penetration = 0.0  # over h
        self.penetration = 0.0  # over h, the largest at the last step
        self.touching = 0  # nodes in contact at the last step
        self.seconds = 0.0  # wall time spent in force (and correct)
        self._x_last = None  # the nodes' positions at the last force()

    def _check_options(self, view, penalty, facet_points):
        """Refuse the options this method has no use for (before all else)."""
        if facet_points is not None:
            raise ValueError(f"add_contact: facet_points is for method='segment', not "
                             f"{self.method!r}.")

    def _check_particles(self, view):
        """Refuse particle nodes where the method cannot take them: a subclass
        with its own :meth:`force` adds to ``f[nodes]`` directly."""
        if type(self).force is not ContactMethod.force:
            bad = self.nodes[view.is_particle[self.nodes]][0]
            raise ValueError(
                f"add_contact: node {bad} is a particle of a meshfree zone (its "
                f"coefficient is not a nodal value) and {type(self).__name__} overrides "
                "force(); implement _force(x, t, dt) instead, which force() feeds with "
                "the nodal positions, or give FE-type nodes only.")

    def _setup(self, view, penalty, facet_points):
        """The method's own set-up; returns beta and the springs k."""
        raise NotImplementedError

    @property
    def nodal_rows(self):
        """The rows :math:`A_c` at the nodes (csr) or ``None`` (class doc)."""
        return self._rows

    @nodal_rows.setter
    def nodal_rows(self, rows):
        self._rows = rows
        self._rows_t = None if rows is None else rows.T.tocsr()  # for spread

    def nodal(self, d):
        r"""Nodal values :math:`\hat u_c = A_c d` (nodes, dim) at the contact
        nodes of coefficients d (nnodes, dim): ``d[nodes]`` where all are FE-type."""
        rows = self.nodal_rows
        if rows is None:
            return d[self.nodes]
        return _rows_times(rows.indptr, rows.indices, rows.data, np.asarray(d, np.float64),
                           self.nodal_columns)

    def spread(self, fc, f):
        r"""Add nodal forces fc (nodes, dim) at the contact nodes to the forces
        on coefficients f (nnodes, dim): :math:`f \mathrel{+}= A_c^T f_c`."""
        if self.nodal_rows is None:
            f[self.nodes] += fc
        else:
            rt = self._rows_t
            _spread_rows(rt.indptr, rt.indices, rt.data, np.asarray(fc, np.float64),
                         self.nodal_columns, f)

    def _positions(self, d):
        """The nodes' current positions (nodes, dim) for coefficients d."""
        return self._reference + self.nodal(d)

    @timed
    def force(self, d, t, dt, f):
        """Contact forces at time t for coefficients d into f (nnodes, dim):
        moves the tool to t, gives the nodes' positions at their nodal values
        to :meth:`_force` and spreads its forces; updates the friction state
        (once per step)."""
        self.tool.advance(t)
        x = self._positions(d)
        self._x_last = x
        fc = self._force(x, t, dt)
        if fc is not None:
            self.spread(fc, f)

    def _force(self, x, t, dt):
        """The method's nodal forces (nodes, dim; ``None``: none) at node
        positions x (nodes, dim), the tool at t; sets ``force_on_tool`` and
        the gauges."""
        raise NotImplementedError

    def correct(self, d, t, v_half, a, dt_mid, dt, f, inv_mass):
        """Kinematic correction of the step (kinematic methods only)."""

    def springs(self, d):
        """The springs (nodes,) at coefficients d (pure)."""
        return self.k

    def stiffness_times(self, d, v):
        r"""The springs k at d times v (nnodes, dim), isotropic, through the
        nodal rows: :math:`A_c^T (k \odot A_c v)`, an upper bound of the
        contact stiffness, for the stable step (pure)."""
        if not isinstance(d, np.ndarray):  # deprecated form (model, v)
            _deprecated("stiffness_times(model, v)", "stiffness_times(d, v) and estimated(d)")
            out = self.stiffness_times(d.d, v)
            self.estimated(d.d)
            return out
        out = np.zeros_like(v)
        if self.nodal_rows is None:
            out[self.nodes] = self.springs(d)[:, None] * v[self.nodes]
        else:
            self.spread(self.springs(d)[:, None] * self.nodal(v), out)
        return out

    def estimated(self, d):
        """Record the springs a stable-step estimate at displacements d saw."""
        self.k = self.springs(d)
        self.k_estimated = self.k.copy()

    def needs_reestimate(self, tol=0.05):
        """Whether a spring has grown by more than ``tol`` since the last
        :meth:`estimated` (checked once per step); fixed springs: never."""
        return False

    def stiffened(self, tol=0.05):
        """Alias of :meth:`needs_reestimate`."""
        return self.needs_reestimate(tol)

    def contact_points(self, d=None):
        r"""Current positions (npts, dim) of the points at which the contact
        acts for the nodal displacements d (nnodes, dim): nodal values
        :math:`\hat u`, as the output frames hold them (``model.nodal(d)``
        of coefficients; the same at FE-type nodes); default those of the
        last :meth:`force` call, the reference before the first."""
        if d is not None:
            d = np.asarray(d, dtype=np.float64)
            x = self._reference + d[self.nodes]
        elif self._x_last is None:
            x = self._reference.copy()
        else:
            x = self._x_last.copy()
        return self._points(x)

    def _points(self, x):
        """The contact's points (npts, dim) for node positions x (nodes, dim)."""
        return x

    def _gauge(self, pen, on):
        """The penetration (over h) and the nodes in contact at this step, and
        the largest penetration so far."""
        self.touching = int(on.sum())
        self.penetration = float((pen / self.h).max()) if self.touching else 0.0
        self.max_penetration = max(self.max_penetration, self.penetration)

    def _nodal_gap(self, x):
        """The gap, normals, penetration and contact mask of the nodes at
        positions x, gauged."""
        g, n = self.tool.gap(x)
        pen = np.maximum(-g, 0.0)
        on = pen > 0
        self._gauge(pen, on)
        return n, pen, on

    # deprecated call forms of the old Contact class (model as first argument),
    # kept for one release

    def add_force(self, model, t, dt, f):
        """Deprecated: ``force(model.d, t, dt, f)``."""
        _deprecated("add_force(model, t, dt, f)", "force(model.d, t, dt, f)")
        self.force(model.d, t, dt, f)

    def add_constraint(self, model, t, vh, a, hh, dt, f, inv_m):
        """Deprecated: ``correct(model.d, t, vh, a, hh, dt, f, inv_m)``."""
        _deprecated("add_constraint(model, ...)", "correct(model.d, ...)")
        self.correct(model.d, t, vh, a, hh, dt, f, inv_m)


def _deprecated(old, new):
    warnings.warn(f"{old} is deprecated; use {new}.", DeprecationWarning, stacklevel=3)
