"""condense_nodal: the transformation method for nodal values."""
import numpy as np
import pytest
import skfem
from skfem.models.poisson import laplace, mass

from skfem_meshfree import MeshfreeBasis, condense_nodal

from .helpers import make_mesh


@pytest.fixture(scope="module")
def pure_rk():
    m = make_mesh("quad", 8, 0.2, 1)
    mf = MeshfreeBasis(m, skfem.ElementQuad1(), boundary="interface")
    return m, mf


def test_prescribed_nodal_values_are_met_exactly(pure_rk):
    m, mf = pure_rk
    assert len(mf.fe_nodes) == 0
    K = skfem.asm(laplace, mf)
    D = m.boundary_nodes()
    g = np.sin(m.p[0]) + m.p[1] ** 2
    d = skfem.solve(*condense_nodal(K, np.zeros(mf.N), mf, D, x=g))
    assert np.abs(mf.nodal_values(d)[D] - g[D]).max() < 1e-13
    # the raw coefficients are not the nodal values (no Kronecker delta)
    assert np.abs(d[D] - g[D]).max() > 1e-4


def test_harmonic_linear_field_is_recovered(pure_rk):
    m, mf = pure_rk
    K = skfem.asm(laplace, mf)
    D = m.boundary_nodes()
    g = 1 + 2 * m.p[0] - m.p[1]
    d = skfem.solve(*condense_nodal(K, np.zeros(mf.N), mf, D, x=g))
    err = np.abs(mf.nodal_values(d) - g).max() / np.abs(g).max()
    assert 1e-10 < err < 1e-3  # Gauss: small, not exact


def test_eigenproblem_with_homogeneous_constraints(pure_rk):
    m, mf = pure_rk
    K, M = skfem.asm(laplace, mf), skfem.asm(mass, mf)
    D = m.boundary_nodes()
    L, X = skfem.solve(*condense_nodal(K, M, mf, D),
                       solver=skfem.solver_eigen_scipy_sym(k=3, sigma=0.0))
    assert np.isclose(L[0], 2 * np.pi ** 2, rtol=0.05)
    assert np.abs(mf.nodal_values(X[:, 0])[D]).max() < 1e-12
    with pytest.raises(ValueError, match="homogeneous"):
        condense_nodal(K, M, mf, D, x=np.ones(mf.N))


def test_fe_dofs_in_d_are_plain(pure_rk):
    m, mf = pure_rk
    K = skfem.asm(laplace, mf)
    with pytest.raises(ValueError, match="shape"):
        condense_nodal(K, np.zeros(mf.N), mf, [0], x=np.ones(3))
    with pytest.raises(ValueError, match="DOF indices"):
        condense_nodal(K, np.zeros(mf.N), mf, [mf.N + 5])


def test_skfem_condense_argument_order(pure_rk):
    """condense_nodal(A, b, x, I=..., D=..., basis=...) as skfem.condense takes
    them: the same system as condense_nodal(A, b, basis, D, x); I is the
    complement of D; misuse says what the forms are."""
    m, mf = pure_rk
    K = skfem.asm(laplace, mf)
    f = np.ones(mf.N)
    D = m.boundary_nodes()
    g = 1 + 2 * m.p[0] - m.p[1]
    ref = condense_nodal(K, f, mf, D, x=g)
    keep = np.setdiff1d(np.arange(mf.N), D)
    for out in (condense_nodal(K, f, g, D=D, basis=mf),
                condense_nodal(K, f, x=g, I=keep, basis=mf),
                condense_nodal(K, f, g, keep, basis=mf),  # skfem: (A, b, x, I)
                condense_nodal(K, f, basis=mf, D=D, x=g)):
        assert (out[0] != ref[0]).nnz == 0 and np.array_equal(out[1], ref[1])
        assert np.array_equal(skfem.solve(*out), skfem.solve(*ref))
    with pytest.raises(TypeError, match="needs the MeshfreeBasis"):
        condense_nodal(K, f, g, D=D)
    with pytest.raises(ValueError, match="not both"):
        condense_nodal(K, f, g, D=D, I=keep, basis=mf)
    with pytest.raises(ValueError, match="not neither"):
        condense_nodal(K, f, mf)
    with pytest.raises(TypeError, match="twice"):
        condense_nodal(K, f, mf, D, D=D)
