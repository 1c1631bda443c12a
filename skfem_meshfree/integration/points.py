"""What every integration scheme returns: :class:`IntegrationPoints` (and
:class:`Smoothing` for the smoothed schemes), and the scheme names."""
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
