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
every cell (:mod:`.smoothing`), from which the shape functions give smoothed
gradients (eq. 15).

Every scheme reads a :class:`~skfem_meshfree.zones.Zone` (mesh, elements,
mapping) and its own parameters, not the basis.  Orientation: points and local
coordinates are point-major, ``(npoints, dim)``, points ordered cell by cell
(``nq`` per cell); only the reference rule ``X`` keeps scikit-fem's
``(dim, nq)``.
"""
from dataclasses import dataclass

import numpy as np

SCHEMES = ("gauss", "scni", "lbi")


@dataclass
class Smoothing:
    """Boundary quadrature of the smoothing cell of every integration point.

    Attributes
    ----------
    xb : ndarray, (nb, dim)
        Boundary quadrature points (each shared face's points once).
    cells : ndarray, (nb,)
        A zone element containing each of them.
    ptr, idx : ndarray
        Entries of point g: ``idx[ptr[g]:ptr[g+1]]`` index ``xb``.
    nw : ndarray, (nentries, dim)
        Outward normal times weight of each entry.
    local : ndarray or None, (nb, dim)
        Reference coordinates of ``xb`` in ``cells`` when known (else None).
    """

    xb: np.ndarray
    cells: np.ndarray
    ptr: np.ndarray
    idx: np.ndarray
    nw: np.ndarray
    local: np.ndarray | None = None


@dataclass
class IntegrationPoints:
    """Integration points of a zone, ``nq`` per cell.

    Attributes
    ----------
    X, W : ndarray
        Reference points ``(dim, nq)`` and weights ``(nq,)``.
    x : ndarray, (ncells * nq, dim)
        Global coordinates.
    dx : ndarray, (ncells, nq)
        Weights times Jacobians: the measure of each point.
    local : ndarray, (ncells * nq, dim)
        Local coordinates of each point in its background element.
    cells : ndarray, (ncells * nq,)
        The zone element containing each point (where it is evaluated).
    smoothing : Smoothing or None
        Boundary quadrature for smoothed gradients (None: point gradients).
    """

    X: np.ndarray
    W: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    local: np.ndarray
    cells: np.ndarray
    smoothing: Smoothing | None = None


#: Schemes whose points belong to one cell each, so that a zone's points can be
#: built for blocks of cells (:mod:`skfem_meshfree.blocks`); SCNI's nodal cells
#: span several elements.
CELLWISE = ("gauss", "lbi")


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
        from .gauss import gauss_points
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
            from .lbi import lbi_points
            return lbi_points(zone, segment_points, tind)
        from .scni import scni_points
        return scni_points(zone, segment_points)
    raise ValueError(f"integration={scheme!r}; use one of {SCHEMES}.")
