"""The pitfalls of the method (see docs/method.md, section 1)."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import InconsistentMomentError, MeshfreeBasis


def helmholtz_mesh():
    return skfem.MeshLine1.init_tensor(np.linspace(0.0, 2.5, 12))


def test_order1_support15_with_fe_end_nodes_works():
    """Rank-deficient but consistent: near x = 0 one particle is in view."""
    m = helmholtz_mesh()
    mf = MeshfreeBasis(m, skfem.ElementLineP1(), order=1, support=1.5)
    assert list(mf.fe_nodes) == [0, 11]
    h = 2.5 / 11
    x = np.array([np.linspace(1e-3, 2.5 - 1e-3, 400)])
    V, G = mf.evaluate(x)
    # in (0, h/2) a point sees exactly one particle (node 1)
    first = x[0] < 0.5 * h
    seen = (np.abs(V[:, mf.particles].toarray()) > 0).sum(axis=1)
    assert np.all(seen[first] == 1)
    assert np.allclose(V[first][:, 1].toarray()[:, 0], x[0, first] / h, rtol=1e-11)
    for k in range(2):
        assert np.abs(V @ m.p[0] ** k - x[0] ** k).max() < 1e-11
        assert np.abs(G[0] @ m.p[0] ** k - k * x[0] ** max(k - 1, 0)).max() < 1e-10


def test_order2_support25_with_fe_end_nodes_is_refused():
    m = helmholtz_mesh()
    with pytest.raises(InconsistentMomentError) as err:
        MeshfreeBasis(m, skfem.ElementLineP1(), order=2, support=2.5)
    msg = str(err.value)
    assert "sees 2 particle(s) and 1 FE node(s) for 3 monomial terms" in msg
    assert "support >= " in msg and "boundary='interface'" in msg
    cmin = float(msg.split("support >= ")[1].split()[0])
    assert 2.5 < cmin < 3.5
    MeshfreeBasis(m, skfem.ElementLineP1(), order=2, support=cmin * 1.05)


def test_order2_support25_without_fe_nodes_reproduces():
    m = helmholtz_mesh()
    mf = MeshfreeBasis(m, skfem.ElementLineP1(), order=2, support=2.5,
                       boundary="interface")
    assert len(mf.fe_nodes) == 0
    x = np.array([np.linspace(0.0, 2.5, 301)])
    V, G = mf.evaluate(x)
    for k in range(3):
        assert np.abs(V @ m.p[0] ** k - x[0] ** k).max() < 1e-10 * 2.5 ** k
        assert np.abs(G[0] @ m.p[0] ** k - k * x[0] ** max(k - 1, 0)).max() < 1e-9


def test_particles_on_a_line_are_consistent_with_fe_help():
    """2D, n = 1: a strip of 2 x 10 quads, boundary='fe': the particles all lie
    on y = 1/2, so M has rank 2 everywhere, yet the FE nodes make the system
    consistent and linear fields are reproduced."""
    m = skfem.MeshQuad1.init_tensor(np.linspace(0, 1, 11), np.linspace(0, 1, 3))
    mf = MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=2.0)
    assert np.allclose(m.p[1, mf.particles], 0.5)
    x = np.random.default_rng(0).uniform(0, 1, (2, 100))
    V, G = mf.evaluate(x)
    for p, gp in [(m.p[0], (1, 0)), (m.p[1], (0, 1))]:
        assert np.abs(V @ p - (x[0] if gp[0] else x[1])).max() < 1e-11
        assert np.abs(G[0] @ p - gp[0]).max() < 1e-10
        assert np.abs(G[1] @ p - gp[1]).max() < 1e-10


def test_support_below_one_is_refused():
    """c < 1: next to an element edge a point's window holds only the two
    (collinear) nodes of that edge, so x cannot be reproduced."""
    m = skfem.MeshQuad1.init_tensor(np.linspace(0, 1, 11), np.linspace(0, 1, 3))
    with pytest.raises(InconsistentMomentError, match="particle"):
        MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=0.6,
                      boundary="interface")
