"""Bases built in blocks of cells (skfem_meshfree.blocks): the same shape
functions as one block, bitwise the same with any number of threads."""
import warnings

import numpy as np
import pytest
import skfem
from scipy.sparse import csr_matrix
from skfem.models.elasticity import lame_parameters, linear_elasticity

from skfem_meshfree import InconsistentMomentError, MeshfreeBasis, SupportTooLargeError, blocks
from skfem_meshfree import neighbours as nb

QUAD = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 21), np.linspace(0, 1, 17))
CASES = {
    "quad": (QUAD, skfem.ElementQuad1(), {}),
    "quad-zone-vector": (QUAD, skfem.ElementVector(skfem.ElementQuad1()),
                         dict(elements=lambda x: x[0] > 0.4)),
    "quad-n2": (QUAD, skfem.ElementQuad1(), dict(order=2, support=3.2)),
    "quad-gauss": (QUAD, skfem.ElementQuad1(), dict(integration="gauss")),
    "quad-interface": (QUAD, skfem.ElementQuad1(),
                       dict(elements=lambda x: x[0] > 0.4, boundary="interface")),
    "tri": (skfem.MeshTri.init_sqsymmetric().refined(3), skfem.ElementTriP1(),
            dict(elements=lambda x: x[1] > 0.3)),
    "hex": (skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 6)] * 3), skfem.ElementHex1(),
            dict(elements=lambda x: x[0] > 0.3)),
    "tet": (skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 5)] * 3), skfem.ElementTetP1(), {}),
    "line": (skfem.MeshLine(np.linspace(0, 1, 41)), skfem.ElementLineP1(),
             dict(elements=lambda x: x[0] > 0.5)),
}


def build(monkeypatch, case, block, threads):
    m, e, kw = CASES[case]
    monkeypatch.setattr(blocks, "BLOCK_CELLS", {1: block, 2: block, 3: block})
    monkeypatch.setenv("SKFEM_MESHFREE_THREADS", str(threads))
    with np.errstate(all="ignore"), pytest.warns() if kw.get("order") == 2 else _null():
        return MeshfreeBasis(m, e, **kw)


class _null:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def shape_matrices(b):
    """Values and gradients at the points as sparse point x node matrices."""
    T = b.point_table()
    shape = (T.x.shape[0], b.mesh.nvertices)
    return [csr_matrix((T.val, T.nodes, T.ptr), shape=shape)] + [
        csr_matrix((T.grad[:, d], T.nodes, T.ptr), shape=shape)
        for d in range(T.grad.shape[1])]


@pytest.mark.parametrize("case", sorted(CASES))
def test_blocks_give_the_same_shape_functions(monkeypatch, case):
    one = build(monkeypatch, case, 10 ** 9, 1)
    many = build(monkeypatch, case, 7, 1)
    assert one.layout.ncells >= 2 * 7  # several blocks
    for k in ("x", "dx", "cells"):
        assert np.array_equal(getattr(one.layout, k), getattr(many.layout, k))
    for a, r in zip(shape_matrices(many), shape_matrices(one)):
        assert abs(a - r).max() <= 1e-13 * abs(r).max()
    assert many.N == one.N


@pytest.mark.parametrize("case", ["quad-zone-vector", "hex", "quad-n2"])
def test_threads_do_not_change_a_bit(monkeypatch, case):
    ref = build(monkeypatch, case, 11, 1)
    for threads in (2, 3):
        b = build(monkeypatch, case, 11, threads)
        for k in ("loc_nodes", "V", "G", "counts", "x", "dx", "cells"):
            assert np.array_equal(getattr(b.layout, k), getattr(ref.layout, k)), k
        assert np.array_equal(b.element_dofs, ref.element_dofs)


def test_blocked_patch_test_is_exact(monkeypatch):
    """Linear patch test of elasticity on a jittered coupled model, built in
    many blocks with two threads: exact to round-off."""
    rng = np.random.default_rng(3)
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 17), np.linspace(0, 1, 17))
    inner = (m.p > 1e-9).all(axis=0) & (m.p < 1 - 1e-9).all(axis=0)
    p = m.p.copy()
    p[:, inner] += rng.uniform(-0.2, 0.2, (2, inner.sum())) / 16
    m = skfem.MeshQuad(p, m.t)
    e = skfem.ElementVector(skfem.ElementQuad1())
    zone = m.p[0, m.t].mean(axis=0) < 0.6
    monkeypatch.setattr(blocks, "BLOCK_CELLS", {2: 9})
    monkeypatch.setenv("SKFEM_MESHFREE_THREADS", "2")
    mf = MeshfreeBasis(m, e, elements=np.nonzero(zone)[0])
    fe = skfem.Basis(m, e, elements=np.nonzero(~zone)[0])
    K = skfem.asm(linear_elasticity(*lame_parameters(1.0, 0.3)), [fe, mf])
    full = skfem.Basis(m, e)
    u0 = np.zeros(K.shape[0])
    u0[full.nodal_dofs[0]] = 0.1 + 0.3 * m.p[0] - 0.2 * m.p[1]
    u0[full.nodal_dofs[1]] = -0.2 + 0.1 * m.p[0] + 0.4 * m.p[1]
    D = full.get_dofs().all()
    x = np.zeros(K.shape[0])
    x[D] = u0[D]
    u = skfem.solve(*skfem.condense(K, np.zeros(K.shape[0]), x=x, D=D))
    err = np.abs(mf.nodal_values(u) - u0).max() / np.abs(u0).max()
    assert err < 1e-12


def test_inconsistent_points_are_named_with_their_block(monkeypatch):
    monkeypatch.setattr(blocks, "BLOCK_CELLS", {2: 50})
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 21), np.linspace(0, 1, 21))
    with pytest.raises(InconsistentMomentError, match=r"blocks of 50 cells.*zone cells"):
        MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=0.6)


def test_whole_zone_memory_is_checked_before_the_blocks(monkeypatch):
    """Each block alone would fit, the whole zone would not: refused, with a
    support that fits the whole zone."""
    monkeypatch.setattr(blocks, "BLOCK_CELLS", {2: 16})
    monkeypatch.setattr(nb, "MEMORY_LIMIT", 1e7)  # 10 MB
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 41), np.linspace(0, 1, 41))
    with pytest.raises(SupportTooLargeError, match=r"support <= [\d.]+ would fit") as err:
        MeshfreeBasis(m, skfem.ElementQuad1(), support=4.0)
    c = float(str(err.value).split("support <= ")[1].split()[0])
    assert 1.5 <= c < 4.0
    MeshfreeBasis(m, skfem.ElementQuad1(), support=c)


def test_bad_thread_count_is_refused(monkeypatch):
    monkeypatch.setenv("SKFEM_MESHFREE_THREADS", "two")
    with pytest.raises(ValueError, match="SKFEM_MESHFREE_THREADS='two'"):
        MeshfreeBasis(QUAD, skfem.ElementQuad1())
    monkeypatch.setenv("SKFEM_MESHFREE_THREADS", "0")
    with pytest.raises(ValueError, match="positive integer"):
        MeshfreeBasis(QUAD, skfem.ElementQuad1())


def test_unused_layout_rows_are_not_kept(monkeypatch):
    """The layout is a view of the first rows of its (lazily zeroed) buffer,
    as deep as the most local functions of any cell, padded as before."""
    b = build(monkeypatch, "quad", 17, 1)
    lay = b.layout
    assert lay.V.shape[0] == lay.counts.max() == b.Nbfun
    e = np.argmin(lay.counts)
    assert np.all(lay.V[lay.counts[e]:, e] == 0)
    assert np.all(lay.loc_nodes[lay.counts[e]:, e] == lay.loc_nodes[0, e])


def test_layout_grows_while_threads_write_it(monkeypatch, caplog):
    """A grid coarse in x, then 4x finer: the nodes' supports follow their
    longest edge (the y-spacing), so cells in the fine part see far more
    nodes than the first block's.  The layout is grown while other threads
    write blocks into it (:meth:`blocks._Growing.writing`); the result is the
    same to the bit with 1, 2 and 3 threads, and that of a single block to
    round-off."""
    x = np.concatenate([np.linspace(0.0, 1.0, 21), np.linspace(1.0, 1.5, 41)[1:]])
    m = skfem.MeshQuad.init_tensor(x, np.linspace(0.0, 0.2, 5))

    def basis():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the supports' overlap warning
            return MeshfreeBasis(m, skfem.ElementQuad1())

    monkeypatch.setattr(blocks, "BLOCK_CELLS", {2: 10 ** 9})
    one = basis()
    monkeypatch.setattr(blocks, "BLOCK_CELLS", {2: 12})
    built = []
    for threads in (1, 2, 3):
        monkeypatch.setenv("SKFEM_MESHFREE_THREADS", str(threads))
        caplog.clear()
        with caplog.at_level("DEBUG", logger="skfem_meshfree.blocks"):
            built.append(basis())
        assert "layout grown" in caplog.text
    ref = built[0].layout
    for b in built[1:]:
        for k in ("loc_nodes", "V", "G", "counts", "x", "dx"):
            assert np.array_equal(getattr(b.layout, k), getattr(ref, k)), k
    # the first blocks that 3 threads start together are all coarse: whichever
    # finishes first sizes the layout for far fewer functions than the fine cells'
    first = ref.counts[:3 * 12]
    assert np.all(ref.x[0, :3 * 12] < 0.8) and ref.counts.max() > 2 * first.max() + 8
    for a, r in zip(shape_matrices(built[0]), shape_matrices(one)):
        assert abs(a - r).max() <= 1e-13 * abs(r).max()


def test_growing_layout_waits_for_writers():
    """Growing replaces the arrays, so it waits until the blocks being written
    are done, and keeps what they wrote."""
    import threading
    import time
    g = blocks._Growing(6, 1, 1)
    entered, done = threading.Event(), []

    def writer():
        with g.writing(2) as (L, V, G):
            entered.set()
            time.sleep(0.2)
            V[1, :3] = 7.0
            done.append(time.perf_counter())

    t = threading.Thread(target=writer)
    t.start()
    entered.wait()
    with g.writing(40) as (L, V, G):
        grown = time.perf_counter()
        assert g.rows >= 40 and V.shape[0] >= 40
        assert np.all(V[1, :3] == 7.0) and np.all(V[1, 3:] == 0.0)
    t.join()
    assert done and grown >= done[0]
