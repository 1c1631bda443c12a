"""The explicit solver's run-time failures (FEBio's ``FEException``).

Each carries ``time`` and, once the run has flushed its output, ``result``:
the :class:`~skfem_meshfree.explicit.record.Result` recorded until the
failure.  All derive from :class:`skfem_meshfree.errors.MeshfreeError` and
from ``RuntimeError``.
"""
from ..errors import MeshfreeError

__all__ = ["SimulationError", "InvertedElementError", "StableStepCollapseError"]


class SimulationError(MeshfreeError, RuntimeError):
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
