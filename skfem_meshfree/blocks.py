"""A zone's cell layout built block by block: bounded memory, several threads.

The integration points, neighbour lists and shape functions of a zone are
computed for one block of cells at a time (:data:`BLOCK_CELLS` cells) and
written into the zone's :class:`~skfem_meshfree.layout.CellLayout` by the thread
that computed them (for the smoothed schemes straight from the shape functions
at the points, :class:`~skfem_meshfree.shape.smoothed.SmoothedCells`),
so that the transient memory is that of a block per thread, not of the
whole zone: no array sized by all points times their neighbours exists
beyond the layout that the basis keeps.

Blocks are independent, so they run in several threads (the numba kernels and
scipy's tree queries release the GIL); the partition into blocks does not
depend on the number of threads, so the result is the same to the last bit
with any number of them.  Against a build of the whole zone at once, points
are evaluated by the same operations, except the boundary quadrature points
on the faces between two blocks, which each block evaluates in its own cell:
where FE functions are present there (``boundary="fe"`` cells at the zone's
boundary) their values can differ in the last bit (tested to 1e-13).

The layout arrays are allocated for more local functions than the first
block written needs (with several threads, whichever finishes first),
zero-filled lazily by the operating system: rows no cell uses are never
written and so take no memory; a block that needs more grows them, once no
other block is being written.

Orientation: as :mod:`skfem_meshfree.layout` (scikit-fem's, cell-major).
"""
import logging
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

import numpy as np

from ._threads import default_threads
from .errors import InconsistentMomentError
from .integration import CELLWISE, integration_points
from .layout import CellLayout, cell_unions, fill_entries, pad_local_nodes
from .neighbours import release_trees

logger = logging.getLogger(__name__)

#: Cells per block, by dimension: about 1-2 million point-particle pairs each
#: for n = 1, c = 2 (LBI), a few tens of MB.
BLOCK_CELLS = {1: 65536, 2: 4096, 3: 256}


class _Growing:
    """The layout arrays, ``rows`` local functions deep, grown on demand.

    Blocks write into them from several threads (:meth:`writing`); growing
    replaces the arrays, so it waits until no block is writing."""

    def __init__(self, ncells, nq, dim):
        self.ncells, self.nq, self.dim = ncells, nq, dim
        self.rows = 0
        self.loc_nodes = self.V = self.G = None
        self._cond = threading.Condition()
        self._writers = 0

    def grow(self, rows):
        """At least ``rows`` local functions deep: the first time twice as many
        (at least 8 more), after that half as many again spare."""
        if rows <= self.rows:
            return
        rows = max(rows, (3 * self.rows) // 2) if self.rows else max(2 * rows, rows + 8)
        if self.rows:
            logger.debug("layout grown from %d to %d local functions", self.rows, rows)
        # np.zeros gets zeroed pages from the OS lazily: unused rows cost nothing
        new = (np.zeros((rows, self.ncells), dtype=np.int64),
               np.zeros((rows, self.ncells, self.nq)),
               np.zeros((rows, self.dim, self.ncells, self.nq)))
        if self.rows:
            for a, b in zip(new, (self.loc_nodes, self.V, self.G)):
                a[:self.rows] = b[:self.rows]
        self.loc_nodes, self.V, self.G = new
        self.rows = rows

    @contextmanager
    def writing(self, rows):
        """The arrays ``(loc_nodes, V, G)``, at least ``rows`` deep, not grown
        (replaced) until the block is written."""
        with self._cond:
            while rows > self.rows and self._writers:
                self._cond.wait()
            self.grow(rows)
            self._writers += 1
            arrays = self.loc_nodes, self.V, self.G
        try:
            yield arrays
        finally:
            with self._cond:
                self._writers -= 1
                self._cond.notify_all()


def _block_plan(zone, shape, scheme, rule, intorder, segment_points, tind):
    """Points of cells ``tind``, their function counts, and ``fill(loc, V, G)``,
    which writes the cells' layout into ``loc (>= rows, n)``, ``V (>= rows, n,
    nq)``, ``G (>= rows, dim, n, nq)`` (views of the zone's layout), ``rows``
    the block's largest count."""
    pts = integration_points(zone, scheme, rule=rule, intorder=intorder,
                             segment_points=segment_points, tind=tind)
    ncells, nq = pts.dx.shape
    if pts.smoothing is not None:  # smoothed gradients, straight into the layout
        plan = shape.smoothed_cells(pts.x, pts.cells, pts.local, pts.smoothing,
                                    pts.dx.ravel(), nq)
        return pts, plan.counts, plan.fill
    ptr, nodes, val, grad = shape.evaluate(pts.x, pts.cells, pts.local)
    slot = np.empty(len(nodes), dtype=np.int64)
    counts = np.zeros(ncells, dtype=np.int64)
    cell_unions(ptr, nodes, ncells, nq, slot, counts)

    def fill(loc, V, G):
        fill_entries(ptr, nodes, val, grad, slot, ncells, nq, loc, V, G)

    return pts, counts, fill


def _in_block(err, block, lo, hi, ncells):
    """``err`` (an :class:`InconsistentMomentError`) naming its block."""
    return InconsistentMomentError(
        f"{err} (The basis is built in blocks of {block} cells; the counts and "
        f"the suggested support above are those of the first block with such "
        f"points, zone cells {lo}-{hi - 1} of {ncells}.)")


def _run_blocks(run, nblocks, threads):
    """``run(i)`` for every block ``i``, in a pool of ``threads`` where there
    are several threads and blocks; the first failing block's error is raised
    (blocks not yet started are cancelled)."""
    if threads > 1 and nblocks > 1:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            futures = [pool.submit(run, i) for i in range(nblocks)]
            try:
                for f in futures:  # in order: the first failing block's error
                    f.result()
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    else:
        for i in range(nblocks):
            run(i)


def build_layout(zone, shape, scheme, rule=None, intorder=None, segment_points=2,
                 block_cells=None, threads=None):
    """The points and :class:`~skfem_meshfree.layout.CellLayout` of a zone, built
    block by block.

    Parameters
    ----------
    zone : Zone
    shape : CoupledShapeFunctions
    scheme : str
        ``"gauss"`` or ``"lbi"`` (:data:`~skfem_meshfree.integration.CELLWISE`).
    rule : tuple, optional
        The reference Gauss rule ``(X, W)`` of ``"gauss"``.
    intorder : int, optional
        Checked as by :func:`~skfem_meshfree.integration.integration_points`.
    segment_points : int
    block_cells : int, optional
        Cells per block (default :data:`BLOCK_CELLS` for the dimension).
    threads : int, optional
        Threads (default :func:`default_threads`); the result does not
        depend on it.

    Returns
    -------
    X, W : ndarray
        The reference rule.
    layout : CellLayout
    """
    if scheme not in CELLWISE:
        raise ValueError(f"build_layout: integration={scheme!r} is not cell-wise; "
                         f"use one of {CELLWISE}.")
    tind = zone.tind
    ncells = len(tind)
    block = int(block_cells or BLOCK_CELLS[zone.dim])
    if block < 1:
        raise ValueError(f"block_cells={block_cells!r}; use a positive integer.")
    threads = default_threads() if threads is None else int(threads)
    starts = np.arange(0, max(ncells, 1), block)
    bounds = [(int(s), int(min(s + block, ncells))) for s in starts]

    # what the basis keeps must fit (each block's search checks its own transient)
    probe = integration_points(zone, scheme, rule=rule, intorder=intorder,
                               segment_points=segment_points, tind=tind[:1])
    nq = probe.dx.shape[1]
    shape.check_memory(tind, nq)

    out = _Growing(ncells, nq, zone.dim)
    x, dx = np.empty((zone.dim, ncells, nq)), np.empty((ncells, nq))
    counts_all = np.zeros(ncells, dtype=np.int64)

    def run(i):
        """Block i, written into the layout by the thread that computed it."""
        lo, hi = bounds[i]
        try:
            pts, counts, fill = _block_plan(zone, shape, scheme, rule, intorder,
                                            segment_points, tind[lo:hi])
        except InconsistentMomentError as err:
            if len(bounds) == 1:
                raise
            raise _in_block(err, block, lo, hi, ncells) from None
        with out.writing(int(counts.max(initial=1))) as (L, V, G):
            fill(L[:, lo:hi], V[:, lo:hi], G[:, :, lo:hi])
        x[:, lo:hi] = pts.x.T.reshape(zone.dim, hi - lo, nq)
        dx[lo:hi] = pts.dx
        counts_all[lo:hi] = counts

    _run_blocks(run, len(bounds), threads)
    release_trees(zone.xp)  # the particles' search trees are rebuilt if needed
    nbfun = max(int(counts_all.max(initial=0)), 1)
    loc_nodes, V, G = out.loc_nodes[:nbfun], out.V[:nbfun], out.G[:nbfun]
    pad_local_nodes(loc_nodes, counts_all)
    logger.info("layout of %d cells in %d block(s) of %d, %d thread(s), %d local "
                "functions per cell", ncells, len(bounds), block, threads, nbfun)
    return probe.X, probe.W, CellLayout(x, dx, np.repeat(tind, x.shape[2]), loc_nodes, V, G,
                            counts_all)
