"""The guarded assembly dispatch (skfem_meshfree/assembly.py).

scikit-fem's private API it relies on is what we expect; the fast path is
taken for bilinear forms and refused (with a warning) for others; elemental
matrices come from the generic path; forms reading second derivatives get a
clear error; the bilinearity verdicts are cached without keeping anything alive.
"""
import gc
import inspect
import warnings
import weakref

import numpy as np
import pytest
import skfem
from skfem.assembly.form.bilinear_form import BilinearForm
from skfem.assembly.form.coo_data import COOData
from skfem.assembly.form.form import Form, FormExtraParams
from skfem.element import DiscreteField
from skfem.helpers import dd, ddot, dot, grad
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace, mass

from skfem_meshfree import MeshfreeBasis, NonBilinearFormWarning, set_fast_assembly
from skfem_meshfree import assembly as A
from skfem_meshfree.assembly import MeshfreeDerivativeError, assemble_bilinear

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


# -- scikit-fem's private API --------------------------------------------------

def test_scikit_fem_private_signature_is_what_the_dispatch_expects():
    gen = BilinearForm._assemble.__wrapped__
    assert gen is A._generic_assemble
    assert gen.__qualname__ == "BilinearForm._assemble"
    assert gen.__module__ == "skfem.assembly.form.bilinear_form"
    params = list(inspect.signature(gen).parameters.values())
    assert [p.name for p in params] == ["self", "ubasis", "vbasis", "kwargs"]
    assert params[2].default is None
    assert params[3].kind is inspect.Parameter.VAR_KEYWORD
    # its return value: (indices, data, shape, local_shape), in COOData's order
    m = make_mesh("quad", 3)
    fe = skfem.Basis(m, element_for("quad"))
    out = gen(laplace, fe)
    assert isinstance(out, tuple) and len(out) == 4
    indices, data, shape, local_shape = out
    assert indices.shape == (2, data.size)
    assert tuple(shape) == (fe.N, fe.N)
    assert tuple(local_shape) == (fe.Nbfun, fe.Nbfun)
    assert [f.name for f in COOData.__dataclass_fields__.values()] == [
        "indices", "data", "shape", "local_shape"]
    assert COOData(*out).tolocal().shape == (fe.nelems, fe.Nbfun, fe.Nbfun)
    assert abs(COOData(*out).tocsr() - skfem.asm(laplace, fe)).max() == 0.0
    # Form._normalize_asm_kwargs(w, basis): a staticmethod that interpolates DOF arrays
    assert isinstance(inspect.getattr_static(Form, "_normalize_asm_kwargs"), staticmethod)
    assert list(inspect.signature(Form._normalize_asm_kwargs).parameters) == ["w", "basis"]
    w = Form._normalize_asm_kwargs({"k": np.ones(fe.N), "c": 2.0}, fe)
    assert isinstance(w["k"], DiscreteField) and w["k"].shape == fe.dx.shape
    assert w["c"] == 2.0
    # FormExtraParams: the dict with attribute access that forms get as w
    assert issubclass(FormExtraParams, dict)
    assert FormExtraParams({"a": 1}).a == 1
    # DiscreteField(value, grad) and the higher derivatives it may carry
    f = DiscreteField(np.zeros((2, 3)), np.ones((2, 2, 3)))
    assert f.shape == (2, 3) and f.grad.shape == (2, 2, 3)
    for name in A.HIGHER_DERIVATIVES:
        assert name in DiscreteField._extra_attrs and getattr(f, name) is None
    # asm goes through coo_data, elemental through the wrapped entry points
    assert "coo_data" in inspect.getsource(skfem.asm)
    assert "self._assemble(" in inspect.getsource(Form.coo_data)
    assert BilinearForm.elemental.__wrapped__ is Form.elemental
    # coo_data and assemble are wrapped to return the fast path's PatternCOO;
    # asm's default ``to`` sums the blocks (``sum``: 0 + first + ...) and asks
    # for ``todefault()``, which is where a COOSum adds CSR matrices
    assert BilinearForm.coo_data.__wrapped__ is Form.coo_data
    gen_matrix = BilinearForm.assemble.__wrapped__
    assert gen_matrix.__qualname__ == "BilinearForm.assemble"
    assert "COOData._assemble_scipy_csr(*self._assemble(" in inspect.getsource(gen_matrix)
    to = inspect.signature(skfem.asm).parameters["to"].default
    assert "sum(" in inspect.getsource(to) and "todefault()" in inspect.getsource(to)
    assert "self.__add__(other)" in inspect.getsource(COOData.__radd__)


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
    skfem.asm(form, mf)
    assert form.form in A._VERDICTS[mf]
    refs = weakref.ref(mf), weakref.ref(form.form)
    gc.collect()
    n = len(A._VERDICTS)
    del mf, form
    gc.collect()
    assert refs[0]() is None and refs[1]() is None
    assert len(A._VERDICTS) == n - 1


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


def test_elemental_of_fe_bases_is_unchanged():
    fe = skfem.Basis(make_mesh("quad", 3), element_for("quad"))
    ref = COOData(*A._generic_assemble(laplace, fe))
    assert np.array_equal(laplace.elemental(fe).tolocal(), ref.tolocal())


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
