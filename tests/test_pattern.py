"""The node-pair pattern and the contraction kernels
(skfem_meshfree/assembly/pattern.py): the same result for any thread count and
any order of a cell's local functions, to the last bit."""
import gc
import weakref

import numpy as np
import pytest
import scipy.sparse as sp
import skfem
from skfem.assembly.form.coo_data import COOData
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace, unit_load

from skfem_meshfree import MeshfreeBasis, set_fast_assembly
from skfem_meshfree.assembly.jets import form_parameters, jet_matrix, jet_vector
from skfem_meshfree.assembly.pattern import (
    accumulate,
    contract_bilinear,
    contract_linear,
    incidence,
    node_pattern,
    pattern,
)

from .helpers import element_for, make_mesh


@pytest.mark.parametrize("kind", ["quad", "tri", "hex"])
def test_incidence_lists_each_nodes_cells_ascending(kind):
    m = make_mesh(kind, 6 if kind != "hex" else 4, 0.2)
    zone = np.nonzero(m.p[0, m.t].mean(axis=0) < 0.6)[0]
    lay = MeshfreeBasis(m, element_for(kind), elements=zone).layout
    cnt, cells = incidence(lay.loc_nodes, lay.counts, m.nvertices)
    assert cnt[0] == 0 and cnt[-1] == lay.counts.sum() == len(cells)
    for n in range(m.nvertices):
        ref = [e for e in range(lay.ncells) if n in lay.loc_nodes[:lay.counts[e], e]]
        assert cells[cnt[n]:cnt[n + 1]].tolist() == ref


@pytest.mark.parametrize("ncomp", [1, 2])
def test_contraction_by_row_ranges_in_threads_is_the_one_thread_sum(ncomp):
    """Threads take ranges of rows and the cells touching them; every entry
    still gets its cells' terms in cell order, so the matrix is the same to
    the last bit for any thread count (and equals the plain cell-by-cell sum
    of the module's first kernel, which the one-thread path is)."""
    m = make_mesh("quad", n=16, jitter=0.2)
    e = skfem.ElementQuad1() if ncomp == 1 else skfem.ElementVector(skfem.ElementQuad1())
    b = MeshfreeBasis(m, e, elements=np.nonzero(m.p[0, m.t].mean(axis=0) < 0.6)[0])
    form = laplace if ncomp == 1 else linear_elasticity(*lame_parameters(1.0, 0.3))
    D = jet_matrix(form, b, form_parameters(form, b, {}))
    indptr, indices = node_pattern(b)
    lay = b.layout

    def run(threads):
        out = np.zeros((len(indices), ncomp, ncomp))
        accumulate(lay.loc_nodes, lay.counts, lay.V, lay.G, D, ncomp, indptr, indices,
                      out, threads=threads)
        return out

    ref = run(1)
    assert np.abs(ref).max() > 0
    for threads in (2, 3, 7):
        assert np.array_equal(run(threads), ref)


@pytest.mark.parametrize("kind", ["quad", "tri", "hex"])
def test_node_pattern_is_the_cells_connectivity_with_any_threads(kind):
    """The node-pair pattern (rows in ranges, one per thread) is the sparsity of
    C^T C, C the cells' incidence of their local functions, each row ascending,
    with 1, 2, 3 or more threads than rows ranges can use."""
    m = make_mesh(kind, 8 if kind != "hex" else 4, 0.2)
    zone = np.nonzero(m.p[0, m.t].mean(axis=0) < 0.6)[0]
    b = MeshfreeBasis(m, element_for(kind), elements=zone)
    lay = b.layout
    rows = np.repeat(np.arange(lay.ncells), lay.counts)
    cols = np.concatenate([lay.loc_nodes[:c, e] for e, c in enumerate(lay.counts)])
    C = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(lay.ncells, m.nvertices))
    ref = (C.T @ C).tocsr()
    ref.sort_indices()
    for threads in (1, 2, 3, 64):
        indptr, indices = pattern(lay.loc_nodes, lay.counts, m.nvertices, threads=threads)
        assert np.array_equal(indptr, ref.indptr) and np.array_equal(indices, ref.indices)


def test_contraction_does_not_depend_on_the_order_of_a_cells_functions():
    """The kernel walks a pattern row where a cell's columns ascend (the
    layout's unions do) and bisects it where they do not: the same matrix to
    the last bit with each cell's local functions in a random order."""
    m = make_mesh("quad", n=10, jitter=0.2)
    b = MeshfreeBasis(m, skfem.ElementVector(skfem.ElementQuad1()))
    form = linear_elasticity(*lame_parameters(1.0, 0.3))
    D = jet_matrix(form, b, form_parameters(form, b, {}))
    indptr, indices = node_pattern(b)
    lay = b.layout
    assert np.all(np.diff(lay.loc_nodes[:lay.counts.min()], axis=0) > 0)
    loc, V, G = lay.loc_nodes.copy(), lay.V.copy(), lay.G.copy()
    rng = np.random.default_rng(0)
    for e in range(lay.ncells):
        p = rng.permutation(lay.counts[e])
        loc[:len(p), e], V[:len(p), e], G[:len(p), :, e] = (
            loc[p, e], V[p, e], G[p, :, e])
    out = []
    for args in ((lay.loc_nodes, lay.V, lay.G), (loc, V, G)):
        o = np.zeros((len(indices), 2, 2))
        accumulate(args[0], lay.counts, args[1], args[2], D, 2, indptr, indices, o,
                      threads=1)
        out.append(o)
    assert not np.array_equal(loc, lay.loc_nodes)
    assert np.abs(out[0]).max() > 0 and np.array_equal(out[0], out[1])


@pytest.mark.parametrize("vector", [False, True])
def test_contractions_match_scikit_fems_generic_path(vector):
    m = make_mesh("quad", n=6, jitter=0.2)
    e = skfem.ElementVector(skfem.ElementQuad1()) if vector else skfem.ElementQuad1()
    b = MeshfreeBasis(m, e)
    form = linear_elasticity(*lame_parameters(1.0, 0.3)) if vector else laplace
    K = contract_bilinear(b, jet_matrix(form, b, form_parameters(form, b, {}))).tocsr()
    with set_fast_assembly(False):
        ref = skfem.asm(form, b)
    assert abs(K - ref).max() <= 1e-13 * abs(ref).max()
    if not vector:
        C = jet_vector(unit_load, b, form_parameters(unit_load, b, {}))
        f = COOData(*contract_linear(b, C)).toarray()
        assert np.isclose(f.sum(), 1.0, rtol=1e-12)


def test_the_pattern_is_made_once_per_layout_and_keeps_nothing_alive():
    b = MeshfreeBasis(make_mesh("quad", 4), skfem.ElementQuad1())
    first = node_pattern(b)
    assert node_pattern(b) is first
    ref = weakref.ref(b.layout)
    del b
    gc.collect()
    assert ref() is None
