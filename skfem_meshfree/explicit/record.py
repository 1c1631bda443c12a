"""What a run records: :class:`Result`, and the observers that fill it.

An observer of :func:`.run.run` has ``every`` (steps between its
``on_sample`` calls, also called at the last step; ``None``: never),
``needs_velocity`` (whether ``on_sample`` reads ``state.v``) and
``on_start(state)``, ``on_sample(state)``, ``on_failure(state, error)``,
``on_end(state)``: FEBio's callbacks.  :class:`Recorder` samples energies,
DOF series and contact series; :class:`EnergyCheck` stops a run whose
energy balance fails; :class:`Progress` shows a tqdm bar.
"""
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputTypeError
from .errors import SimulationError

__all__ = ["Result", "Series", "Observer", "Recorder", "EnergyCheck", "Progress"]

#: Energies at most this times the largest energy of the run are round-off:
#: the energy balance is 0 there, and :class:`EnergyCheck` does not test it.
ROUNDOFF = 1e-6


def above_roundoff(scale, largest):
    """Whether energies of size ``scale`` (array or float) are above round-off
    where the largest energy is ``largest``."""
    return scale > ROUNDOFF * largest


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
        It is 0 at the samples where every one of these energies is at
        round-off level, i.e. where their largest so far is at most
        ``ROUNDOFF`` (1e-6) times their largest over the whole run, the guard
        of the ``energy_tolerance`` check: a run that starts at rest reports
        0 there, not the ratio of two round-off numbers.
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
    distortion : dict of ndarray
        The fold check's history, one entry per check
        (:class:`~.distortion.FoldCheck`: ``"time"``, ``"step"``,
        ``"min_ratio"``, ``"min_det_F"``, ``"folded_cells"``, ``"zone_min"``,
        ``"uncertified"``); empty with ``fold_check="off"``.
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
    distortion: dict = field(default_factory=dict)


@dataclass
class Series:
    """The sampled energies and steps of a run, one entry per sample."""

    time: list = field(default_factory=list)
    kinetic: list = field(default_factory=list)
    internal: list = field(default_factory=list)
    external: list = field(default_factory=list)
    contact: list = field(default_factory=list)
    balance: list = field(default_factory=list)
    scale: list = field(default_factory=list)
    dt: list = field(default_factory=list)


class Observer:
    """The observer interface (all calls optional to override)."""

    every = None
    needs_velocity = False

    def on_start(self, state):
        """The initial state is complete (before the first step)."""

    def on_sample(self, state):
        """A step ended where ``every`` asks for a call."""

    def on_failure(self, state, error):
        """The run stops with ``error`` (any exception)."""

    def on_end(self, state):
        """The run reached ``t_end``."""


class Recorder(Observer):
    """Samples energies, recorded DOFs and contact series every ``every`` steps.

    ``probes``: name -> (node, comp, rows of A at node), the DOFs whose nodal
    displacement and internal force are recorded; ``mass`` gives the kinetic
    energy, ``energy`` the work integrals (:class:`.state.EnergyAccount`)."""

    needs_velocity = True

    def __init__(self, every, probes, contacts, mass, energy):
        self.every = every
        self.probes, self.contacts, self.mass, self.energy = probes, contacts, mass, energy
        self.series = Series()
        self.displacement = {k: [] for k in probes}
        self.force = {k: [] for k in probes}
        names = [ct.name for ct in contacts]
        self.contact_force = {k: [] for k in names}
        self.tool_position = {k: [] for k in names}
        self.penetration = {k: [] for k in names}
        self.touching = {k: [] for k in names}
        self.last_balance, self.last_scale = 0.0, 0.0

    def sample(self, state, f_int):
        """Book one sample of ``state`` with internal force ``f_int``."""
        v = state.v
        kinetic = 0.5 * float(np.sum(v * self.mass.times(v)))
        bal, scale = self.energy.balance(kinetic)
        en, s = self.energy, self.series
        s.time.append(state.t)
        s.kinetic.append(kinetic)
        s.internal.append(en.internal)
        s.external.append(en.external)
        s.contact.append(en.contact)
        s.balance.append(bal)
        s.scale.append(scale)
        s.dt.append(state.dt)
        for k, (node, comp, rows) in self.probes.items():
            self.displacement[k].append((rows @ state.d)[np.arange(len(node)), comp])
            self.force[k].append(f_int[node, comp])
        for ct in self.contacts:
            self.contact_force[ct.name].append(ct.force_on_tool.copy())
            self.tool_position[ct.name].append(ct.tool.position(state.t))
            self.penetration[ct.name].append(ct.penetration)
            self.touching[ct.name].append(ct.touching)
        self.last_balance, self.last_scale = bal, scale

    def on_start(self, state):
        self.sample(state, state.f_int)

    def on_sample(self, state):
        self.sample(state, state.f_int)

    def on_failure(self, state, error):
        if not isinstance(error, SimulationError):
            return
        s = self.series
        if not s.time or s.time[-1] != state.t:
            try:
                self.sample(state, np.zeros(state.d.shape))
            except Exception:  # noqa: BLE001 - keep the original error
                pass

    def result(self, state, nodal, from_nodes, zone_forces, **extra):
        """The :class:`Result` of what was recorded; ``extra``: ``steps``,
        ``stable_dt``, ``wall_time``, ``added_mass``, ``output``, ``distortion``."""
        s = self.series
        energy = {k: np.array(getattr(s, k)) for k in
                  ("kinetic", "internal", "external", "contact", "balance")}
        scale = np.array(s.scale, dtype=np.float64)
        finite = scale[np.isfinite(scale)]  # a run that blew up keeps its samples
        if finite.size:  # round-off energies: no balance (see Result.energy)
            energy["balance"][scale <= ROUNDOFF * finite.max()] = 0.0
        return Result(
            time=np.array(s.time),
            energy=energy,
            displacement={k: np.array(v) for k, v in self.displacement.items()},
            force={k: np.array(v) for k, v in self.force.items()},
            u=from_nodes(nodal(state.d)), v=from_nodes(nodal(state.v)),
            plastic_strain=[zf.hist[:, 6].copy() for zf in zone_forces],
            von_mises=[zf.vm.copy() for zf in zone_forces], dt=np.array(s.dt),
            contact_force={k: np.array(v) for k, v in self.contact_force.items()},
            tool_position={k: np.array(v) for k, v in self.tool_position.items()},
            contact_penetration={ct.name: ct.max_penetration for ct in self.contacts},
            contact_penetration_history={k: np.array(v) for k, v in self.penetration.items()},
            contact_nodes={k: np.array(v, dtype=np.int64) for k, v in self.touching.items()},
            **extra)


def check_observers(observers):
    """``Model.run(observers=...)``: a sequence of :class:`Observer` instances;
    returns them as a list."""
    if isinstance(observers, Observer):
        observers = [observers]
    try:
        out = list(observers)
    except TypeError:
        raise InputTypeError(f"observers={observers!r}: give a list of Observer instances "
                             "(skfem_meshfree.explicit.record.Observer).") from None
    for obs in out:
        if not isinstance(obs, Observer):
            raise InputTypeError(f"observers: {obs!r} is not an Observer; subclass "
                                 "skfem_meshfree.explicit.record.Observer (every, "
                                 "on_start, on_sample, on_end, on_failure).")
    return out


class EnergyCheck(Observer):
    """Stops the run with :class:`SimulationError` once the energy balance of
    ``recorder``'s last sample exceeds ``tolerance`` (``None``: never), once
    the energies are above round-off, from the 10th step after they first
    rose above zero (:data:`SETTLE_STEPS`): a body at rest set in motion by an
    impulse (a tool's first touch) has, for a few steps, a kinetic energy that
    the trapezoidal work books a step late, an imbalance of the order of the
    energies of those steps that the growing energies then dilute."""

    #: Steps after the energies first rise above zero before the check applies.
    SETTLE_STEPS = 10

    def __init__(self, recorder, tolerance):
        self.every = recorder.every
        self.recorder, self.tolerance = recorder, tolerance
        self.largest = 0.0
        self.onset = None  # the step at which the energies first rose above zero

    def on_start(self, state):
        if self.recorder.last_scale > 0.0:  # a run that starts in motion (or loaded)
            self.onset = state.steps

    def on_sample(self, state):
        bal, scale = self.recorder.last_balance, self.recorder.last_scale
        self.largest = max(self.largest, scale)
        if self.onset is None and scale > 0.0:
            self.onset = state.steps
        if (self.tolerance is not None and bal > self.tolerance
                and above_roundoff(scale, self.largest)
                and state.steps > self.onset + self.SETTLE_STEPS):
            raise SimulationError(
                f"energy balance error {bal:.3g} > energy_tolerance="
                f"{self.tolerance} at t = {state.t:.6g} (step {state.steps}): the "
                "run is unstable or the step too large.", time=state.t)


class Progress(Observer):
    """A tqdm bar over the simulated time, from ``t_start`` to ``t_end``
    (the fraction shown is t / t_end), with the step and the energy balance.

    The bar's clock starts after the first step, whose time is mostly the
    compilation of the kernels: the time left is estimated from the steps
    that follow, not from that one, nor from an estimated number of steps
    (the stable step changes during a run)."""

    every = 1
    #: the bar's layout: simulated time done and to do, wall time, postfix
    bar_format = ("{l_bar}{bar}| t = {n:.4g} of {total:.4g} "
                  "[{elapsed}<{remaining}{postfix}]")

    def __init__(self, t_start, t_end, recorder):
        from tqdm.auto import tqdm  # optional: only for progress=True
        self.bar = tqdm(total=float(t_end), initial=float(t_start), leave=False,
                        bar_format=self.bar_format)
        self.recorder, self.first = recorder, True

    def on_sample(self, state):
        if self.first:  # leave the first step's compile time out of the estimate
            self.bar.unpause()
            self.first = False
        self.bar.update(min(state.t, self.bar.total) - self.bar.n)
        if state.steps % 100 == 0:
            self.bar.set_postfix({"step": state.steps,
                                  "balance": f"{self.recorder.series.balance[-1]:.2e}"})

    def on_failure(self, state, error):
        self.bar.close()

    def on_end(self, state):
        self.bar.close()
