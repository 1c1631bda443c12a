"""Per-cell layout of meshfree shape functions for scikit-fem's assembly.

scikit-fem's :func:`skfem.asm` loops over the pairs of *local* functions of a
cell and evaluates the form on arrays of shape ``(ncells, nqp)``.  A meshfree
cell's local functions are the union, over its integration points, of the
particles and FE nodes that are nonzero there.  This module turns the
point-wise neighbour tables (CSR by point) into that cell layout, padding cells
with fewer functions with zero functions (whose matrix entries are exact zeros
and are dropped by the assembly).

On a uniform grid the union over a cell's points is no larger than what one
point sees (for Q1 cells and ``c = 2`` both are 4 per direction), so the
layout adds little work; see the README for the cost model.
"""
import numba
import numpy as np


@numba.njit(cache=True)
def _cell_unions(ptr, nodes, ncells, nq, slot, counts):
    """Local slot of every entry; ``counts[e]`` = functions of cell e.

    Slots number a cell's distinct nodes in ascending order (insertion sort:
    a cell has a few dozen)."""
    maxn = 0
    for e in range(ncells):
        if ptr[(e + 1) * nq] - ptr[e * nq] > maxn:
            maxn = ptr[(e + 1) * nq] - ptr[e * nq]
    u = np.empty(maxn, dtype=np.int64)
    for e in range(ncells):
        a = ptr[e * nq]
        b = ptr[(e + 1) * nq]
        n = 0
        for p in range(a, b):
            v = nodes[p]
            i = n
            while i > 0 and u[i - 1] > v:
                i -= 1
            if i > 0 and u[i - 1] == v:
                continue
            for j in range(n, i, -1):
                u[j] = u[j - 1]
            u[i] = v
            n += 1
        counts[e] = n
        for p in range(a, b):
            lo, hi = 0, n
            v = nodes[p]
            while lo < hi:
                mid = (lo + hi) // 2
                if u[mid] < v:
                    lo = mid + 1
                else:
                    hi = mid
            slot[p] = lo


@numba.njit(cache=True)
def _fill(ptr, nodes, val, grad, slot, ncells, nq, loc_nodes, V, G):
    dim = grad.shape[1]
    for e in range(ncells):
        for q in range(nq):
            g = e * nq + q
            for p in range(ptr[g], ptr[g + 1]):
                k = slot[p]
                loc_nodes[k, e] = nodes[p]
                V[k, e, q] = val[p]
                for d in range(dim):
                    G[k, d, e, q] = grad[p, d]
        # padding: any valid node of the cell, zero function
        first = loc_nodes[0, e]
        for k in range(loc_nodes.shape[0]):
            if loc_nodes[k, e] < 0:
                loc_nodes[k, e] = first


@numba.njit(cache=True)
def merge_by_point(pptr, pnodes, pval, pgrad, fptr, fnodes, fval, fgrad):
    """Concatenate two CSR-by-point tables (particles, then FE nodes)."""
    npts = len(pptr) - 1
    dim = pgrad.shape[1]
    ptr = np.empty(npts + 1, dtype=np.int64)
    ptr[0] = 0
    for g in range(npts):
        ptr[g + 1] = ptr[g] + (pptr[g + 1] - pptr[g]) + (fptr[g + 1] - fptr[g])
    n = ptr[npts]
    nodes = np.empty(n, dtype=np.int64)
    val = np.empty(n)
    grad = np.empty((n, dim))
    for g in range(npts):
        o = ptr[g]
        for p in range(pptr[g], pptr[g + 1]):
            nodes[o] = pnodes[p]
            val[o] = pval[p]
            for d in range(dim):
                grad[o, d] = pgrad[p, d]
            o += 1
        for p in range(fptr[g], fptr[g + 1]):
            nodes[o] = fnodes[p]
            val[o] = fval[p]
            for d in range(dim):
                grad[o, d] = fgrad[p, d]
            o += 1
    return ptr, nodes, val, grad


def cell_layout(ptr, nodes, val, grad, ncells, nq):
    """Arrange point-wise shape functions by cell.

    Parameters
    ----------
    ptr, nodes, val, grad
        CSR by point (points ordered cell by cell, ``nq`` per cell): the node,
        value and gradient ``(nentries, dim)`` of each nonzero function.
    ncells, nq : int

    Returns
    -------
    loc_nodes : ndarray, (nbfun, ncells)
        Node of each local function (padding repeats a node of the cell).
    V : ndarray, (nbfun, ncells, nq)
    G : ndarray, (nbfun, dim, ncells, nq)
    counts : ndarray, (ncells,)
        Number of real (unpadded) local functions of each cell; they come
        first.
    """
    dim = grad.shape[1]
    slot = np.empty(len(nodes), dtype=np.int64)
    counts = np.zeros(ncells, dtype=np.int64)
    _cell_unions(ptr, nodes, ncells, nq, slot, counts)
    nbfun = max(int(counts.max(initial=0)), 1)
    loc_nodes = np.full((nbfun, ncells), -1, dtype=np.int64)
    V = np.zeros((nbfun, ncells, nq))
    G = np.zeros((nbfun, dim, ncells, nq))
    _fill(ptr, nodes, val, grad, slot, ncells, nq, loc_nodes, V, G)
    return loc_nodes, V, G, counts


def component_views(blocks, ncomp):
    """Vector-valued local functions without storing their zero components.

    ``blocks[k]`` is the scalar field of local function ``k``, shape
    ``(ncells, nq)`` (values) or ``(dim, ncells, nq)`` (gradients).  Local
    function ``ncomp * k + c`` of an ``ElementVector`` is ``blocks[k]`` in
    component ``c`` and zero elsewhere.  All of them are returned as strided
    views into one buffer laid out ``Z..Z B_0 Z..Z B_1 ...`` (``ncomp - 1``
    zero blocks between data blocks), so memory is about ``ncomp`` times lower
    than storing every component.

    Returns
    -------
    list of ndarray
        ``nbfun * ncomp`` arrays of shape ``(ncomp,) + blocks.shape[1:]``.
    """
    nb = blocks.shape[0]
    sh = blocks.shape[1:]
    buf = np.zeros((ncomp * nb + ncomp - 1,) + sh)
    buf[ncomp - 1::ncomp][:nb] = blocks
    out = []
    for k in range(nb):
        base = ncomp * k + ncomp - 1
        for c in range(ncomp):
            out.append(buf[base - c:base - c + ncomp])
    return out
