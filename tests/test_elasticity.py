"""Static elasticity on a coupled mesh with a linear exact solution (Gauss).

Measured (max nodal error / max|u|, 10 x 10 quads, FE zone x < 0.4, c = 2,
2 x 2 Gauss): boundary "fe" + condense 8.8e-5 (uniform), 6.6e-4 (interior
nodes jittered by 0.2 h); boundary "interface" + condense_nodal 6.5e-4
(uniform), 1.4e-3 (jittered).

Two different errors are at work.  With boundary="fe" it is the quadrature
error of Gauss on RK functions: it falls with the Gauss order.  With
boundary="interface" the particle functions reach the Dirichlet boundary,
nodal constraints leave test functions that do not vanish between boundary
nodes, and the second integration constraint (eq. 16) is violated: the error
does not fall with the Gauss order at all.  Both are asserted below, so a
silent change either way is caught.
"""
import numpy as np
import pytest
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity

from skfem_meshfree import MeshfreeBasis, condense_nodal

from .helpers import make_mesh, with_zones

LAM, MU = lame_parameters(1.0, 0.3)


def exact(p):
    ux = 0.1 + 0.02 * p[0] - 0.01 * p[1]
    uy = -0.05 + 0.015 * p[0] + 0.03 * p[1]
    return np.array([ux, uy])


def patch_error(boundary, kind="quad", jitter=0.0, intorder=2, support=2.0):
    """Max nodal error / max|u| of the coupled linear patch (all-Dirichlet)."""
    m = with_zones(make_mesh(kind, 10, jitter, 11))
    e = skfem.ElementVector(skfem.ElementQuad1() if kind == "quad" else skfem.ElementTriP1())
    fe = skfem.Basis(m, e, elements="fe")
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=support, boundary=boundary,
                       intorder=intorder, integration="gauss")
    K = skfem.asm(linear_elasticity(LAM, MU), [fe, mf])
    u = np.zeros(fe.N)
    u[fe.nodal_dofs[0]], u[fe.nodal_dofs[1]] = exact(m.p)
    D = fe.get_dofs().flatten()
    if boundary == "fe":
        d = skfem.solve(*skfem.condense(K, np.zeros(fe.N), x=u, D=D))
    else:
        d = skfem.solve(*condense_nodal(K, np.zeros(fe.N), mf, D, x=u))
        assert np.abs(mf.nodal_values(d)[D] - u[D]).max() < 1e-13  # imposed exactly
    return np.abs(mf.nodal_values(d) - u).max() / np.abs(u).max()


@pytest.mark.parametrize("kind", ["quad", "tri"])
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_boundary_fe_with_condense(kind, jitter):
    err = patch_error("fe", kind, jitter)
    assert 1e-10 < err < 1e-3  # small, and not exact with Gauss


def test_boundary_interface_with_condense_nodal():
    err = patch_error("interface")
    assert 1e-10 < err < 1e-3


def test_boundary_fe_error_is_quadrature_error():
    e2, e8 = patch_error("fe", intorder=2), patch_error("fe", intorder=8)
    assert e8 < 0.1 * e2


def test_boundary_interface_error_is_not_quadrature_error():
    """Eq. (16) violated: more Gauss points do not help."""
    e2, e8 = patch_error("interface", intorder=2), patch_error("interface", intorder=8)
    assert e8 > 0.5 * e2 and e8 > 1e-4
