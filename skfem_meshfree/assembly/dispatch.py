"""Fast or generic: where scikit-fem's form calls on a MeshfreeBasis go.

A bilinear form whose trial basis is a
:class:`~skfem_meshfree.layout.LayoutBasis` (test basis the same or omitted,
real dtype) is called on the unit jets and contracted into the node-pair
pattern (:mod:`.jets`, :mod:`.pattern`): the result is a
:class:`~skfem_meshfree.assembly.coo.PatternCOO`, equal to scikit-fem's
generic matrix to round-off.  Linear forms on such a basis take the same route
and keep scikit-fem's layout (one entry per local function and cell; the
values equal to round-off: the point measure is multiplied in another order).
Everything else goes to scikit-fem's own methods unchanged.

Guards:

- *Linearity*, checked once per form function, basis and form kind (one
  verdict cache, weak on both keys): a bilinear form that fails the check is
  assembled by scikit-fem's generic path with a
  :class:`~skfem_meshfree.errors.NonBilinearFormWarning`; a linear form that
  fails it (or fails on the jets) quietly.  A form whose linearity depends on
  the values in ``w`` is judged on the first call's values.
- *Elemental matrices* always come from the generic path (the fast path has
  no per-cell matrices).
- *Missing derivatives*: a form that fails on a MeshfreeBasis because it reads
  second or higher derivatives raises
  :class:`~skfem_meshfree.errors.MeshfreeDerivativeError` (:mod:`.derivatives`).

The functions named after scikit-fem's methods (:func:`bilinear_triplets`,
...) are what :mod:`skfem_meshfree._skfem_hooks` installs in their place.
"""
import logging
import sys
import warnings
import weakref

import numpy as np
from skfem.assembly.form.bilinear_form import BilinearForm
from skfem.assembly.form.coo_data import COOData
from skfem.assembly.form.linear_form import LinearForm

from ..errors import NonBilinearFormWarning
from ..layout import LayoutBasis
from .coo import PatternCOO
from .derivatives import raise_if_missing_derivatives
from .jets import check_linearity, form_parameters, jet_matrix, jet_vector
from .pattern import contract_bilinear, contract_linear

__all__ = ["set_fast_assembly", "fast_assembly_enabled", "unwrapped", "cached_verdict",
           "assemble_bilinear", "bilinear_triplets", "bilinear_coo", "bilinear_matrix",
           "bilinear_elemental", "linear_triplets"]

logger = logging.getLogger(__name__)
#: scikit-fem's logger of ``BilinearForm.assemble``
_skfem_logger = logging.getLogger(BilinearForm.__module__)

_STATE = {"enabled": True}


class FastAssemblySetting(int):
    """The previous setting that :func:`set_fast_assembly` returns: true or
    false as a bool is, and a context manager that restores it on exit."""

    def __repr__(self):
        return repr(bool(self))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        _STATE["enabled"] = bool(self)
        return False


def set_fast_assembly(enabled=True):
    """Switch the meshfree assembly fast path on (default) or off, for the
    whole process.

    Returns the previous setting; as a context manager, ``with
    set_fast_assembly(False): ...`` restores it on exit.
    """
    prev = FastAssemblySetting(_STATE["enabled"])
    _STATE["enabled"] = bool(enabled)
    return prev


def fast_assembly_enabled():
    """Whether the fast path is switched on (:func:`set_fast_assembly`)."""
    return _STATE["enabled"]


def unwrapped(cls, name):
    """scikit-fem's own ``cls.name``, also where a hook has replaced it (the
    hook keeps it as ``__wrapped__``)."""
    attr = getattr(cls, name)
    return getattr(attr, "__wrapped__", attr)


#: scikit-fem's methods that the hooks replace
generic_bilinear = unwrapped(BilinearForm, "_assemble")
generic_elemental = unwrapped(BilinearForm, "elemental")
generic_coo_data = unwrapped(BilinearForm, "coo_data")
generic_matrix = unwrapped(BilinearForm, "assemble")
generic_linear = unwrapped(LinearForm, "_assemble")

# -- the verdict cache -------------------------------------------------------------

#: basis -> {form function -> {form kind -> (ok, detail)}}, weak on both keys
_VERDICTS = weakref.WeakKeyDictionary()
#: the jet table of each form kind
_JET_TABLES = {"bilinear": jet_matrix, "linear": jet_vector}


def _verdict_table(form, basis):
    """The verdict dictionary of ``basis`` and the key of ``form`` in it, or
    ``(None, None)`` where either cannot be weakly referenced."""
    try:
        table = _VERDICTS.get(basis)
        if table is None:
            table = _VERDICTS[basis] = weakref.WeakKeyDictionary()
    except TypeError:
        return None, None
    for key in (form.form, form):
        try:
            weakref.ref(key)
            hash(key)
        except TypeError:
            continue
        return table, key
    return None, None


def _kind(form):
    return "linear" if isinstance(form, LinearForm) else "bilinear"


def cached_verdict(form, basis):
    """The cached linearity verdict ``(ok, detail)`` of ``form`` on ``basis``,
    or ``None`` where it has not been judged (or cannot be cached)."""
    table, key = _verdict_table(form, basis)
    return None if table is None else table.get(key, {}).get(_kind(form))


def _judged(form, basis, kwargs):
    """``(T, verdict)``: the form's jet table on ``basis`` (``None`` where a
    cached verdict refuses the form) and its verdict ``(ok, detail)``, checked
    once per form function, basis and kind.  The form's errors propagate."""
    kind = _kind(form)
    table, key = _verdict_table(form, basis)
    verdict = None if table is None else table.get(key, {}).get(kind)
    if verdict is not None and not verdict[0]:
        return None, verdict
    wdict = form_parameters(form, basis, kwargs)
    T = _JET_TABLES[kind](form, basis, wdict)
    if verdict is None:
        verdict = check_linearity(form, basis, T, wdict)
        if table is not None:
            table.setdefault(key, {})[kind] = verdict
    return T, verdict


# -- bilinear forms ------------------------------------------------------------------

def _name(form):
    return getattr(form.form, "__name__", "form")


def _caller_stacklevel():
    """``stacklevel`` of the first caller outside scikit-fem and this package's
    assembly (its hooks included)."""
    frame, level = sys._getframe(2), 2  # the caller of the function that warns
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if not (name.startswith(("skfem_meshfree.assembly", "skfem.")) or name in (
                "skfem", "skfem_meshfree._skfem_hooks")):
            break
        frame, level = frame.f_back, level + 1
    return level


def _fast(form, basis, kwargs):
    """The fast path's block, or ``None`` when the form is not bilinear (warned)."""
    try:
        D, verdict = _judged(form, basis, kwargs)
    except Exception as exc:
        raise_if_missing_derivatives(exc, form, basis, None, kwargs)
        raise
    if verdict[0]:
        logger.debug("meshfree fast path for '%s'", _name(form))
        return contract_bilinear(basis, D)
    warnings.warn(
        f"form '{_name(form)}' is not bilinear in (u, v) on this MeshfreeBasis: "
        f"{verdict[1]}. It is assembled by scikit-fem's generic path (one form call per "
        "pair of local functions; slow).", NonBilinearFormWarning,
        stacklevel=_caller_stacklevel())
    return None


def _fast_block(form, ubasis, vbasis, kwargs):
    """The fast path's :class:`PatternCOO` where it applies (a LayoutBasis,
    test basis the same or omitted, real dtype, a bilinear form), else ``None``."""
    if (isinstance(ubasis, LayoutBasis) and _STATE["enabled"]
            and (vbasis is None or vbasis is ubasis) and np.dtype(form.dtype) == np.float64):
        return _fast(form, ubasis, kwargs)
    return None


def _generic(form, ubasis, vbasis, kwargs):
    """scikit-fem's generic path, with a clear error for missing derivatives."""
    try:
        return generic_bilinear(form, ubasis, vbasis, **kwargs)
    except Exception as exc:
        raise_if_missing_derivatives(exc, form, ubasis, vbasis, kwargs)
        raise


def assemble_bilinear(form, basis, **kwargs):
    """COO triplets of a bilinear form on a MeshfreeBasis by the fast path,
    unchecked: what ``BilinearForm._assemble`` returns, ``(indices, data,
    shape, local_shape)`` with ``local_shape=None`` (no elemental matrices)."""
    wdict = form_parameters(form, basis, kwargs)
    return contract_bilinear(basis, jet_matrix(form, basis, wdict)).astuple() + (None,)


def bilinear_triplets(form, ubasis, vbasis=None, **kwargs):
    """``BilinearForm._assemble``: COO triplets by the fast path where it
    applies, else scikit-fem's (with the missing-derivative probe)."""
    if isinstance(ubasis, LayoutBasis):
        out = _fast_block(form, ubasis, vbasis, kwargs)
        if out is not None:
            return out.astuple() + (None,)
        return _generic(form, ubasis, vbasis, kwargs)
    try:
        return generic_bilinear(form, ubasis, vbasis, **kwargs)
    except Exception as exc:
        if vbasis is not None:  # an FE trial basis with a meshfree test basis
            raise_if_missing_derivatives(exc, form, ubasis, vbasis, kwargs)
        raise


def _bases_of(args, kwargs):
    """``(ubasis, vbasis, other kwargs)`` of a form call, the bases given by
    position or by keyword."""
    rest = dict(kwargs)
    ubasis = args[0] if args else rest.pop("ubasis", None)
    vbasis = args[1] if len(args) > 1 else rest.pop("vbasis", None)
    return ubasis, vbasis, rest


def bilinear_coo(form, *args, **kwargs):
    """``BilinearForm.coo_data`` (what ``asm`` calls): the fast path's
    :class:`PatternCOO` where it applies, else a ``COOData``."""
    ubasis, vbasis, rest = _bases_of(args, kwargs)
    if isinstance(ubasis, LayoutBasis):
        out = _fast_block(form, ubasis, vbasis, rest)
        return out if out is not None else COOData(*_generic(form, ubasis, vbasis, rest))
    return COOData(*form._assemble(*args, **kwargs))


def bilinear_matrix(form, *args, **kwargs):
    """``BilinearForm.assemble``: the CSR matrix, on a MeshfreeBasis straight
    from the fast path's pattern; logs what scikit-fem's method logs."""
    assert form.form is not None
    ubasis = _bases_of(args, kwargs)[0]
    if not isinstance(ubasis, LayoutBasis):
        return generic_matrix(form, *args, **kwargs)
    _skfem_logger.info(f"Assembling '{form.form.__name__}'.")
    out = bilinear_coo(form, *args, **kwargs)
    # a block made here and dropped: its CSR may keep the block's value array
    mat = out._tocsr(copy=False) if isinstance(out, PatternCOO) else out.tocsr()
    _skfem_logger.info("Assembling finished.")
    return mat


def bilinear_elemental(form, *args, **kwargs):
    """``BilinearForm.elemental``: on a MeshfreeBasis scikit-fem's generic
    path (which has elemental matrices), else scikit-fem's method."""
    ubasis, vbasis, rest = _bases_of(args, kwargs)
    if isinstance(ubasis, LayoutBasis):
        return COOData(*_generic(form, ubasis, vbasis, rest))
    return generic_elemental(form, *args, **kwargs)


# -- linear forms --------------------------------------------------------------------

def _fast_linear(form, basis, kwargs):
    """COO triplets of a linear form by the jet contraction, or ``None`` (the
    form is not linear in ``v``, or fails on the jets: the generic path)."""
    try:
        C, verdict = _judged(form, basis, kwargs)
    except Exception:  # noqa: BLE001 - the generic path raises what it raises
        return None
    if not verdict[0]:
        if C is not None:  # judged just now
            logger.debug("linear form '%s' takes the generic path: %s", _name(form),
                         verdict[1])
        return None
    return contract_linear(basis, C)


def linear_triplets(form, ubasis, vbasis=None, **kwargs):
    """``LinearForm._assemble``: COO triplets by the jet contraction where it
    applies (a LayoutBasis, no second basis, real dtype, a linear form), else
    scikit-fem's."""
    if (isinstance(ubasis, LayoutBasis) and vbasis is None and _STATE["enabled"]
            and np.dtype(form.dtype) == np.float64):
        out = _fast_linear(form, ubasis, kwargs)
        if out is not None:
            return out
    return generic_linear(form, ubasis, vbasis, **kwargs)
