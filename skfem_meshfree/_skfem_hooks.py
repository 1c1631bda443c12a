"""The seam to scikit-fem: the only module that replaces scikit-fem's methods.

``import skfem_meshfree`` (and so ``import skfem_meshfree.explicit``) replaces
five methods of scikit-fem, for the whole process:

- ``BilinearForm._assemble``: the COO triplets of a bilinear form;
- ``BilinearForm.coo_data``: what ``skfem.asm`` calls, the block itself (a
  :class:`~skfem_meshfree.assembly.coo.PatternCOO` whose CSR matrix comes
  straight from its pattern, added to other blocks as CSR matrices);
- ``BilinearForm.assemble``: its CSR matrix;
- ``BilinearForm.elemental``: on a meshfree basis, scikit-fem's generic path
  (the fast path has no elemental matrices);
- ``LinearForm._assemble``: the COO entries of a linear form.

On a :class:`~skfem_meshfree.MeshfreeBasis` or
:class:`~skfem_meshfree.MeshfreeFacetBasis` (trial basis; test basis the same
or omitted, real dtype) a form is called on the unit jets of the basis and
contracted in numba (:mod:`skfem_meshfree.assembly`); every other call goes to
scikit-fem's method unchanged (a form that fails with an FE trial and a
meshfree test basis gets the missing-derivative error).  Each wrapper keeps
scikit-fem's method as ``__wrapped__``; re-import and ``importlib.reload`` do
not wrap twice.

At import the installed scikit-fem is checked against the supported range
(``>=12,<13``) and the private API the wrappers rely on
(:func:`seam_problems`); on a mismatch nothing is installed and one
:class:`ScikitFemMismatchWarning` says that ``asm`` on a meshfree basis takes
scikit-fem's generic, slower path.

To switch it off: ``skfem_meshfree.set_fast_assembly(False)`` (or ``with
set_fast_assembly(False): ...``) sends meshfree bases to scikit-fem's generic
path (the same matrices to round-off, slower) with the wrappers in place;
:func:`uninstall` puts scikit-fem's five methods back, :func:`install` the
wrappers again.
"""
import inspect
import warnings

import skfem
from skfem.assembly.form.bilinear_form import BilinearForm
from skfem.assembly.form.coo_data import COOData
from skfem.assembly.form.form import Form, FormExtraParams
from skfem.assembly.form.linear_form import LinearForm
from skfem.element import DiscreteField

from .assembly.derivatives import HIGHER_DERIVATIVES
from .assembly.dispatch import (
    bilinear_coo,
    bilinear_elemental,
    bilinear_matrix,
    bilinear_triplets,
    generic_bilinear,
    generic_coo_data,
    generic_elemental,
    generic_linear,
    generic_matrix,
    linear_triplets,
)
from .errors import ScikitFemMismatchWarning

__all__ = ["ScikitFemMismatchWarning", "SUPPORTED_SKFEM", "seam_problems", "install",
           "uninstall", "installed"]

#: the supported scikit-fem major versions, ``[low, high)``
SUPPORTED_SKFEM = (12, 13)

# kept across importlib.reload, so that a mismatch is warned once per process
_STATE = globals().get("_STATE", {"warned": False})


# -- the wrappers ------------------------------------------------------------------

def _assemble(self, ubasis, vbasis=None, **kwargs):
    return bilinear_triplets(self, ubasis, vbasis, **kwargs)


def _coo_data(self, *args, **kwargs):
    return bilinear_coo(self, *args, **kwargs)


def _assemble_matrix(self, *args, **kwargs):
    return bilinear_matrix(self, *args, **kwargs)


def _elemental(self, *args, **kwargs):
    return bilinear_elemental(self, *args, **kwargs)


def _assemble_linear(self, ubasis, vbasis=None, **kwargs):
    return linear_triplets(self, ubasis, vbasis, **kwargs)


#: (class, method, wrapper, scikit-fem's method)
_HOOKS = (
    (BilinearForm, "_assemble", _assemble, generic_bilinear),
    (BilinearForm, "coo_data", _coo_data, generic_coo_data),
    (BilinearForm, "assemble", _assemble_matrix, generic_matrix),
    (BilinearForm, "elemental", _elemental, generic_elemental),
    (LinearForm, "_assemble", _assemble_linear, generic_linear),
)

for _cls, _name, _wrapper, _original in _HOOKS:
    _wrapper.__doc__ = _original.__doc__
    _wrapper.__wrapped__ = _original
_elemental.__doc__ = ((_elemental.__doc__ or "")
                      + "\n\n(On a MeshfreeBasis: scikit-fem's generic path, which has them.)")


# -- the checks ----------------------------------------------------------------------

def _version_problem(version):
    try:
        major = int(str(version).split(".")[0])
    except ValueError:
        major = None
    low, high = SUPPORTED_SKFEM
    if major is None or not low <= major < high:
        return f"scikit-fem {version} is installed, supported: >={low},<{high}"
    return None


def _assemble_problems(method):
    """Problems of an ``_assemble(self, ubasis, vbasis=None, **kwargs)``."""
    params = list(inspect.signature(method).parameters.values())
    if ([p.name for p in params] != ["self", "ubasis", "vbasis", "kwargs"]
            or params[2].default is not None
            or params[3].kind is not inspect.Parameter.VAR_KEYWORD):
        return [f"{method.__qualname__}{inspect.signature(method)} is not "
                "(self, ubasis, vbasis=None, **kwargs)"]
    return []


def _api_problems():
    out = _assemble_problems(generic_bilinear)
    out += _assemble_problems(generic_linear)
    fields = [f.name for f in getattr(COOData, "__dataclass_fields__", {}).values()]
    if fields != ["indices", "data", "shape", "local_shape"]:
        out.append(f"COOData's fields are {fields}")
    for name in ("astuple", "tocsr", "todefault"):
        if not callable(getattr(COOData, name, None)):
            out.append(f"COOData has no method {name}")
    norm = inspect.getattr_static(Form, "_normalize_asm_kwargs", None)
    if not (isinstance(norm, staticmethod)
            and list(inspect.signature(norm.__func__).parameters) == ["w", "basis"]):
        out.append("Form._normalize_asm_kwargs is not a staticmethod (w, basis)")
    for original in (generic_coo_data, generic_matrix,
                     generic_elemental):
        if not callable(original):
            out.append(f"{original!r} is not a method")
    if not issubclass(FormExtraParams, dict):
        out.append("FormExtraParams is not a dict")
    params = inspect.signature(DiscreteField.__new__).parameters
    extra = getattr(DiscreteField, "_extra_attrs", ())
    if list(params)[1:3] != ["value", "grad"] or not set(HIGHER_DERIVATIVES) <= set(extra):
        out.append("DiscreteField is not DiscreteField(value, grad, ..., "
                   f"{', '.join(HIGHER_DERIVATIVES)})")
    return out


def seam_problems(version=None):
    """What keeps the hooks off: a scikit-fem ``version`` (default: the
    installed one) outside :data:`SUPPORTED_SKFEM`, or a private signature or
    field of scikit-fem that is not what the wrappers rely on.  Empty where
    none."""
    problem = _version_problem(getattr(skfem, "__version__", "unknown")
                               if version is None else version)
    if problem:
        return [problem]
    try:
        return _api_problems()
    except Exception as exc:  # noqa: BLE001 - any surprise is a mismatch
        return [f"checking scikit-fem's private API raised {type(exc).__name__} ({exc})"]


# -- installing ------------------------------------------------------------------------

def installed():
    """Whether the five wrappers are in place."""
    return all(getattr(cls, name) is wrapper for cls, name, wrapper, _ in _HOOKS)


def install(version=None):
    """Put the five wrappers in place, where :func:`seam_problems` finds none
    (``version``: as there); otherwise install nothing and warn, once per
    process.  Returns :func:`installed`."""
    problems = seam_problems(version)
    if problems:
        if not _STATE["warned"]:
            _STATE["warned"] = True
            warnings.warn(
                "skfem_meshfree's assembly hooks are not installed ("
                + "; ".join(problems) + "): asm on a MeshfreeBasis takes scikit-fem's "
                "generic, slower path (one form call per pair of local functions).",
                ScikitFemMismatchWarning, stacklevel=2)
        return installed()
    for cls, name, wrapper, _ in _HOOKS:
        setattr(cls, name, wrapper)
    return True


def uninstall():
    """Put scikit-fem's own five methods back."""
    for cls, name, _, original in _HOOKS:
        if original.__qualname__ == f"{cls.__name__}.{name}":
            setattr(cls, name, original)
        elif name in vars(cls):  # inherited: drop the wrapper
            delattr(cls, name)


install()
