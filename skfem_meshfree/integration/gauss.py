"""Gauss integration of a meshfree zone on its background elements."""
import numpy as np

from . import IntegrationPoints


def gauss_points(basis):
    """The background element's Gauss rule on every cell of the zone.

    Uses the rule already chosen for ``basis`` (``basis.X``, ``basis.W`` from
    ``intorder``), so the points are those of a ``CellBasis`` on the same
    elements.
    """
    X, W = basis.X, basis.W
    tind = basis.tind
    x = basis.mapping.F(X, tind=tind)  # (dim, ncells, nq)
    dx = np.abs(basis.mapping.detDF(X, tind=tind)) * W[None, :]
    local = np.broadcast_to(X[:, None, :], (X.shape[0], len(tind), X.shape[1]))
    return IntegrationPoints(X=X, W=W, x=np.asarray(x), dx=dx,
                             local=local.reshape(X.shape[0], -1),
                             cells=np.repeat(tind, X.shape[1]))
