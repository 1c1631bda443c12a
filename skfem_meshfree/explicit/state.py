"""The state of an explicit model between steps, and its energy account.

:class:`State` is everything the central difference carries from one step to
the next (node-by-node arrays, ``(nnodes, dim)``); :class:`EnergyAccount`
the three work integrals and the balance of :attr:`Result.energy`;
:func:`run_guard` keeps a run from starting on a state that a stopped run
left between two instants.
"""
from contextlib import contextmanager
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..errors import IncompleteRunError

__all__ = ["State", "EnergyAccount", "run_guard"]


def _empty():
    return np.zeros((0, 0))


@dataclass(eq=False)
class State:
    """The model's state at time ``t``.

    Attributes
    ----------
    t : float
    d : ndarray, (nnodes, dim)
        Coefficients (eq. 13) at t.
    v : ndarray, (nnodes, dim)
        Velocity at t (the run brings it up to date where it samples, writes
        a frame or ends).
    v_half : ndarray
        Velocity over the step into t + dt (the leapfrog's half step).
    a : ndarray
        Accelerations at t.
    f_int, f_ext, f_contact : ndarray
        Internal, external and contact forces at t.
    increment : ndarray
        The step's displacement increment, from the previous state to t.
    reactions : ndarray, (nfix,)
        Forces on the prescribed DOFs (flat indices ``fix``), and
    a_prescribed : ndarray, (nfix,)
        their accelerations at t.
    steps : int
        Steps taken by the current run.
    dt : float
        The step in use (at the last sample: :attr:`Result.dt`).
    stopped : str or None
        Why the state is not of one instant (a run stopped part-way through
        a step), else ``None``: :func:`run_guard`.
    """

    t: float
    d: np.ndarray
    v: np.ndarray
    v_half: np.ndarray = field(default_factory=_empty)
    a: np.ndarray = field(default_factory=_empty)
    f_int: np.ndarray = field(default_factory=_empty)
    f_ext: np.ndarray = field(default_factory=_empty)
    f_contact: np.ndarray = field(default_factory=_empty)
    increment: np.ndarray = field(default_factory=_empty)
    reactions: np.ndarray = field(default_factory=_empty)
    a_prescribed: np.ndarray = field(default_factory=_empty)
    steps: int = 0
    dt: float = 0.0
    stopped: str | None = None


@dataclass
class EnergyAccount:
    r"""The energies of a model over all its runs.

    ``internal``, ``external`` (loads and prescribed motion) and ``contact``
    (tools) are trapezoidal work integrals :math:`\sum \frac12 (f_n +
    f_{n+1}) \cdot \Delta d`; ``initial`` is the kinetic energy the body
    starts with and ``scale`` the largest energy seen so far.
    """

    internal: float = 0.0
    external: float = 0.0
    contact: float = 0.0
    initial: float | None = None
    scale: float = 0.0

    def balance(self, kinetic):
        r"""Book a sample of kinetic energy; returns ``(balance, scale)``:
        :math:`|E_{kin} + E_{int} - W_{ext} - W_{contact} - E_0|` over the
        running largest of the energies (see :attr:`Result.energy`)."""
        if self.initial is None:
            self.initial = kinetic  # the energy the body starts with
        ei, we, wc, e0 = self.internal, self.external, self.contact, self.initial
        self.scale = scale = max(self.scale, kinetic, abs(ei), abs(we), abs(wc), e0)
        bal = abs(kinetic + ei - we - wc - e0) / scale if scale > 0 else 0.0
        return bal, scale


@contextmanager
def run_guard(state, energy):
    """Around one run from ``state`` (with its ``energy`` account).

    A run that stops with any exception (``KeyboardInterrupt``, a
    :class:`~.errors.SimulationError`, an error in a user's function) after
    its time advanced leaves the state between two instants: the time and
    displacements of one, the velocities (brought up to date only where the
    run samples) and history of others.  The state is then marked
    (``state.stopped``) and the next run refuses it with
    :class:`~skfem_meshfree.errors.IncompleteRunError`, saying why.  A run
    that stops before its time advanced puts back the displacements,
    velocities and energies it started from, so that one may run again (e.g.
    with a smaller ``dt``).
    """
    if state.stopped:
        raise IncompleteRunError(state.stopped)
    t0, d0, v0, e0 = state.t, state.d.copy(), state.v.copy(), replace(energy)
    try:
        yield
    except BaseException as err:
        if state.t == t0:
            state.d[...] = d0  # in place: the array others may hold
            state.v = v0
            for f in fields(energy):
                setattr(energy, f.name, getattr(e0, f.name))
        else:
            why = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
            state.stopped = (
                f"the last run stopped at t = {state.t:.6g} (step {state.steps}) with "
                f"{why[:200]}, part-way through a step: the model's time and displacements "
                "have advanced, its velocities and history are not of the same instant, so a "
                "run from here would start wrong. Build the model again to run it further "
                "(a SimulationError's .result holds what the stopped run recorded).")
        raise
