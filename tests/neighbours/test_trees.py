"""Support groups and the caches of trees and grids (neighbours/trees.py)."""
import gc

import numpy as np

from skfem_meshfree.neighbours import trees as T


def test_support_groups_split_at_the_ratio():
    ap = np.array([1.0, 1.4, 1.6, 3.0, 1.2, 4.4])
    groups = T.support_groups(ap)
    assert [g.tolist() for g in groups] == [[0, 4, 1], [2], [3, 5]]
    assert all(ap[g].max() <= 1.5 * ap[g].min() for g in groups)
    per_axis = np.c_[ap, ap[::-1]]
    for g in T.support_groups(per_axis):
        assert (per_axis[g].max(axis=0) <= 1.5 * per_axis[g].min(axis=0)).all()
    assert sorted(np.concatenate(T.support_groups(per_axis)).tolist()) == list(range(6))


def test_particle_cache_by_identity_and_bounded():
    """Built once per pair of arrays (by identity, weakly), the last ``kept``
    kept; dead arrays and ``drop`` remove their entries."""
    cache = T.ParticleCache(kept=2)
    calls = []

    def build(xp, ap):
        calls.append(1)
        return len(calls)

    xs = [np.zeros((3, 2)) for _ in range(3)]
    ap = np.ones(3)
    assert cache.get(xs[0], ap, build) == 1 and cache.get(xs[0], ap, build) == 1
    assert cache.get(xs[0].copy(), ap, build) == 2  # equal, not the same array
    cache.get(xs[1], ap, build)
    cache.get(xs[2], ap, build)
    assert len(cache) == 2 and cache.get(xs[0], ap, build) == 5  # evicted, rebuilt
    cache.drop(xs[0])
    assert len(cache) == 1
    del xs[2]
    gc.collect()
    cache.get(xs[1], ap, build)
    assert len(cache) == 1  # the dead entry went
    cache.drop()
    assert len(cache) == 0


def test_group_trees_are_cached_until_released():
    rng = np.random.default_rng(0)
    xp = rng.uniform(0, 1, (200, 2))
    ap = np.where(xp[:, 0] < 0.5, 0.05, 0.2)
    groups = T.group_trees(xp, ap)
    assert T.group_trees(xp, ap) is groups and len(groups) == 2
    for grp, R, tree, box in groups:
        assert R is None and box is None and tree.n == len(grp)
    T.release_trees(xp)
    assert T.group_trees(xp, ap) is not groups
    d = T.group_trees(xp, np.c_[ap, 2 * ap])
    for grp, R, tree, (lo, hi) in d:
        assert np.allclose(tree.data * R, xp[grp])
        assert (lo <= xp[grp] - ap[grp, None]).all() and (hi >= xp[grp]).all()
    T.release_trees()
    assert len(T.TREES) == 0 and len(T.GRIDS) == 0
