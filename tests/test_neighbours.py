"""Neighbour search: the per-cell search equals the per-point reference."""
import numpy as np
import pytest
import skfem

from skfem_meshfree.neighbours import find_neighbours, find_neighbours_in_cells, nodal_spacing

from .helpers import element_for, make_mesh


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
@pytest.mark.parametrize("spherical", [False, True])
def test_cell_search_matches_point_search(kind, spherical):
    m = make_mesh(kind, 10 if kind in ("line", "tri", "quad") else 5, 0.2, 1)
    rng = np.random.default_rng(0)
    cells = rng.integers(0, m.nelements, 2000)
    if m.refdom.nnodes == m.dim() + 1 and m.dim() > 1:
        X = rng.dirichlet(np.ones(m.dim() + 1), 2000).T[1:]
    else:
        X = rng.uniform(0, 1, (m.dim(), 2000))
    x = skfem.CellBasis(m, element_for(kind)).mapping.F(X[:, :, None], tind=cells)[:, :, 0].T
    xp = m.p.T.copy()
    ap = nodal_spacing(m) * rng.uniform(1.0, 3.0, m.nvertices)  # varying supports
    a = find_neighbours(x, xp, ap, spherical)
    b = find_neighbours_in_cells(x, cells, m, xp, ap, spherical)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    # brute force on a few points
    for g in range(0, 2000, 400):
        d = (np.linalg.norm(xp - x[g], axis=1) if spherical
             else np.abs(xp - x[g]).max(axis=1))
        assert np.array_equal(np.nonzero(d < ap)[0], a[1][a[0][g]:a[0][g + 1]])


def test_scatter_max_min_equal_ufunc_at():
    """scatter_max / scatter_min (the nodal spacings' and overlap estimate's
    one-pass scatters) give np.maximum.at / np.minimum.at's result, NaN
    included, for vectors and tables."""
    from skfem_meshfree.neighbours import scatter_max, scatter_min
    rng = np.random.default_rng(0)
    for shape in [(50,), (50, 3)]:
        idx = rng.integers(0, 50, 500)
        val = rng.normal(size=(500,) + shape[1:])
        val[3] = np.nan
        for ours, ref in ((scatter_max, np.maximum), (scatter_min, np.minimum)):
            a = rng.normal(size=shape)
            b = a.copy()
            with np.errstate(invalid="ignore"):
                ref.at(a, idx, val)
            ours(b, idx, val)
            assert np.array_equal(a, b, equal_nan=True)
            with pytest.raises(IndexError):
                ours(b, np.array([0, 50]), val[:2])


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("spherical", [False, True])
def test_cell_search_keeps_neighbours_of_points_just_outside_their_cell(dim, spherical):
    """Points located in a cell up to a tolerance (``Zone.in_cells``,
    ``Zone.locate``: 1e-9 in reference coordinates) may lie just outside its
    box; the cell's reach grows to them, so a particle whose support holds
    such a point by a hair (radius tuned to the last ulps) is still found, as
    the point search finds it."""
    import skfem

    from skfem_meshfree import neighbours as N
    rng = np.random.default_rng(dim)
    n = {1: 10, 2: 6, 3: 4}[dim]
    h = 1.0 / n
    g = np.linspace(0, 1, n + 1)
    m = skfem.MeshLine(g) if dim == 1 else (skfem.MeshQuad, skfem.MeshHex)[dim - 2].init_tensor(
        *[g] * dim)
    xp = m.p.T.copy()
    for _ in range(20):
        e = int(rng.integers(m.nelements))
        lo, hi = m.p[:, m.t[:, e]].min(axis=1), m.p[:, m.t[:, e]].max(axis=1)
        x = 0.5 * (lo + hi) + rng.choice([-1.0, 1.0], dim) * (0.5 * h + 0.9e-9 * h)
        I = int(rng.integers(m.nvertices))
        d = x - xp[I]
        ap = np.full(m.nvertices, 2.0 * h)
        ap[I] = (np.linalg.norm(d) if spherical else np.abs(d).max()) / (1 - N.EDGE_TOL) \
            * (1 + 16 * 2.2e-16)
        a = N.find_neighbours(x[None], xp, ap, spherical)
        b = N.find_neighbours_in_cells(x[None], np.array([e]), m, xp, ap, spherical)
        assert np.array_equal(a[1], b[1])
