"""Monomials and moment solves (:mod:`skfem_meshfree.shape.moments`): exact
solution on the range, refusal when inconsistent, the written-out solves."""
import numpy as np

from skfem_meshfree.shape.moments import (
    PIVOT_TOL,
    ldl3,
    ldl4,
    monomial_exponents,
    solve_moment_system,
)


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


def test_written_out_moment_solves():
    """ldl3 / ldl4 (the n = 1 value kernels' moment solves): on a
    well-conditioned SPD matrix they take the written-out path and solve it to
    round-off, the pivoted solve's answer; on a singular or near-singular one
    they decline (False, c untouched), so the pivoted solve keeps those."""
    rng = np.random.default_rng(5)
    for m in (3, 4):
        A = rng.normal(size=(m, m))
        M = A @ A.T + m * np.eye(m)
        b = rng.normal(size=m)
        c = np.zeros(m)
        if m == 3:
            ok = ldl3(M[0, 0], M[0, 1], M[0, 2], M[1, 1], M[1, 2], M[2, 2], b[0], b[1],
                          b[2], PIVOT_TOL, c)
        else:
            ok = ldl4(M, b, PIVOT_TOL, c)
        assert ok and np.abs(M @ c - b).max() < 1e-13
        assert np.allclose(c, solve_moment_system(M, b)[0], rtol=1e-13, atol=1e-14)
        v = rng.normal(size=(m, m - 1))
        S = v @ v.T  # rank m - 1
        S2 = S + 1e-13 * np.eye(m)  # full rank, but not clearly
        for bad in (S, S2):
            c = np.full(m, 7.0)
            if m == 3:
                ok = ldl3(bad[0, 0], bad[0, 1], bad[0, 2], bad[1, 1], bad[1, 2],
                              bad[2, 2], b[0], b[1], b[2], PIVOT_TOL, c)
            else:
                ok = ldl4(bad, b, PIVOT_TOL, c)
            assert not ok and (c == 7.0).all()
