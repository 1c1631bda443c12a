"""The internal force of one zone (one basis): FEBio's solid domain.

A :class:`ZoneForce` owns what the force kernels of :mod:`.force` read and
write for its points: the point table, the material and its parameters, the
history and von Mises stress of every point, the F-bar flag, the cells'
frequency proxies (:class:`.stable.StepFollower`) and the thread plan.
``force(d, f, probe, time, monitor)`` adds the zone's internal force at the
coefficients ``d`` (nnodes, dim) into ``f``.
"""
import threading
from typing import NamedTuple

import numpy as np

from .._csr import row_ranges
from .._threads import force_pool, force_threads, results
from .errors import InvertedElementError
from .force import gamma_table, node_table, zone_kernels
from .materials import initial_history

__all__ = ["THREADED_FORCE_POINTS", "ZoneForce", "NodeTable", "ForcePlan", "internal_force_into"]

#: Points of a zone from which its internal force runs in threads (when
#: :func:`~skfem_meshfree._threads.force_threads` is above 1); below it the
#: threads' hand-offs cost more than they save.
THREADED_FORCE_POINTS = 4096


class NodeTable(NamedTuple):
    """The point table transposed: node I's entries are ``entry[ptr[I]:ptr[I+1]]``
    (indices into the table's entries), at points ``point[...]``."""

    ptr: np.ndarray
    entry: np.ndarray
    point: np.ndarray


class ForcePlan(NamedTuple):
    """A zone's threaded internal force: the stresses buffer ``stress``
    (npoints, dim * dim), the ranges of cells and of nodes per thread, the node
    table and the lock that gives the buffer to one force at a time."""

    stress: np.ndarray
    cells: list
    nodes: list
    table: NodeTable
    lock: object


class ZoneForce:
    """Internal force of the points of one basis.

    Parameters
    ----------
    index : int
        The zone's index in the model (for error messages).
    basis : skfem Basis or MeshfreeBasis
    table : PointTable
    material : Material
    fbar : bool
    nnodes, dim : int

    Attributes
    ----------
    table, material, params, fbar
    hist : ndarray, (npoints, NHIST)
        History of every point (plastic state; column 6 the effective plastic strain).
    vm : ndarray, (npoints,)
        Von Mises stress of every point.
    """

    def __init__(self, index, basis, table, material, fbar, nnodes, dim):
        self.index, self.basis, self.table = index, basis, table
        self.material, self.fbar = material, fbar
        self.nnodes, self.dim = nnodes, dim
        self.params = material.params()
        self.law_id = material.law_id
        self.kernels = zone_kernels(material, dim)
        self.hist = initial_history(table.npoints)
        self.vm = np.zeros(table.npoints)
        self._gamma = None
        self._omega = None
        self._plan = None
        self._planned = False
        #: The fold check's per-zone data by its key, made on a run's first use
        #: and kept for the next runs (:mod:`.distortion`).
        self.fold_data = {}

    @property
    def proxies(self):
        """Each cell's frequency proxy at the last monitored force (npoints // nq,);
        ``None`` before one."""
        return self._omega

    @property
    def plan(self):
        """The :class:`ForcePlan`, made on first use; ``None`` where the force
        runs in one thread (1D, one force thread, or fewer than
        :data:`THREADED_FORCE_POINTS` points)."""
        if not self._planned:
            tb = self.table
            threads = force_threads()
            self._plan = None
            if self.dim in (2, 3) and threads > 1 and tb.npoints >= THREADED_FORCE_POINTS:
                nt = NodeTable(*node_table(tb.ptr, tb.nodes, self.nnodes))
                self._plan = ForcePlan(np.empty((tb.npoints, self.dim * self.dim)),
                                       row_ranges(tb.ptr[::tb.nq], threads),
                                       row_ranges(nt.ptr, threads), nt, threading.Lock())
            self._planned = True
        return self._plan

    def monitor(self):
        """Make the proxies' arrays (once): the next monitored force fills them."""
        if self._gamma is None:
            tb = self.table
            self._gamma = gamma_table(tb.ptr, tb.grad)
            self._omega = np.zeros(tb.npoints // tb.nq)

    def force(self, d, f, probe, time, monitor=False):
        """Add the internal force at coefficients ``d`` (nnodes, dim, C-contiguous)
        into ``f``; ``probe=True`` leaves the history untouched; with
        ``monitor`` also each cell's frequency proxy into :attr:`proxies`.
        Raises :class:`InvertedElementError` (at ``time``) where det F <= 0."""
        tb, plan = self.table, self.plan
        if monitor:
            self.monitor()
        if plan is None:
            args = (d, tb.ptr, tb.nodes, tb.grad, tb.dx, tb.nq, self.law_id, self.params,
                    self.hist, self.vm, self.fbar, probe, f)
            bad = self.kernels.fused(*args, self._gamma, self._omega) if monitor else \
                self.kernels.fused(*args)
        else:
            bad = self._threaded(plan, d, f, probe, monitor)
        if bad >= 0:
            self._inverted(bad, time)

    def _inverted(self, bad, time):
        tb, z, basis = self.table, self.index, self.basis
        kind = "FE element" if not hasattr(basis, "particles") else \
            "meshfree zone (map folding) at element"
        raise InvertedElementError(
            f"det F <= 0 (or not finite) at t = {time:.6g}: "
            f"zone {z} ({type(basis).__name__}), {kind} {tb.cell[bad]}, "
            f"point {bad} at X = {np.array2string(tb.x[bad], precision=4)}.",
            time=time, zone=z, cell=int(tb.cell[bad]), point=int(bad), x=tb.x[bad].copy())

    def _threaded(self, plan, d, f, probe, monitor):
        """The force into ``f`` in threads: the cells' stresses in ranges of
        cells, then the scatter in ranges of nodes over the node table, so
        every nodal force sums the same terms in the same order as in one
        thread (the same bits).  Returns the first bad point.  The step that
        finds it is left incomplete, as in one thread, but not alike: the
        cells of later ranges have been updated in it too."""
        tb = self.table
        stresses, scatter = self.kernels.stresses, self.kernels.scatter
        gamma, omega = (self._gamma, self._omega) if monitor else (None, None)
        nt, stress = plan.table, plan.stress
        pool = force_pool()
        with plan.lock:  # the buffer is the zone's: one force at a time (user threads)
            bads = results([
                pool.submit(stresses, d, tb.ptr, tb.nodes, tb.grad, tb.dx, tb.nq, self.law_id,
                            self.params, self.hist, self.vm, self.fbar, probe,
                            lo, hi, stress, gamma, omega) for lo, hi in plan.cells])
            bad = next((b for b in bads if b >= 0), -1)
            if bad >= 0:
                return bad
            results([pool.submit(scatter, stress, nt.ptr, nt.entry, nt.point, tb.grad, f,
                                 lo, hi) for lo, hi in plan.nodes])
        return -1


def internal_force_into(zone_forces, d, f, probe, time, monitor=False):
    """Add the internal force of every zone at coefficients ``d`` into ``f``."""
    d = np.ascontiguousarray(d)
    for zf in zone_forces:
        zf.force(d, f, probe, time, monitor)
