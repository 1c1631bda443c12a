r"""The central difference (leapfrog) step of eq. (18)-(19).

.. math::

    d_{n+1} = d_n + \Delta t_{n+1/2}\, v_{n+1/2}, \qquad
    a_{n+1} = M^{-1}(f_{ext} + f_{contact} - f_{int})(d_{n+1}), \qquad
    v_{n+3/2} = v_{n+1/2} + \tfrac12(\Delta t_{n+1/2} + \Delta t_{n+3/2})\, a_{n+1},

with the prescribed DOFs moved at their prescribed velocities, kinematic
contacts correcting the trial velocities, the reactions of the prescribed
DOFs and the trapezoidal work increments of :class:`.state.EnergyAccount`.
A step is :meth:`CentralDifference.advance` (the new position and its
forces) then :meth:`CentralDifference.finish` (accelerations, velocities,
work), so that a driver can choose the next step from the new forces in
between; :meth:`CentralDifference.step` does both.
"""
import numba
import numpy as np

from .errors import SimulationError
from .kinematics import prescribe_half
from .step_kernels import lumped_accelerations, lumped_finish, prescribed_values
from .zone_force import internal_force_into

__all__ = ["CentralDifference", "work"]


@numba.njit(cache=True)
def work(f0, f1, increment):
    """Trapezoidal work :math:`\\frac12 (f_0 + f_1) \\cdot \\Delta d`."""
    f0, f1, step = f0.reshape(-1), f1.reshape(-1), increment.reshape(-1)
    w = 0.0
    for i in range(len(step)):
        w += (f0[i] + f1[i]) * step[i]
    return 0.5 * w


class CentralDifference:
    """One-step integrator over a model's pieces.

    Parameters
    ----------
    zone_forces : list of ZoneForce
    mass : Mass
    fixed : ndarray of bool, (nnodes, dim)
        The prescribed DOFs.
    prescribed : list of Prescribed
    loads : list of (f (nnodes, dim), amplitude or None)
    contacts : list of ContactMethod
    energy : EnergyAccount
    monitor : bool
        Whether the force kernels also give each cell's frequency proxy.

    Notes
    -----
    With the lumped mass :meth:`finish` is two compiled calls
    (:mod:`.step_kernels`), the kinematic contacts' corrections between them;
    with the consistent mass the same operations run in numpy.
    """

    def __init__(self, zone_forces, mass, fixed, prescribed, loads, contacts, energy,
                 monitor=True):
        self.zone_forces, self.mass, self.fixed = zone_forces, mass, fixed
        self.prescribed, self.loads, self.contacts = prescribed, loads, contacts
        self.energy, self.monitor = energy, monitor
        dim = fixed.shape[1]
        self.fix = np.concatenate([pr.node * dim + pr.comp for pr in prescribed]
                                  ) if prescribed else np.zeros(0, dtype=np.int64)
        self.zeros = np.zeros(fixed.shape)
        self.f_int_new = np.zeros(fixed.shape)
        self.f_ext_new = self.zeros
        self.compiled = mass.kind == "lumped"
        self._work = np.zeros(4)
        self._is_velocity = np.array([pr.kind == "velocity" for pr in prescribed
                                      for _ in range(len(pr.node))], dtype=np.bool_)
        self._target = None  # the prescribed targets where none depends on time
        if all(pr.constant for pr in prescribed):
            self._target = self._targets(0.0, 0.0)

    def _targets(self, t, dt):
        """The prescribed flat DOFs' targets over [t, t + dt]: velocities at
        the midpoint, displacements at the end (:func:`.step_kernels.prescribed_values`)."""
        if not self.prescribed:
            return np.zeros(0)
        return np.ascontiguousarray(np.concatenate([
            pr.at(t + 0.5 * dt) if pr.kind == "velocity" else pr.at(t + dt)
            for pr in self.prescribed]), dtype=np.float64)

    def prescribed_velocities(self, d, t, dt):
        """The prescribed DOFs' velocities (nfix,) over [t, t + dt] from
        coefficients d at t (as :func:`.kinematics.prescribe_half` sets them)."""
        target = self._target if self._target is not None else self._targets(t, dt)
        out = np.empty(len(self.fix))
        prescribed_values(self.fix, self._is_velocity, target, d, dt, out)
        return out

    def external_force(self, t):
        """The loads at time t (nnodes, dim)."""
        f = np.zeros(self.fixed.shape)
        for load, amp in self.loads:
            f += load * (1.0 if amp is None else float(amp(t)))
        return f

    def contact_force(self, d, t, dt):
        """The contacts' forces at coefficients d, time t, over a step dt."""
        f = np.zeros(self.fixed.shape)
        for ct in self.contacts:
            ct.force(d, t, dt, f)
        return f

    def correct(self, d, t, v_half, a, dt_mid, dt, f_contact):
        """Kinematic contacts: their forces into ``f_contact`` and ``a``, from the
        trial velocities ``v_half + dt_mid a`` over the step ``dt``."""
        for ct in self.contacts:
            if ct.kinematic:
                ct.correct(d, t, v_half, a, dt_mid, dt, f_contact, self.mass.inverse(self.fixed))

    def accelerations(self, f_int, f_ext, f_contact):
        return self.mass.accelerations(f_int, f_ext, f_contact, self.fixed, bool(self.loads),
                                       bool(self.contacts))

    def start(self, state, dt_now, dt_contact=None, on_ready=None):
        """Initial accelerations and the first half-step velocity, for a first
        step ``dt_now`` (contacts over ``dt_contact``, default ``dt_now``);
        prescribed DOFs start at their prescribed velocity (no impulse).
        ``on_ready(state)`` is called once the state is complete, before the
        contact work of the first half step is booked."""
        dt_contact = dt_now if dt_contact is None else dt_contact
        t, d, fix = state.t, state.d, self.fix
        f_int = np.zeros(self.fixed.shape)
        internal_force_into(self.zone_forces, d, f_int, False, t, self.monitor)
        f_contact = self.contact_force(d, t, dt_contact)
        f_ext = self.external_force(t)
        a = self.accelerations(f_int, f_ext, f_contact)
        v = state.v.copy()
        prescribe_half(self.prescribed, v, d, t, dt_now)
        self.correct(d, t, v, a, 0.5 * dt_now, dt_now, f_contact)
        state.v = v
        v_half = v + 0.5 * dt_now * a
        prescribe_half(self.prescribed, v_half, d, t, dt_now)
        a_prescribed = (v_half.reshape(-1)[fix] - v.reshape(-1)[fix]) / (0.5 * dt_now)
        state.reactions = self.mass.reactions(fix, a, a_prescribed, f_int, f_ext, f_contact)
        state.f_int, state.f_ext, state.f_contact = f_int, f_ext, f_contact
        state.a, state.a_prescribed, state.v_half = a, a_prescribed, v_half
        if on_ready is not None:
            on_ready(state)
        if self.contacts:
            # the first half step: the step's trapezoid books f_contact . increment
            # with v_half; the mean velocity over it is (v + v_half) / 2 (an
            # impact at the start: a kinematic wall stops its nodes in it)
            self.energy.contact += 0.25 * dt_now * float(np.sum(f_contact * (v - v_half)))

    def advance(self, state, dt_now):
        """Move to t + dt_now: the new coefficients, the internal force there
        (into :attr:`f_int_new`, history updated) and the loads
        (:attr:`f_ext_new`)."""
        increment = dt_now * state.v_half
        state.d += increment
        state.t += dt_now
        state.steps += 1
        state.increment = increment
        f_int = self.f_int_new
        f_int[:] = 0.0
        internal_force_into(self.zone_forces, state.d, f_int, False, state.t, self.monitor)
        self.f_ext_new = self.external_force(state.t) if self.loads else self.zeros

    def finish(self, state, dt_now, dt_next, dt_contact=None, full=True):
        """Complete the step :meth:`advance` began: contact forces (over
        ``dt_contact``, default ``dt_next``), accelerations, the velocity over
        the next step ``dt_next``, reactions and work; with ``full`` also the
        velocity at t (``state.v``)."""
        dt_contact = dt_next if dt_contact is None else dt_contact
        t, d, fix, energy = state.t, state.d, self.fix, self.energy
        f_int, f_ext = self.f_int_new, self.f_ext_new
        f_contact = self.contact_force(d, t, dt_contact) if self.contacts else self.zeros
        if self.compiled:
            self._finish_compiled(state, dt_now, dt_next, full, f_int, f_ext, f_contact)
            return
        a = self.accelerations(f_int, f_ext, f_contact)
        dt_mid = 0.5 * (dt_now + dt_next)
        v_half = state.v_half
        self.correct(d, t, v_half, a, dt_mid, dt_next, f_contact)
        v_half_new = v_half + dt_mid * a
        prescribe_half(self.prescribed, v_half_new, d, t, dt_next)
        a_prescribed = (v_half_new.reshape(-1)[fix] - v_half.reshape(-1)[fix]) / dt_mid
        reactions = self.mass.reactions(fix, a, a_prescribed, f_int, f_ext, f_contact)
        increment = state.increment
        dw = work(state.f_int, f_int, increment)
        if not np.isfinite(dw):
            raise SimulationError(f"non-finite internal force at t = {t:.6g} "
                                  f"(step {state.steps}).", time=t)
        energy.internal += dw
        energy.external += 0.5 * float((state.reactions + reactions) @ increment.reshape(-1)[fix])
        if self.loads:
            energy.external += work(state.f_ext, f_ext, increment)
        if self.contacts:
            energy.contact += work(state.f_contact, f_contact, increment)
        if full:
            v = v_half + 0.5 * dt_now * a
            v.reshape(-1)[fix] = v_half.reshape(-1)[fix] + 0.5 * dt_now * a_prescribed
            state.v = v
        self.f_int_new, state.f_int = state.f_int, f_int
        state.f_ext, state.f_contact, state.reactions = f_ext, f_contact, reactions
        state.v_half, state.a, state.a_prescribed = v_half_new, a, a_prescribed

    def _finish_compiled(self, state, dt_now, dt_next, full, f_int, f_ext, f_contact):
        """:meth:`finish` after the contact forces, in one compiled call."""
        t, energy, w = state.t, self.energy, self._work
        loads, contacts = bool(self.loads), bool(self.contacts)
        a = lumped_accelerations(f_int, f_ext, f_contact, self.mass.inverse(self.fixed),
                                 loads, contacts)
        if contacts:
            self.correct(state.d, t, state.v_half, a, 0.5 * (dt_now + dt_next), dt_next,
                         f_contact)
        vp = self.prescribed_velocities(state.d, t, dt_next)
        v_half_new, a_prescribed, reactions, v = lumped_finish(
            a, f_int, f_ext, f_contact, self.mass.lumped, state.v_half, self.fix, vp,
            state.f_int, state.f_ext, state.f_contact, state.reactions, state.increment,
            dt_now, dt_next, loads, contacts, full, w)
        if not np.isfinite(w[0]):
            raise SimulationError(f"non-finite internal force at t = {t:.6g} "
                                  f"(step {state.steps}).", time=t)
        energy.internal += float(w[0])
        energy.external += float(w[1])
        if self.loads:
            energy.external += float(w[2])
        if self.contacts:
            energy.contact += float(w[3])
        if full:
            state.v = v
        self.f_int_new, state.f_int = state.f_int, f_int
        state.f_ext, state.f_contact, state.reactions = f_ext, f_contact, reactions
        state.v_half, state.a, state.a_prescribed = v_half_new, a, a_prescribed

    def step(self, state, dt_now, dt_next, dt_contact=None, full=True):
        """One whole step: :meth:`advance` by ``dt_now``, then :meth:`finish`."""
        self.advance(state, dt_now)
        self.finish(state, dt_now, dt_next, dt_contact, full)
