r"""Smoothed gradients of the shape functions over integration cells, eq. (15).

The smoothed gradient of node J at integration point g is

.. math::

    \tilde b_J(g) = \frac{1}{|C_g|} \sum_e \Psi_J(\mathbf{x}_e)\, \mathbf{n}_e w_e ,

summed over the boundary quadrature points e of g's smoothing cell
(:mod:`skfem_meshfree.integration.pieces`).  The shape functions come as
two CSR tables by point (particles, FE nodes) over the value points followed
by the boundary points.  :func:`smoothed_gradients` gives the merged table
by point; :class:`SmoothedCells` and :func:`smoothed_cell_layout` write the
same sums straight into a cell layout.
"""
import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _cell_nodes(g, npts, pptr, pidx, particles, fptr, fnodes, sptr, sidx, slot, out, base):
    """Distinct nodes seen by value point g and its cell's boundary points, in
    order of appearance: written to ``out[base:]``, numbered in ``slot``;
    returns their count."""
    c = 0
    for e in range(sptr[g] - 1, sptr[g + 1]):  # e = sptr[g] - 1: the point itself
        r = g if e < sptr[g] else npts + sidx[e]
        for p in range(pptr[r], pptr[r + 1]):
            n = particles[pidx[p]]
            if slot[n] < 0:
                slot[n] = c
                out[base + c] = n
                c += 1
        for p in range(fptr[r], fptr[r + 1]):
            n = fnodes[p]
            if slot[n] < 0:
                slot[n] = c
                out[base + c] = n
                c += 1
    return c


@numba.njit(cache=True, nogil=True)
def smoothed_gradients(npts, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr, sidx,
                       snw, vol, nnodes):
    """Values at the points and gradients smoothed over their cells.

    The shape functions come as two CSR tables over ``npts`` value points
    followed by the boundary points: particle entries (``pidx`` indexes
    ``particles``, the global nodes) and FE-node entries (``fnodes`` global).
    ``s*``: boundary entries of each value point's cell (``sidx`` numbers the
    boundary points from 0).  The gradient of node J at point g is
    ``sum_e Psi_J(xb_e) nw_e / vol_g``.  Returns the merged CSR table
    ``(ptr, nodes, val, grad)`` of the value points.
    """
    dim = snw.shape[1]
    slot = np.full(nnodes, -1, dtype=np.int64)
    ptr = np.zeros(npts + 1, dtype=np.int64)
    # one pass, into arrays grown by doubling: a point's entries are at most
    # the lengths of its lists (the point's and its boundary points')
    cap = 32 * npts + 64
    nodes = np.empty(cap, dtype=np.int64)
    val = np.empty(cap)
    grad = np.empty((cap, dim))
    for g in range(npts):
        base = ptr[g]
        bound = pptr[g + 1] - pptr[g] + fptr[g + 1] - fptr[g]
        for e in range(sptr[g], sptr[g + 1]):
            r = npts + sidx[e]
            bound += pptr[r + 1] - pptr[r] + fptr[r + 1] - fptr[r]
        if base + bound > cap:
            cap = max(2 * cap, base + bound)
            n2 = np.empty(cap, dtype=np.int64)
            v2 = np.empty(cap)
            g2 = np.empty((cap, dim))
            n2[:base] = nodes[:base]
            v2[:base] = val[:base]
            g2[:base] = grad[:base]
            nodes, val, grad = n2, v2, g2
        c = _cell_nodes(g, npts, pptr, pidx, particles, fptr, fnodes, sptr, sidx, slot,
                        nodes, base)
        for i in range(base, base + c):
            val[i] = 0.0
            for d in range(dim):
                grad[i, d] = 0.0
        for p in range(pptr[g], pptr[g + 1]):
            val[base + slot[particles[pidx[p]]]] += pval[p]
        for p in range(fptr[g], fptr[g + 1]):
            val[base + slot[fnodes[p]]] += fval[p]
        inv = 1.0 / vol[g]
        for e in range(sptr[g], sptr[g + 1]):
            r = npts + sidx[e]
            for p in range(pptr[r], pptr[r + 1]):
                q = base + slot[particles[pidx[p]]]
                for d in range(dim):
                    grad[q, d] += pval[p] * snw[e, d] * inv
            for p in range(fptr[r], fptr[r + 1]):
                q = base + slot[fnodes[p]]
                for d in range(dim):
                    grad[q, d] += fval[p] * snw[e, d] * inv
        for i in range(c):
            slot[nodes[base + i]] = -1
        ptr[g + 1] = base + c
    n = ptr[npts]
    if 4 * n < 3 * cap:  # more than a third spare: do not keep it
        return ptr, nodes[:n].copy(), val[:n].copy(), grad[:n].copy()
    nodes, val, grad = nodes[:n], val[:n], grad[:n]
    return ptr, nodes, val, grad


@numba.njit(cache=True, inline="always")
def _add_node(n, slot, un, c):
    """Append node ``n`` at ``un[c]`` unless marked in ``slot``; the new count."""
    if slot[n] < 0:
        slot[n] = 0
        un[c] = n
        return c + 1
    return c


@numba.njit(cache=True, nogil=True)
def _smoothed_cell_unions(ncells, nq, pptr, pidx, particles, fptr, fnodes, sptr, sidx,
                          nnodes):
    """Pass 1 of :func:`smoothed_cell_layout`: each cell's distinct nodes (over
    its distinct points, the value points and their boundary points),
    ascending.  Returns the particles' global nodes ``nod``, the lowest and
    highest node seen (a slot table over that range is all a block needs, not
    one over the whole mesh), the unions ``un`` (CSR by cell, ``uptr``) and
    the counts."""
    npts = ncells * nq
    nall = len(pptr) - 1
    nod = np.empty(len(pidx), dtype=np.int64)  # the particles' global nodes
    lo, hi = nnodes, -1
    for p in range(len(pidx)):
        v = particles[pidx[p]]
        nod[p] = v
        lo, hi = min(lo, v), max(hi, v)
    for p in range(len(fnodes)):
        lo, hi = min(lo, fnodes[p]), max(hi, fnodes[p])
    if hi < lo:
        lo = hi = 0
    slot = np.full(hi - lo + 1, -1, dtype=np.int64)
    seen = np.full(nall, -1, dtype=np.int64)  # boundary point visited by cell e
    counts = np.zeros(ncells, dtype=np.int64)
    uptr = np.zeros(ncells + 1, dtype=np.int64)
    cap = 48 * ncells + 64  # grown by doubling where the cells see more
    un = np.empty(cap, dtype=np.int64)
    for e in range(ncells):
        base = uptr[e]
        c = base
        for g in range(e * nq, (e + 1) * nq):
            for j in range(sptr[g] - 1, sptr[g + 1]):  # j = sptr[g] - 1: the point itself
                r = g if j < sptr[g] else npts + sidx[j]
                if seen[r] == e:
                    continue
                seen[r] = e
                if c + (pptr[r + 1] - pptr[r]) + (fptr[r + 1] - fptr[r]) > cap:
                    cap = 2 * cap + (pptr[r + 1] - pptr[r]) + (fptr[r + 1] - fptr[r])
                    u2 = np.empty(cap, dtype=np.int64)
                    u2[:c] = un[:c]
                    un = u2
                for p in range(pptr[r], pptr[r + 1]):
                    c = _add_node(nod[p] - lo, slot, un, c)
                for p in range(fptr[r], fptr[r + 1]):
                    c = _add_node(fnodes[p] - lo, slot, un, c)
        un[base:c].sort()
        for i in range(base, c):
            slot[un[i]] = -1
            un[i] += lo
        counts[e] = c - base
        uptr[e + 1] = c
    return nod, lo, hi, un, uptr, counts



# inlined by LLVM, without reference counts (see skfem_meshfree.shape.rk)
@numba.njit(cache=True, nogil=True, forceinline=True, _nrt=False)
def _cell_sums(e, nq, npts, pptr, nod, lo, pval, fptr, fnodes, fval, sptr, sidx, snw, vol,
               slot, av, ag):
    """The sums of cell ``e`` into the buffers ``av (rows, nq)``, ``ag (rows,
    dim, nq)`` (slots by node in ``slot``), in the order of
    :func:`smoothed_gradients`; 2D and 3D with the directions written out."""
    dim = snw.shape[1]
    for q in range(nq):
        g = e * nq + q
        for p in range(pptr[g], pptr[g + 1]):
            av[slot[nod[p] - lo], q] += pval[p]
        for p in range(fptr[g], fptr[g + 1]):
            av[slot[fnodes[p] - lo], q] += fval[p]
        inv = 1.0 / vol[g]
        for s in range(sptr[g], sptr[g + 1]):
            r = npts + sidx[s]
            if dim == 2:
                n0, n1 = snw[s, 0], snw[s, 1]
                for p in range(pptr[r], pptr[r + 1]):
                    k = slot[nod[p] - lo]
                    ag[k, 0, q] += pval[p] * n0 * inv
                    ag[k, 1, q] += pval[p] * n1 * inv
                for p in range(fptr[r], fptr[r + 1]):
                    k = slot[fnodes[p] - lo]
                    ag[k, 0, q] += fval[p] * n0 * inv
                    ag[k, 1, q] += fval[p] * n1 * inv
            elif dim == 3:
                n0, n1, n2 = snw[s, 0], snw[s, 1], snw[s, 2]
                for p in range(pptr[r], pptr[r + 1]):
                    k = slot[nod[p] - lo]
                    ag[k, 0, q] += pval[p] * n0 * inv
                    ag[k, 1, q] += pval[p] * n1 * inv
                    ag[k, 2, q] += pval[p] * n2 * inv
                for p in range(fptr[r], fptr[r + 1]):
                    k = slot[fnodes[p] - lo]
                    ag[k, 0, q] += fval[p] * n0 * inv
                    ag[k, 1, q] += fval[p] * n1 * inv
                    ag[k, 2, q] += fval[p] * n2 * inv
            else:
                for p in range(pptr[r], pptr[r + 1]):
                    k = slot[nod[p] - lo]
                    for d in range(dim):
                        ag[k, d, q] += pval[p] * snw[s, d] * inv
                for p in range(fptr[r], fptr[r + 1]):
                    k = slot[fnodes[p] - lo]
                    for d in range(dim):
                        ag[k, d, q] += fval[p] * snw[s, d] * inv


@numba.njit(cache=True, nogil=True)
def _smoothed_cell_fill(ncells, nq, pptr, nod, lo, hi, un, uptr, counts, pval, fptr, fnodes,
                        fval, sptr, sidx, snw, vol, loc, V, G):
    """Pass 2 of :func:`smoothed_cell_layout`: the sums of
    :func:`smoothed_gradients`, in its order, into each cell's slots of
    ``loc (>= rows, ncells)``, ``V (>= rows, ncells, nq)``, ``G (>= rows,
    dim, ncells, nq)``, which may be views of a larger layout (rows past a
    cell's count are left untouched).  A cell's sums go to small buffers
    first and are written once (the layout's rows lie a power of two apart,
    the same cache sets)."""
    npts = ncells * nq
    dim = snw.shape[1]
    rows = 1
    for e in range(ncells):
        rows = max(rows, counts[e])
    slot = np.full(hi - lo + 1, -1, dtype=np.int64)
    av = np.zeros((rows, nq))
    ag = np.zeros((rows, dim, nq))
    for e in range(ncells):
        c = counts[e]
        for i in range(uptr[e], uptr[e + 1]):
            slot[un[i] - lo] = i - uptr[e]
        _cell_sums(e, nq, npts, pptr, nod, lo, pval, fptr, fnodes, fval, sptr, sidx, snw,
                   vol, slot, av, ag)
        for k in range(c):
            loc[k, e] = un[uptr[e] + k]
            for q in range(nq):
                V[k, e, q] = av[k, q]
                av[k, q] = 0.0
            for d in range(dim):
                for q in range(nq):
                    G[k, d, e, q] = ag[k, d, q]
                    ag[k, d, q] = 0.0
        for i in range(uptr[e], uptr[e + 1]):
            slot[un[i] - lo] = -1


class SmoothedCells:
    """The cells' layout from smoothed shape functions, planned (each cell's
    local functions known) and written on demand (:meth:`fill`): the two
    passes of :func:`smoothed_cell_layout`, so that a block can be written
    straight into a larger layout once its row count is known.

    Attributes
    ----------
    counts : ndarray, (ncells,)
        Local functions of each cell.
    rows : int
        The largest count (at least 1).
    """

    def __init__(self, ncells, nq, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr,
                 sidx, snw, vol, nnodes):
        self.ncells, self.nq = int(ncells), int(nq)
        self._nod, self._lo, self._hi, self._un, self._uptr, self.counts = \
            _smoothed_cell_unions(ncells, nq, pptr, pidx, particles, fptr, fnodes, sptr,
                                  sidx, nnodes)
        self.rows = max(1, int(self.counts.max(initial=0)))
        self._rest = (pptr, pval, fptr, fnodes, fval, sptr, sidx, snw, vol)

    def fill(self, loc, V, G):
        """Write the cells into ``loc (>= rows, ncells)``, ``V (>= rows, ncells,
        nq)``, ``G (>= rows, dim, ncells, nq)`` (views of a larger layout
        allowed; rows past a cell's count are left as they are)."""
        pptr, pval, fptr, fnodes, fval, sptr, sidx, snw, vol = self._rest
        _smoothed_cell_fill(self.ncells, self.nq, pptr, self._nod, self._lo, self._hi,
                            self._un, self._uptr, self.counts, pval, fptr, fnodes, fval,
                            sptr, sidx, snw, vol, loc, V, G)


def smoothed_cell_layout(ncells, nq, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr,
                         sidx, snw, vol, nnodes):
    """:func:`smoothed_gradients` written straight into a cell layout (eq. 15).

    The value points are ``nq`` per cell, cell by cell (``ncells * nq`` of
    them, then the boundary points, as in :func:`smoothed_gradients`).  Each
    cell's local functions are the distinct nodes seen by its value points and
    their boundary points, in ascending order (the slots of
    :func:`~skfem_meshfree.layout.cell_unions`); each value and gradient is
    summed in the order :func:`smoothed_gradients` sums it, so the layout is
    the one :func:`smoothed_gradients`, ``cell_unions`` and ``fill_entries``
    build, to the last bit, without the table by point in between.

    Returns ``loc_nodes (rows, ncells)``, ``V (rows, ncells, nq)``, ``G
    (rows, dim, ncells, nq)`` and ``counts (ncells,)``, ``rows`` the largest
    count; padding is zero.  :class:`SmoothedCells` is the same in two steps.
    """
    plan = SmoothedCells(ncells, nq, pptr, pidx, particles, pval, fptr, fnodes, fval, sptr,
                         sidx, snw, vol, nnodes)
    dim = snw.shape[1]
    loc = np.zeros((plan.rows, ncells), dtype=np.int64)
    V = np.zeros((plan.rows, ncells, nq))
    G = np.zeros((plan.rows, dim, ncells, nq))
    plan.fill(loc, V, G)
    return loc, V, G, plan.counts
