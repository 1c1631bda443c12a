"""Integration schemes of a meshfree zone.

Each scheme returns :class:`IntegrationPoints`: the points of every cell of the
zone, their weights and their local coordinates in the background element.

- ``"gauss"``: the background element's Gauss rule (:mod:`.gauss`).  RK
  functions fail the linear patch test with it: it is the baseline.
- ``"lbi"``: the modified local boundary integration (:mod:`.lbi`): one
  smoothing cell per point of the element's low-order Gauss rule.
- ``"scni"``: stabilized conforming nodal integration (:mod:`.scni`): one
  point per node, its median-dual cell.

Smoothed schemes also return :class:`Smoothing`: the boundary quadrature of
every cell (:mod:`.pieces`), from which the shape functions give smoothed
gradients (eq. 15).

Every scheme reads a :class:`~skfem_meshfree.zones.Zone` (mesh, elements,
mapping) and its own parameters, not the basis.  Orientation: points and local
coordinates are point-major, ``(npoints, dim)``, points ordered cell by cell
(``nq`` per cell); only the reference rule ``X`` keeps scikit-fem's
``(dim, nq)``.
"""
import numpy as np

from .gauss import gauss_points
from .lbi import lbi_points
from .points import CELLWISE, SCHEMES, IntegrationPoints, Smoothing
from .scni import scni_points

__all__ = ["CELLWISE", "SCHEMES", "IntegrationPoints", "Smoothing", "integration_points"]


def integration_points(zone, scheme, *, rule=None, intorder=None, segment_points=2,
                       tind=None):
    """Integration points of ``zone`` (a :class:`~skfem_meshfree.zones.Zone`)
    for the named scheme.

    ``rule`` is the reference Gauss rule ``(X, W)`` of ``"gauss"``;
    ``intorder`` is only checked (it applies to ``"gauss"`` alone);
    ``segment_points`` is the smoothed schemes' rule per cell side;
    ``tind``, a subset of the zone's cells (schemes in :data:`CELLWISE`
    only), restricts the points to those cells.
    """
    if tind is not None and scheme not in CELLWISE:
        raise ValueError(f"integration={scheme!r} cannot be built for a subset of the "
                         f"zone's cells; only {CELLWISE} can.")
    if scheme == "gauss":
        return gauss_points(zone, *rule, tind=tind)
    if scheme in ("scni", "lbi"):
        if intorder is not None:
            raise ValueError(f"intorder applies to integration='gauss' only; "
                             f"integration={scheme!r} has a fixed rule.")
        if len(zone.tind if tind is None else tind) == 0:  # no cells: no points
            dim = zone.dim
            return IntegrationPoints(X=np.zeros((dim, 1)), W=np.ones(1),
                                     x=np.zeros((0, dim)), dx=np.zeros((0, 1)),
                                     local=np.zeros((0, dim)),
                                     cells=np.zeros(0, dtype=np.int64))
        if scheme == "lbi":
            return lbi_points(zone, segment_points, tind)
        return scni_points(zone, segment_points)
    raise ValueError(f"integration={scheme!r}; use one of {SCHEMES}.")
