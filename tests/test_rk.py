"""Moment systems: exact solution on the range, refusal when inconsistent."""
import numpy as np

from skfem_meshfree.rk import coupled_shape_functions, monomial_exponents, solve_moment_system


def test_monomial_counts():
    for dim, counts in [(1, [1, 2, 3]), (2, [1, 3, 6]), (3, [1, 4, 10])]:
        assert [len(monomial_exponents(dim, n)) for n in range(3)] == counts


def test_rank_deficient_consistent_system_is_solved_exactly():
    H = np.array([1.0, 0.3, -0.2])
    M = 0.5 * np.outer(H, H)
    c, rank, res = solve_moment_system(M, 2.0 * H)
    assert rank == 1 and res < 1e-14
    assert np.isclose(c @ H * 0.5, 2.0)  # the shape function value is unique


def test_inconsistent_system_reports_residual():
    H = np.array([1.0, 0.3, -0.2])
    M = np.outer(H, H)
    _, rank, res = solve_moment_system(M, np.array([1.0, 0.0, 0.0]))
    assert rank == 1 and res > 0.1


def test_full_rank_matches_dense_solve():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    M = A @ A.T + 0.1 * np.eye(6)
    b = rng.normal(size=6)
    c, rank, res = solve_moment_system(M, b)
    assert rank == 6 and res < 1e-12
    assert np.allclose(c, np.linalg.solve(M, b), rtol=1e-10)


def test_one_particle_next_to_fe_node_gives_x_over_h():
    """METHOD.md pitfall: 1D, n = 1, c = 1.5, FE node at 0, particle at h.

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
