"""The missing-derivative probe: a clear error for forms that read second or
higher derivatives on a MeshfreeBasis.

A meshfree basis gives values and first derivatives only.  After a form has
failed on such a basis, :func:`raise_if_missing_derivatives` calls it once more
on fields whose higher derivatives raise on any use; if that is what fails,
it raises :class:`~skfem_meshfree.errors.MeshfreeDerivativeError` from the
original error.
"""
import numpy as np
from skfem.element import DiscreteField

from ..errors import MeshfreeDerivativeError
from ..layout import LayoutBasis
from .jets import form_parameters, jet_combination

__all__ = ["HIGHER_DERIVATIVES", "probe_arguments", "raise_if_missing_derivatives"]

#: the derivatives a DiscreteField can carry that a MeshfreeBasis does not give
HIGHER_DERIVATIVES = ("hess", "grad3", "grad4", "grad5", "grad6")


class _MissingUsed(Exception):
    pass


class _Missing:
    """Stands in for a derivative a MeshfreeBasis lacks when a failed form is
    probed: any use of it raises :class:`_MissingUsed`."""

    def __init__(self, name):
        self._name = name

    def _used(self, *args, **kwargs):
        raise _MissingUsed(self._name)

    __array_ufunc__ = __array_function__ = _used  # numpy operations on it

    def __getattr__(self, attr):
        if attr.startswith("__") and attr.endswith("__"):
            raise AttributeError(attr)
        self._used()

    __array__ = __getitem__ = __iter__ = __len__ = __float__ = __neg__ = _used
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _used
    __truediv__ = __rtruediv__ = __matmul__ = __rmatmul__ = __pow__ = _used


def probe_arguments(basis):
    """Arguments for a form from ``basis``: its first local function, or for a
    MeshfreeBasis a field of ones whose higher derivatives raise on use."""
    if not isinstance(basis, LayoutBasis):
        return basis.basis[0]
    f = jet_combination(np.ones((basis.ncomp * (1 + basis.mesh.dim()),) + basis.dx.shape),
                        basis)
    return (DiscreteField(np.asarray(f), f.grad,
                          **{k: _Missing(k) for k in HIGHER_DERIVATIVES}),)


def raise_if_missing_derivatives(exc, form, ubasis, vbasis, kwargs):
    """After ``form`` raised ``exc`` on ``ubasis``/``vbasis`` (``None``: the
    same): if one of them is a MeshfreeBasis and the form reads a derivative
    it lacks, raise :class:`MeshfreeDerivativeError` from ``exc``; otherwise
    return."""
    vbasis = ubasis if vbasis is None else vbasis
    if not (isinstance(ubasis, LayoutBasis) or isinstance(vbasis, LayoutBasis)):
        return
    try:
        form.form(*probe_arguments(ubasis), *probe_arguments(vbasis),
                  form_parameters(form, ubasis, dict(kwargs)))
    except _MissingUsed as used:
        name = getattr(form.form, "__name__", "form")
        raise MeshfreeDerivativeError(
            f"form '{name}' uses '{used.args[0]}' of its arguments on a MeshfreeBasis, but "
            "meshfree bases have no second (or higher) derivatives here: they give values "
            "and first derivatives only (u, grad(u) and what skfem.helpers builds from "
            "them: div, curl, sym_grad, ...); hess/dd and grad3... are not available"
        ) from exc
    except Exception:  # noqa: BLE001 - the probe failed otherwise: keep exc
        return
