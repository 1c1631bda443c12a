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


def test_2d_linear_values_path_equals_the_general_kernel():
    """The value-only 2D n = 1 kernel (used for smoothing points) against the
    general kernel, with FE nodes in view (corrected right-hand side), for both
    B-splines; and at points on FE edges, where the moment system is rank
    deficient but consistent."""
    import skfem

    from skfem_meshfree import MeshfreeBasis

    g = np.linspace(0.0, 1.0, 9)
    m = skfem.MeshQuad1.init_tensor(g, g)
    rng = np.random.default_rng(3)
    for kernel in ("cubic", "quadratic"):
        mf = MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=2.0, kernel=kernel)
        inside = rng.uniform(0, 1, (2, 300))
        edge = np.vstack([rng.uniform(0, 1, 50), np.zeros(50)])  # on the FE boundary
        x = np.hstack([inside, edge])
        cells, local = mf.locate(x)
        val = mf.shape.evaluate(x.T, cells, local.T, gradient=False)
        ref = mf.shape.evaluate(x.T, cells, local.T, gradient=True)
        assert np.array_equal(val[0], ref[0]) and np.array_equal(val[1], ref[1])
        assert np.abs(val[2] - ref[2]).max() < 1e-13
        # the written-out solve inside (rank 3), the pivoted one on the edge
        # (rank deficient): the general kernel's ranks
        tv = mf.shape.solve(x.T, cells, local.T, None, False)
        tg = mf.shape.solve(x.T, cells, local.T, None, True)
        assert np.array_equal(tv.rank, tg.rank)
        assert (tv.rank[:300] == 3).all() and (tv.rank[300:] < 3).all()
        assert np.abs(tv.resid - tg.resid).max() < 1e-13
        # and it reproduces linear fields, particles and FE nodes together
        u = 1.0 + 2.0 * m.p[0] - 3.0 * m.p[1]
        uh = np.add.reduceat(val[2] * u[val[1]], val[0][:-1])
        assert np.abs(uh - (1.0 + 2.0 * x[0] - 3.0 * x[1])).max() < 1e-12


def test_3d_linear_values_path_equals_the_general_kernel():
    """The value-only 3D n = 1 kernel (the 3D smoothing points) against the
    general kernel, with FE nodes in view, isotropic and directional radii,
    both B-splines; and at points on the FE boundary (rank deficient but
    consistent)."""
    import skfem

    from skfem_meshfree import MeshfreeBasis

    m = skfem.MeshHex1.init_tensor(np.linspace(0, 1, 6), np.linspace(0, 1, 6),
                                   np.linspace(0, 2, 6))
    rng = np.random.default_rng(4)
    for kernel, shape in (("cubic", "isotropic"), ("quadratic", "isotropic"),
                          ("cubic", "directional")):
        mf = MeshfreeBasis(m, skfem.ElementHex1(), order=1, support=2.0, kernel=kernel,
                           support_shape=shape)
        inside = rng.uniform(0, 1, (3, 200)) * np.array([[1], [1], [2]])
        face = np.vstack([rng.uniform(0, 1, (2, 40)), np.zeros(40)])
        x = np.hstack([inside, face])
        cells, local = mf.locate(x)
        val = mf.shape.evaluate(x.T, cells, local.T, gradient=False)
        ref = mf.shape.evaluate(x.T, cells, local.T, gradient=True)
        assert np.array_equal(val[0], ref[0]) and np.array_equal(val[1], ref[1])
        assert np.abs(val[2] - ref[2]).max() < 1e-13
        tv = mf.shape.solve(x.T, cells, local.T, None, False)  # written-out solve inside,
        tg = mf.shape.solve(x.T, cells, local.T, None, True)  # pivoted on the face
        assert np.array_equal(tv.rank, tg.rank)
        assert (tv.rank[:200] == 4).all() and (tv.rank[200:] < 4).all()
        assert np.abs(tv.resid - tg.resid).max() < 1e-13
        u = 1.0 + 2.0 * m.p[0] - 3.0 * m.p[1] + 0.5 * m.p[2]
        uh = np.add.reduceat(val[2] * u[val[1]], val[0][:-1])
        assert np.abs(uh - (1.0 + 2.0 * x[0] - 3.0 * x[1] + 0.5 * x[2])).max() < 1e-12


def test_written_out_moment_solves():
    """rk._ldl3 / rk._ldl4 (the n = 1 value kernels' moment solves): on a
    well-conditioned SPD matrix they take the written-out path and solve it to
    round-off, the pivoted solve's answer; on a singular or near-singular one
    they decline (False, c untouched), so the pivoted solve keeps those."""
    from skfem_meshfree import rk
    rng = np.random.default_rng(5)
    for m in (3, 4):
        A = rng.normal(size=(m, m))
        M = A @ A.T + m * np.eye(m)
        b = rng.normal(size=m)
        c = np.zeros(m)
        if m == 3:
            ok = rk._ldl3(M[0, 0], M[0, 1], M[0, 2], M[1, 1], M[1, 2], M[2, 2], b[0], b[1],
                          b[2], rk.PIVOT_TOL, c)
        else:
            ok = rk._ldl4(M, b, rk.PIVOT_TOL, c)
        assert ok and np.abs(M @ c - b).max() < 1e-13
        assert np.allclose(c, rk.solve_moment_system(M, b)[0], rtol=1e-13, atol=1e-14)
        v = rng.normal(size=(m, m - 1))
        S = v @ v.T  # rank m - 1
        S2 = S + 1e-13 * np.eye(m)  # full rank, but not clearly
        for bad in (S, S2):
            c = np.full(m, 7.0)
            if m == 3:
                ok = rk._ldl3(bad[0, 0], bad[0, 1], bad[0, 2], bad[1, 1], bad[1, 2],
                              bad[2, 2], b[0], b[1], b[2], rk.PIVOT_TOL, c)
            else:
                ok = rk._ldl4(bad, b, rk.PIVOT_TOL, c)
            assert not ok and (c == 7.0).all()
