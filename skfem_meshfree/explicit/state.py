"""The state of an explicit model between steps, and its energy account.

:class:`State` is everything the central difference carries from one step to
the next (node-by-node arrays, ``(nnodes, dim)``); :class:`EnergyAccount`
the three work integrals and the balance of :attr:`Result.energy`.
"""
from dataclasses import dataclass, field

import numpy as np

__all__ = ["State", "EnergyAccount"]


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
