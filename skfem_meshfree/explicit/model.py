r"""Explicit dynamics of coupled FE / meshfree models (eq. 18-21): the set-up.

Total Lagrangian with Lagrangian kernels: every shape function and smoothed
gradient is computed once, in the reference configuration, as the point
table of each basis (:mod:`skfem_meshfree.tables`).  A step never calls
``asm``: it is the fused gather / stress update / scatter of
:mod:`.force` over each zone's points (:mod:`.zone_force`), then the
central difference update (:mod:`.integrator`) with the row-sum lumped mass
of eq. (19) (or the consistent mass, for verification; :mod:`.inertia`).

Unknowns are the generalized coefficients d (eq. 13), stored node by node as
``(nnodes, dim)``; prescribed motion acts on FE-type DOFs only (with
``boundary="fe"`` every meshfree-zone boundary node is one; a node selection
as ``boundary`` keeps the selected ones FE-type), contact on any boundary
node (particles through :math:`\hat u_c = A_c d` and the forces through
:math:`A_c^T`), and nodal output is :math:`\hat u = A d` (:mod:`.kinematics`).
:meth:`Model.run` is the driver of :mod:`.run`.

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
import numpy as np

from .._threads import force_threads
from ..errors import InputValueError
from ..tables import point_table
from . import run as _driver
from .contact import ContactView, contact_method
from .errors import InvertedElementError, SimulationError, StableStepCollapseError
from .force import (  # noqa: F401 - the names this module exported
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
from .inertia import Mass
from .inputs import TimeFunction, check_run_arguments
from .kinematics import (  # noqa: F401 - dof_array: a name this module exported
    DofMap,
    NodalMap,
    Prescribed,
    dof_array,
    fix_targets,
    smooth_ramp,
)
from .materials import Material, check_law, initial_history  # noqa: F401
from .model_checks import (
    check_contact_arguments,
    check_model_arguments,
    check_start_outside,
    check_zones,
)
from .output import OutputWriter, frame_safe
from .record import Result, check_observers
from .stable import StableStep, StepFollower, lanczos_max  # noqa: F401
from .state import EnergyAccount, State, run_guard
from .zone_force import THREADED_FORCE_POINTS, ZoneForce, internal_force_into

__all__ = ["Model", "Result", "smooth_ramp", "SimulationError", "InvertedElementError",
           "StableStepCollapseError", "THREADED_FORCE_POINTS", "force_threads", "frame_safe",
           "OutputWriter"]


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
    allow_unused_elements : bool
        Accept mesh elements in no basis without a word.  By default they
        give an :class:`~skfem_meshfree.errors.UnusedElementsWarning` (the
        body has no mass or stiffness there), and are refused where leaving
        them out cuts the body into more pieces than the mesh has.

    Attributes
    ----------
    zone_forces : list of ZoneForce
        Per basis: the point table, material, history, proxies (:mod:`.zone_force`).
    mass : Mass
    stable_step : StableStep
        The stable-step estimate (``.info``, ``.ritz``, ``.follower``).
    state : State
        ``t``, ``d``, ``vel`` are its ``t``, ``d``, ``v``.
    energy : EnergyAccount

    Notes
    -----
    The arguments are checked by :mod:`.inputs`, the zones together by
    :mod:`.model_checks`: two bases sharing an element, tangled, folded or
    zero-size FE elements are refused; nodes of the zones at one place (an
    unmerged seam) give an :class:`~skfem_meshfree.errors.UnmergedNodesWarning`.
    """

    def __init__(self, bases, material, density, mass="lumped", fbar=None, mass_scale=1.0,
                 allow_unused_elements=False):
        bases, mesh, dim, self.materials, self.densities, fb, self.mass_scale = \
            check_model_arguments(bases, material, density, mass, fbar, mass_scale,
                                  allow_unused_elements)
        self.mesh, self.dim, self.bases = mesh, dim, bases
        self.N = bases[0].N
        self.nnodes = mesh.nvertices
        self.dofs = np.atleast_2d(np.asarray(bases[0].nodal_dofs))  # (dim, nnodes)
        for mt in self.materials:
            check_law(mt)
        check_zones(mesh, bases, allow_unused_elements)
        self.fbar = [mt.plastic if f is None else bool(f) for f, mt in zip(fb, self.materials)]
        tables = [point_table(b) for b in bases]
        self.zone_forces = [ZoneForce(z, b, tb, mt, fbz, self.nnodes, dim) for z, (b, tb, mt, fbz)
                            in enumerate(zip(bases, tables, self.materials, self.fbar))]
        self.mass_kind = mass
        self.mass = Mass(tables, self.densities, self.mass_scale, mass, self.nnodes, dim)
        self.nodal_map = NodalMap(bases, self.nnodes)
        self.dof_map = DofMap(self.dofs, self.N)
        self.state = State(0.0, np.zeros((self.nnodes, dim)), np.zeros((self.nnodes, dim)))
        self.prescribed = []
        self.fixed = np.zeros((self.nnodes, dim), dtype=bool)
        self.loads = []
        self.contacts = []
        self.energy = EnergyAccount()
        self.stable_step = StableStep(self.internal_force, self.mass, self.contacts,
                                      np.ptp(mesh.p, axis=1).max())

    # -- read-only faces ----------------------------------------------------------

    tables = property(lambda self: tuple(zf.table for zf in self.zone_forces),
                      doc="Per basis, its point table.")
    params = property(lambda self: tuple(zf.params for zf in self.zone_forces),
                      doc="Per basis, its material's parameter vector (read-only: the\n"
                          "materials are fixed at construction).")
    hist = property(lambda self: tuple(zf.hist for zf in self.zone_forces),
                    doc="Per basis, the history of every point (column 6: plastic strain).")
    vm = property(lambda self: tuple(zf.vm for zf in self.zone_forces),
                  doc="Per basis, the von Mises stress of every point.")
    lumped = property(lambda self: self.mass.lumped, doc="Row-sum lumped mass (nnodes,).")
    active = property(lambda self: self.mass.active, doc="Nodes of some basis (nnodes,).")
    added_mass = property(lambda self: self.mass.added_mass, doc="Mass added by mass_scale.")
    Mc = property(lambda self: self.mass.consistent,
                  doc="The consistent mass (``mass='consistent'``; else ``None``).")
    A = property(lambda self: self.nodal_map.matrix, doc="Scalar A of eq. (13) (nnodes^2).")
    particles = property(lambda self: self.nodal_map.particles, doc="The particles' nodes.")
    particle_mask = property(lambda self: self.nodal_map.is_particle,
                             doc="(nnodes,) bool, read-only: which nodes are particles.")

    @property
    def t(self):
        """The model's time."""
        return self.state.t

    @t.setter
    def t(self, value):
        self.state.t = value

    @property
    def d(self):
        """Coefficients (nnodes, dim) at the model's time."""
        return self.state.d

    @d.setter
    def d(self, value):
        self.state.d = value

    @property
    def vel(self):
        """Velocity coefficients (nnodes, dim) at the model's time."""
        return self.state.v

    @vel.setter
    def vel(self, value):
        self.state.v = value

    # -- set-up ---------------------------------------------------------------

    def fix(self, dofs, displacement=None, velocity=None):
        """Prescribe the displacement or the velocity of FE-type DOFs.

        Parameters
        ----------
        dofs : array of int, DofsView or boolean mask of length N
            Global DOFs (scikit-fem numbering), in the order of the values.
        displacement, velocity : float, array or callable
            Exactly one: a value for all DOFs, one per DOF (in the order of
            ``dofs``), or a function of time returning either (checked at
            every call: finite, of one of those shapes).

        Notes
        -----
        A DOF listed twice is taken once where the value is one number (and
        refused where the values are per DOF); a DOF that an earlier call
        prescribes is left out where that call gives it the same constant
        value of the same kind (a corner fixed through both of its edges) and
        refused otherwise (a DOF takes one prescription), as are particles'
        DOFs and non-finite values.
        """
        if (displacement is None) == (velocity is None):
            raise InputValueError("fix: give exactly one of displacement= or velocity=.")
        kind = "displacement" if displacement is not None else "velocity"
        value = displacement if displacement is not None else velocity
        node, comp, keep = fix_targets(self.dof_map, dofs, value, self.particle_mask,
                                       self.fixed, self.prescribed, kind)
        if not callable(value) and np.ndim(value) != 0:
            value = np.asarray(value).ravel()[keep] if np.size(value) > keep.max(
                initial=-1) else value  # a wrong length is refused by Prescribed
        pr = Prescribed(node, comp, kind, value, name=f"fix(..., {kind}=...)")
        now = pr.validate(self.t)
        self.prescribed.append(pr)
        self.fixed[node, comp] = True
        if kind == "displacement":
            self.d[node, comp] = now

    def add_contact(self, tool, nodes, friction=0.0, penalty=None, name="punch",
                    method="penalty", facet_points=None):
        r"""Penalty (or kinematic) contact with Coulomb friction between a rigid
        ``tool`` and boundary ``nodes`` (:mod:`.contact`).

        Parameters
        ----------
        tool : RigidPlane, RigidCircle, RigidSphere, RigidCylinder or RigidPolyline
        nodes : array of int
            Mesh node indices on the boundary.  Particles among them are
            taken at their nodal values :math:`\hat u_c = A_c d` (rows of
            :attr:`A`), their contact forces mapped back by :math:`A_c^T`
            (the transformation method); FE-type nodes as they are.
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
            node to node; or ``"constraint"``: the force that puts each node
            on the tool at the end of its step (kinematic, like LS-DYNA's
            rigid walls; lumped mass only, no ``penalty``): no penetration and
            no spring in the stable step, for impacts whose pressure would
            need a stiff spring (the Taylor bar).
        facet_points : int, optional
            Gauss points per facet of ``method="segment"`` (default 4).
        """
        if any(c.name == name for c in self.contacts):
            raise InputValueError(f"add_contact: a contact named {name!r} exists already.")
        nodes = check_contact_arguments(self.nnodes, tool, nodes, friction, penalty)
        cls = contact_method(method)
        ct = cls(ContactView.of(self), tool, nodes, friction, penalty, name, facet_points)
        check_start_outside(ct, self.mesh.p[:, ct.nodes].T + ct.nodal(self.d), self.t)
        ct.estimated(self.d)
        self.contacts.append(ct)
        self.stable_step.forget()
        return ct

    def add_force(self, f, amplitude=None):
        """An external load ``f`` times ``amplitude(t)`` (default 1).

        ``f``: a global vector of length N (scikit-fem numbering), or an
        array ``(dim, nnodes)`` (as ``u[basis.nodal_dofs]``) or ``(nnodes,
        dim)``, finite; ``amplitude``: a function of time returning one
        finite number (checked at every call)."""
        f = self.dof_map.to_nodes(f, "add_force: f")
        if amplitude is not None:
            amplitude = TimeFunction("add_force: amplitude", amplitude, ((),),
                                     "one real number (the load's factor at t)")
            amplitude.validate(self.t)
        self.loads.append((f, amplitude))

    def coefficients(self, nodal):
        """Coefficients :math:`d = A^{-1}\\hat u` of nodal values (nnodes, dim)."""
        return self.nodal_map.coefficients(nodal)

    def nodal(self, d):
        """Nodal values :math:`\\hat u = A d` (eq. 13) of coefficients (nnodes, dim)."""
        return self.nodal_map.nodal(d)

    def to_vector(self, a):
        """A node-by-node array (nnodes, dim) as a global vector of length N."""
        return self.dof_map.from_nodes(a)

    def set_initial_velocity(self, v):
        """Initial nodal velocities (length N, scikit-fem numbering; or ``(dim,
        nnodes)`` as ``u[basis.nodal_dofs]``, or ``(nnodes, dim)``), finite;
        converted to coefficients with :math:`A^{-1}`."""
        self.vel = self.coefficients(self.dof_map.to_nodes(v, "set_initial_velocity"))

    def set_initial_displacement(self, u):
        """Initial nodal displacements (as :meth:`set_initial_velocity`);
        stress-free reference kept."""
        self.d = self.coefficients(self.dof_map.to_nodes(u, "set_initial_displacement"))

    # -- forces and the stable step ------------------------------------------------

    def internal_force(self, d=None, probe=True):
        """Internal force (nnodes, dim) at coefficients ``d`` (default: the
        current state).  ``probe=True`` leaves the history untouched."""
        d = self.d if d is None else d
        f = np.zeros((self.nnodes, self.dim))
        internal_force_into(self.zone_forces, d, f, probe, self.t)
        return f

    def stable_time_step(self, maxiter=40, tol=1e-3, f0=None, focus=None):
        r"""Critical step :math:`2/\sqrt{\lambda_{max}(M^{-1}K)}` at the current
        state, no safety factor (:class:`.stable.StableStep`).  ``f0``: the
        internal force at the current state, if known (the run passes the one
        of its step: after the step's history update it equals the probe-mode
        force).  ``focus`` (nnodes,): weights of a random part added to the
        warm start (the run passes the cells whose frequency proxy has grown
        most), so that a new critical mode away from the last Ritz vector is in
        the Krylov space from the start."""
        return self.stable_step.estimate(self.d, self.fixed, maxiter, tol, f0, focus)

    # -- the time loop -------------------------------------------------------------

    def run(self, t_end, dt=None, safety=0.9, record=None, record_every=1, output=None,
            output_every=None, progress=True, unsafe_dt=False, reestimate_every=500,
            reestimate_strain=0.1, energy_tolerance=0.1, max_steps=None, dt_min=None,
            fold_check="error", fold_check_every=None, observers=()):
        r"""Advance the model from its current time to ``t_end``; returns a :class:`Result`.

        Parameters
        ----------
        t_end : float
        dt, safety, unsafe_dt, reestimate_every, reestimate_strain, dt_min
            The step control (:class:`~.run.StepControl` documents each): by
            default 0.9 times the stable step, re-estimated as the body
            deforms; a ``dt`` above the stable step is refused.
        record : dict, optional
            Name -> DOFs whose nodal displacement and internal force are sampled.
        record_every : int
            Steps between samples (energies are sampled with them).
        output : str, optional
            ``*.xdmf`` or ``*.pvd`` file written as the run goes, a frame every
            ``output_every`` steps (default: about 50 frames).
        progress : bool
            A tqdm progress bar (time, step, energy balance).
        energy_tolerance : float or None
            Stop with :class:`SimulationError` once the balance error exceeds
            it (:class:`~.record.EnergyCheck`).
        max_steps : int, optional
            Stop with :class:`SimulationError` after this many steps.
        fold_check, fold_check_every : {"error", "warn", "off"}, int
            What a fold does, steps between checks (20): :class:`~.distortion.FoldCheck`.
        observers : sequence of Observer
            Called after the built-in ones (:class:`~.record.Observer`).

        Raises
        ------
        InvertedElementError, StableStepCollapseError, SimulationError
            With ``.result``: everything recorded until the failure (output flushed).
        InputValueError, InputTypeError
            A bad argument (:data:`.inputs.RUN`), before anything runs.
        IncompleteRunError
            The last run stopped part-way (:func:`.state.run_guard`).
        """
        record, observers = check_run_arguments(self, locals()), check_observers(observers)
        control = _driver.StepControl(dt, safety, unsafe_dt, reestimate_every,
                                      reestimate_strain, dt_min)
        with run_guard(self.state, self.energy):
            return _driver.run(self, t_end, control, record, record_every, output,
                               output_every, progress, energy_tolerance, max_steps,
                               observers, fold_check, fold_check_every)
