"""The run driver: the time loop around :class:`.integrator.CentralDifference`.

:func:`run` checks the arguments, makes the first stable-step estimate,
starts the integrator, then steps to ``t_end``: after each new position the
:class:`StepControl` predicts or re-estimates the stable step and chooses the
next one; the observers (:mod:`.record`, the output writer) sample, check
and write.  Any failure flushes the output; a :class:`SimulationError`
carries the :class:`~.record.Result` recorded until then (FEBio's
``FEAnalysis::Solve`` with its callbacks and ``FETimeStepController``).
"""
import logging
import time as _time

import numpy as np

from .distortion import FoldCheck
from .errors import SimulationError
from .inputs import RUN
from .integrator import CentralDifference
from .kinematics import dof_array
from .output import FrameWriter
from .record import EnergyCheck, Observer, Progress, Recorder
from .stable import StepFollower, collapse_error

logger = logging.getLogger(__name__)

__all__ = ["StepControl", "run"]


class StepControl:
    """The step of a run (FEBio's time-step controller): the arguments of
    :meth:`Model.run` that choose the step.

    Parameters
    ----------
    dt : float, optional
        Fixed step; default ``safety`` times the stable step, re-estimated
        as the mesh deforms (see ``reestimate_strain``).  A ``dt`` above
        the stable step (at the start or at a re-estimate) is refused with
        ``ValueError`` / :class:`SimulationError` unless ``unsafe_dt=True``.
    safety : float
        Factor on the stable step (0 < safety <= 1).
    unsafe_dt : bool
        Accept a ``dt`` above the stable step.
    reestimate_every : int
        Most steps between stable-step estimates.
    reestimate_strain : float or None
        Between estimates the stable step is predicted every step from
        each cell's frequency proxy (:class:`.stable.StepFollower`).
        With ``dt=None`` the step is ``safety`` times the prediction; a
        new estimate is made once the prediction has fallen by this
        fraction since the last one, and, with a given ``dt``, as soon
        as ``dt`` exceeds the prediction (a ``dt`` above the new
        estimate stops the run).  ``None`` (or ``inf``): no prediction,
        estimates every ``reestimate_every`` steps only.  Either way a
        new estimate is also made once a contact's springs have grown by
        5% since the last (``needs_reestimate`` of the contact method).
    dt_min : float, optional
        Stop with :class:`StableStepCollapseError` once the stable step
        (as predicted between estimates, or estimated) falls below
        ``dt_min`` times its first estimate, e.g. 0.01: LS-DYNA's DTMIN.
        Default: no such limit.

    Notes
    -----
    After :meth:`begin`: ``step`` (the step in use), ``auto``, ``first`` (the
    first estimate), ``estimates`` (every ``(time, step, dt_crit)``) and
    ``follower`` (:class:`.stable.StepFollower`).
    """

    def __init__(self, dt=None, safety=0.9, unsafe_dt=False, reestimate_every=500,
                 reestimate_strain=0.1, dt_min=None):
        args = dict(dt=dt, safety=safety, unsafe_dt=unsafe_dt, reestimate_every=reestimate_every,
                    reestimate_strain=reestimate_strain, dt_min=dt_min)
        for name, value in args.items():  # the declared checks (a direct caller's too)
            RUN[name].check(name, value)
        self.dt, self.safety, self.unsafe_dt = dt, safety, unsafe_dt
        self.reestimate_every, self.reestimate_strain = reestimate_every, reestimate_strain
        self.dt_min = dt_min
        self.step = self.first = self.follower = self.t_end = None
        self.auto = dt is None
        self.estimates = []

    def begin(self, t, t_end, dt_crit):
        """The first step from the first estimate ``dt_crit`` at time t."""
        self.t_end = t_end
        self.estimates = [(t, 0, dt_crit)]
        if self.auto:
            step = self.safety * dt_crit
        else:
            step = float(self.dt)
            if step > dt_crit and not self.unsafe_dt:
                raise ValueError(
                    f"dt={step:.4g} exceeds the stable step {dt_crit:.4g} of this model "
                    f"(2/sqrt(lambda_max(M^-1 K))); use dt <= {dt_crit:.4g} (e.g. "
                    f"{0.9 * dt_crit:.4g}), dt=None, or unsafe_dt=True.")
        if not np.isfinite(step):
            raise ValueError("the stable step is infinite (no stiffness on free DOFs); "
                             "give dt.")
        self.step, self.first = step, dt_crit
        self.follower = StepFollower(dt_crit, self.safety, self.reestimate_strain,
                                     self.reestimate_every)

    def next_step(self, t):
        """The step from t: the step in use, the last one shortened to end at t_end."""
        rem = self.t_end - t
        return rem if 0.0 < rem < 1.5 * self.step else self.step

    def adjust(self, t, nstep, dt_now, omegas, contacts, estimate, focus):
        """At the new state (after step ``nstep`` of ``dt_now``): the predicted
        step (``omegas``: the zones' proxies), a new estimate where due
        (``estimate(focus)``; ``focus()`` its warm start's weights), the step
        in use.  Returns the predicted stable step where it fell below
        ``dt_min`` times the first estimate, else ``None``."""
        follow = self.follower
        factor = follow.factor(omegas) if follow.monitor else 1.0
        if follow.due(factor, nstep, self.step, self.auto) or any(
                ct.needs_reestimate() for ct in contacts):
            # warm re-estimates: a short Krylov space; theta + rho stays an
            # upper bound of lambda_max, the step at most 0.5% smaller
            dt_crit = estimate(focus() if follow.monitor else None)
            self.estimates.append((t, nstep, dt_crit))
            follow.estimated(dt_crit, nstep, dt_now, omegas if follow.monitor else None)
            factor = 1.0
            if not self.auto and self.step > dt_crit and not self.unsafe_dt:
                raise SimulationError(
                    f"dt={self.step:.4g} exceeds the re-estimated stable step "
                    f"{dt_crit:.4g} at t = {t:.6g}; use dt=None (follows the "
                    "estimate) or a smaller dt.", time=t)
        if self.auto:
            self.step = self.safety * follow.dt_est * factor
        if self.dt_min is not None and follow.dt_est * factor < self.dt_min * self.first:
            return follow.dt_est * factor
        return None


def _probes(model, record):
    """name -> (node, comp, rows of A) of the recorded DOFs."""
    probes = {}
    for name, dofs in dict(record or {}).items():
        flat = dof_array(dofs, model.N) if not isinstance(dofs, np.ndarray) else \
            np.asarray(dofs, dtype=np.int64).ravel()
        node, comp = model.dof_map.node_comp(flat)
        probes[name] = (node, comp, model.A[node])
    return probes


class _VelocityAtFrames(Observer):
    """Without output, the full-step velocity is still made every ``every`` steps,
    as where frames are written: the state a failed run keeps does not depend on
    whether it wrote output."""

    needs_velocity = True

    def __init__(self, every):
        self.every = every


def _observers(model, control, t_end, recorder, energy_tolerance, output, output_every,
               progress):
    """The run's observers in their order: sample, check, write, show."""
    nsteps_est = int(np.ceil((t_end - model.t) / control.step))
    if output_every is None:
        output_every = max(1, nsteps_est // 50)
    observers = [recorder, EnergyCheck(recorder, energy_tolerance)]
    if output is not None:
        observers.append(FrameWriter(output, model.mesh, output_every, model.nodal,
                                     model.zone_forces))
    else:  # the full velocity at the frames' steps all the same (what a failure keeps)
        observers.append(_VelocityAtFrames(output_every))
    if progress:
        observers.append(Progress(model.t, t_end, recorder))
    return observers


def run(model, t_end, control, record=None, record_every=1, output=None, output_every=None,
        progress=True, energy_tolerance=0.1, max_steps=None, observers=(), fold_check="error",
        fold_check_every=None):
    """Advance ``model`` from its time to ``t_end`` under ``control``
    (:class:`StepControl`); the other arguments as :meth:`Model.run` takes
    them, plus ``observers`` called after the built-in ones (the fold check,
    :class:`~.distortion.FoldCheck`, first of all).  Returns the
    :class:`~.record.Result`."""
    if not t_end > model.t:
        raise ValueError(f"t_end={t_end!r} must be later than the model's time {model.t}.")
    probes = _probes(model, record)
    wall0 = _time.perf_counter()
    control.begin(model.t, t_end, model.stable_time_step())
    recorder = Recorder(record_every, probes, model.contacts, model.mass, model.energy)
    fold = FoldCheck(model.zone_forces, fold_check, fold_check_every)
    observers = [fold] + _observers(model, control, t_end, recorder, energy_tolerance, output,
                                    output_every, progress) + list(observers)
    model.stable_step.follower = control.follower
    state = model.state
    state.steps = 0
    stepper = CentralDifference(model.zone_forces, model.mass, model.fixed, model.prescribed,
                                model.loads, model.contacts, model.energy,
                                control.follower.monitor)

    def result():
        return recorder.result(state, model.nodal, model.dof_map.from_nodes, model.zone_forces,
                               steps=state.steps, stable_dt=control.estimates,
                               wall_time=_time.perf_counter() - wall0,
                               added_mass=model.added_mass,
                               output=None if output is None else str(output),
                               distortion=fold.history if fold.zones else {})
    try:
        _loop(model, state, stepper, control, observers, t_end, max_steps)
    except BaseException as err:
        for obs in observers:  # each one, whatever the others do; the error stays
            try:
                obs.on_failure(state, err)
            except Exception:  # noqa: BLE001
                logger.warning("observer %r failed after a failed run", obs, exc_info=True)
        if isinstance(err, SimulationError):
            err.result = result()
        raise
    for obs in observers:
        obs.on_end(state)
    res = result()
    logger.info("run: %d steps to t = %.6g in %.2f s, final energy balance %.2e",
                state.steps, state.t, res.wall_time, res.energy["balance"][-1])
    return res


def _loop(model, state, stepper, control, observers, t_end, max_steps):
    """Start the integrator and step to ``t_end``, calling the observers."""
    follow = control.follower
    state.dt = control.step
    dt_now = control.next_step(state.t)

    def ready(state):
        for obs in observers:
            obs.on_start(state)
    stepper.start(state, dt_now, control.step, on_ready=ready)
    omegas = [zf.proxies for zf in model.zone_forces] if follow.monitor else None
    if follow.monitor:
        follow.calibrate(omegas)
    cells = [zf.table.cell[::zf.table.nq] for zf in model.zone_forces]

    def estimate(focus):  # the force of this step is the probe force at this state
        return model.stable_time_step(maxiter=15, tol=1e-2, f0=stepper.f_int_new, focus=focus)

    def focus():
        return follow.focus(omegas, model.mesh.t, cells, model.nnodes)
    due = [(obs, obs.every, obs.needs_velocity) for obs in observers if obs.every]
    while state.t < t_end - 1e-12 * control.step:
        if max_steps is not None and state.steps >= max_steps:
            raise SimulationError(f"max_steps={max_steps} reached at t = {state.t:.6g}.",
                                  time=state.t)
        stepper.advance(state, dt_now)
        nstep = state.steps
        collapse = control.adjust(state.t, nstep, dt_now, omegas, model.contacts, estimate,
                                  focus)
        state.dt = control.step
        if collapse is not None:
            raise collapse_error(follow, omegas, cells, model.mesh, collapse, control.first,
                                 control.dt_min, state.t, nstep)
        dt_next = control.next_step(state.t)
        last = state.t >= t_end - 1e-12 * control.step
        full = False
        for _obs, every, velocity in due:
            if velocity and (last or nstep % every == 0):
                full = True
                break
        stepper.finish(state, dt_now, dt_next, control.step, full)
        dt_now = dt_next
        for obs, every, _velocity in due:
            if last or nstep % every == 0:
                obs.on_sample(state)
