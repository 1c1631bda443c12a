"""Smoothed gradients (:mod:`skfem_meshfree.shape.smoothed`): the one-pass table
by point and the cell layout against the two-pass sums, to the last bit."""
import warnings

import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.layout import cell_unions, fill_entries
from skfem_meshfree.shape import coupled
from skfem_meshfree.shape.smoothed import smoothed_cell_layout, smoothed_gradients

from .helpers import make_mesh


def _smoothed_gradients_reference(npts, pptr, pidx, particles, pval, fptr, fnodes, fval,
                                  sptr, sidx, snw, vol, nnodes):
    """Two passes in plain Python, as the kernel was first written: the same
    operations in the same order."""
    def seen(g):
        out = []
        for e in range(sptr[g] - 1, sptr[g + 1]):
            r = g if e < sptr[g] else npts + sidx[e]
            for n in list(particles[pidx[pptr[r]:pptr[r + 1]]]) + list(fnodes[fptr[r]:fptr[r + 1]]):
                if n not in out:
                    out.append(int(n))
        return out

    dim = snw.shape[1]
    ptr, nodes, val, grad = [0], [], [], []
    for g in range(npts):
        ns = seen(g)
        slot = {n: i for i, n in enumerate(ns)}
        v, gr = [0.0] * len(ns), [[0.0] * dim for _ in ns]
        for p in range(pptr[g], pptr[g + 1]):
            v[slot[particles[pidx[p]]]] += pval[p]
        for p in range(fptr[g], fptr[g + 1]):
            v[slot[fnodes[p]]] += fval[p]
        inv = 1.0 / vol[g]
        for e in range(sptr[g], sptr[g + 1]):
            r = npts + sidx[e]
            for p in range(pptr[r], pptr[r + 1]):
                for d in range(dim):
                    gr[slot[particles[pidx[p]]]][d] += pval[p] * snw[e, d] * inv
            for p in range(fptr[r], fptr[r + 1]):
                for d in range(dim):
                    gr[slot[fnodes[p]]][d] += fval[p] * snw[e, d] * inv
        nodes += ns
        val += v
        grad += gr
        ptr.append(len(nodes))
    return (np.array(ptr), np.array(nodes, dtype=np.int64), np.array(val),
            np.array(grad).reshape(-1, dim))


@pytest.mark.parametrize("kind, support, grows", [("tri", 2.0, False), ("tri", 4.5, True),
                                                  ("hex", 2.0, False)])
def test_smoothed_kernels_equal_the_two_pass_sums(kind, support, grows, monkeypatch):
    """The smoothing kernels on the inputs a basis gives them (boundary='fe':
    FE-node entries included): the one-pass table by point
    (:func:`smoothed_gradients`, its output grown by doubling where the points
    see more nodes than its first guess) is the two-pass sums' to the last
    bit; the cell layout written straight from the same inputs
    (:func:`smoothed_cell_layout`; the blocks write its plan,
    :class:`SmoothedCells`, into views of the zone's layout; its union buffer grown
    where the cells see more than its first guess) is what ``cell_unions`` and
    ``fill_entries`` make of that table, to the last bit."""
    calls = []
    real = coupled.SmoothedCells

    def spy(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(coupled, "SmoothedCells", spy)
    m = make_mesh(kind, n={"tri": 6, "hex": 4}[kind] * (2 if grows else 1), jitter=0.2)
    el = skfem.ElementTriP1() if kind == "tri" else skfem.ElementHex1()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the large support's overlap warning
        MeshfreeBasis(m, el, elements=np.nonzero(m.p[0, m.t].mean(axis=0) < 0.6)[0],
                      support=support)
    assert calls
    for args in calls:
        ncells, nq = args[:2]
        loc, V, G, counts = smoothed_cell_layout(*args)
        table = smoothed_gradients(ncells * nq, *args[2:])
        for a, b in zip(table, _smoothed_gradients_reference(ncells * nq, *args[2:])):
            assert np.array_equal(a, b)
        assert np.asarray(args[6]).size > 1  # FE entries present
        ptr, nodes, val, grad = table
        slot = np.empty(len(nodes), dtype=np.int64)
        counts_ref = np.zeros(ncells, dtype=np.int64)
        cell_unions(ptr, nodes, ncells, nq, slot, counts_ref)
        assert np.array_equal(counts, counts_ref) and loc.shape[0] == counts.max()
        loc_ref, V_ref, G_ref = np.zeros_like(loc), np.zeros_like(V), np.zeros_like(G)
        fill_entries(ptr, nodes, val, grad, slot, ncells, nq, loc_ref, V_ref, G_ref)
        assert np.array_equal(loc, loc_ref)
        assert np.array_equal(V, V_ref) and np.array_equal(G, G_ref)
        # what the blocks do: the plan written into views of a larger layout
        # (more rows, the block's columns at an offset) writes the same
        # numbers there and nothing elsewhere
        plan, rows, o = real(*args), loc.shape[0], 5
        big = (np.full((rows + 3, ncells + 9), -7, dtype=np.int64),
               np.full((rows + 3, ncells + 9, nq), -7.0),
               np.full((rows + 3, G.shape[1], ncells + 9, nq), -7.0))
        plan.fill(big[0][:, o:o + ncells], big[1][:, o:o + ncells], big[2][:, :, o:o + ncells])
        written = np.arange(rows)[:, None] < counts[None, :]  # (rows, ncells)
        for full, ref, axis in zip(big, (loc, V, G), (1, 1, 2)):
            part, ref = np.moveaxis(full, axis, 1), np.moveaxis(ref, axis, 1)
            inside = part[:, o:o + ncells]
            k = written.reshape(written.shape + (1,) * (ref.ndim - 2))
            assert np.array_equal(np.where(k, inside[:rows], 0), ref)  # ref: zero padding
            assert np.all(np.where(k, -7, inside[:rows]) == -7) and np.all(inside[rows:] == -7)
            assert np.all(part[:, :o] == -7) and np.all(part[:, o + ncells:] == -7)
        # the cases that must grow the buffers (the table by point, the cells'
        # unions: more entries than the first guess) and those that need not
        assert (ptr[-1] > 32 * ncells * nq + 64) == grows
        assert (counts.sum() > 48 * ncells + 64) == grows
