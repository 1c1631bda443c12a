"""Integration constraints (eq. 15, 16) and linear patch tests for SCNI and LBI.

Measured on the coupled, jittered 10 x 10 quad mesh below (max nodal error /
max|u|): boundary "fe": LBI and SCNI 1e-15 to 6e-14 for c = 1.5, 2, 3
(elasticity and Poisson, all-Dirichlet and mixed); Gauss (3 x 3, the default
on Q1): 1.8e-4 to 3.0e-3.  Boundary "interface" with nodal Dirichlet data
(elasticity): LBI 7.9e-4, 1.8e-3, 2.2e-3 and SCNI 2.2e-3, 3.5e-3, 6.3e-3 for
c = 1.5, 2, 3: without the boundary extension the second integration
constraint (eq. 16) fails and no scheme is linearly exact; SCNI loses more,
as the paper says.
"""

import numpy as np
import pytest
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace

from skfem_meshfree import MeshfreeBasis, MeshfreeFacetBasis, condense_nodal

from .helpers import make_mesh, with_zones

LAM, MU = lame_parameters(1.0, 0.3)  # plane strain
A0 = np.array([0.1, -0.05])
B = np.array([[0.02, -0.01], [0.015, 0.03]])


def elastic_exact(p):
    return A0[:, None] + B @ p


def stress():
    eps = 0.5 * (B + B.T)
    return 2 * MU * eps + LAM * np.trace(eps) * np.eye(2)


def first_constraint(mf):
    """sum_g grad Psi_I(x_g) A_g per node, relative to the largest term."""
    nn = mf.mesh.nvertices
    dim = mf.mesh.dim()
    tot = np.zeros((dim, nn))
    big = np.zeros(nn)
    for k in range(mf.layout.V.shape[0]):
        nodes = mf.layout.loc_nodes[k]
        for d in range(dim):
            term = (mf.layout.G[k, d] * mf.dx).sum(axis=1)
            np.add.at(tot[d], nodes, term)
            np.maximum.at(big, nodes, np.abs(mf.layout.G[k, d] * mf.dx).max(axis=1))
    return tot, big


def interior_particles(mf):
    """Particles whose support stays off the zone boundary (box support)."""
    from skfem_meshfree.zones import zone_boundary_nodes
    bn = zone_boundary_nodes(mf.mesh, mf.tind)
    pb = mf.mesh.p[:, bn]
    keep = []
    for i, node in enumerate(mf.particles):
        d = np.abs(pb - mf.mesh.p[:, [node]]).max(axis=0)
        if d.min() > mf.a[i] * 1.01:
            keep.append(node)
    return np.array(keep, dtype=int)


@pytest.mark.parametrize("kind, segment_points",
                         [("line", 2), ("tri", 2), ("quad", 2), ("tet", 2), ("hex", 2),
                          ("tri", 1), ("quad", 1)])
@pytest.mark.parametrize("scheme", ["lbi", "scni"])
@pytest.mark.parametrize("boundary", ["fe", "interface"])
def test_first_integration_constraint(kind, segment_points, scheme, boundary):
    n = {"line": 24, "tri": 14, "quad": 14, "tet": 10, "hex": 8}[kind]
    # h_I is the longest edge: the cube diagonal on these tetrahedra, so
    # c = 1.2 there is about the c = 2 of the other meshes
    c = 1.2 if kind == "tet" else 2.0
    m = make_mesh(kind, n, 0.2, 5)
    e = {"line": skfem.ElementLineP1(), "tri": skfem.ElementTriP1(),
         "quad": skfem.ElementQuad1(), "tet": skfem.ElementTetP1(),
         "hex": skfem.ElementHex1()}[kind]
    mf = MeshfreeBasis(m, e, order=1, support=c, integration=scheme, boundary=boundary,
                       segment_points=segment_points)
    tot, big = first_constraint(mf)
    # boundary="fe": every particle function vanishes on the zone boundary (n = 1)
    nodes = mf.particles if boundary == "fe" else interior_particles(mf)
    assert len(nodes) > 5
    rel = np.abs(tot[:, nodes]).max(axis=0) / big[nodes]
    assert rel.max() < 1e-12
    g = MeshfreeBasis(m, e, order=1, support=c, integration="gauss", boundary=boundary)
    tg, bg = first_constraint(g)
    assert (np.abs(tg[:, nodes]).max(axis=0) / bg[nodes]).max() > 1e-6  # Gauss violates


def coupled(scheme, boundary, support, kind="quad", vector=True, n=10,
            segment_points=2):
    m = with_zones(make_mesh(kind, n, 0.2, 11))
    e = skfem.ElementQuad1() if kind == "quad" else skfem.ElementTriP1()
    if vector:
        e = skfem.ElementVector(e)
    fe = skfem.Basis(m, e, elements="fe")
    kw = {} if scheme == "gauss" else {"segment_points": segment_points}
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=support, boundary=boundary,
                       integration=scheme, **kw)
    return m, e, fe, mf


def solve_patch(scheme, boundary, support, kind="quad", problem="elasticity",
                mixed=False, segment_points=2):
    """Max nodal error / max|u| of the linear patch test."""
    vector = problem == "elasticity"
    m, e, fe, mf = coupled(scheme, boundary, support, kind, vector,
                           segment_points=segment_points)
    form = linear_elasticity(LAM, MU) if vector else laplace
    K = skfem.asm(form, [fe, mf])
    f = np.zeros(fe.N)
    if vector:
        u = np.zeros(fe.N)
        u[fe.nodal_dofs[0]], u[fe.nodal_dofs[1]] = elastic_exact(m.p)
    else:
        u = 1.0 + 2.0 * m.p[0] - 3.0 * m.p[1]
    D = fe.get_dofs().flatten()
    if mixed:  # traction (elasticity) or flux (Poisson) on the meshfree edge x = 1
        bf = m.boundary_facets()
        on_right = np.isclose(m.p[0, m.facets[:, bf]].mean(axis=0), 1.0)
        fb = skfem.FacetBasis(m, e, facets=bf[on_right])
        if vector:
            t = stress() @ np.array([1.0, 0.0])
            f = skfem.asm(skfem.LinearForm(lambda v, w: t[0] * v[0] + t[1] * v[1]), fb)
        else:
            f = skfem.asm(skfem.LinearForm(lambda v, w: 2.0 * v), fb)
        D = fe.get_dofs(bf[~on_right]).flatten()
    if boundary == "fe":
        d = skfem.solve(*skfem.condense(K, f, x=u, D=D))
    else:
        d = skfem.solve(*condense_nodal(K, f, mf, D, x=u))
    return np.abs(mf.nodal_values(d) - u).max() / np.abs(u).max()


@pytest.mark.parametrize("scheme", ["lbi", "scni"])
@pytest.mark.parametrize("support", [1.5, 2.0, 3.0])
@pytest.mark.parametrize("problem", ["elasticity", "poisson"])
@pytest.mark.parametrize("mixed", [False, True])
@pytest.mark.parametrize("segment_points", [2, 1])
def test_linear_patch_boundary_fe_is_exact(scheme, support, problem, mixed, segment_points):
    assert solve_patch(scheme, "fe", support, problem=problem, mixed=mixed,
                       segment_points=segment_points) < 1e-9


@pytest.mark.parametrize("kind", ["quad", "tri"])
@pytest.mark.parametrize("scheme", ["lbi", "scni"])
def test_midpoint_segment_rule_changes_the_gradients_only_slightly(kind, scheme):
    """The 1-point rule is another quadrature, not the same one (so the option
    does something), yet the stiffness differs by O(h^2) only."""
    m = make_mesh(kind, 12, 0.2, 3)
    e = skfem.ElementQuad1() if kind == "quad" else skfem.ElementTriP1()
    b2, b1 = (MeshfreeBasis(m, e, order=1, support=2.0, integration=scheme,
                            segment_points=s) for s in (2, 1))
    K2, K1 = (skfem.asm(laplace, b).toarray() for b in (b2, b1))
    diff = np.abs(K1 - K2).max() / np.abs(K2).max()
    assert 1e-6 < diff < 0.1
    assert np.allclose(b1.dx, b2.dx, rtol=1e-12)  # cell measures are exact with both


@pytest.mark.parametrize("support", [1.5, 2.0, 3.0])
@pytest.mark.parametrize("problem", ["elasticity", "poisson"])
@pytest.mark.parametrize("mixed", [False, True])
def test_linear_patch_gauss_is_not_exact(support, problem, mixed):
    err = solve_patch("gauss", "fe", support, problem=problem, mixed=mixed)
    assert 1e-7 < err < 1e-2


@pytest.mark.parametrize("kind", ["quad", "tri"])
@pytest.mark.parametrize("scheme", ["lbi", "scni"])
def test_linear_patch_triangles_and_quads(kind, scheme):
    assert solve_patch(scheme, "fe", 2.0, kind=kind) < 1e-9


@pytest.mark.parametrize("scheme", ["lbi", "scni"])
@pytest.mark.parametrize("support", [1.5, 2.0, 3.0])
def test_linear_patch_interface_nodal_data_is_not_exact(scheme, support):
    """Eq. (16) violated: both smoothing schemes lose linear exactness."""
    err = solve_patch(scheme, "interface", support)
    assert 1e-4 < err < 5e-2


@pytest.mark.parametrize("kind", ["hex", "tet"])
@pytest.mark.parametrize("scheme", ["lbi", "scni"])
def test_linear_patch_3d(kind, scheme):
    m = make_mesh(kind, 6 if kind == "hex" else 4, 0.2, 3).with_subdomains(
        {"fe": lambda x: x[0] < 0.34, "mf": lambda x: x[0] >= 0.34})
    e = skfem.ElementVector(skfem.ElementHex1() if kind == "hex" else skfem.ElementTetP1())
    fe = skfem.Basis(m, e, elements="fe")
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0 if kind == "hex" else 1.2,
                       integration=scheme)
    K = skfem.asm(linear_elasticity(LAM, MU), [fe, mf])
    Bm = np.array([[0.02, -0.01, 0.005], [0.015, 0.03, -0.02], [0.0, 0.01, -0.01]])
    ue = 0.1 + Bm @ m.p
    u = np.zeros(fe.N)
    for c in range(3):
        u[fe.nodal_dofs[c]] = ue[c]
    d = skfem.solve(*skfem.condense(K, np.zeros(fe.N), x=u, D=fe.get_dofs().flatten()))
    assert np.abs(mf.nodal_values(d) - u).max() / np.abs(u).max() < 1e-9


def quadratic_patch(scheme):
    """Poisson with u = x^2 + xy - y^2 (harmonic), n = 2, pure meshfree."""
    m = make_mesh("quad", 10, 0.2, 2)
    mf = MeshfreeBasis(m, skfem.ElementQuad1(), order=2, support=3.0, integration=scheme,
                       boundary="interface",
                       **({"intorder": 8} if scheme == "gauss" else {}))
    u = m.p[0] ** 2 + m.p[0] * m.p[1] - m.p[1] ** 2
    K = skfem.asm(laplace, mf)
    d = skfem.solve(*condense_nodal(K, np.zeros(mf.N), mf, m.boundary_nodes(), x=u))
    return np.abs(mf.nodal_values(d) - u).max() / np.abs(u).max()


def test_quadratic_patch_order2():
    """Measured: SCNI 8.9e-3, LBI 4.3e-3, 8 x 8 Gauss 2.8e-3: with nodal
    Dirichlet data no scheme is quadratically exact (eq. 16 again); SCNI
    fails it worst."""
    e_scni, e_lbi, e_gauss = (quadratic_patch(s) for s in ("scni", "lbi", "gauss"))
    assert e_scni > 1e-4
    assert e_lbi > 1e-5
    assert e_scni > e_lbi


@pytest.mark.parametrize("problem", ["elasticity", "poisson"])
def test_linear_patch_with_selected_fe_nodes_is_exact(problem):
    """``boundary=`` the nodes of the Dirichlet edges: FE-type where the values
    are imposed (plain condense), particles on the loaded edge x = 1 (its
    traction through MeshfreeFacetBasis): LBI stays exact (measured 1e-15),
    unlike ``"interface"`` with nodal data (eq. 16)."""
    vector = problem == "elasticity"
    m = with_zones(make_mesh("quad", 10, 0.2, 11))
    e = skfem.ElementVector(skfem.ElementQuad1()) if vector else skfem.ElementQuad1()
    bf = m.boundary_facets()
    loaded = np.isclose(m.p[0, m.facets[:, bf]].mean(axis=0), 1.0)
    fe = skfem.Basis(m, e, elements="fe")
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0,
                       boundary=m.facets[:, bf[~loaded]].ravel())
    assert mf.boundary == "interface+nodes"
    right = np.isclose(m.p[0], 1.0) & (m.p[1] > 0) & (m.p[1] < 1)
    assert np.array_equal(mf.particles[np.isin(mf.particles, m.boundary_nodes())],
                          np.flatnonzero(right))
    K = skfem.asm(linear_elasticity(LAM, MU) if vector else laplace, [fe, mf])
    fb = MeshfreeFacetBasis(mf, facets=bf[loaded])
    if vector:
        u = np.zeros(fe.N)
        u[fe.nodal_dofs[0]], u[fe.nodal_dofs[1]] = elastic_exact(m.p)
        t = stress() @ np.array([1.0, 0.0])
        f = skfem.asm(skfem.LinearForm(lambda v, w: t[0] * v[0] + t[1] * v[1]), fb)
    else:
        u = 1.0 + 2.0 * m.p[0] - 3.0 * m.p[1]
        f = skfem.asm(skfem.LinearForm(lambda v, w: 2.0 * v), fb)
    d = skfem.solve(*skfem.condense(K, f, x=u, D=fe.get_dofs(bf[~loaded]).flatten()))
    assert np.abs(mf.nodal_values(d) - u).max() / np.abs(u).max() < 1e-12
