"""MeshfreeFacetBasis and Nitsche's method (skfem_meshfree.facet, .nitsche).

Measured (jittered 8 x 8 meshes, max nodal error / max|u|): the linear patch
test with Nitsche is exact to <= 2e-14 for LBI and SCNI, n = 1 and n = 2, on
quads and triangles, and with ``boundary="interface"`` (where condense_nodal
gives 8e-4 to 2e-3); 6 x 6 Gauss is not exact (1e-5 to 4e-5).  With n = 2,
values imposed on the FE nodes alone fail it (LBI 8.7e-3, Gauss 7.1e-3): the
particle functions do not vanish on the boundary, so the weak form keeps its
boundary term.  Quadratic patch, n = 2, Nitsche: LBI 2.5e-4, 6 x 6 Gauss
2.7e-5, SCNI 1.8e-1.
"""
import numpy as np
import pytest
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace

from skfem_meshfree import (
    InconsistentMomentError,
    MeshfreeBasis,
    MeshfreeFacetBasis,
    set_fast_assembly,
)
from skfem_meshfree.nitsche import (
    nitsche_elasticity,
    nitsche_elasticity_load,
    nitsche_laplace,
    nitsche_laplace_load,
)

from .helpers import element_for, make_mesh, with_zones

LAM, MU = lame_parameters(1.0, 0.3)


def basis(kind, order, c, integration="lbi", n=8, jitter=0.2, vector=False, **kw):
    m = make_mesh(kind, n, jitter, 7)
    e = element_for(kind)
    if vector:
        e = skfem.ElementVector(e)
    opts = ({"integration": "gauss", "intorder": 11} if integration == "gauss6"
            else {"integration": integration})
    return m, MeshfreeBasis(m, e, order=order, support=c, **opts, **kw)


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
def test_facet_measure_and_divergence_identity(kind):
    n = 4 if kind in ("tet", "hex") else 8
    c = 1.2 if kind == "tet" else 2.0
    m, mf = basis(kind, 1, c, n=n)
    fb = MeshfreeFacetBasis(mf)
    dim = m.dim()
    area = {1: 2.0, 2: 4.0, 3: 6.0}[dim]
    one = skfem.Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(fb)
    assert np.isclose(one, area, rtol=1e-12)
    # int x . n = dim |Omega| (outward normals)
    div = skfem.Functional(lambda w: sum(w.x[d] * w.n[d] for d in range(dim))).assemble(fb)
    assert np.isclose(div, dim, rtol=1e-12)


@pytest.mark.parametrize("kind", ["tri", "quad"])
@pytest.mark.parametrize("order, c", [(1, 2.0), (2, 3.2)])
@pytest.mark.parametrize("vector", [False, True])
def test_facet_values_and_gradients_reproduce(kind, order, c, vector):
    m, mf = basis(kind, order, c, vector=vector)
    fb = MeshfreeFacetBasis(mf)
    x = np.asarray(fb.global_coordinates())
    u = m.p[0] ** order + 2 * m.p[0] * m.p[1] ** (order - 1) - m.p[1]
    ex = x[0] ** order + 2 * x[0] * x[1] ** (order - 1) - x[1]
    gx = order * x[0] ** (order - 1) + 2 * x[1] ** (order - 1)
    gy = 2 * (order - 1) * x[0] * x[1] ** max(order - 2, 0) - 1
    if vector:
        d = np.zeros(mf.N)
        d[mf.nodal_dofs[1]] = u
        uh = fb.interpolate(d)
        val, grad = np.asarray(uh)[1], uh.grad[1]
        assert np.abs(np.asarray(uh)[0]).max() == 0.0
    else:
        uh = fb.interpolate(u)
        val, grad = np.asarray(uh), uh.grad
    assert np.abs(val - ex).max() < 1e-11
    assert np.abs(grad[0] - gx).max() < 1e-9
    assert np.abs(grad[1] - gy).max() < 1e-9


def test_order2_support3_on_a_grid_is_refused_on_facets():
    """n = 2, c = 3, box window, uniform grid: the particles 3 h from the
    boundary sit on their support's edge, the moment matrix is singular there
    and the gradients are wrong by h (values are right)."""
    m, mf = basis("quad", 2, 3.0, jitter=0.0, n=16)
    with pytest.raises(InconsistentMomentError, match=r"support=3\.2"):
        MeshfreeFacetBasis(mf)


def test_facets_must_belong_to_the_zone():
    m = with_zones(make_mesh("quad", 10, 0.0))
    mf = MeshfreeBasis(m, skfem.ElementQuad1(), elements="mf", order=1, support=2.0)
    fb = MeshfreeFacetBasis(mf)
    zone = np.zeros(m.nelements, dtype=bool)
    zone[mf.tind] = True
    bf = m.boundary_facets()
    assert np.array_equal(np.sort(fb.find), np.sort(bf[zone[m.f2t[0, bf]]]))
    with pytest.raises(ValueError, match="not facets of the meshfree zone"):
        MeshfreeFacetBasis(mf, facets=bf[~zone[m.f2t[0, bf]]])
    with pytest.raises(TypeError, match="FacetBasis"):
        MeshfreeFacetBasis(skfem.Basis(m, skfem.ElementQuad1()))


@pytest.mark.parametrize("vector", [False, True])
def test_facet_fast_and_generic_assembly_agree(vector):
    m, mf = basis("quad", 2, 3.2, vector=vector)
    fb = MeshfreeFacetBasis(mf)
    form = nitsche_elasticity(LAM, MU) if vector else nitsche_laplace()
    A = skfem.asm(form, fb).toarray()
    prev = set_fast_assembly(False)
    try:
        B = skfem.asm(form, fb).toarray()
    finally:
        set_fast_assembly(prev)
    assert np.abs(A - B).max() < 1e-12 * np.abs(B).max()
    assert np.abs(A - A.T).max() < 1e-12 * np.abs(A).max()  # symmetric terms


def nitsche_poisson_patch(kind, order, c, integration, quadratic=False, bc="nitsche",
                          beta=100.0, **kw):
    m, mf = basis(kind, order, c, integration, **kw)
    if quadratic:
        def g(x):
            return 1 + x[0] + 0.5 * x[1] + x[0] ** 2 + x[0] * x[1]
        source = -2.0  # f = -Laplace g
    else:
        def g(x):
            return 1 + 2 * x[0] - 3 * x[1]
        source = 0.0
    K = skfem.asm(laplace, mf)
    f = skfem.asm(skfem.LinearForm(lambda v, w: source * v), mf)
    if bc == "nitsche":
        fb = MeshfreeFacetBasis(mf)
        K = K + skfem.asm(nitsche_laplace(beta), fb)
        f = f + skfem.asm(nitsche_laplace_load(g, beta), fb)
        d = skfem.solve(K, f)
    else:
        d = skfem.solve(*skfem.condense(K, f, x=g(m.p), D=mf.get_dofs()))
    u = g(m.p)
    return np.abs(mf.nodal_values(d) - u).max() / np.abs(u).max()


@pytest.mark.parametrize("kind", ["tri", "quad"])
@pytest.mark.parametrize("order, c", [(1, 2.0), (2, 3.2)])
@pytest.mark.parametrize("scheme", ["lbi", "scni"])
def test_nitsche_linear_patch_is_exact(kind, order, c, scheme):
    assert nitsche_poisson_patch(kind, order, c, scheme) < 1e-12


@pytest.mark.parametrize("beta", [10.0, 1000.0])
def test_nitsche_linear_patch_is_exact_for_other_penalties(beta):
    assert nitsche_poisson_patch("quad", 2, 3.2, "lbi", beta=beta) < 1e-12


def test_nitsche_linear_patch_hexahedra():
    """n = 1, boundary="fe": Psi = 0 on the boundary, the FE facet terms are
    exact with the default Gauss facet rule (measured 1.6e-15)."""
    assert nitsche_poisson_patch("hex", 1, 2.0, "lbi", n=4) < 1e-12


@pytest.mark.parametrize("scheme", ["lbi", "scni"])
def test_nitsche_makes_boundary_interface_linearly_exact(scheme):
    """condense_nodal: 8e-4 to 6e-3 (test_integration); Nitsche: exact."""
    assert nitsche_poisson_patch("quad", 1, 2.0, scheme, boundary="interface") < 1e-12


@pytest.mark.parametrize("kind", ["tri", "quad"])
def test_nitsche_linear_patch_gauss_is_not_exact(kind):
    assert nitsche_poisson_patch(kind, 2, 3.2, "gauss6") > 1e-7


@pytest.mark.parametrize("scheme", ["lbi", "gauss6"])
def test_order2_values_on_fe_nodes_alone_fail_the_linear_patch(scheme):
    """The missing boundary term: measured LBI 8.7e-3, 6 x 6 Gauss 7.1e-3."""
    assert nitsche_poisson_patch("quad", 2, 3.2, scheme, bc="condense") > 1e-3


def test_nitsche_quadratic_patch_order2():
    """Measured: LBI 2.5e-4 (its smoothed gradients are piecewise constant),
    6 x 6 Gauss 2.7e-5, SCNI 1.8e-1."""
    lbi = nitsche_poisson_patch("quad", 2, 3.2, "lbi", quadratic=True)
    gauss = nitsche_poisson_patch("quad", 2, 3.2, "gauss6", quadratic=True)
    scni = nitsche_poisson_patch("quad", 2, 3.2, "scni", quadratic=True)
    assert 1e-6 < lbi < 1e-3
    assert gauss < 1e-4
    assert scni > 1e-2


@pytest.mark.parametrize("order, c", [(1, 2.0), (2, 3.2)])
def test_nitsche_elasticity_linear_patch(order, c):
    m, mf = basis("quad", order, c, vector=True)

    def g(x):
        return np.array([0.1 + 0.2 * x[0] - 0.3 * x[1], -0.1 + 0.4 * x[0] + 0.1 * x[1]])

    fb = MeshfreeFacetBasis(mf)
    K = skfem.asm(linear_elasticity(LAM, MU), mf) + skfem.asm(nitsche_elasticity(LAM, MU), fb)
    f = skfem.asm(nitsche_elasticity_load(g, LAM, MU), fb)
    d = skfem.solve(K, f)
    u = g(m.p)
    err = max(np.abs(mf.nodal_values(d)[mf.nodal_dofs[i]] - u[i]).max() for i in range(2))
    assert err / np.abs(u).max() < 1e-12


def test_order2_flux_needs_the_meshfree_trace():
    """Mixed linear patch, n = 2: Nitsche on three sides, the flux du/dn = 2 on
    x = 1.  With the MeshfreeFacetBasis the flux is exact; a plain FacetBasis
    (FE functions only) misses the particles' trace there."""
    m, mf = basis("quad", 2, 3.2)

    def g(x):
        return 1 + 2 * x[0] - 3 * x[1]

    bf = m.boundary_facets()
    right = np.isclose(m.p[0, m.facets[:, bf]].mean(axis=0), 1.0)
    fd = MeshfreeFacetBasis(mf, facets=bf[~right])
    K = skfem.asm(laplace, mf) + skfem.asm(nitsche_laplace(), fd)
    fnit = skfem.asm(nitsche_laplace_load(g), fd)
    flux = skfem.LinearForm(lambda v, w: 2.0 * v)
    errs = []
    for fbn in (MeshfreeFacetBasis(mf, facets=bf[right]),
                skfem.FacetBasis(m, skfem.ElementQuad1(), facets=bf[right])):
        d = skfem.solve(K, fnit + skfem.asm(flux, fbn))
        errs.append(np.abs(mf.nodal_values(d) - g(m.p)).max() / np.abs(g(m.p)).max())
    assert errs[0] < 1e-12
    assert errs[1] > 1e-3


def test_order2_warns_about_the_boundary_in_2d_not_in_1d():
    import warnings

    from skfem_meshfree import Order2BoundaryWarning
    with pytest.warns(Order2BoundaryWarning, match="MeshfreeFacetBasis"):
        basis("quad", 2, 3.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Order2BoundaryWarning)
        basis("quad", 1, 2.0)
        basis("line", 2, 3.2, n=12)  # a boundary point is an FE node: Psi = 0 there
