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

from ..errors import InputValueError
from .inputs import Range, TimeFunction, dof_indices, finite, nodal_array, real_array

__all__ = ["DofMap", "NodalMap", "Prescribed", "dof_array", "fix_targets", "prescribe_half",
           "smooth_ramp"]


def smooth_ramp(duration, value=1.0):
    r"""A smooth ramp from 0 to ``value`` over ``duration``, then constant:
    :math:`r(t) = t/T - \sin(2\pi t/T)/(2\pi)`, whose rate starts and ends
    at zero (no shock at either end).  Returns a function of t."""
    T = Range("the ramp's duration", gt=0.0).check("smooth_ramp: duration", duration)
    value = finite("smooth_ramp: value", real_array("smooth_ramp: value", value))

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
        """A vector of length N, or an array ``(dim, nnodes)`` (component, node:
        as ``u[basis.nodal_dofs]``) or ``(nnodes, dim)``, as ``(nnodes, dim)``
        (a copy); refused unless finite (:func:`.inputs.nodal_array`)."""
        return nodal_array(name, x, self.dofs)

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
    pairs ``node``, ``comp``: a value, one per pair (in their order), or a
    function of time returning either (checked at every call: a
    :class:`~.inputs.TimeFunction`).  ``name`` names it in messages."""

    def __init__(self, node, comp, kind, value, name=None):
        self.node, self.comp, self.kind = node, comp, kind
        self.value = value
        self.name = name or f"fix(..., {kind}=...)"
        n = len(node)
        wants = f"one number, or {n} (one per DOF, in the order the DOFs were given)"
        self._f = self._const = None
        if callable(value):
            self._f = TimeFunction(self.name, value, ((), (n,)), wants)
            return
        a = real_array(self.name, value)
        if a.shape not in ((), (n,)):
            raise InputValueError(f"{self.name}: {a.size} value(s) of shape {a.shape} for {n} "
                                  f"DOFs; give {wants}.")
        self._const = np.broadcast_to(finite(self.name, a), self.node.shape)

    @property
    def constant(self):
        """Whether the values do not depend on time."""
        return self._f is None

    def at(self, t):
        """The prescribed values at time t, shape ``node.shape`` (a function
        returning a bad value stops the run: :class:`~.errors.SimulationError`)."""
        if self._f is None:
            return self._const
        return np.broadcast_to(self._f(t), self.node.shape)

    def validate(self, t):
        """The values at time t, a bad one refused as at set-up (``InputValueError``)."""
        if self._f is None:
            return self._const
        return np.broadcast_to(self._f.validate(t), self.node.shape)


def prescribe_half(prescribed, v_half, d, t, dt):
    """Velocities ``v_half`` (in place) of the prescribed DOFs over [t, t + dt],
    at coefficients ``d`` at t."""
    for pr in prescribed:
        if pr.kind == "velocity":
            v_half[pr.node, pr.comp] = pr.at(t + 0.5 * dt)
        else:
            v_half[pr.node, pr.comp] = (pr.at(t + dt) - d[pr.node, pr.comp]) / dt


def fix_targets(dof_map, dofs, value, particle, fixed, prescribed, kind=None):
    """The (node, component) pairs that ``fix(dofs, ...=value)`` prescribes,
    in the order the DOFs are given (:func:`.inputs.dof_indices`), and which
    of the given DOFs they are (``keep``, indices into the DOFs after
    repeats are taken out).  A DOF listed twice is taken once where
    ``value`` is one number, refused where the values are per DOF; a
    particle's DOF is refused.  A DOF that an earlier prescription in
    ``prescribed`` holds (``fixed``) is left out where that one prescribes
    the same ``kind`` and the same constant value (fixing a corner through
    both of its edges), refused otherwise."""
    d = dof_indices("fix: dofs", dofs, dof_map.N)
    uniq, first, count = np.unique(d, return_index=True, return_counts=True)
    if len(uniq) < len(d):
        if callable(value) or np.ndim(value) != 0:
            raise InputValueError(
                f"fix: DOF {uniq[count > 1][0]} is listed {count.max()} times with values one "
                "per DOF (or a function of time): list each DOF once.")
        d = d[np.sort(first)]
    node, comp = dof_map.node_comp(d)
    part = particle[node]
    if part.any():
        raise InputValueError(
            f"fix: DOF {d[part][0]} belongs to node {node[part][0]}, a particle of a "
            "meshfree zone (its coefficient is not a nodal value); prescribe motion "
            "on FE-type DOFs only. With boundary='fe' every zone-boundary node is "
            "FE-type; put the constrained nodes on the zone's boundary, or keep them "
            "FE-type with MeshfreeBasis(boundary=<their selection>).")
    keep = np.ones(len(d), dtype=bool)
    for k in np.flatnonzero(fixed[node, comp]):
        j = next(i for i, pr in enumerate(prescribed)
                 if np.any((pr.node == node[k]) & (pr.comp == comp[k])))
        if _same_prescription(prescribed[j], node[k], comp[k], kind, value, k):
            keep[k] = False
            continue
        raise InputValueError(
            f"fix: DOF {d[k]} (node {node[k]}, component {comp[k]}) is prescribed already, by "
            f"fix call {j + 1} ({prescribed[j].kind}), with another value or kind: a DOF "
            "takes one prescription. Leave it out of one of the calls.")
    return node[keep], comp[keep], np.flatnonzero(keep)


def _same_prescription(pr, node, comp, kind, value, k):
    """Whether the earlier prescription ``pr`` gives (node, comp) the same
    constant ``kind`` value as entry k of ``value``."""
    if kind != pr.kind or callable(value) or callable(pr.value):
        return False
    a = np.asarray(value, dtype=np.float64)
    mine = a if a.ndim == 0 else a.ravel()[k] if a.size > k else np.nan
    theirs = pr.at(0.0)[(pr.node == node) & (pr.comp == comp)][0]
    return bool(mine == theirs)
