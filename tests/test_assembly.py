"""The assembly fast path gives scikit-fem's generic matrices to round-off."""
import numpy as np
import pytest
import skfem
from skfem import LinearForm
from skfem.helpers import dot, grad
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace, mass

from skfem_meshfree import MeshfreeBasis, set_fast_assembly
from skfem_meshfree.assembly import cached_verdict

from .helpers import element_for, make_mesh, with_zones


@skfem.BilinearForm
def variable(u, v, w):
    return (1 + w.x[0] ** 2) * dot(grad(u), grad(v)) + w.x[-1] * u.grad[0] * v + u * v


@skfem.BilinearForm
def with_field(u, v, w):
    return w["k"] * dot(grad(u), grad(v))


def both_paths(form, basis, **kw):
    prev = set_fast_assembly(True)
    try:
        fast = skfem.asm(form, basis, **kw)
        set_fast_assembly(False)
        slow = skfem.asm(form, basis, **kw)
    finally:
        set_fast_assembly(prev)
    return fast, slow


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
@pytest.mark.parametrize("form", [laplace, mass, variable])
def test_scalar_forms(kind, form):
    m = with_zones(make_mesh(kind, 6, 0.0 if kind == "line" else 0.2, 3))
    mf = MeshfreeBasis(m, element_for(kind), elements="mf")
    fast, slow = both_paths(form, mf)
    assert abs(fast - slow).max() <= 1e-13 * abs(slow).max()


@pytest.mark.parametrize("kind", ["tri", "quad", "tet", "hex"])
def test_elasticity(kind):
    m = with_zones(make_mesh(kind, 6, 0.2, 3))
    mf = MeshfreeBasis(m, skfem.ElementVector(element_for(kind)), elements="mf")
    fast, slow = both_paths(linear_elasticity(*lame_parameters(1.0, 0.3)), mf)
    assert abs(fast - slow).max() <= 1e-13 * abs(slow).max()


def test_forms_with_interpolated_fields():
    m = with_zones(make_mesh("quad", 6, 0.2, 3))
    mf = MeshfreeBasis(m, element_for("quad"), elements="mf")
    k = 1 + m.p[0] ** 2
    fast, slow = both_paths(with_field, mf, k=mf.interpolate(k))
    assert abs(fast - slow).max() <= 1e-13 * abs(slow).max()


def test_complex_forms_take_the_generic_path():
    m = make_mesh("quad", 4)
    mf = MeshfreeBasis(m, element_for("quad"))
    form = skfem.BilinearForm(lambda u, v, w: 1j * u * v, dtype=np.complex128)
    K = skfem.asm(form, mf)
    assert np.iscomplexobj(K.data)
    assert np.isclose(K.sum(), 1j, rtol=1e-12)


def test_fe_bases_are_untouched():
    m = make_mesh("quad", 4)
    fe = skfem.Basis(m, element_for("quad"))
    fast, slow = both_paths(laplace, fe)
    assert (fast != slow).nnz == 0


@pytest.mark.parametrize("vector", [False, True])
def test_linear_forms_take_the_jet_path_and_match_the_generic_one(vector):
    """Linear forms are contracted from their values on unit jets: the same
    vector as scikit-fem's path to round-off (the point measure is multiplied
    in another order); forms that are not linear in v (affine, quadratic) go
    to the generic path and give exactly its vector."""
    m = make_mesh("quad", n=12, jitter=0.2)
    el = skfem.ElementQuad1()
    if vector:
        el = skfem.ElementVector(el)
    zone = m.p[0, m.t].mean(axis=0) < 0.5
    b = MeshfreeBasis(m, el, elements=np.nonzero(zone)[0])
    fe = skfem.Basis(m, el, elements=np.nonzero(~zone)[0])
    if vector:
        linear = {"lin": LinearForm(lambda v, w: v[0] * w.x[1] + grad(v)[1, 0] - 3 * v[1])}
        other = {"quad": LinearForm(lambda v, w: v[0] * v[1] + v[0])}
    else:
        linear = {"load": LinearForm(lambda v, w: np.sin(3 * w.x[0]) * v),
                  "grad": LinearForm(lambda v, w: w.x[0] * grad(v)[0] + 2 * grad(v)[1])}
        other = {"affine": LinearForm(lambda v, w: 1.0 + v),
                 "quad": LinearForm(lambda v, w: v * v + v)}
    for name, f in {**linear, **other}.items():
        fast = skfem.asm(f, [fe, b])
        prev = set_fast_assembly(False)
        try:
            ref = skfem.asm(f, [fe, b])
            ref_local = f.elemental(b).tolocal() if name in linear else None
        finally:
            set_fast_assembly(prev)
        ok = cached_verdict(f, b)[0]
        assert ok == (name in linear), name
        if ok:
            assert np.abs(fast - ref).max() <= 1e-13 * np.abs(ref).max(), name
            # elemental vectors keep scikit-fem's layout
            loc = f.elemental(b).tolocal()
            assert loc.shape == ref_local.shape
            assert np.abs(loc - ref_local).max() <= 1e-13 * np.abs(ref_local).max()
        else:
            assert np.array_equal(fast, ref), name
