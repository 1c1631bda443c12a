"""The node-pair sparsity pattern of a layout and the contraction kernels.

A bilinear form's matrix lives on the node-pair pattern (CSR over mesh nodes,
each row's nodes ascending, no duplicates): :func:`node_pattern` makes it once
per layout, :func:`accumulate` contracts the jet matrix ``D`` (see
:mod:`.jets`) with the shape functions straight into it, and
:func:`contract_bilinear` returns the result as a
:class:`~skfem_meshfree.assembly.coo.PatternCOO`.  Linear forms keep
scikit-fem's layout (one entry per local function and cell):
:func:`contract_linear`.  Threads take ranges of rows; the results do not
depend on the thread count, to the last bit.
"""
import weakref
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from .._csr import counting_sort, lower_bound, row_ranges, sort_run
from .._threads import default_threads
from .coo import PatternCOO

__all__ = ["incidence", "pattern", "node_pattern", "accumulate", "contract_bilinear",
           "contract_linear"]


@numba.njit(cache=True, nogil=True)
def _cell_entries(loc_nodes, counts):
    """The cells' local functions, cell by cell: their nodes and their cells."""
    nt = loc_nodes.shape[1]
    n = 0
    for e in range(nt):
        n += counts[e]
    nodes = np.empty(n, dtype=np.int64)
    cells = np.empty(n, dtype=np.int64)
    i = 0
    for e in range(nt):
        for k in range(counts[e]):
            nodes[i] = loc_nodes[k, e]
            cells[i] = e
            i += 1
    return nodes, cells


def incidence(loc_nodes, counts, nnodes):
    """Node -> cells incidence of the cells' local functions, CSR: ``cells[
    cnt[n]:cnt[n+1]]`` (ascending) are the cells that hold node ``n``."""
    nodes, cells = _cell_entries(loc_nodes, counts)
    cnt, order = counting_sort(nodes, np.arange(len(nodes), dtype=np.int64), int(nnodes))
    return cnt, cells[order]


@numba.njit(cache=True, nogil=True)
def _pattern_rows(loc_nodes, counts, cnt, cells, rlo, rhi, indptr, indices):
    """Rows ``rlo:rhi`` of the node-pair pattern: without ``indices`` (an
    empty array) each row's count into ``indptr[r + 1]``; with it, the row's
    nodes, ascending, into ``indices[indptr[r]:indptr[r + 1]]``."""
    fill = len(indices) > 0
    mark = np.full(len(cnt) - 1, -1, dtype=np.int64)
    for r in range(rlo, rhi):
        c = 0
        for p in range(cnt[r], cnt[r + 1]):
            e = cells[p]
            for k in range(counts[e]):
                n = loc_nodes[k, e]
                if mark[n] != r:
                    mark[n] = r
                    if fill:
                        indices[indptr[r] + c] = n
                    c += 1
        if fill:
            sort_run(indices, indptr[r], indptr[r] + c)
        else:
            indptr[r + 1] = c


def pattern(loc_nodes, counts, nnodes, threads=None):
    """Node-pair sparsity pattern ``(indptr, indices)`` (CSR) of the cells'
    local functions, each row's nodes ascending: two passes over ranges of
    rows (of about equal incidence), one per thread; the result does not
    depend on ``threads`` (default :func:`~skfem_meshfree._threads.default_threads`)."""
    cnt, cells = incidence(loc_nodes, counts, nnodes)
    threads = max(1, default_threads() if threads is None else int(threads))
    bounds = row_ranges(cnt, threads)
    indptr = np.zeros(nnodes + 1, dtype=np.int64)

    def each(indices):
        if len(bounds) == 1:
            _pattern_rows(loc_nodes, counts, cnt, cells, 0, nnodes, indptr, indices)
            return
        with ThreadPoolExecutor(max_workers=len(bounds)) as pool:
            for f in [pool.submit(_pattern_rows, loc_nodes, counts, cnt, cells, lo, hi,
                                  indptr, indices) for lo, hi in bounds]:
                f.result()

    each(np.zeros(0, dtype=np.int64))  # the row counts
    np.cumsum(indptr, out=indptr)
    indices = np.empty(indptr[-1], dtype=np.int64)
    if len(indices):
        each(indices)
    return indptr, indices


#: layout -> its node-pair pattern, kept while the layout (its basis) lives
_PATTERNS = weakref.WeakKeyDictionary()


def node_pattern(basis):
    """The node-pair CSR pattern ``(indptr, indices)`` of a basis (cached
    here, per layout, while the layout lives)."""
    lay = basis.layout
    pat = _PATTERNS.get(lay)
    if pat is None:
        pat = _PATTERNS[lay] = pattern(lay.loc_nodes, lay.counts, basis.mesh.nvertices)
    return pat


@numba.njit(cache=True, nogil=True)
def _accumulate_rows(loc_nodes, counts, V, G, D, ncomp, indptr, indices, out, cells,
                     rlo, rhi):
    """out[pos(l, k), cv, cu] += sum_q sum_ts S_k[t] D[(cu,t),(cv,s)] S_l[s], for
    the cells ``cells`` (ascending) and the rows (nodes) ``rlo:rhi`` only.

    The loops run with the local function innermost (contiguous, so they
    vectorize), each sum still taken in the order ``t``, then ``s``.  A cell's
    columns are found by walking its row of the pattern where they ascend (the
    layout's unions do), by bisection where they do not."""
    nb = loc_nodes.shape[0]
    dim = G.shape[1]
    nq = V.shape[2]
    ntj = 1 + dim
    St = np.zeros((ntj, nb))
    P = np.zeros((ncomp, ntj, ncomp, nb))
    Lb = np.empty((ncomp, ncomp, nb, nb))
    tmp = np.empty(nb)
    for e in cells:
        n = counts[e]
        mine = False
        for l in range(n):
            row = loc_nodes[l, e]
            if rlo <= row < rhi:
                mine = True
        if not mine:
            continue
        for cv in range(ncomp):
            for cu in range(ncomp):
                for k in range(n):
                    for l in range(n):
                        Lb[cv, cu, k, l] = 0.0
        for q in range(nq):
            for k in range(n):
                St[0, k] = V[k, e, q]
            for d in range(dim):
                for k in range(n):
                    St[1 + d, k] = G[k, d, e, q]
            for cu in range(ncomp):  # P_k(cv, s, cu) = sum_t S_k[t] D[(cu,t),(cv,s)]
                for cv in range(ncomp):
                    for s in range(ntj):
                        for k in range(n):
                            P[cv, s, cu, k] = 0.0
                        for t in range(ntj):
                            dv = D[cu * ntj + t, cv * ntj + s, e, q]
                            for k in range(n):
                                P[cv, s, cu, k] += St[t, k] * dv
            for cv in range(ncomp):  # Lb(k, l) += sum_s S_l[s] P_k(cv, s, cu)
                for cu in range(ncomp):
                    for k in range(n):
                        for l in range(n):
                            tmp[l] = 0.0
                        for s in range(ntj):
                            p = P[cv, s, cu, k]
                            for l in range(n):
                                tmp[l] += St[s, l] * p
                        for l in range(n):
                            Lb[cv, cu, k, l] += tmp[l]
        for l in range(n):
            row = loc_nodes[l, e]
            if not (rlo <= row < rhi):
                continue
            a = indptr[row]
            b = indptr[row + 1]
            pos = a
            prev = -1
            for k in range(n):
                col = loc_nodes[k, e]
                if col > prev:  # ascending columns: walk on from the last one
                    while indices[pos] < col:
                        pos += 1
                else:  # bisection of the row
                    pos = lower_bound(indices, a, b, col)
                prev = col
                for cv in range(ncomp):
                    for cu in range(ncomp):
                        out[pos, cv, cu] += Lb[cv, cu, k, l]


def accumulate(loc_nodes, counts, V, G, D, ncomp, indptr, indices, out, threads=None):
    """out[pos(l, k), cv, cu] += sum_q sum_ts S_k[t] D[(cu,t),(cv,s)] S_l[s].

    ``loc_nodes, counts, V, G`` are a layout's arrays, ``D`` the jet matrix
    (:func:`~.jets.jet_matrix`), ``indptr, indices`` the node-pair pattern,
    ``out`` ``(nnz, ncomp, ncomp)``.  With several ``threads`` each takes a
    range of rows (nodes, of about equal pattern entries) and the cells that
    touch it, in ascending order, and adds only into its rows (a cell on the
    edge of two ranges has its cell matrix computed by both).  Every entry of
    ``out`` so receives its cells' terms in ascending cell order, by the same
    operations as one thread: the result does not depend on the thread
    count, to the last bit.
    """
    nb, nt = loc_nodes.shape
    if nt == 0:
        return
    nrows = len(indptr) - 1
    threads = max(1, default_threads() if threads is None else int(threads))
    args = (loc_nodes, counts, V, G, D, ncomp, indptr, indices, out)
    if threads == 1 or nt < 2 * threads:
        _accumulate_rows(*args, np.arange(nt), 0, nrows)
        return
    # padding repeats a cell's first node, so these are the cells' node ranges
    cmin, cmax = loc_nodes.min(axis=0), loc_nodes.max(axis=0)
    with ThreadPoolExecutor(max_workers=threads) as pool:
        futs = [pool.submit(_accumulate_rows, *args,
                            np.flatnonzero((cmax >= lo) & (cmin < hi)), lo, hi)
                for lo, hi in row_ranges(indptr, threads)]
        for f in futs:
            f.result()


def contract_bilinear(basis, D):
    """The contraction of ``D`` (:func:`~.jets.jet_matrix`) with the basis'
    functions, as a :class:`~skfem_meshfree.assembly.coo.PatternCOO` on the
    node-pair pattern.  Needs one DOF per component and node."""
    indptr, indices = node_pattern(basis)
    nc = basis.ncomp
    lay = basis.layout
    out = np.zeros((len(indices), nc, nc))
    accumulate(lay.loc_nodes, lay.counts, lay.V, lay.G, D, nc, indptr, indices, out)
    nd = np.ascontiguousarray(basis.dofs.nodal_dofs, dtype=np.int64)
    if nd.shape != (nc, basis.mesh.nvertices):
        raise NotImplementedError(
            f"the meshfree fast path needs one DOF per component and node (nodal DOFs "
            f"{nd.shape}, expected {(nc, basis.mesh.nvertices)}).")
    return PatternCOO(indptr, indices, out, nd, (basis.N, basis.N))


@numba.njit(cache=True, nogil=True)
def _contract_linear(counts, V, G, C, ncomp, out):
    """out[ncomp k + cv, e] = sum_q sum_s C[cv (1 + dim) + s, e, q] S_k[s](e, q)."""
    nt = V.shape[1]
    dim = G.shape[1]
    nq = V.shape[2]
    ntj = 1 + dim
    for e in range(nt):
        for k in range(counts[e]):
            for cv in range(ncomp):
                acc = 0.0
                for q in range(nq):
                    v = C[cv * ntj, e, q] * V[k, e, q]
                    for d in range(dim):
                        v += C[cv * ntj + 1 + d, e, q] * G[k, d, e, q]
                    acc += v
                out[ncomp * k + cv, e] = acc


def contract_linear(basis, C):
    """COO triplets ``(rows, data, shape, local_shape)`` of a linear form from
    ``C`` (:func:`~.jets.jet_vector`), in scikit-fem's layout: one entry per
    local function and cell, local function by local function."""
    lay = basis.layout
    nc = basis.ncomp
    out = np.zeros((nc * lay.loc_nodes.shape[0], lay.ncells))
    _contract_linear(lay.counts, lay.V, lay.G, C, nc, out)
    rows = np.asarray(basis.element_dofs).ravel()
    return np.array([rows]), out.ravel(), (basis.N,), (basis.Nbfun,)
