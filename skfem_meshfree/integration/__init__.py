"""Integration schemes of a meshfree zone.

Each scheme returns :class:`IntegrationPoints`: the points of every cell of the
zone, their weights and their local coordinates in the background element.

- ``"gauss"``: the background element's Gauss rule (:mod:`.gauss`).  RK
  functions fail the linear patch test with it: it is the baseline.
- ``"scni"`` and ``"lbi"`` (stabilized conforming nodal integration and the
  modified local boundary integration of the paper) are planned; asking for
  them raises ``NotImplementedError``.
"""
from dataclasses import dataclass

import numpy as np

SCHEMES = ("gauss", "scni", "lbi")


@dataclass
class IntegrationPoints:
    """Integration points of a zone, ``nq`` per cell.

    Attributes
    ----------
    X, W : ndarray
        Reference points ``(dim, nq)`` and weights ``(nq,)``.
    x : ndarray, (dim, ncells, nq)
        Global coordinates.
    dx : ndarray, (ncells, nq)
        Weights times Jacobians: the measure of each point.
    local : ndarray, (dim, ncells * nq)
        Local coordinates of each point in its cell, cell by cell.
    """

    X: np.ndarray
    W: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    local: np.ndarray


def integration_points(basis, scheme):
    """Integration points of ``basis``' zone for the named scheme."""
    if scheme == "gauss":
        from .gauss import gauss_points
        return gauss_points(basis)
    if scheme in ("scni", "lbi"):
        raise NotImplementedError(
            f"integration={scheme!r} is not implemented yet; use "
            "integration='gauss' (the background element's Gauss rule, set its "
            "order with intorder).")
    raise ValueError(f"integration={scheme!r}; use one of {SCHEMES}.")
