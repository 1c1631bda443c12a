"""The missing-derivative probe (skfem_meshfree/assembly/derivatives.py)."""
import numpy as np
import pytest
import skfem
from skfem import BilinearForm
from skfem.helpers import dd, dot, grad

from skfem_meshfree import MeshfreeBasis, MeshfreeDerivativeError
from skfem_meshfree.assembly.derivatives import (
    HIGHER_DERIVATIVES,
    probe_arguments,
    raise_if_missing_derivatives,
)

from .helpers import make_mesh


def bases():
    m = make_mesh("quad", 4)
    return skfem.Basis(m, skfem.ElementQuad1()), MeshfreeBasis(m, skfem.ElementQuad1())


def test_probe_fields_have_values_gradients_and_no_higher_derivatives():
    fe, mf = bases()
    (f,) = probe_arguments(mf)
    assert np.all(np.asarray(f) == 1.0) and np.all(f.grad == 1.0)
    for name in HIGHER_DERIVATIVES:
        with pytest.raises(Exception) as info:
            np.asarray(getattr(f, name)) + 1
        assert type(info.value).__name__ == "_MissingUsed"
    assert probe_arguments(fe) is fe.basis[0]


def test_a_form_reading_second_derivatives_gets_the_clear_error():
    fe, mf = bases()
    form = BilinearForm(lambda u, v, w: u * dd(v)[0, 0])
    cause = AttributeError("'NoneType' ...")
    for u, v in ((mf, None), (fe, mf)):
        with pytest.raises(MeshfreeDerivativeError, match="'hess'") as info:
            raise_if_missing_derivatives(cause, form, u, v, {})
        assert info.value.__cause__ is cause
    # FE bases only, or a form that fails otherwise: nothing to say
    raise_if_missing_derivatives(cause, form, fe, None, {})
    other = BilinearForm(lambda u, v, w: dot(grad(u), grad(v)) * w.nothing)
    raise_if_missing_derivatives(cause, other, mf, None, {})
