"""The fast path's COO blocks (skfem_meshfree/assembly/coo.py): CSR straight from the
pattern, sums of blocks as CSR sums, the same matrices as scikit-fem's stacked
route."""
import numpy as np
import pytest
import skfem
from skfem import BilinearForm, LinearForm, asm
from skfem.assembly.form.coo_data import COOData
from skfem.helpers import ddot, dot, grad, sym_grad

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.assembly.coo import COOSum, PatternCOO


@BilinearForm
def laplace_mass(u, v, w):
    return dot(grad(u), grad(v)) + 0.3 * u * v


@BilinearForm
def elasticity(u, v, w):
    return 2.0 * ddot(sym_grad(u), sym_grad(v)) + 0.1 * dot(u, v)


def _zone(mesh, e, frac=0.4):
    zone = mesh.p[0, mesh.t].mean(axis=0) < frac
    fe = skfem.Basis(mesh, e, elements=np.nonzero(~zone)[0])
    mf = MeshfreeBasis(mesh, e, elements=np.nonzero(zone)[0], order=1, support=2.0)
    return fe, mf


def _stacked(form, bases):
    """scikit-fem's route: the blocks' triplets stacked, then one tocsr."""
    blocks = [form.coo_data(b) for b in bases]
    return sum(COOData(c.indices, c.data, c.shape, None) for c in blocks).tocsr()


CASES = [
    ("quad scalar", lambda: skfem.MeshQuad.init_tensor(np.linspace(0, 1, 21),
                                                       np.linspace(0, 1, 17)),
     skfem.ElementQuad1(), laplace_mass),
    ("quad vector", lambda: skfem.MeshQuad.init_tensor(np.linspace(0, 1, 13),
                                                       np.linspace(0, 1, 11)),
     skfem.ElementVector(skfem.ElementQuad1()), elasticity),
    ("tri vector", lambda: skfem.MeshTri.init_sqsymmetric().refined(3),
     skfem.ElementVector(skfem.ElementTriP1()), elasticity),
    ("hex scalar", lambda: skfem.MeshHex.init_tensor(*(np.linspace(0, 1, 6),) * 3),
     skfem.ElementHex1(), laplace_mass),
    ("hex vector", lambda: skfem.MeshHex.init_tensor(*(np.linspace(0, 1, 5),) * 3),
     skfem.ElementVector(skfem.ElementHex1()), elasticity),
]


@pytest.mark.parametrize("name, mesh, e, form", CASES, ids=[c[0] for c in CASES])
def test_block_csr_is_the_triplets_csr_bitwise(name, mesh, e, form):
    """A meshfree block's CSR, built from its pattern, is scikit-fem's tocsr of
    its triplets to the last bit (the pattern has no duplicates to sum)."""
    m = mesh()
    for mf in (MeshfreeBasis(m, e, order=1, support=2.0), _zone(m, e)[1]):
        c = form.coo_data(mf)
        assert isinstance(c, PatternCOO)
        A = c.tocsr()
        B = COOData(c.indices, c.data, c.shape, None).tocsr()
        assert A.has_canonical_format
        assert A.shape == B.shape
        np.testing.assert_array_equal(A.indptr, B.indptr)
        np.testing.assert_array_equal(A.indices, B.indices)
        np.testing.assert_array_equal(A.data, B.data)
        # form.assemble takes the same route
        C = form.assemble(mf)
        assert (C != B).nnz == 0


@pytest.mark.parametrize("name, mesh, e, form", CASES, ids=[c[0] for c in CASES])
def test_asm_of_fe_and_meshfree_is_the_stacked_sum(name, mesh, e, form):
    """``asm(form, [fe, mf])`` (a COOSum: the blocks' CSR matrices added)
    equals the stacked route to round-off, in either order of the bases; it
    stores no entry that the stacked route lacks, and drops the entries that
    cancel exactly across blocks (the stacked route keeps them as explicit
    zeros: 249 of 8,826 in the 2D vector case)."""
    fe, mf = _zone(mesh(), e)
    K0 = _stacked(form, [fe, mf])
    r0, c0 = np.repeat(np.arange(K0.shape[0]), np.diff(K0.indptr)), K0.indices
    stored0 = set(zip(r0.tolist(), c0.tolist()))
    for bases in ([fe, mf], [mf, fe]):
        blocks = [form.coo_data(b) for b in bases]
        s = blocks[0] + blocks[1]
        assert isinstance(s, COOSum)
        K = asm(form, bases)
        assert K.format == "csr"
        assert K.has_canonical_format
        assert K.shape == K0.shape
        assert abs(K - K0).max() <= 1e-14 * abs(K0).max()
        r, c = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr)), K.indices
        assert set(zip(r.tolist(), c.tolist())) <= stored0
        assert (K.data != 0).all()
        # the triplets of the sum are the blocks' stacked
        np.testing.assert_array_equal(s.indices, np.hstack([b.indices for b in blocks]))
        np.testing.assert_array_equal(s.data, np.hstack([b.data for b in blocks]))


def test_reflected_add_reaches_the_sum():
    """``COOData + PatternCOO`` calls the subclass' ``__radd__`` first
    (Python's rule for a right operand whose type subclasses the left's), and
    ``sum`` starts from 0: both give a COOSum of the blocks in order."""
    fe, mf = _zone(skfem.MeshQuad().refined(3), skfem.ElementQuad1())
    a, b = laplace_mass.coo_data(fe), laplace_mass.coo_data(mf)
    assert type(a) is COOData
    for s, order in ((a + b, (a, b)), (b + a, (b, a)), (sum([a, b]), (a, b)),
                     ((a + b) + a, (a, b, a)), (a + (b + a), (a, b, a))):
        assert isinstance(s, COOSum)
        assert s.parts == order
    assert (0 + b) is b


def test_three_blocks_and_other_shapes():
    """A sum of three blocks, one of them a smaller matrix (padded, as
    ``COOData.__add__`` takes the largest shape)."""
    m = skfem.MeshQuad().refined(3)
    fe, mf = _zone(m, skfem.ElementQuad1())
    small = COOData(np.array([[0, 1], [1, 0]]), np.array([2.0, -1.0]), (3, 3), None)
    blocks = [laplace_mass.coo_data(fe), laplace_mass.coo_data(mf), small]
    K = sum(blocks).todefault()
    ref = sum(COOData(b.indices, b.data, b.shape, None) for b in blocks).tocsr()
    assert K.shape == ref.shape == (m.nvertices, m.nvertices)
    assert abs(K - ref).max() <= 1e-15 * abs(ref).max()


def _synthetic(nd, shape):
    """A 3-node pattern (full) with distinct values, two components."""
    indptr = np.array([0, 3, 6, 9])
    indices = np.array([0, 1, 2] * 3)
    values = np.arange(1.0, 1.0 + 9 * 4).reshape(9, 2, 2)
    return PatternCOO(indptr, indices, values, np.asarray(nd, dtype=np.int64), shape)


@pytest.mark.parametrize("nd", [
    [[0, 2, 4], [1, 3, 5]],      # interleaved: columns ascend as written
    [[0, 1, 2], [3, 4, 5]],      # by component: sorted afterwards
    [[5, 1, 3], [0, 4, 2]],      # scrambled
], ids=["interleaved", "blocked", "scrambled"])
def test_dof_maps(nd):
    """Any one-to-one DOF map gives the triplets' matrix."""
    c = _synthetic(nd, (6, 6))
    A = c.tocsr()
    B = COOData(c.indices, c.data, c.shape, None).tocsr()
    assert A.has_sorted_indices
    assert (A != B).nnz == 0


def test_shared_dofs_and_out_of_range_fall_back_to_the_triplets():
    """Two (component, node) pairs on one DOF, or DOFs outside the shape: the
    pattern is not a matrix's, so tocsr sums the triplets as scikit-fem would
    (or fails as it would)."""
    c = _synthetic([[0, 1, 2], [2, 3, 4]], (5, 5))  # DOF 2 twice
    B = COOData(c.indices, c.data, c.shape, None).tocsr()
    assert (c.tocsr() != B).nnz == 0
    with pytest.raises(ValueError):
        _synthetic([[0, 1, 2], [3, 4, 9]], (6, 6)).tocsr()


def test_exact_zeros_are_dropped_and_values_kept():
    """An entry that is exactly zero is not stored (scikit-fem's tocsr drops
    them too), and dropping it leaves the block's own values intact."""
    m = skfem.MeshQuad().refined(2)
    mf = MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=2.0)
    c = laplace_mass.coo_data(mf)
    values = c.pattern[2]
    values[0, 0, 0] = 0.0
    before = values.copy()
    A = c.tocsr()
    B = COOData(c.indices, c.data, c.shape, None).tocsr()
    assert A.nnz == B.nnz == np.count_nonzero(values) < values.size
    np.testing.assert_array_equal(values, before)
    assert (A != B).nnz == 0


def test_linear_forms_stay_plain():
    """Linear forms keep scikit-fem's COOData (vectors are not summed as CSR)."""
    fe, mf = _zone(skfem.MeshQuad().refined(3), skfem.ElementQuad1())
    load = LinearForm(lambda v, w: w.x[0] * v)
    assert type(load.coo_data(mf)) is COOData
    f = asm(load, [fe, mf])
    assert f.shape == (fe.N,)


def test_bases_by_keyword_and_replace_and_owned_arrays():
    """``vbasis=`` by keyword takes the right path (the fast one for the same
    basis, scikit-fem's for another); ``dataclasses.replace`` gives a plain
    COOData with the new values; the CSR of a block owns its arrays, so
    changing it leaves the block alone."""
    import dataclasses

    m = skfem.MeshQuad().refined(3)
    e = skfem.ElementQuad1()
    mf = MeshfreeBasis(m, e, order=1, support=2.0)
    mf2 = MeshfreeBasis(m, e, order=1, support=2.5)
    K = laplace_mass.assemble(mf)
    assert (laplace_mass.assemble(mf, vbasis=mf) != K).nnz == 0
    assert (asm(laplace_mass, mf, vbasis=mf) != K).nnz == 0
    assert isinstance(laplace_mass.coo_data(ubasis=mf), PatternCOO)
    cross = asm(laplace_mass, mf, vbasis=mf2)
    ref = laplace_mass.coo_data(mf, mf2).tocsr()  # two bases: the generic path
    assert abs(cross - ref).max() == 0.0
    c = laplace_mass.coo_data(mf)
    r = dataclasses.replace(c, data=2.0 * c.data)
    assert type(r) is COOData
    assert abs(r.tocsr() - 2.0 * K).max() <= 1e-15 * abs(K).max()
    A = c.tocsr()
    A *= 10.0
    A.data[:] = -1.0
    assert (c.tocsr() != K).nnz == 0


def test_the_old_module_path_is_an_alias():
    from skfem_meshfree import coo as old
    from skfem_meshfree.assembly import coo
    assert old.__doc__.startswith("Deprecated alias")
    for name in ("BlockCOO", "COOSum", "PatternCOO"):
        assert getattr(old, name) is getattr(coo, name)
