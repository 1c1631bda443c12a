"""The explicit solver's run-time failures (FEBio's ``FEException``).

Each carries ``time`` and, once the run has flushed its output, ``result``:
the :class:`~skfem_meshfree.explicit.record.Result` recorded until the
failure.  All derive from :class:`skfem_meshfree.errors.MeshfreeError` and
from ``RuntimeError``.
"""
from ..errors import MeshfreeError, MeshfreeWarning

__all__ = ["SimulationError", "InvertedElementError", "StableStepCollapseError", "FoldWarning"]


class SimulationError(MeshfreeError, RuntimeError):
    """A run stopped before ``t_end``; ``.result`` holds what was recorded so far."""

    def __init__(self, message, result=None, time=None):
        super().__init__(message)
        self.result = result
        self.time = time


class InvertedElementError(SimulationError):
    """A map folded: the run stops (``Model.run(fold_check="error")``, the
    default; :mod:`~skfem_meshfree.explicit.distortion`).

    What was checked is ``kind``:

    * ``"corner"``: an FE cell's Jacobian, current over reference, at a
      corner (quadrilaterals, exact), at the cell (triangles, tetrahedra:
      det F, exact) or at a point of the {0, 1/2, 1} lattice (hexahedra, the
      corners among them);
    * ``"sample"``: det F of a meshfree zone's displacement interpolant at a
      sample point of a background cell, between the integration points;
    * ``"point"``: det F <= 0 (or not finite) at an integration point, where
      the stress update found it (the last resort, with every check off).

    Attributes ``time``, ``step``, ``zone`` (basis index), ``cell`` (mesh
    element), ``x`` (reference coordinates of the folded point), ``x_current``
    (its current position), ``value`` (the ratio or det F found), ``folded``
    (how many cells were folded at that check) and, for ``"point"``,
    ``point`` (index in the zone's point table)."""

    def __init__(self, message, result=None, time=None, zone=None, cell=None,
                 point=None, x=None, kind="point", x_current=None, value=None, step=None,
                 folded=None):
        super().__init__(message, result, time)
        self.zone, self.cell, self.point, self.x = zone, cell, point, x
        self.kind, self.x_current, self.value = kind, x_current, value
        self.step, self.folded = step, folded


class FoldWarning(MeshfreeWarning, RuntimeWarning):
    """A map folded in a run with ``fold_check="warn"``: at each check that
    finds cells no earlier check reported (per zone), the message of
    :class:`InvertedElementError` for the worst of them."""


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
