"""Reproducing conditions, eq. (2): sum over particles and FE nodes of
Psi_J p(x_J) equals p(x) for every monomial of degree <= n, with gradients."""
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.shape.moments import monomial_exponents

from .helpers import element_for, make_mesh, random_points, with_zones

SUPPORT = {0: 1.5, 1: 2.0, 2: 3.5}


def reproduction_errors(basis, npts=60, seed=0):
    """Max relative errors of values and gradients over all monomials."""
    m = basis.mesh
    x, cells = random_points(basis, npts, seed)
    V, G = basis.evaluate(x, cells=cells)
    err_v, err_g = 0.0, 0.0
    for e in monomial_exponents(m.dim(), basis.order):
        pn = np.prod(m.p ** e[:, None], axis=0)
        px = np.prod(x ** e[:, None], axis=0)
        err_v = max(err_v, np.abs(V @ pn - px).max() / max(np.abs(px).max(), 1e-300))
        for d in range(m.dim()):
            ed = e.copy()
            coef = ed[d]
            ed[d] = max(ed[d] - 1, 0)
            gx = coef * np.prod(x ** ed[:, None], axis=0)
            scale = max(np.abs(gx).max(), 1.0)
            err_g = max(err_g, np.abs(G[d] @ pn - gx).max() / scale)
    return err_v, err_g


_CASES = dict(kind=st.sampled_from(["line", "tri", "quad", "tet", "hex"]),
              order=st.sampled_from([0, 1, 2]),
              kernel=st.sampled_from(["cubic", "quadratic"]),
              boundary=st.sampled_from(["fe", "interface"]),
              fe_zone=st.booleans(),
              jitter=st.sampled_from([0.0, 0.2]),
              seed=st.integers(0, 1000))


def _reproduces(kind, order, kernel, boundary, fe_zone, jitter, seed):
    if kind == "line":
        jitter = 0.0
    m = with_zones(make_mesh(kind, 8, jitter, seed), fe_zone)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mf = MeshfreeBasis(m, element_for(kind), elements="mf", order=order,
                           support=SUPPORT[order], kernel=kernel, boundary=boundary)
    ev, eg = reproduction_errors(mf, seed=seed)
    assert ev < 1e-10, (ev, eg)
    assert eg < 1e-10, (ev, eg)


@settings(max_examples=20, deadline=None)
@given(**_CASES)
def test_reproduction_property(kind, order, kernel, boundary, fe_zone, jitter, seed):
    """Random meshes, orders, windows, boundary modes and seeds (20 draws; the
    slow set draws 200): linear (order) fields reproduced to 1e-10."""
    _reproduces(kind, order, kernel, boundary, fe_zone, jitter, seed)


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(**_CASES)
def test_reproduction_property_many_draws(kind, order, kernel, boundary, fe_zone, jitter,
                                          seed):
    _reproduces(kind, order, kernel, boundary, fe_zone, jitter, seed)


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
@pytest.mark.parametrize("order", [0, 1, 2])
@pytest.mark.parametrize("kernel", ["cubic", "quadratic", "cubic-sphere"])
def test_reproduction_every_mesh(kind, order, kernel):
    """The full grid of mesh types, orders and windows, jittered, coupled."""
    m = with_zones(make_mesh(kind, 8, 0.0 if kind == "line" else 0.2, 7), True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mf = MeshfreeBasis(m, element_for(kind), elements="mf", order=order,
                           support=SUPPORT[order], kernel=kernel)
    ev, eg = reproduction_errors(mf)
    assert ev < 1e-10 and eg < 1e-10, (ev, eg)


def test_reproduction_at_integration_points():
    """What asm sees: the basis' own functions at its quadrature points."""
    m = with_zones(make_mesh("quad", 8, 0.2, 3))
    mf = MeshfreeBasis(m, element_for("quad"), elements="mf", order=1, support=2.0)
    x = mf.global_coordinates()
    for e in monomial_exponents(2, 1):
        pn = np.prod(m.p ** e[:, None], axis=0)
        val = sum(pn[mf.element_dofs[j]][:, None] * mf.basis[j][0]
                  for j in range(mf.Nbfun))
        assert np.abs(val - np.prod(x ** e[:, None, None], axis=0)).max() < 1e-12
        grad = sum(pn[mf.element_dofs[j]][None, :, None] * mf.basis[j][0].grad
                   for j in range(mf.Nbfun))
        assert np.abs(grad - e[:, None, None]).max() < 1e-11
