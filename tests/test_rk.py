"""The particle functions of eq. (4) (:mod:`skfem_meshfree.shape.rk`)."""
import numpy as np

from skfem_meshfree.shape.rk import coupled_shape_functions


def test_one_particle_next_to_fe_node_gives_x_over_h():
    """A pitfall of the method (docs/method.md): 1D, n = 1, c = 1.5, FE node at 0, particle at h.

    In (0, h/2) the point sees one particle, M has rank 1, and the exact
    coupled function is x / h."""
    h = 0.1
    xp = np.array([[h], [2 * h]])
    ap = np.array([1.5 * h, 1.5 * h])
    x = np.array([[0.02], [0.04]])
    # particle 1 only (particle 2 at 2h is farther than 1.5 h)
    ptr = np.array([0, 1, 2])
    nbr = np.array([0, 0])
    xf = np.array([[0.0]])
    phi = 1.0 - x[:, 0] / h  # FE hat of node 0
    dphi = np.full((2, 1), -1.0 / h)
    psi, dpsi, rank, res = coupled_shape_functions(
        x, np.full(2, 0.3), ptr, nbr, xp, ap, np.array([0, 1, 2]),
        np.array([0, 0]), xf, phi, dphi, order=1)
    assert np.all(rank == 1) and res.max() < 1e-14
    assert np.allclose(psi, x[:, 0] / h, rtol=1e-12)
    assert np.allclose(dpsi[:, 0], 1.0 / h, rtol=1e-10)
