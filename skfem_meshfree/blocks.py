"""A zone's cell layout built block by block: bounded memory, several threads.

The integration points, neighbour lists and shape functions of a zone are
computed for one block of cells at a time (:data:`BLOCK_CELLS` cells), as the
block's own layout (for the smoothed schemes straight from the shape functions
at the points, :func:`~skfem_meshfree.integration.smoothing.smoothed_cell_layout`),
and copied into the :class:`~skfem_meshfree.layout.CellLayout` as soon as a block
is done, so that the transient memory is that of a few blocks, not of the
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
block needs, zero-filled lazily by the operating system: rows no cell uses
are never written and so take no memory; a block that needs more grows them.

Orientation: as :mod:`skfem_meshfree.layout` (scikit-fem's, cell-major).
"""
import logging
import os
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from .integration import CELLWISE, integration_points
from .layout import CellLayout, cell_unions, fill_entries, pad_local_nodes
from .neighbours import release_trees
from .shape import InconsistentMomentError

logger = logging.getLogger(__name__)

#: Cells per block, by dimension: about 1-2 million point-particle pairs each
#: for n = 1, c = 2 (LBI), a few tens of MB.
BLOCK_CELLS = {1: 65536, 2: 4096, 3: 256}


def default_threads():
    """Threads for the blocks: ``SKFEM_MESHFREE_THREADS`` if set, else numba's
    thread count (``NUMBA_NUM_THREADS``, by default the number of cores)."""
    env = os.environ.get("SKFEM_MESHFREE_THREADS")
    if env:
        try:
            n = int(env)
        except ValueError:
            raise ValueError(f"SKFEM_MESHFREE_THREADS={env!r}; use a positive "
                             "integer.") from None
        if n < 1:
            raise ValueError(f"SKFEM_MESHFREE_THREADS={env!r}; use a positive integer.")
        return n
    return int(numba.get_num_threads())


class _Growing:
    """The layout arrays, ``rows`` local functions deep, grown on demand."""

    def __init__(self, rows, ncells, nq, dim):
        self.ncells, self.nq, self.dim = ncells, nq, dim
        self.rows = 0
        self.loc_nodes = self.V = self.G = None
        self.grow(rows)

    def grow(self, rows):
        """At least ``rows`` local functions deep (half as many again spare)."""
        if rows <= self.rows:
            return
        if self.rows:
            rows = max(rows, (3 * self.rows) // 2)
            logger.debug("layout grown from %d to %d local functions", self.rows, rows)
        old, used = (self.loc_nodes, self.V, self.G), self.rows
        # np.zeros gets zeroed pages from the OS lazily: unused rows cost nothing
        self.loc_nodes = np.zeros((rows, self.ncells), dtype=np.int64)
        self.V = np.zeros((rows, self.ncells, self.nq))
        self.G = np.zeros((rows, self.dim, self.ncells, self.nq))
        if used:
            self.loc_nodes[:used] = old[0][:used]
            self.V[:used] = old[1][:used]
            self.G[:used] = old[2][:used]
        self.rows = rows


def _block_layout(zone, shape, scheme, rule, intorder, segment_points, tind):
    """Points and layout of cells ``tind``: ``loc_nodes (rows, n)``, ``V (rows,
    n, nq)``, ``G (rows, dim, n, nq)`` (``rows`` the block's largest function
    count, zero padding) and the function count of every cell."""
    pts = integration_points(zone, scheme, rule=rule, intorder=intorder,
                             segment_points=segment_points, tind=tind)
    ncells, nq = pts.dx.shape
    if pts.smoothing is not None:  # smoothed gradients, straight into the layout
        loc, V, G, counts = shape.smoothed_layout(pts.x, pts.cells, pts.local,
                                                  pts.smoothing, pts.dx.ravel(), nq)
        return pts, (loc, V, G), counts
    ptr, nodes, val, grad = shape.evaluate(pts.x, pts.cells, pts.local)
    slot = np.empty(len(nodes), dtype=np.int64)
    counts = np.zeros(ncells, dtype=np.int64)
    cell_unions(ptr, nodes, ncells, nq, slot, counts)
    rows = max(int(counts.max(initial=0)), 1)
    loc = np.zeros((rows, ncells), dtype=np.int64)
    V = np.zeros((rows, ncells, nq))
    G = np.zeros((rows, zone.dim, ncells, nq))
    fill_entries(ptr, nodes, val, grad, slot, ncells, nq, loc, V, G)
    return pts, (loc, V, G), counts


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

    def run(i):
        lo, hi = bounds[i]
        try:
            return _block_layout(zone, shape, scheme, rule, intorder, segment_points,
                                 tind[lo:hi])
        except InconsistentMomentError as err:
            if len(bounds) == 1:
                raise
            raise InconsistentMomentError(
                f"{err} (The basis is built in blocks of {block} cells; the counts and "
                f"the suggested support above are those of the first block with such "
                f"points, zone cells {lo}-{hi - 1} of {ncells}.)") from None

    # what the basis keeps must fit (each block's search checks its own transient)
    probe = integration_points(zone, scheme, rule=rule, intorder=intorder,
                               segment_points=segment_points, tind=tind[:1])
    shape.check_memory(tind, probe.dx.shape[1])

    counts_all = np.zeros(ncells, dtype=np.int64)
    out = x = dx = X = W = None
    ahead = max(1, threads)
    with ThreadPoolExecutor(max_workers=ahead) as pool:
        pending = {}
        for i, (lo, hi) in enumerate(bounds):
            for j in range(i, min(i + ahead, len(bounds))):  # a few blocks in flight
                if j not in pending:
                    pending[j] = pool.submit(run, j) if threads > 1 else None
            fut = pending.pop(i)
            pts, (loc, V, G), counts = fut.result() if fut else run(i)
            nq = pts.dx.shape[1]
            if out is None:
                first = int(counts.max(initial=1))
                out = _Growing(max(2 * first, first + 8), ncells, nq, zone.dim)
                x, dx = np.empty((zone.dim, ncells, nq)), np.empty((ncells, nq))
                X, W = pts.X, pts.W
            out.grow(int(counts.max(initial=0)))
            x[:, lo:hi] = pts.x.T.reshape(zone.dim, hi - lo, nq)
            dx[lo:hi] = pts.dx
            counts_all[lo:hi] = counts
            k = loc.shape[0]
            out.loc_nodes[:k, lo:hi] = loc
            out.V[:k, lo:hi] = V
            out.G[:k, :, lo:hi] = G
            del pts, loc, V, G
    release_trees(zone.xp)  # the particles' search trees are rebuilt if needed
    nbfun = max(int(counts_all.max(initial=0)), 1)
    loc_nodes, V, G = out.loc_nodes[:nbfun], out.V[:nbfun], out.G[:nbfun]
    pad_local_nodes(loc_nodes, counts_all)
    logger.info("layout of %d cells in %d block(s) of %d, %d thread(s), %d local "
                "functions per cell", ncells, len(bounds), block, threads, nbfun)
    return X, W, CellLayout(x, dx, np.repeat(tind, x.shape[2]), loc_nodes, V, G,
                            counts_all)
