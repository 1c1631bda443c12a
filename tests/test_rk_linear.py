"""The written-out value kernels of n = 1 (:mod:`skfem_meshfree.shape.rk_linear`)
against the general kernel, through the shape functions of a basis."""
import numpy as np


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

