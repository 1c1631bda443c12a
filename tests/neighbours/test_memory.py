"""Memory estimates and the limit (neighbours/memory.py)."""
import numpy as np
import pytest

from skfem_meshfree.neighbours import find_neighbours_in_cells

from ..helpers import make_mesh


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("spherical", [False, True])
@pytest.mark.parametrize("shift", [0.0, 1e6])
def test_grid_ball_counts_equal_the_trees_counts(dim, spherical, shift):
    """The memory estimate's ball counts from the bucket grids are
    ``cKDTree.query_ball_point``'s, ties included: lattice particles at exactly
    the query radius (cell centres half a step off the nodes), far from the
    origin too, and random graded particles in several support groups."""
    from skfem_meshfree import neighbours as N
    rng = np.random.default_rng(dim)
    n = {1: 2001, 2: 61, 3: 16}[dim]
    h = 1.0 / (n - 1)
    grid = np.meshgrid(*[np.linspace(0, 1, n)] * dim, indexing="ij")
    lattice = np.stack([a.ravel() for a in grid], 1) + shift
    graded = rng.uniform(0, 1, (3000, dim)) ** 2 + shift
    cases = [(lattice, np.full(len(lattice), 2 * h),
              lattice[rng.integers(0, len(lattice), 300)] + 0.5 * h,
              np.full(300, 0.5 * h * (np.sqrt(dim) if spherical else 1.0))),
             (graded, 0.05 + 0.2 * (graded[:, 0] - shift),
              rng.uniform(-0.1, 1.1, (300, dim)) + shift, rng.uniform(0, 0.02, 300))]
    p = 2 if spherical else np.inf
    for xp, ap, y, reach in cases:
        for shrink in (1.0, 1.0 - N.EDGE_TOL):
            got = N.ball_counts(y, reach, xp, ap, spherical, shrink)
            ref = np.zeros(len(y))
            for grp, _, tree, _ in N.group_trees(xp, ap):
                ref += tree.query_ball_point(y, shrink * float(ap[grp].max() + reach.max()),
                                             p=p, return_length=True)
            assert ref.sum() > len(y) and np.array_equal(got, ref)


def test_memory_limit_is_set_on_the_package(monkeypatch):
    """``skfem_meshfree.neighbours.MEMORY_LIMIT`` (the package attribute) is
    what :func:`memory_limit` and the cell search read, at each call."""
    import skfem_meshfree.neighbours as N
    from skfem_meshfree import SupportTooLargeError
    from skfem_meshfree.neighbours import memory

    assert not hasattr(memory, "MEMORY_LIMIT")  # one knob, on the package
    monkeypatch.setattr(N, "MEMORY_LIMIT", 12345)
    assert N.memory_limit() == memory.memory_limit() == 12345.0
    m = make_mesh("quad", 6, 0.0, 1)
    x = m.p[:, m.t].mean(axis=1).T
    cells = np.arange(m.nelements)
    with pytest.raises(SupportTooLargeError, match="neighbours.MEMORY_LIMIT"):
        find_neighbours_in_cells(x, cells, m, m.p.T.copy(), np.full(m.nvertices, 0.5))
    monkeypatch.setattr(N, "MEMORY_LIMIT", None)
    assert N.memory_limit() > 1e6
    find_neighbours_in_cells(x, cells, m, m.p.T.copy(), np.full(m.nvertices, 0.5))
