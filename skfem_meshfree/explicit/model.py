r"""Explicit dynamics of coupled FE / meshfree models (eq. 18-21).

Total Lagrangian with Lagrangian kernels: every shape function and smoothed
gradient is computed once, in the reference configuration, as the point
table of each basis (:mod:`skfem_meshfree.tables`).  A step never calls
``asm``: it is the fused gather / stress update / scatter of
:mod:`.force` over each zone's points (one material call per zone), then the
central difference update with the row-sum lumped mass of eq. (19) (or the
consistent mass, for verification).

Unknowns are the generalized coefficients d (eq. 13), stored node by node as
``(nnodes, dim)``; prescribed motion acts on FE-type DOFs only (with
``boundary="fe"`` every meshfree-zone boundary node is one), and nodal output
is :math:`\hat u = A d`.

Examples
--------
>>> import numpy as np, skfem
>>> from skfem_meshfree.explicit import Model, LinearElastic
>>> m = skfem.MeshQuad.init_tensor(np.linspace(0, 4, 9), np.linspace(0, 1, 3))
>>> fe = skfem.Basis(m, skfem.ElementVector(skfem.ElementQuad1()), intorder=3)
>>> model = Model([fe], material=LinearElastic(E=1.0, nu=0.0), density=1.0)
>>> model.fix(fe.get_dofs(lambda x: x[0] == 0.0).all(), displacement=0.0)
>>> v = np.zeros(fe.N); v[fe.nodal_dofs[0]] = 1e-3 * m.p[0]
>>> model.set_initial_velocity(v)
>>> r = model.run(20.0, progress=False)
>>> r.steps, bool(r.energy["balance"].max() < 0.02)   # 44 steps: coarse, 1.5% at most
(44, True)
"""
import logging
import threading
import time as _time
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.sparse import coo_matrix, csr_matrix, identity
from scipy.sparse.linalg import splu
from skfem import ElementVector

from .._csr import row_ranges
from .._threads import force_pool as _force_pool
from .._threads import force_threads
from .._threads import results as _results
from ..tables import point_table
from .force import (
    gamma_table,
    internal_force,
    internal_force_plane,
    internal_force_solid,
    node_table,
    plane_stresses,
    scatter_forces_nodes,
    scatter_solid_nodes,
    solid_stresses,
)
from .materials import Material, initial_history
from .output import OutputWriter
from .stable import StepFollower, lanczos_max

logger = logging.getLogger(__name__)


#: Points of a zone from which its internal force runs in threads (when
#: :func:`force_threads` is above 1); below it the threads' hand-offs cost
#: more than they save.
THREADED_FORCE_POINTS = 4096

class SimulationError(RuntimeError):
    """A run stopped before ``t_end``; ``.result`` holds what was recorded so far."""

    def __init__(self, message, result=None, time=None):
        super().__init__(message)
        self.result = result
        self.time = time


class InvertedElementError(SimulationError):
    """:math:`\\det F \\le 0` at an integration point (FE element inversion or
    meshfree map folding).  Attributes ``time``, ``zone`` (basis index),
    ``cell`` (mesh element), ``point`` (index in the zone's point table) and
    ``x`` (its reference coordinates)."""

    def __init__(self, message, result=None, time=None, zone=None, cell=None,
                 point=None, x=None):
        super().__init__(message, result, time)
        self.zone, self.cell, self.point, self.x = zone, cell, point, x


class StableStepCollapseError(SimulationError):
    """The stable step fell below ``dt_min`` times its first estimate
    (:meth:`Model.run`; LS-DYNA's DTMIN of ``*CONTROL_TERMINATION``): the mesh
    (or the particles' cells) is so distorted somewhere that the run would
    need ever more steps per unit time.  Attributes ``time``, ``step`` (the
    predicted stable step), ``first`` (the first estimate), ``zone`` (basis
    index: the zone that sets the predicted step) and ``cell`` (mesh element:
    that zone's cell with the highest frequency proxy, the most compressed;
    ``None`` without step prediction)."""

    def __init__(self, message, result=None, time=None, step=None, first=None, zone=None,
                 cell=None):
        super().__init__(message, result, time)
        self.step, self.first, self.zone, self.cell = step, first, zone, cell


@dataclass
class Result:
    """What a run recorded.

    Attributes
    ----------
    time : ndarray, (nsamples,)
    energy : dict of ndarray
        ``"kinetic"``, ``"internal"``, ``"external"`` (work of loads and of
        prescribed motion), ``"contact"`` (work done on the body by tools),
        ``"balance"``: :math:`|E_{kin} + E_{int} - W_{ext} - W_{contact} - E_0|`
        over the largest of :math:`E_{kin}, E_{int}, |W_{ext}|, |W_{contact}|,
        E_0` seen so far in the run, with :math:`E_0` the kinetic energy the
        body starts with (initial velocities).  (Over the running largest, not
        the current values: those all return to near zero when a body comes
        back to its initial state, e.g. a step-loaded bar at t = 4L/c.)
    displacement, force : dict of ndarray, (nsamples, len(dofs))
        Nodal displacements :math:`\\hat u` and internal forces of each
        recorded DOF set (the reaction where the DOFs are prescribed).
    u, v : ndarray, (N,)
        Final nodal displacement and velocity (scikit-fem DOF numbering).
    plastic_strain, von_mises : list of ndarray
        Per basis, the effective plastic strain and von Mises stress at each
        integration point.
    steps : int
    dt : ndarray, (nsamples,)
        The step in use at each sample.
    stable_dt : list of (time, step, dt_crit)
        Every stable-step estimate of the run.
    wall_time : float
    added_mass : float
        Mass added by ``mass_scale``.
    output : str or None
    contact_force, tool_position : dict of ndarray, (nsamples, dim)
        Per contact: the force on the tool and the tool's reference point.
    contact_penetration : dict of float
        Per contact: the largest penetration over the run, in units of the
        node's element size h.
    contact_penetration_history, contact_nodes : dict of ndarray, (nsamples,)
        Per contact, at each sample: the largest penetration over h, and how
        many of the contact's nodes touch the tool.  Penalty: the nodes that
        penetrate it, and their depth, at the sample's time.
        ``method="segment"``: the nodes of the facets that carry pressure, and
        the depth at the Gauss points (over the facet's h) and at the nodes.
        ``method="constraint"``: the nodes that the step's correction holds on
        the tool, and the depth left after the previous step's correction
        (round-off).
    """

    time: np.ndarray
    energy: dict
    displacement: dict
    force: dict
    u: np.ndarray
    v: np.ndarray
    plastic_strain: list
    von_mises: list
    steps: int
    dt: np.ndarray
    stable_dt: list
    wall_time: float
    added_mass: float = 0.0
    output: str | None = None
    contact_force: dict = field(default_factory=dict)
    tool_position: dict = field(default_factory=dict)
    contact_penetration: dict = field(default_factory=dict)
    contact_penetration_history: dict = field(default_factory=dict)
    contact_nodes: dict = field(default_factory=dict)


def smooth_ramp(duration, value=1.0):
    r"""A smooth ramp from 0 to ``value`` over ``duration``, then constant:
    :math:`r(t) = t/T - \sin(2\pi t/T)/(2\pi)`, whose rate starts and ends
    at zero (no shock at either end).  Returns a function of t."""
    T = float(duration)
    if not T > 0:
        raise ValueError(f"smooth_ramp: duration={duration!r} must be positive.")

    def ramp(t):
        s = np.clip(np.asarray(t, dtype=np.float64) / T, 0.0, 1.0)
        return value * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
    return ramp


def _as_list(x, n, name):
    if isinstance(x, (list, tuple)):
        if len(x) != n:
            raise ValueError(f"{name}: {len(x)} given for {n} bases; give one, or one "
                             "per basis.")
        return list(x)
    return [x] * n


def _dof_array(dofs, N):
    if hasattr(dofs, "all") and not isinstance(dofs, np.ndarray):
        dofs = dofs.all()  # a scikit-fem DofsView
    d = np.unique(np.asarray(dofs, dtype=np.int64).ravel())
    if len(d) and (d.min() < 0 or d.max() >= N):
        raise ValueError(f"DOF indices must lie in [0, {N}); got {d.min()} .. {d.max()}.")
    return d


class _Prescribed:
    """Prescribed displacement or velocity of a set of (node, component) pairs."""

    def __init__(self, node, comp, kind, value):
        self.node, self.comp, self.kind = node, comp, kind
        self.value = value

    def at(self, t):
        v = self.value(t) if callable(self.value) else self.value
        return np.broadcast_to(np.asarray(v, dtype=np.float64), self.node.shape)


class Model:
    r"""An explicit model on FE and meshfree bases of one mesh.

    Parameters
    ----------
    bases : list
        ``skfem.Basis`` (``CellBasis``) of FE zones and
        :class:`~skfem_meshfree.MeshfreeBasis` of meshfree zones, all with
        ``ElementVector`` of the mesh's linear element.  Use 2 x 2 (x 2)
        Gauss points on FE zones (``intorder=3`` on quads and hexahedra): the
        points of LBI zones.
    material : Material or list of Material
        One for all bases, or one per basis.
    density : float or list of float
    mass : {"lumped", "consistent"}
        Row-sum lumped mass (eq. 19, the explicit default) or the consistent
        mass (eq. 12; a sparse solve per step, for verification).
    fbar : bool or list of bool, optional
        F-bar volumetric locking control over the points of each background
        element; default on for plastic materials, off otherwise.
    mass_scale : float
        Uniform density factor for quasi-static runs (>= 1); the added mass is
        reported in :attr:`Result.added_mass`.
    """

    def __init__(self, bases, material, density, mass="lumped", fbar=None, mass_scale=1.0):
        bases = list(bases) if isinstance(bases, (list, tuple)) else [bases]
        if not bases:
            raise ValueError("Model needs at least one basis.")
        mesh = bases[0].mesh
        dim = mesh.dim()
        for b in bases:
            if b.mesh is not mesh:
                raise ValueError("all bases of a Model must be on the same mesh object.")
            if not isinstance(b.elem, ElementVector) or b.elem.dim != dim:
                raise ValueError(
                    f"Model needs vector bases: ElementVector of the mesh's linear element "
                    f"({dim} components), got {type(b.elem).__name__}.")
        if mass not in ("lumped", "consistent"):
            raise ValueError(f"mass={mass!r}; use 'lumped' (eq. 19) or 'consistent' (eq. 12).")
        if not (np.isfinite(mass_scale) and mass_scale >= 1.0):
            raise ValueError(f"mass_scale={mass_scale!r} must be a number >= 1.")
        self.mesh, self.dim, self.bases = mesh, dim, bases
        self.N = bases[0].N
        self.nnodes = mesh.nvertices
        self.dofs = np.atleast_2d(np.asarray(bases[0].nodal_dofs))  # (dim, nnodes)
        for b in bases[1:]:
            if not np.array_equal(np.asarray(b.nodal_dofs), self.dofs):
                raise ValueError("all bases of a Model must share one DOF numbering.")
        self.materials = _as_list(material, len(bases), "material")
        for mt in self.materials:
            if not isinstance(mt, Material):
                raise TypeError(f"material: expected a Material (LinearElastic, "
                                f"StVenantKirchhoff, NeoHookean, J2Plasticity), got {mt!r}.")
        self.densities = [float(r) for r in _as_list(density, len(bases), "density")]
        if not all(np.isfinite(r) and r > 0 for r in self.densities):
            raise ValueError(f"density={density!r} must be positive.")
        fb = _as_list(fbar, len(bases), "fbar")
        self.fbar = [mt.plastic if f is None else bool(f) for f, mt in zip(fb, self.materials)]
        self.tables = [point_table(b) for b in bases]
        self.params = [mt.params() for mt in self.materials]
        self.hist = [initial_history(t.npoints) for t in self.tables]
        self.vm = [np.zeros(t.npoints) for t in self.tables]
        self.mass_kind = mass
        self.mass_scale = float(mass_scale)
        self._build_mass()
        self._build_nodal_transform()
        # state
        self.t = 0.0
        self.d = np.zeros((self.nnodes, dim))
        self.vel = np.zeros((self.nnodes, dim))
        self.prescribed = []
        self.fixed = np.zeros((self.nnodes, dim), dtype=bool)
        self.loads = []
        self.contacts = []
        self._ritz = None
        self._energy = {"internal": 0.0, "external": 0.0, "contact": 0.0, "initial": None}

    # -- set-up ---------------------------------------------------------------

    def _build_mass(self):
        nn = self.nnodes
        m = np.zeros(nn)
        Mc = csr_matrix((nn, nn))
        for t, rho in zip(self.tables, self.densities):
            w = rho * self.mass_scale * t.dx
            rows = np.repeat(np.arange(t.npoints), np.diff(t.ptr))
            m += np.bincount(t.nodes, weights=t.val * w[rows], minlength=nn)
            if self.mass_kind == "consistent":
                V = csr_matrix((t.val, t.nodes, t.ptr), shape=(t.npoints, nn))
                Mc = Mc + (V.T.multiply(w[None, :]) @ V).tocsr()
        self.active = np.zeros(nn, dtype=bool)
        for t in self.tables:
            self.active[t.nodes] = True
        bad = np.nonzero(self.active & ~(m > 0))[0]
        if len(bad):
            raise ValueError(
                f"the row-sum lumped mass is not positive at {len(bad)} node(s), e.g. "
                f"node {bad[0]} (mass {m[bad[0]]:.3g}); a meshfree support that is too "
                "small or too large makes some integrals of shape functions "
                "non-positive: use support 1.5-2.5 (order 1) or mass='consistent'.")
        self.lumped = m
        self.added_mass = (self.mass_scale - 1.0) * m.sum() / self.mass_scale
        if self.mass_kind == "consistent":
            self.Mc = Mc.tocsr()
        self._mass_lu = {}
        self._inv_m = None

    def _build_nodal_transform(self):
        """Scalar A of eq. (13) over all nodes: identity but at particles."""
        nn = self.nnodes
        self.particles = np.zeros(0, dtype=np.int64)
        rows = []
        for b in self.bases:
            if hasattr(b, "nodal_matrix") and len(getattr(b, "particles", [])):
                A = b.nodal_matrix()
                nd0 = np.asarray(b.nodal_dofs)[0]
                S = A[nd0][:, nd0].tocsr()[b.particles]
                rows.append((b.particles, S))
                self.particles = np.union1d(self.particles, b.particles)
        keep = np.ones(nn)
        keep[self.particles] = 0.0
        A = identity(nn, format="csr").multiply(keep[:, None]).tocsr()
        for p, S in rows:
            Sc = S.tocoo()
            A = A + coo_matrix((Sc.data, (p[Sc.row], Sc.col)), shape=(nn, nn)).tocsr()
        self.A = A.tocsr()
        self._is_particle = np.zeros(nn, dtype=bool)
        self._is_particle[self.particles] = True
        self._App = None

    def _node_comp(self, dofs):
        node = np.empty(self.N, dtype=np.int64)
        comp = np.empty(self.N, dtype=np.int64)
        for c in range(self.dim):
            node[self.dofs[c]] = np.arange(self.nnodes)
            comp[self.dofs[c]] = c
        return node[dofs], comp[dofs]

    def fix(self, dofs, displacement=None, velocity=None):
        """Prescribe the displacement or the velocity of FE-type DOFs.

        Parameters
        ----------
        dofs : array of int or DofsView
            Global DOFs (scikit-fem numbering).
        displacement, velocity : float, array or callable
            Exactly one: a value for all DOFs, one per DOF, or a function of
            time returning either.
        """
        if (displacement is None) == (velocity is None):
            raise ValueError("fix: give exactly one of displacement= or velocity=.")
        d = _dof_array(dofs, self.N)
        node, comp = self._node_comp(d)
        part = self._is_particle[node]
        if part.any():
            raise ValueError(
                f"fix: DOF {d[part][0]} belongs to node {node[part][0]}, a particle of a "
                "meshfree zone (its coefficient is not a nodal value); prescribe motion "
                "on FE-type DOFs only. With boundary='fe' every zone-boundary node is "
                "FE-type; put the constrained nodes on the zone's boundary.")
        kind = "displacement" if displacement is not None else "velocity"
        value = displacement if displacement is not None else velocity
        pr = _Prescribed(node, comp, kind, value)
        pr.at(0.0)  # validates the shape now
        self.prescribed.append(pr)
        self.fixed[node, comp] = True
        if kind == "displacement":
            self.d[node, comp] = pr.at(self.t)

    def add_contact(self, tool, nodes, friction=0.0, penalty=None, name="punch",
                    method="penalty", facet_points=None):
        r"""Penalty (or kinematic) contact with Coulomb friction between a rigid
        ``tool`` and FE-type mesh ``nodes`` (:mod:`.contact`).

        Parameters
        ----------
        tool : RigidPlane, RigidCircle, RigidSphere, RigidCylinder or RigidPolyline
        nodes : array of int
            Mesh node indices on the boundary (not particles).
        friction : float
            Coulomb coefficient :math:`\mu`.
        penalty : float, optional
            The factor :math:`\beta` of the penalty :math:`\beta(\lambda +
            2\mu) A_I / h_I` per node (default 0.1; ``"segment"``:
            :math:`\beta(\lambda + 2\mu) / h_f` per unit area of a facet).
        name : str
            Key of :attr:`Result.contact_force`, :attr:`Result.tool_position`
            and :attr:`Result.contact_penetration`.
        method : {"penalty", "segment", "constraint"}
            Penalty springs at the nodes (the default); ``"segment"`` (2D):
            the penalty pressure and friction traction at ``facet_points``
            Gauss points per contact facet (boundary edges with both nodes in
            ``nodes``), integrated with the facet's linear functions, so that
            the contact edge moves through a facet instead of jumping from
            node to node (a coarse mesh's force no longer drops by a node's
            share each time the outermost node leaves the tool); or
            ``"constraint"``: the force that puts each node on the tool at the
            end of its step (kinematic, like LS-DYNA's rigid walls; lumped
            mass only, no ``penalty``): no penetration and no spring in the
            stable step, for impacts whose pressure would need a stiff spring
            (the Taylor bar).
        facet_points : int, optional
            Gauss points per facet of ``method="segment"`` (default 4).
        """
        from .contact import Contact
        if any(c.name == name for c in self.contacts):
            raise ValueError(f"add_contact: a contact named {name!r} exists already.")
        ct = Contact(self, tool, nodes, friction, penalty, name, method, facet_points)
        self.contacts.append(ct)
        self._ritz = None
        return ct

    def add_force(self, f, amplitude=None):
        """An external load ``f`` (a global vector of length N) times
        ``amplitude(t)`` (default 1)."""
        f = np.asarray(f, dtype=np.float64).ravel()
        if f.shape != (self.N,):
            raise ValueError(f"add_force: the load vector has length {f.size}, the model "
                             f"has N = {self.N} DOFs.")
        if amplitude is not None and not callable(amplitude):
            raise ValueError("add_force: amplitude must be a function of time t.")
        self.loads.append((f[self.dofs.T].copy(), amplitude))

    def _to_nodes(self, x, name):
        x = np.asarray(x, dtype=np.float64).ravel()
        if x.shape != (self.N,):
            raise ValueError(f"{name}: expected a vector of length N = {self.N}, got {x.size}.")
        return x[self.dofs.T].copy()  # (nnodes, dim)

    def _from_nodes(self, a):
        out = np.empty(self.N)
        out[self.dofs.T] = a
        return out

    def coefficients(self, nodal):
        """Coefficients :math:`d = A^{-1}\\hat u` of nodal values (nnodes, dim)."""
        if len(self.particles) == 0:
            return nodal.copy()
        P = self.particles
        if self._App is None:
            O = np.nonzero(~self._is_particle)[0]
            self._App = splu(self.A[P][:, P].tocsc())
            self._APO = self.A[P][:, O]
            self._O = O
        d = nodal.copy()
        d[P] = self._App.solve(nodal[P] - self._APO @ nodal[self._O])
        return d

    def nodal(self, d):
        """Nodal values :math:`\\hat u = A d` (eq. 13) of coefficients (nnodes, dim)."""
        return self.A @ d

    def set_initial_velocity(self, v):
        """Initial nodal velocities (length N, scikit-fem numbering); converted to
        coefficients with :math:`A^{-1}`."""
        self.vel = self.coefficients(self._to_nodes(v, "set_initial_velocity"))

    def set_initial_displacement(self, u):
        """Initial nodal displacements (length N); stress-free reference kept."""
        self.d = self.coefficients(self._to_nodes(u, "set_initial_displacement"))

    # -- forces ----------------------------------------------------------------

    def internal_force(self, d=None, probe=True):
        """Internal force (nnodes, dim) at coefficients ``d`` (default: the
        current state).  ``probe=True`` leaves the history untouched."""
        d = self.d if d is None else d
        f = np.zeros((self.nnodes, self.dim))
        self._fint(d, f, probe)
        return f

    def _fint(self, d, f, probe, t=None, monitor=False):
        """Internal force into f; with ``monitor`` also each cell's frequency
        proxy into ``self._omega`` (:class:`.stable.StepFollower`)."""
        d = np.ascontiguousarray(d)
        kernel = {2: internal_force_plane, 3: internal_force_solid}.get(self.dim,
                                                                        internal_force)
        if monitor and getattr(self, "_gamma", None) is None:
            self._gamma = [gamma_table(tb.ptr, tb.grad) for tb in self.tables]
            self._omega = [np.zeros(tb.npoints // tb.nq) for tb in self.tables]
        for z, (tb, mt) in enumerate(zip(self.tables, self.materials)):
            plan = self._force_plan(z)
            if plan is None:
                args = (d, tb.ptr, tb.nodes, tb.grad, tb.dx, tb.nq, mt.kind, self.params[z],
                        self.hist[z], self.vm[z], self.fbar[z], probe, f)
                bad = kernel(*args, self._gamma[z], self._omega[z]) if monitor else \
                    kernel(*args)
            else:
                bad = self._fint_threads(z, plan, d, f, probe, monitor)
            if bad >= 0:
                kind = "FE element" if not hasattr(self.bases[z], "particles") else \
                    "meshfree zone (map folding) at element"
                raise InvertedElementError(
                    f"det F <= 0 (or not finite) at t = {self.t if t is None else t:.6g}: "
                    f"zone {z} ({type(self.bases[z]).__name__}), {kind} {tb.cell[bad]}, "
                    f"point {bad} at X = {np.array2string(tb.x[bad], precision=4)}.",
                    time=self.t if t is None else t, zone=z, cell=int(tb.cell[bad]),
                    point=int(bad), x=tb.x[bad].copy())

    def _force_plan(self, z):
        """Zone ``z``'s threaded internal force: ``(Pw, cell ranges, node table,
        node ranges, lock)``, made once; ``None`` where it runs in one thread
        (1D, :func:`force_threads` 1, or fewer than
        :data:`THREADED_FORCE_POINTS` points)."""
        plans = self.__dict__.setdefault("_force_plans", {})
        if z not in plans:
            tb = self.tables[z]
            threads = force_threads()
            plans[z] = None
            if self.dim in (2, 3) and threads > 1 and tb.npoints >= THREADED_FORCE_POINTS:
                tptr, tent, tpt = node_table(tb.ptr, tb.nodes, self.nnodes)
                plans[z] = (np.empty((tb.npoints, self.dim * self.dim)),
                            row_ranges(tb.ptr[::tb.nq], threads), (tptr, tent, tpt),
                            row_ranges(tptr, threads), threading.Lock())
        return plans[z]

    def _fint_threads(self, z, plan, d, f, probe, monitor):
        """Zone ``z``'s internal force into ``f`` in threads: the cells' stresses
        in ranges of cells, then the scatter in ranges of nodes over the
        transposed table, so every nodal force sums the same terms in the same
        order as in one thread (the same bits).  Returns the first bad point.
        The step that finds it is left incomplete, as in one thread, but not
        alike: the cells of later ranges have been updated in it too."""
        tb, mt = self.tables[z], self.materials[z]
        Pw, cells, (tptr, tent, tpt), nodes, lock = plan
        stresses, scatter = ((plane_stresses, scatter_forces_nodes) if self.dim == 2 else
                             (solid_stresses, scatter_solid_nodes))
        gamma, omega = (self._gamma[z], self._omega[z]) if monitor else (None, None)
        pool = _force_pool()
        with lock:  # Pw is the zone's: one force at a time (calls from user threads)
            bads = _results([
                pool.submit(stresses, d, tb.ptr, tb.nodes, tb.grad, tb.dx, tb.nq, mt.kind,
                            self.params[z], self.hist[z], self.vm[z], self.fbar[z], probe,
                            lo, hi, Pw, gamma, omega) for lo, hi in cells])
            bad = next((b for b in bads if b >= 0), -1)
            if bad >= 0:
                return bad
            _results([pool.submit(scatter, Pw, tptr, tent, tpt, tb.grad, f, lo, hi)
                      for lo, hi in nodes])
        return -1

    def _fext(self, t):
        f = np.zeros((self.nnodes, self.dim))
        for fl, amp in self.loads:
            f += fl * (1.0 if amp is None else float(amp(t)))
        return f

    def _minv(self, r):
        """Accelerations of the free DOFs from the residual r (nnodes, dim);
        zero on fixed and inactive DOFs."""
        if self.mass_kind == "lumped":
            a = np.zeros_like(r)
            act = self.active
            a[act] = r[act] / self.lumped[act, None]
            a[self.fixed] = 0.0
            return a
        a = np.zeros_like(r)
        for c in range(self.dim):
            free = self.active & ~self.fixed[:, c]
            lu = self._mass_lu.get(c)
            if lu is None:
                lu = self._mass_lu[c] = (splu(self.Mc[free][:, free].tocsc()), free)
            a[lu[1], c] = lu[0].solve(r[lu[1], c])
        return a

    def _accelerations(self, fi, fe, fc):
        """:math:`M^{-1}(f_{ext} + f_{contact} - f_{int})` on free DOFs, zero on
        prescribed and inactive ones."""
        if self.mass_kind == "lumped":
            if self._inv_m is None or self._inv_m_key != self.fixed.tobytes():
                inv = np.zeros((self.nnodes, self.dim))
                inv[self.active] = 1.0 / self.lumped[self.active, None]
                inv[self.fixed] = 0.0
                self._inv_m, self._inv_m_key = inv, self.fixed.tobytes()
            a = fe - fi if self.loads else -fi
            if self.contacts:
                a += fc
            a *= self._inv_m
            return a
        return self._minv(fe + fc - fi)

    def _reactions(self, fix, a, a_fix, fi, fe, fc):
        """Force the prescribed DOFs need: :math:`(M a)_c + f_{int} - f_{ext} -
        f_{contact}` with their prescribed accelerations ``a_fix``."""
        if len(fix) == 0:
            return np.zeros(0)
        if self.mass_kind == "lumped":
            ma = self.lumped[fix // self.dim] * a_fix
        else:
            af = a.copy()
            af.reshape(-1)[fix] = a_fix
            ma = (self.Mc @ af).reshape(-1)[fix]
        return (ma + fi.reshape(-1)[fix] - fe.reshape(-1)[fix] - fc.reshape(-1)[fix])

    def _mass_times(self, a):
        if self.mass_kind == "lumped":
            return self.lumped[:, None] * a
        return self.Mc @ a

    # -- stable step -------------------------------------------------------------

    def stable_time_step(self, maxiter=40, tol=1e-3, f0=None, focus=None):
        r"""Critical step :math:`2/\sqrt{\lambda_{max}(M^{-1}K)}` at the current
        state, no safety factor (:mod:`.stable`).  ``f0``: the internal force
        at the current state, if known (the run passes the one of its step:
        after the step's history update it equals the probe-mode force).
        ``focus`` (nnodes,): weights of a random part added to the warm start
        (the run passes the cells whose frequency proxy has grown most), so
        that a new critical mode away from the last Ritz vector is in the
        Krylov space from the start."""
        free = self.active[:, None] & ~self.fixed
        nfree = int(free.sum())
        if nfree == 0:
            return np.inf
        ext = np.ptp(self.mesh.p, axis=1).max()
        d0 = self.d.copy()

        if f0 is None:
            f0 = self.internal_force(d0)

        def apply_K(v):  # forward difference: one force evaluation per product
            vv = np.zeros((self.nnodes, self.dim))
            vv[free] = v
            h = 1e-7 * ext / max(np.abs(v).max(), 1e-300)
            out = (self.internal_force(d0 + h * vv) - f0) / h
            for ct in self.contacts:
                out += ct.stiffness_times(self, vv)
            return out[free]

        if self.mass_kind == "lumped":
            mf = np.broadcast_to(self.lumped[:, None], free.shape)[free]

            def mass_apply(v):
                return mf * v

            def mass_solve(v):
                return v / mf
        else:
            def mass_apply(v):
                vv = np.zeros((self.nnodes, self.dim))
                vv[free] = v
                return (self.Mc @ vv)[free]

            def mass_solve(v):
                vv = np.zeros((self.nnodes, self.dim))
                vv[free] = v
                return self._minv(vv)[free]
        rng = np.random.default_rng(0)
        v0 = rng.standard_normal(nfree)
        if self._ritz is not None and len(self._ritz) == nfree:
            v1 = self._ritz + 0.1 * np.abs(self._ritz).max() * v0
            if focus is not None:
                w = np.broadcast_to(np.asarray(focus, dtype=np.float64)[:, None],
                                    free.shape)[free] * rng.standard_normal(nfree)
                nw = np.sqrt(np.sum(w * mass_apply(w)))  # not BLAS: see .stable
                nr = np.sqrt(np.sum(v1 * mass_apply(v1)))
                if nw > 0:
                    v1 = v1 + (nr / nw) * w  # as much again, on the hot cells
            v0 = v1
        lam, vec, info = lanczos_max(apply_K, mass_apply, mass_solve, v0, maxiter, tol)
        self._ritz = vec
        self._stable_info = info
        if not lam > 0:
            return np.inf
        return 2.0 / np.sqrt(lam)

    # -- the time loop -------------------------------------------------------------

    def _prescribe_half(self, vh, t, dt):
        """Velocities of prescribed DOFs over [t, t + dt]."""
        for pr in self.prescribed:
            if pr.kind == "velocity":
                vh[pr.node, pr.comp] = pr.at(t + 0.5 * dt)
            else:
                vh[pr.node, pr.comp] = (pr.at(t + dt) - self.d[pr.node, pr.comp]) / dt

    def run(self, t_end, dt=None, safety=0.9, record=None, record_every=1, output=None,
            output_every=None, progress=True, unsafe_dt=False, reestimate_every=500,
            reestimate_strain=0.1,
            energy_tolerance=0.1, max_steps=None, dt_min=None):
        r"""Advance the model from its current time to ``t_end``.

        Parameters
        ----------
        t_end : float
        dt : float, optional
            Fixed step; default ``safety`` times the stable step, re-estimated
            as the mesh deforms (see ``reestimate_strain``).  A ``dt`` above
            the stable step (at the start or at a re-estimate) is refused with
            ``ValueError`` / :class:`SimulationError` unless ``unsafe_dt=True``.
        safety : float
            Factor on the stable step (0 < safety <= 1).
        record : dict, optional
            Name -> DOFs whose nodal displacement and internal force are
            sampled.
        record_every : int
            Steps between samples (energies are sampled with them).
        output : str, optional
            ``*.xdmf`` or ``*.pvd`` file written as the run goes.
        output_every : int, optional
            Steps between frames (default: about 50 frames in the run).
        progress : bool
            A tqdm progress bar with time, step and energy balance.
        reestimate_every : int
            Most steps between stable-step estimates.
        reestimate_strain : float or None
            Between estimates the stable step is predicted every step from
            each cell's frequency proxy (returned by the force kernels:
            :class:`.stable.StepFollower`; for J2 the inverse squared current
            size of the cell's points).  With ``dt=None`` the step is
            ``safety`` times the prediction, so it shrinks as the critical
            cells are compressed; a new estimate is made once the prediction
            has fallen by this fraction since the last one (about the
            compressive strain of the critical cell), and, with a given
            ``dt``, as soon as ``dt`` exceeds the prediction (a ``dt`` above
            the new estimate stops the run).  ``None`` (or ``inf``): no
            prediction, estimates every ``reestimate_every`` steps only.
            Either way a new estimate is also made once a ``"segment"``
            contact's springs (which follow the facets' current lengths)
            have grown by 5% since the last (:meth:`.Contact.stiffened`).
        energy_tolerance : float or None
            Stop with :class:`SimulationError` when the energy balance error
            exceeds it (once the energies are above round-off).
        max_steps : int, optional
            Stop with :class:`SimulationError` after this many steps.
        dt_min : float, optional
            Stop with :class:`StableStepCollapseError` once the stable step
            (as predicted between estimates, or estimated) falls below
            ``dt_min`` times its first estimate, e.g. 0.01: LS-DYNA's DTMIN.
            Default: no such limit.

        Returns
        -------
        Result

        Raises
        ------
        InvertedElementError, StableStepCollapseError, SimulationError
            With ``.result``: everything recorded until the failure (output
            flushed).
        """
        if not (0 < safety <= 1):
            raise ValueError(f"safety={safety!r} must lie in (0, 1].")
        if dt_min is not None and not (0.0 < float(dt_min) < 1.0):
            raise ValueError(f"dt_min={dt_min!r}: give a fraction of the first stable step "
                             "in (0, 1), e.g. 0.01, or None.")
        if not t_end > self.t:
            raise ValueError(f"t_end={t_end!r} must be later than the model's time {self.t}.")
        record = dict(record or {})
        rec = {}
        for name, dofs in record.items():
            dd = _dof_array(dofs, self.N) if not isinstance(dofs, np.ndarray) else \
                np.asarray(dofs, dtype=np.int64).ravel()
            node, comp = self._node_comp(dd)
            rec[name] = (node, comp, self.A[node])
        t0 = _time.perf_counter()
        stable = []
        dt_crit = self.stable_time_step()
        stable.append((self.t, 0, dt_crit))
        if dt is None:
            step = safety * dt_crit
            auto = True
        else:
            step = float(dt)
            auto = False
            if step > dt_crit and not unsafe_dt:
                raise ValueError(
                    f"dt={step:.4g} exceeds the stable step {dt_crit:.4g} of this model "
                    f"(2/sqrt(lambda_max(M^-1 K))); use dt <= {dt_crit:.4g} (e.g. "
                    f"{0.9 * dt_crit:.4g}), dt=None, or unsafe_dt=True.")
        if not np.isfinite(step):
            raise ValueError("the stable step is infinite (no stiffness on free DOFs); "
                             "give dt.")
        dt_first = dt_crit
        nsteps_est = int(np.ceil((t_end - self.t) / step))
        if output_every is None:
            output_every = max(1, nsteps_est // 50)
        writer = OutputWriter(output, self.mesh) if output is not None else None
        S = {"time": [], "kinetic": [], "internal": [], "external": [], "contact": [],
             "balance": [], "dt": []}
        disp = {k: [] for k in rec}
        frc = {k: [] for k in rec}
        cforce = {ct.name: [] for ct in self.contacts}
        cpos = {ct.name: [] for ct in self.contacts}
        cpen = {ct.name: [] for ct in self.contacts}
        cnod = {ct.name: [] for ct in self.contacts}
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=nsteps_est, unit="step", leave=False)
        nstep = 0
        E = self._energy

        def sample(fi, v_full):
            ek = 0.5 * float(np.sum(v_full * self._mass_times(v_full)))
            if E["initial"] is None:
                E["initial"] = ek  # the energy the body starts with
            ei, we, wc, e0 = E["internal"], E["external"], E["contact"], E["initial"]
            E["scale"] = scale = max(E.get("scale", 0.0), ek, abs(ei), abs(we), abs(wc), e0)
            bal = abs(ek + ei - we - wc - e0) / scale if scale > 0 else 0.0
            S["time"].append(self.t)
            S["kinetic"].append(ek)
            S["internal"].append(ei)
            S["external"].append(we)
            S["contact"].append(wc)
            S["balance"].append(bal)
            S["dt"].append(step)
            for k, (node, comp, Ar) in rec.items():
                disp[k].append((Ar @ self.d)[np.arange(len(node)), comp])
                frc[k].append(fi[node, comp])
            for ct in self.contacts:
                cforce[ct.name].append(ct.force_on_tool.copy())
                cpos[ct.name].append(ct.tool.position(self.t))
                cpen[ct.name].append(ct.penetration)
                cnod[ct.name].append(ct.touching)
            return bal, scale

        def frame():
            if writer is None:
                return
            cd = self._cell_averages()
            writer.write(self.t, {"displacement": self.nodal(self.d),
                                  "velocity": self.nodal(vfull)}, cd)

        def result():
            return Result(
                time=np.array(S["time"]),
                energy={k: np.array(S[k]) for k in
                        ("kinetic", "internal", "external", "contact", "balance")},
                displacement={k: np.array(v) for k, v in disp.items()},
                force={k: np.array(v) for k, v in frc.items()},
                u=self._from_nodes(self.nodal(self.d)),
                v=self._from_nodes(self.nodal(vfull)),
                plastic_strain=[h[:, 6].copy() for h in self.hist],
                von_mises=[v.copy() for v in self.vm], steps=nstep,
                dt=np.array(S["dt"]), stable_dt=stable,
                wall_time=_time.perf_counter() - t0, added_mass=self.added_mass,
                output=None if output is None else str(output),
                contact_force={k: np.array(v) for k, v in cforce.items()},
                tool_position={k: np.array(v) for k, v in cpos.items()},
                contact_penetration={ct.name: ct.max_penetration for ct in self.contacts},
                contact_penetration_history={k: np.array(v) for k, v in cpen.items()},
                contact_nodes={k: np.array(v, dtype=np.int64) for k, v in cnod.items()})

        vfull = self.vel.copy()
        emax = 0.0
        nn, dim = self.nnodes, self.dim
        follow = StepFollower(dt_crit, safety, reestimate_strain, reestimate_every)
        self._follower = follow
        fix = np.concatenate([pr.node * dim + pr.comp for pr in self.prescribed]
                             ) if self.prescribed else np.zeros(0, dtype=np.int64)
        zeros = np.zeros((nn, dim))
        try:
            # initial accelerations and half-step velocities
            fi = np.zeros((nn, dim))
            self._fint(self.d, fi, False, monitor=follow.monitor)
            if follow.monitor:
                follow.calibrate(self._omega)
            fc = self._contact_forces(self.t, step)
            fe = self._fext(self.t)
            a = self._accelerations(fi, fe, fc)

            def next_step(t):  # the last step is shortened to end at t_end
                rem = t_end - t
                return rem if 0.0 < rem < 1.5 * step else step
            step_now = next_step(self.t)
            # prescribed DOFs start at their prescribed velocity (no impulse)
            self._prescribe_half(self.vel, self.t, step_now)
            self._constrain(self.t, self.vel, a, 0.5 * step_now, step_now, fc)
            vfull = self.vel.copy()
            vh = self.vel + 0.5 * step_now * a
            self._prescribe_half(vh, self.t, step_now)
            a_fix = (vh.reshape(-1)[fix] - self.vel.reshape(-1)[fix]) / (0.5 * step_now)
            r = self._reactions(fix, a, a_fix, fi, fe, fc)
            sample(fi, vfull)
            if self.contacts:
                # the first half step: the loop's trapezoid books fc . dd over
                # it with the velocity vh; the mean velocity is (v + vh) / 2.
                # This matters for an impact at the start: a kinematic wall
                # stops the nodes on it within this half step.
                E["contact"] += 0.25 * step_now * float(np.sum(fc * (vfull - vh)))
            frame()
            fi_new = np.zeros((nn, dim))
            while self.t < t_end - 1e-12 * step:
                if max_steps is not None and nstep >= max_steps:
                    raise SimulationError(f"max_steps={max_steps} reached at t = {self.t:.6g}.",
                                          time=self.t)
                dd = step_now * vh
                self.d += dd
                self.t += step_now
                nstep += 1
                fi_new[:] = 0.0
                self._fint(self.d, fi_new, False, self.t, monitor=follow.monitor)
                fe_new = self._fext(self.t) if self.loads else zeros
                # next step size: the last estimate times the factor the cells'
                # frequency proxies predict, a new estimate once it has fallen by
                # reestimate_strain (.stable.StepFollower)
                factor = follow.factor(self._omega) if follow.monitor else 1.0
                if follow.due(factor, nstep, step, auto) or any(
                        ct.stiffened() for ct in self.contacts):
                    # warm re-estimates: a short Krylov space; theta + rho stays an
                    # upper bound of lambda_max, the step at most 0.5% smaller; the
                    # force of this step is the probe force at this state
                    focus = follow.focus(self._omega, self.mesh.t,
                                         [tb.cell[::tb.nq] for tb in self.tables],
                                         nn) if follow.monitor else None
                    dt_crit = self.stable_time_step(maxiter=15, tol=1e-2, f0=fi_new,
                                                    focus=focus)
                    stable.append((self.t, nstep, dt_crit))
                    follow.estimated(dt_crit, nstep, step_now,
                                     self._omega if follow.monitor else None)
                    factor = 1.0
                    if not auto and step > dt_crit and not unsafe_dt:
                        raise SimulationError(
                            f"dt={step:.4g} exceeds the re-estimated stable step "
                            f"{dt_crit:.4g} at t = {self.t:.6g}; use dt=None (follows the "
                            "estimate) or a smaller dt.", time=self.t)
                if auto:
                    step = safety * follow.dt_est * factor
                if dt_min is not None and follow.dt_est * factor < dt_min * dt_first:
                    self._step_collapse(follow, follow.dt_est * factor, dt_first, dt_min,
                                        nstep)
                fc_new = self._contact_forces(self.t, step) if self.contacts else zeros
                a = self._accelerations(fi_new, fe_new, fc_new)
                step_next = next_step(self.t)
                hh = 0.5 * (step_now + step_next)
                self._constrain(self.t, vh, a, hh, step_next, fc_new)
                vh_new = vh + hh * a
                self._prescribe_half(vh_new, self.t, step_next)
                a_fix = (vh_new.reshape(-1)[fix] - vh.reshape(-1)[fix]) / hh
                r_new = self._reactions(fix, a, a_fix, fi_new, fe_new, fc_new)
                dw = _work(fi, fi_new, dd)
                if not np.isfinite(dw):
                    raise SimulationError(f"non-finite internal force at t = {self.t:.6g} "
                                          f"(step {nstep}).", time=self.t)
                E["internal"] += dw
                ddf = dd.reshape(-1)[fix]
                E["external"] += 0.5 * float((r + r_new) @ ddf)
                if self.loads:
                    E["external"] += _work(fe, fe_new, dd)
                if self.contacts:
                    E["contact"] += _work(fc, fc_new, dd)
                last = self.t >= t_end - 1e-12 * step
                sample_now = nstep % record_every == 0 or last
                write_now = nstep % output_every == 0 or last
                if sample_now or write_now:
                    vfull = vh + 0.5 * step_now * a
                    vfull.reshape(-1)[fix] = vh.reshape(-1)[fix] + 0.5 * step_now * a_fix
                fi, fi_new = fi_new, fi
                fe, fc, r, vh = fe_new, fc_new, r_new, vh_new
                step_now = step_next
                if sample_now:
                    bal, scale = sample(fi, vfull)
                    emax = max(emax, scale)
                    if (energy_tolerance is not None and bal > energy_tolerance
                            and scale > 1e-6 * emax and nstep > 10):
                        raise SimulationError(
                            f"energy balance error {bal:.3g} > energy_tolerance="
                            f"{energy_tolerance} at t = {self.t:.6g} (step {nstep}): the "
                            "run is unstable or the step too large.", time=self.t)
                if write_now:
                    frame()
                if bar is not None:
                    bar.update(1)
                    if nstep % 100 == 0:
                        bar.set_postfix(t=f"{self.t:.4g}", balance=f"{S['balance'][-1]:.2e}")
            self.vel = vfull
        except SimulationError as err:
            self.vel = vfull
            if not S["time"] or S["time"][-1] != self.t:
                try:
                    sample(np.zeros((self.nnodes, self.dim)), vfull)
                except Exception:  # noqa: BLE001 - keep the original error
                    pass
            frame_safe(frame)
            if writer is not None:
                writer.close()
            err.result = result()
            raise
        except BaseException:
            # anything else (an error in a user's load function, Ctrl-C): keep
            # what was written, then let it through
            if writer is not None:
                writer.close()
            raise
        finally:
            if bar is not None:
                bar.close()
        if writer is not None:
            writer.close()
        res = result()
        logger.info("run: %d steps to t = %.6g in %.2f s, final energy balance %.2e",
                    nstep, self.t, res.wall_time, res.energy["balance"][-1])
        return res

    def _step_collapse(self, follow, pred, first, dt_min, nstep):
        """Raise :class:`StableStepCollapseError`, naming the critical cell."""
        zone = cell = None
        where = ""
        if follow.monitor and follow.kappa is not None:
            # the zone that sets the predicted step (largest kappa omega), and in
            # it the cell with the highest frequency proxy
            drive = [float((k * om).max()) if len(om) else -np.inf
                     for k, om in zip(follow.kappa, self._omega)]
            if max(drive) > -np.inf:
                zone = int(np.argmax(drive))
                tb = self.tables[zone]
                cell = int(tb.cell[::tb.nq][int(np.argmax(self._omega[zone]))])
        if cell is not None:
            where = (f"; the critical cell is mesh element {cell} (basis {zone}), at "
                     f"{np.round(self.mesh.p[:, self.mesh.t[:, cell]].mean(axis=1), 6)} in "
                     "the reference configuration")
        raise StableStepCollapseError(
            f"the stable step {pred:.4g} fell below dt_min={dt_min:g} times its first "
            f"estimate {first:.4g} at t = {self.t:.6g} (step {nstep}){where}: the model is "
            "too distorted to go on at a bearable cost.", time=self.t, step=pred, first=first,
            zone=zone, cell=cell)

    # -- contact hooks (rigid tools, :mod:`.contact`) ------------------------------

    def _contact_forces(self, t, dt):
        f = np.zeros((self.nnodes, self.dim))
        for ct in self.contacts:
            ct.add_force(self, t, dt, f)
        return f

    def _constrain(self, t, vh, a, hh, dt, fc):
        """Kinematic contacts (``method="constraint"``): their forces into fc
        and a, from the trial velocities vh + hh a over the step dt."""
        for ct in self.contacts:
            if ct.method == "constraint":
                ct.add_constraint(self, t, vh, a, hh, dt, fc, self._inv_m)

    def _contact_work(self, fc, fc_new, dd):
        if not self.contacts:
            return 0.0
        return 0.5 * float(np.sum((fc + fc_new) * dd))

    # -- output --------------------------------------------------------------------

    def _cell_averages(self):
        ne = self.mesh.nelements
        vol = np.zeros(ne)
        ep = np.zeros(ne)
        vm = np.zeros(ne)
        for tb, h, v in zip(self.tables, self.hist, self.vm):
            vol += np.bincount(tb.cell, weights=tb.dx, minlength=ne)
            ep += np.bincount(tb.cell, weights=tb.dx * h[:, 6], minlength=ne)
            vm += np.bincount(tb.cell, weights=tb.dx * v, minlength=ne)
        with np.errstate(invalid="ignore", divide="ignore"):
            return {"plastic_strain": np.where(vol > 0, ep / vol, 0.0),
                    "von_mises": np.where(vol > 0, vm / vol, 0.0)}


@numba.njit(cache=True)
def _work(f0, f1, dd):
    """Trapezoidal work :math:`\\frac12 (f_0 + f_1) \\cdot \\Delta d`."""
    f0, f1, dd = f0.reshape(-1), f1.reshape(-1), dd.reshape(-1)
    w = 0.0
    for i in range(len(dd)):
        w += (f0[i] + f1[i]) * dd[i]
    return 0.5 * w


def frame_safe(frame):
    """Write a last frame if possible (never masks the original error)."""
    try:
        frame()
    except Exception:  # noqa: BLE001
        logger.warning("could not write the last frame after a failure", exc_info=True)
