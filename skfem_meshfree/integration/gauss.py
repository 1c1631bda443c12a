"""Gauss integration of a meshfree zone on its background elements.

Points and local coordinates point-major, ``(npoints, dim)``.
"""
import numpy as np

from .points import IntegrationPoints


def cell_points(zone, X, tind=None):
    """Global coordinates (ncells * nq, dim) of reference points ``X`` (dim, nq)
    in the zone cells ``tind`` (default all), and their local coordinates, cell
    by cell."""
    tind = zone.tind if tind is None else tind
    x = np.asarray(zone.mapping.F(X, tind=tind))  # (dim, ncells, nq)
    local = np.tile(X.T, (len(tind), 1))
    return np.ascontiguousarray(x.reshape(X.shape[0], -1).T), local


def gauss_points(zone, X, W, tind=None):
    """The Gauss rule ``X`` (dim, nq), ``W`` (nq,) on the zone cells ``tind``
    (default every cell of the zone).

    The basis passes the rule chosen from ``intorder`` like ``CellBasis``, so
    the points are those of a ``CellBasis`` on the same elements.
    """
    tind = zone.tind if tind is None else tind
    x, local = cell_points(zone, X, tind)
    dx = np.abs(zone.mapping.detDF(X, tind=tind)) * W[None, :]
    return IntegrationPoints(X=X, W=W, x=x, dx=dx, local=local,
                             cells=np.repeat(tind, X.shape[1]))
