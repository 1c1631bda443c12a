r"""DOF <-> node maps, the nodal transform of eq. (13), prescribed motion.

The explicit unknowns are the coefficients d stored node by node,
``(nnodes, dim)``; scikit-fem numbers the same values as a vector of length
N.  :class:`DofMap` converts between the two; :class:`NodalMap` is the
scalar :math:`A` of eq. (13) over all nodes (the identity but at particles),
:math:`\hat u = A d`, and its inverse; :class:`Prescribed` is a prescribed
displacement or velocity of (node, component) pairs.
"""
import numpy as np
from scipy.sparse import coo_matrix, identity
from scipy.sparse.linalg import splu

__all__ = ["DofMap", "NodalMap", "Prescribed", "dof_array", "prescribe_half", "smooth_ramp"]


def smooth_ramp(duration, value=1.0):
    r"""A smooth ramp from 0 to ``value`` over ``duration``, then constant:
    :math:`r(t) = t/T - \sin(2\pi t/T)/(2\pi)`, whose rate starts and ends
    at zero (no shock at either end).  Returns a function of t."""
    T = float(duration)
    if not T > 0:
        raise ValueError(f"smooth_ramp: duration={duration!r} must be positive.")

    def ramp(t):
        s = np.clip(np.asarray(t, dtype=np.float64) / T, 0.0, 1.0)
        return value * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
    return ramp


def dof_array(dofs, N):
    """Sorted unique global DOFs (int64) of an array or a scikit-fem DofsView."""
    if hasattr(dofs, "all") and not isinstance(dofs, np.ndarray):
        dofs = dofs.all()  # a scikit-fem DofsView
    d = np.unique(np.asarray(dofs, dtype=np.int64).ravel())
    if len(d) and (d.min() < 0 or d.max() >= N):
        raise ValueError(f"DOF indices must lie in [0, {N}); got {d.min()} .. {d.max()}.")
    return d


class DofMap:
    """Global DOFs (length N) <-> node-by-node arrays ``(nnodes, dim)``.

    ``dofs`` is the bases' ``nodal_dofs``, ``(dim, nnodes)``."""

    def __init__(self, dofs, N):
        self.dofs = dofs
        self.N = N
        self.dim, self.nnodes = dofs.shape

    def node_comp(self, dofs):
        """(node, component) of each global DOF in ``dofs``."""
        node = np.empty(self.N, dtype=np.int64)
        comp = np.empty(self.N, dtype=np.int64)
        for c in range(self.dim):
            node[self.dofs[c]] = np.arange(self.nnodes)
            comp[self.dofs[c]] = c
        return node[dofs], comp[dofs]

    def to_nodes(self, x, name):
        """A vector of length N as ``(nnodes, dim)`` (a copy)."""
        x = np.asarray(x, dtype=np.float64).ravel()
        if x.shape != (self.N,):
            raise ValueError(f"{name}: expected a vector of length N = {self.N}, got {x.size}.")
        return x[self.dofs.T].copy()  # (nnodes, dim)

    def from_nodes(self, a):
        """A ``(nnodes, dim)`` array as a vector of length N."""
        out = np.empty(self.N)
        out[self.dofs.T] = a
        return out


class NodalMap:
    r"""Scalar :math:`A` of eq. (13) over all nodes of the bases: the identity
    but at particles, whose rows are the shape functions at the particle.

    Attributes
    ----------
    matrix : csr_matrix, (nnodes, nnodes)
    particles : ndarray of int64
    is_particle : ndarray of bool, (nnodes,), read-only

    The blocks of :math:`A` that :meth:`coefficients` solves with are named
    ``particle_block`` (:math:`A_{PP}`, factorized) and ``coupling``
    (:math:`A_{PO}`), made on first use.
    """

    def __init__(self, bases, nnodes):
        particles = np.zeros(0, dtype=np.int64)
        rows = []
        for b in bases:
            if hasattr(b, "nodal_matrix") and len(getattr(b, "particles", [])):
                A = b.nodal_matrix()
                nd0 = np.asarray(b.nodal_dofs)[0]
                S = A[nd0][:, nd0].tocsr()[b.particles]
                rows.append((b.particles, S))
                particles = np.union1d(particles, b.particles)
        keep = np.ones(nnodes)
        keep[particles] = 0.0
        A = identity(nnodes, format="csr").multiply(keep[:, None]).tocsr()
        for p, S in rows:
            Sc = S.tocoo()
            A = A + coo_matrix((Sc.data, (p[Sc.row], Sc.col)), shape=(nnodes, nnodes)).tocsr()
        self.matrix = A.tocsr()
        self.particles = particles
        mask = np.zeros(nnodes, dtype=bool)
        mask[particles] = True
        mask.flags.writeable = False
        self.is_particle = mask
        self.others = None
        self.particle_block = None
        self.coupling = None

    def nodal(self, d):
        r"""Nodal values :math:`\hat u = A d` of coefficients (nnodes, dim)."""
        return self.matrix @ d

    def coefficients(self, nodal):
        r"""Coefficients :math:`d = A^{-1}\hat u` of nodal values (nnodes, dim)."""
        if len(self.particles) == 0:
            return nodal.copy()
        P = self.particles
        if self.particle_block is None:
            O = np.nonzero(~self.is_particle)[0]
            self.particle_block = splu(self.matrix[P][:, P].tocsc())
            self.coupling = self.matrix[P][:, O]
            self.others = O
        d = nodal.copy()
        d[P] = self.particle_block.solve(nodal[P] - self.coupling @ nodal[self.others])
        return d


class Prescribed:
    """Prescribed displacement or velocity (``kind``) of the (node, component)
    pairs ``node``, ``comp``: a value, one per pair, or a function of time."""

    def __init__(self, node, comp, kind, value):
        self.node, self.comp, self.kind = node, comp, kind
        self.value = value

    def at(self, t):
        """The prescribed values at time t, shape ``node.shape``."""
        v = self.value(t) if callable(self.value) else self.value
        return np.broadcast_to(np.asarray(v, dtype=np.float64), self.node.shape)


def prescribe_half(prescribed, v_half, d, t, dt):
    """Velocities ``v_half`` (in place) of the prescribed DOFs over [t, t + dt],
    at coefficients ``d`` at t."""
    for pr in prescribed:
        if pr.kind == "velocity":
            v_half[pr.node, pr.comp] = pr.at(t + 0.5 * dt)
        else:
            v_half[pr.node, pr.comp] = (pr.at(t + dt) - d[pr.node, pr.comp]) / dt
