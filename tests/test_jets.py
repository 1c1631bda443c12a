"""Unit jets and the one linearity check (skfem_meshfree/assembly/jets.py)."""
import numpy as np
import pytest
import skfem
from skfem import BilinearForm, LinearForm
from skfem.helpers import dot, grad
from skfem.models.poisson import laplace

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.assembly.jets import (
    check_bilinear,
    check_linear,
    check_linearity,
    form_parameters,
    jet_combination,
    jet_matrix,
    jet_vector,
    unit_jets,
)

from .helpers import make_mesh


def basis(vector=False):
    e = skfem.ElementQuad1()
    return MeshfreeBasis(make_mesh("quad", 4, 0.2), skfem.ElementVector(e) if vector else e)


@pytest.mark.parametrize("vector", [False, True])
def test_unit_jets_are_values_then_gradients_per_component(vector):
    b = basis(vector)
    jets = unit_jets(b)
    nc, dim = b.ncomp, 2
    assert len(jets) == nc * (1 + dim)
    for alpha, (f,) in enumerate(jets):
        c, t = divmod(alpha, 1 + dim)
        val = f if nc == 1 else f[c]
        gr = f.grad if nc == 1 else f.grad[c]
        assert np.all(val == (1.0 if t == 0 else 0.0))
        for d in range(dim):
            assert np.all(gr[d] == (1.0 if t == 1 + d else 0.0))
        assert np.asarray(f).sum() + f.grad.sum() == b.dx.size  # one unit only
    coef = np.random.default_rng(0).uniform(size=(len(jets),) + b.dx.shape)
    comb = jet_combination(coef, b)
    ref = sum(coef[a] * np.asarray(j[0]) for a, j in enumerate(jets))
    assert np.allclose(np.asarray(comb), ref)


def test_the_jet_tables_carry_the_point_measure():
    b = basis()
    w = form_parameters(laplace, b, {})
    D = jet_matrix(laplace, b, w)
    assert D.shape == (3, 3) + b.dx.shape
    assert np.array_equal(D[1, 1], b.dx) and np.all(D[0] == 0.0)
    load = LinearForm(lambda v, w: 2.0 * v + grad(v)[1])
    C = jet_vector(load, b, form_parameters(load, b, {}))
    assert np.array_equal(C[0], 2.0 * b.dx) and np.all(C[1] == 0.0)
    assert np.array_equal(C[2], b.dx)


@pytest.mark.parametrize("fun, ok", [
    (lambda u, v, w: dot(grad(u), grad(v)) + u * v, True),
    (lambda u, v, w: np.maximum(u, 0) * v, False),
    (lambda u, v, w: u * v + 1.0, False),
    (lambda u, v, w: np.nan * u * v, False),
])
def test_one_checker_for_bilinear_forms(fun, ok):
    b = basis()
    form = BilinearForm(fun)
    w = form_parameters(form, b, {})
    D = jet_matrix(form, b, w)
    verdict = check_linearity(form, b, D, w)
    assert verdict[0] == ok and (verdict[1] == "") == ok
    assert check_bilinear(form, b, D, w) == verdict


@pytest.mark.parametrize("fun, ok", [
    (lambda v, w: w.x[0] * v + grad(v)[0], True),
    (lambda v, w: v * v, False),
    (lambda v, w: 1.0 + v, False),
])
def test_one_checker_for_linear_forms(fun, ok):
    b = basis()
    form = LinearForm(fun)
    w = form_parameters(form, b, {})
    C = jet_vector(form, b, w)
    verdict = check_linearity(form, b, C, w)
    assert verdict[0] == ok
    assert check_linear(form, b, C, w) == verdict
    if not ok:
        assert "differs from the jet contraction" in verdict[1]


def test_a_form_that_raises_on_the_combination_fails_the_check():
    b = basis()
    jets = {id(np.asarray(j[0]).base) for j in unit_jets(b)}

    def picky(v, w):
        if np.asarray(v).min() < 0:  # only the random combination has negatives
            raise ValueError("negative")
        return v

    form = LinearForm(picky)
    w = form_parameters(form, b, {})
    ok, detail = check_linearity(form, b, jet_vector(form, b, w), w)
    assert jets and not ok and "raised ValueError (negative)" in detail
