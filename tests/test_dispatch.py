"""The guarded assembly dispatch (skfem_meshfree/assembly/dispatch.py).

The fast path is taken for bilinear forms and refused (with a warning) for
others; elemental matrices come from the generic path; forms reading second
derivatives get a clear error; the verdicts of both form kinds are cached in
one cache without keeping anything alive; ``set_fast_assembly`` is a function
and a context manager.  (scikit-fem's private API: tests/test_skfem_hooks.py.)
"""
import gc
import warnings
import weakref

import numpy as np
import pytest
import skfem
from skfem import BilinearForm, LinearForm
from skfem.assembly.form.coo_data import COOData
from skfem.helpers import dd, ddot, dot, grad
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace, mass

from skfem_meshfree import MeshfreeBasis, NonBilinearFormWarning, set_fast_assembly
from skfem_meshfree.assembly import (
    MeshfreeDerivativeError,
    assemble_bilinear,
    cached_verdict,
    fast_assembly_enabled,
)

from .helpers import element_for, make_mesh, with_zones


def meshfree(n=6, vector=False):
    m = with_zones(make_mesh("quad", n, 0.2, 3))
    e = element_for("quad")
    return MeshfreeBasis(m, skfem.ElementVector(e) if vector else e, elements="mf")


def generic(form, basis, **kw):
    prev = set_fast_assembly(False)
    try:
        return skfem.asm(form, basis, **kw)
    finally:
        set_fast_assembly(prev)


def counting(fun):
    """A BilinearForm that counts its calls."""
    calls = []

    def form(u, v, w):
        calls.append(1)
        return fun(u, v, w)

    return BilinearForm(form), calls


def test_asm_takes_the_fast_path_and_checks_once_per_form_and_basis():
    mf = meshfree()
    form, calls = counting(lambda u, v, w: dot(grad(u), grad(v)) + u * v)
    nj = 3 ** 2  # (1 + dim)^2 unit-jet pairs, 2D scalar
    K1 = skfem.asm(form, mf)
    assert len(calls) == nj + 1  # the jets and one bilinearity check
    K2 = skfem.asm(form, mf)
    assert len(calls) == 2 * nj + 1  # the verdict is cached
    assert abs(K1 - K2).max() == 0.0
    skfem.asm(form, meshfree(4))  # another basis: checked again
    assert len(calls) == 3 * nj + 2


# -- bilinearity ---------------------------------------------------------------

@pytest.mark.parametrize("fun", [
    lambda u, v, w: np.maximum(u, 0) * v,
    lambda u, v, w: u * u * v,
    lambda u, v, w: u * v + 1.0,
    lambda u, v, w: np.abs(dot(grad(u), grad(v))),
])
def test_non_bilinear_forms_get_the_generic_result_and_a_warning(fun):
    mf = meshfree()
    form = BilinearForm(fun)
    with pytest.warns(NonBilinearFormWarning, match="not bilinear"):
        K = skfem.asm(form, mf)
    ref = generic(form, mf)
    assert abs(K - ref).max() == 0.0
    # what the unchecked fast path would have given instead
    fast = COOData(*assemble_bilinear(form, mf)).tocsr()
    assert abs(fast - ref).max() > 1e-3 * abs(ref).max()


def test_a_non_bilinear_verdict_is_cached_and_warned_each_time():
    mf = meshfree()
    form, calls = counting(lambda u, v, w: np.maximum(u, 0) * v)
    with pytest.warns(NonBilinearFormWarning):
        skfem.asm(form, mf)
    first = len(calls)
    with pytest.warns(NonBilinearFormWarning):
        skfem.asm(form, mf)
    assert len(calls) - first == mf.Nbfun ** 2  # the generic path only


@pytest.mark.parametrize("vector", [False, True])
def test_bilinear_forms_pass_the_check(vector):
    mf = meshfree(vector=vector)
    lam, mu = lame_parameters(3e7, 0.3)  # large coefficients: the tolerance is relative
    forms = ([linear_elasticity(lam, mu), BilinearForm(lambda u, v, w: dot(u, v))]
             if vector else
             [laplace, mass, BilinearForm(lambda u, v, w: (1 + w.x[0] ** 2) * u.grad[0] * v),
              BilinearForm(lambda u, v, w: ((u + v) ** 2 - u ** 2 - v ** 2) / 2)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", NonBilinearFormWarning)
        for form in forms:
            K = skfem.asm(form, mf)
            ref = generic(form, mf)
            assert abs(K - ref).max() <= 1e-13 * abs(ref).max()


def test_the_verdict_cache_keeps_nothing_alive():
    mf = meshfree()
    form = BilinearForm(lambda u, v, w: u * v)
    assert cached_verdict(form, mf) is None
    skfem.asm(form, mf)
    assert cached_verdict(form, mf) == (True, "")
    refs = weakref.ref(mf), weakref.ref(form.form)
    del mf, form
    gc.collect()
    assert refs[0]() is None and refs[1]() is None


def test_one_cache_holds_both_form_kinds_apart():
    """One function, assembled as a bilinear and as a linear form on the same
    basis: each kind has its own verdict (here: bilinear, but not linear)."""
    mf = meshfree()

    def fun(*args):
        return args[0] * args[-2] if len(args) == 3 else args[0] * args[0]

    bf, lf = BilinearForm(fun), LinearForm(fun)
    skfem.asm(bf, mf)
    assert cached_verdict(lf, mf) is None
    skfem.asm(lf, mf)
    assert cached_verdict(bf, mf)[0] and not cached_verdict(lf, mf)[0]
    assert "differs from the jet contraction" in cached_verdict(lf, mf)[1]


def test_the_warning_points_at_the_caller():
    mf = meshfree()
    with pytest.warns(NonBilinearFormWarning) as rec:
        skfem.asm(BilinearForm(lambda u, v, w: np.maximum(u, 0) * v), mf)
    assert rec[0].filename == __file__


def test_set_fast_assembly_is_a_function_and_a_context_manager():
    assert fast_assembly_enabled()
    prev = set_fast_assembly(False)
    try:
        assert prev == True and bool(prev) and repr(prev) == "True"  # noqa: E712
        assert not fast_assembly_enabled()
        with set_fast_assembly(True) as before:
            assert fast_assembly_enabled() and not before
            with set_fast_assembly(False):
                assert not fast_assembly_enabled()
            assert fast_assembly_enabled()
        assert not fast_assembly_enabled()
    finally:
        assert set_fast_assembly(prev) == False  # noqa: E712
    assert fast_assembly_enabled()
    with pytest.raises(KeyError):
        with set_fast_assembly(False):
            raise KeyError("restored on errors too")
    assert fast_assembly_enabled()
    mf = meshfree()
    form, calls = counting(lambda u, v, w: dot(grad(u), grad(v)))
    with set_fast_assembly(False):
        slow = skfem.asm(form, mf)
    assert len(calls) == mf.Nbfun ** 2  # the generic path
    fast = skfem.asm(form, mf)
    assert len(calls) == mf.Nbfun ** 2 + 3 ** 2 + 1  # the jets and the check
    assert abs(fast - slow).max() <= 1e-13 * abs(slow).max()


# -- elemental matrices --------------------------------------------------------

@pytest.mark.parametrize("vector", [False, True])
def test_elemental_and_tolocal_work_on_a_meshfree_basis(vector):
    mf = meshfree(vector=vector)
    form = linear_elasticity(*lame_parameters(1.0, 0.3)) if vector else laplace
    coo = form.elemental(mf)
    local = coo.tolocal()
    assert local.shape == (mf.nelems, mf.Nbfun, mf.Nbfun)
    # scikit-fem's generic matrices, which sum to the fast path's
    prev = set_fast_assembly(False)
    try:
        ref = form.elemental(mf)
    finally:
        set_fast_assembly(prev)
    assert np.array_equal(local, ref.tolocal())
    K = skfem.asm(form, mf)
    assert abs(coo.tocsr() - K).max() <= 1e-13 * abs(K).max()


# -- derivatives a meshfree basis does not have ---------------------------------

@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("fun", [
    lambda u, v, w: ddot(dd(u), dd(v)),
    lambda u, v, w: (u.hess[0, 0] + u.hess[1, 1]) * v,
    lambda u, v, w: dot(grad(u), grad(v)) + dd(v)[0][0] * u,
    lambda u, v, w: u.grad3[0, 0, 0] * v,
])
def test_second_derivatives_raise_a_clear_error(fast, fun):
    mf = meshfree()
    prev = set_fast_assembly(fast)
    try:
        with pytest.raises(MeshfreeDerivativeError, match="no second .* derivatives"):
            skfem.asm(BilinearForm(fun), mf)
        with pytest.raises(MeshfreeDerivativeError):
            BilinearForm(fun).elemental(mf)
    finally:
        set_fast_assembly(prev)


def test_other_form_errors_are_left_alone():
    mf = meshfree()

    @BilinearForm
    def broken(u, v, w):
        raise KeyError("not a derivative")

    with pytest.raises(KeyError, match="not a derivative"):
        skfem.asm(broken, mf)
    with pytest.raises(AttributeError):  # w has no such field: scikit-fem's own error
        skfem.asm(BilinearForm(lambda u, v, w: w.nothing * u * v), mf)
