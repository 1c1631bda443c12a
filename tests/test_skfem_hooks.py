"""The seam to scikit-fem (skfem_meshfree/_skfem_hooks.py).

These tests pin scikit-fem's private API that the wrappers rely on (they are
the seam's contract), the five replaced methods and their originals, the
version check (nothing installed on a mismatch, one warning), reload without
double wrapping, and scikit-fem's own log lines kept.
"""
import importlib
import inspect
import logging
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
import skfem
from skfem.assembly.form.bilinear_form import BilinearForm
from skfem.assembly.form.coo_data import COOData
from skfem.assembly.form.form import Form, FormExtraParams
from skfem.assembly.form.linear_form import LinearForm
from skfem.element import DiscreteField
from skfem.models.poisson import laplace, unit_load

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree import _skfem_hooks as H
from skfem_meshfree.assembly import HIGHER_DERIVATIVES, PatternCOO, dispatch
from skfem_meshfree.errors import MeshfreeWarning

from .helpers import element_for, make_mesh

REPLACED = [(BilinearForm, "_assemble"), (BilinearForm, "coo_data"),
            (BilinearForm, "assemble"), (BilinearForm, "elemental"),
            (LinearForm, "_assemble")]


@pytest.fixture
def hooks_restored():
    """Leaves the hooks installed, and the once-warning state as it was."""
    warned = H._STATE["warned"]
    try:
        yield
    finally:
        H._STATE["warned"] = warned
        H.install()
        assert H.installed()


def fe_basis(n=3):
    return skfem.Basis(make_mesh("quad", n), element_for("quad"))


# -- scikit-fem's private API --------------------------------------------------

def test_scikit_fem_private_api_is_what_the_wrappers_expect():
    assert H.seam_problems() == []
    gen = BilinearForm._assemble.__wrapped__
    assert gen is dispatch.generic_bilinear
    assert gen.__qualname__ == "BilinearForm._assemble"
    assert gen.__module__ == "skfem.assembly.form.bilinear_form"
    for method in (gen, LinearForm._assemble.__wrapped__):
        params = list(inspect.signature(method).parameters.values())
        assert [p.name for p in params] == ["self", "ubasis", "vbasis", "kwargs"]
        assert params[2].default is None
        assert params[3].kind is inspect.Parameter.VAR_KEYWORD
    # its return value: (indices, data, shape, local_shape), in COOData's order
    fe = fe_basis()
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
    for name in HIGHER_DERIVATIVES:
        assert name in DiscreteField._extra_attrs and getattr(f, name) is None


def test_scikit_fem_calls_the_wrapped_entry_points():
    # asm goes through coo_data, coo_data and elemental through _assemble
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


# -- the five methods ------------------------------------------------------------

def test_five_methods_are_replaced_and_keep_their_originals():
    assert H.installed()
    for cls, name in REPLACED:
        method = getattr(cls, name)
        assert method.__module__ == H.__name__
        original = method.__wrapped__
        assert original.__module__.startswith("skfem.")
        assert not hasattr(original, "__wrapped__")
        assert (method.__doc__ or "").startswith(original.__doc__ or "")
    # the generic functions of the dispatch are these originals
    assert LinearForm._assemble.__wrapped__ is dispatch.generic_linear
    assert BilinearForm.elemental.__wrapped__ is dispatch.generic_elemental


def test_reload_does_not_wrap_twice(hooks_restored):
    importlib.reload(H)
    importlib.reload(dispatch)
    assert H.installed()
    for cls, name in REPLACED:
        assert not hasattr(getattr(cls, name).__wrapped__, "__wrapped__")
    assert dispatch.generic_bilinear.__qualname__ == "BilinearForm._assemble"
    assert dispatch.generic_matrix.__qualname__ == "BilinearForm.assemble"
    mf = MeshfreeBasis(make_mesh("quad", 4), element_for("quad"))
    assert isinstance(laplace.coo_data(mf), PatternCOO)


def test_uninstall_puts_scikit_fem_back(hooks_restored):
    originals = [getattr(cls, name).__wrapped__ for cls, name in REPLACED]
    H.uninstall()
    assert not H.installed()
    for (cls, name), original in zip(REPLACED, originals):
        assert getattr(cls, name) is original
    assert "elemental" not in vars(BilinearForm)  # inherited again, as in scikit-fem
    mf = MeshfreeBasis(make_mesh("quad", 4), element_for("quad"))
    assert type(laplace.coo_data(mf)) is COOData
    assert H.install() and isinstance(laplace.coo_data(mf), PatternCOO)


@pytest.mark.parametrize("version", ["13.0.0", "11.2", "dev"])
def test_a_mismatch_installs_nothing_and_warns_once(hooks_restored, version):
    assert H.seam_problems(version)
    assert H.seam_problems("12.9.1") == []
    H.uninstall()
    H._STATE["warned"] = False
    with pytest.warns(H.ScikitFemMismatchWarning, match="generic, slower path"):
        assert not H.install(version)
    assert issubclass(H.ScikitFemMismatchWarning, MeshfreeWarning)
    assert not H.installed()
    assert BilinearForm._assemble is dispatch.generic_bilinear
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not H.install(version)  # warned once only
    # scikit-fem's generic path still assembles a meshfree basis
    mf = MeshfreeBasis(make_mesh("quad", 4), element_for("quad"))
    K = skfem.asm(laplace, mf)
    assert np.isclose(K.sum(), 0.0, atol=1e-10)


def test_elemental_of_fe_bases_is_unchanged():
    fe = fe_basis()
    ref = COOData(*BilinearForm._assemble.__wrapped__(laplace, fe))
    assert np.array_equal(laplace.elemental(fe).tolocal(), ref.tolocal())


# -- scikit-fem's log lines --------------------------------------------------------

def _records(caplog, fn):
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="skfem"):
        out = fn()
    return out, [(r.name, r.levelname, r.getMessage()) for r in caplog.records
                 if r.name.startswith("skfem.")]


def test_scikit_fem_log_lines_are_kept(caplog, hooks_restored):
    fe = fe_basis(4)
    mf = MeshfreeBasis(make_mesh("quad", 4), element_for("quad"))
    calls = {"matrix": lambda b: laplace.assemble(b),
             "asm": lambda b: skfem.asm(laplace, b),
             "linear": lambda b: unit_load.assemble(b)}
    with_hooks = {(k, i): _records(caplog, lambda f=f, b=b: f(b))
                  for k, f in calls.items() for i, b in enumerate((fe, mf))}
    H.uninstall()
    without = {(k, i): _records(caplog, lambda f=f, b=b: f(b))
               for k, f in calls.items() for i, b in enumerate((fe, mf))}
    H.install()
    for key, (out, records) in with_hooks.items():
        ref, ref_records = without[key]
        assert records == ref_records, key
        assert records, key  # scikit-fem logs every one of them
        if key[1] == 0:  # FE only: the same result
            assert (out != ref).nnz == 0 if key[0] != "linear" else np.array_equal(out, ref)
    assert ("skfem.assembly.form.bilinear_form", "INFO",
            "Assembling 'laplace'.") in with_hooks["matrix", 0][1]


def test_an_unsupported_scikit_fem_is_refused_at_import():
    """A fresh process that sees another scikit-fem version: one warning at
    ``import skfem_meshfree``, no method replaced, asm still works."""
    script = textwrap.dedent("""
        import importlib, warnings
        import skfem
        skfem.__version__ = "13.1.0"
        from skfem.assembly.form.bilinear_form import BilinearForm
        original = BilinearForm._assemble
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            import skfem_meshfree
            from skfem_meshfree import _skfem_hooks as H
            importlib.reload(H)
        # (the reload makes a new class: the one warned is the first import's)
        hits = [w for w in rec if w.category.__name__ == "ScikitFemMismatchWarning"]
        assert len(hits) == 1, [str(w.message) for w in rec]
        assert "13.1.0" in str(hits[0].message)
        assert BilinearForm._assemble is original and not H.installed()
        print("ok")
    """)
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(root)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, cwd=root, timeout=600)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
