"""Bucket grids (neighbours/grid.py): the same candidates as the trees' search,
ties included, bounded buckets, and where they do not apply."""
import numpy as np
import pytest


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("spherical", [False, True])
@pytest.mark.parametrize("graded", [False, True])
def test_bucket_grid_candidates_equal_the_trees(dim, spherical, graded):
    """The cell search's candidates from the bucket grids are the pairs of the
    trees' search (``grouped_pairs``), in the same order: rows of cells inside
    and outside the particles' box, several support groups (graded), and
    random reach per row."""
    from skfem_meshfree import neighbours as N
    rng = np.random.default_rng(dim + 3 * spherical + 7 * graded)
    xp = rng.uniform(0, 1, (3000, dim))
    if graded:
        xp = xp ** 3
    ap = ((0.05 + 0.3 * xp[:, 0]) if graded else np.full(len(xp), 0.08))
    ap = ap * rng.uniform(0.8, 1.2, len(xp))
    y = rng.uniform(-0.2, 1.2, (500, dim))
    reach = rng.uniform(0, 0.03, len(y))
    assert (len(N.support_groups(ap)) > 1) == graded
    ref = N.grouped_pairs(y, xp, ap, spherical, 1.0, reach)
    got = N.grid_candidates(y, xp, ap, spherical, reach)
    assert len(ref[1]) > 2 * len(y)
    assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1])


def test_bucket_grid_is_bounded_and_falls_back_where_it_does_not_apply():
    """Particles sparse over a wide box get wider buckets (at most
    GRID_BUCKETS_PER_PARTICLE per particle), with the same pairs; radii per
    coordinate and coordinates that are not finite take the trees."""
    from skfem_meshfree import neighbours as N
    xp = np.array([[0.0, 0.0], [1e6, 1e6], [0.5, 0.25], [1e6 - 0.1, 1e6]])
    ap = np.full(4, 1e-3)
    grid = N.bucket_grid(xp, ap, np.arange(4))
    assert len(grid[4]) - 1 <= N.GRID_BUCKETS_PER_PARTICLE * 4 + 64
    y = np.array([[0.0, 0.0005], [1e6 - 0.1, 1e6], [0.5, 0.25], [3.0, 3.0]])
    reach = np.zeros(4)
    ref = N.grouped_pairs(y, xp, ap, False, 1.0, reach)
    got = N.grid_candidates(y, xp, ap, False, reach)
    assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1])
    assert got[1].tolist() == [0, 3, 2]
    assert N.grid_candidates(y, xp, np.full((4, 2), 1e-3), False, reach) is None
    bad = xp.copy()
    bad[2, 0] = np.nan
    assert N.grid_candidates(y, bad, ap, False, reach) is None
    assert N.grid_candidates(np.full((1, 2), np.nan), xp, ap, False, np.zeros(1)) is None


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("spherical", [False, True])
def test_bucket_grid_candidates_equal_the_trees_on_lattice_ties(dim, spherical):
    """Cell centres half a step off lattice particles, reach exactly half a
    step (or half a diagonal): candidates at exactly ``a + reach`` are ties,
    left out by both searches alike; far from the origin too."""
    from skfem_meshfree import neighbours as N
    n = {1: 401, 2: 41, 3: 13}[dim]
    h = 1.0 / (n - 1)
    g = np.meshgrid(*[np.linspace(0, 1, n)] * dim, indexing="ij")
    for shift in (0.0, -3.7, 1e6):
        xp = np.stack([a.ravel() for a in g], 1) + shift
        ap = np.full(len(xp), 2 * h)
        y = xp[np.random.default_rng(dim).integers(0, len(xp), 300)] + 0.5 * h
        reach = np.full(len(y), 0.5 * h * (np.sqrt(dim) if spherical else 1.0))
        ref = N.grouped_pairs(y, xp, ap, spherical, 1.0, reach)
        got = N.grid_candidates(y, xp, ap, spherical, reach)
        assert len(ref[1]) > len(y)
        assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1])


def test_bucket_grid_degenerate_groups_and_long_rows():
    """Zero radii, a single particle, coincident particles (zero extent),
    particles numbered against the buckets' order with long candidate rows
    (the rows' sort), and clustered particles (a crowded grid: the trees
    search instead)."""
    from skfem_meshfree import neighbours as N
    rng = np.random.default_rng(5)
    y = rng.uniform(-0.1, 1.1, (200, 2))
    reach = np.full(len(y), 0.05)
    cases = {"zero radius": (rng.uniform(0, 1, (50, 2)), np.r_[0.0, np.full(49, 0.2)]),
             "one particle": (np.array([[0.5, 0.5]]), np.array([0.3])),
             "coincident": (np.full((5, 2), 0.25), np.full(5, 0.1)),
             "all zero": (np.full((3, 2), 0.5), np.zeros(3))}
    x3 = np.stack(np.meshgrid(*[np.linspace(0, 1, 16)] * 3, indexing="ij"), -1)
    x3 = x3[:, :, ::-1].reshape(-1, 3)  # numbered z fastest: against the buckets
    for name, (xp, ap) in cases.items():
        ref = N.grouped_pairs(y, xp, ap, False, 1.0, reach)
        got = N.grid_candidates(y, xp, ap, False, reach)
        assert got is not None, name
        assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1]), name
    y3 = rng.uniform(0, 1, (300, 3))
    ap3 = np.full(len(x3), 0.25)
    ref = N.grouped_pairs(y3, x3, ap3, True, 1.0, np.full(300, 0.02))
    got = N.grid_candidates(y3, x3, ap3, True, np.full(300, 0.02))
    assert np.diff(ref[0]).max() > 32  # rows long enough for the quicksort branch
    assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1])
    # a refined spot in a wide box: crowded buckets, the trees' search
    spot = np.vstack([rng.uniform(0, 1, (500, 2)), 0.5 + 1e-4 * rng.uniform(0, 1, (5000, 2))])
    aspot = np.full(len(spot), 1e-6)
    assert N.bucket_grid(spot, aspot, np.arange(len(spot))).crowded
    assert N.grid_candidates(y, spot, aspot, False, reach) is None
    # extents that overflow: no grid
    huge = np.array([[-1e308, -1e308, 0.0], [1e308, 1e308, 1.0]])
    assert N.bucket_grid(huge, np.ones(2), np.arange(2)) is None


@pytest.mark.parametrize("kind", ["quad", "hex"])
@pytest.mark.parametrize("spherical", [False, True])
@pytest.mark.parametrize("shift", [0.0, 1e6])
def test_tight_cell_candidates_keep_every_neighbour_on_lattice_ties(kind, spherical, shift):
    """The cell search's tight candidate test (``grid_candidates(..., edge=
    EDGE_TOL)``) leaves out the layer of particles at exactly ``a + reach``
    from the cell centres (125 -> 64 per interior hexahedron for c = 2), and
    the neighbour lists still equal the point search's: points at the cells'
    corners, edge and face midpoints and centres (every tie of a lattice with
    a = 2h), also far from the origin."""
    import skfem

    from skfem_meshfree import neighbours as N
    n = 20 if kind == "quad" else 10
    g = np.linspace(0.0, 1.0, n + 1) + shift
    mesh = skfem.MeshQuad if kind == "quad" else skfem.MeshHex
    m = mesh.init_tensor(*[g] * (2 if kind == "quad" else 3))
    dim, h = m.dim(), 1.0 / n
    xp = m.p.T.copy()
    ap = np.full(m.nvertices, 2.0 * h)
    ref = np.array(np.meshgrid(*[[0.0, 0.5, 1.0]] * dim, indexing="ij")).reshape(dim, -1)
    cells = np.repeat(np.arange(m.nelements), ref.shape[1])
    lo = m.p[:, m.t].min(axis=1)
    x = (lo[:, cells] + h * np.tile(ref, m.nelements)).T
    a = N.find_neighbours(x, xp, ap, spherical)
    b = N.find_neighbours_in_cells(x, cells, m, xp, ap, spherical)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    _, slot, centre, reach = N.cell_boxes(m, np.arange(m.nelements), spherical)
    exact = N.grid_candidates(centre.T, xp, ap, spherical, reach)
    tight = N.grid_candidates(centre.T, xp, ap, spherical, reach, edge=N.EDGE_TOL)
    if shift:  # the round-off allowance (coordinates of 1e6) may keep the ties
        return
    for c in range(m.nelements):  # a subset of the exact candidates, cell by cell
        assert set(tight[1][tight[0][c]:tight[0][c + 1]]) <= set(
            exact[1][exact[0][c]:exact[0][c + 1]])
    if not spherical:  # no tie layer: 4 particles per axis, in the interior (exact: 6)
        assert len(tight[1]) < len(exact[1])
        assert np.diff(tight[0]).max() == 4 ** dim < np.diff(exact[0]).max()
