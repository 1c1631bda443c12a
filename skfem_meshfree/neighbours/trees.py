"""Particles in groups of similar support, their search trees, and the caches
that keep them (and the bucket grids of :mod:`.grid`) per particle set."""
import threading
import weakref

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["ParticleCache", "TREES", "GRIDS", "support_groups", "group_trees",
           "release_trees", "scaled_query_radius"]


def support_groups(ap, ratio=1.5):
    """Particles in groups whose support radii differ by at most ``ratio``
    (per direction for radii of shape ``(npart, dim)``): a list of index
    arrays, each ascending in radius (stable)."""
    if ap.ndim == 2:  # split by the first radius, each part by the next, ...
        groups = [np.arange(len(ap))]
        for d in range(ap.shape[1]):
            groups = [g[sub] for g in groups for sub in support_groups(ap[g, d], ratio)]
        return groups
    order = np.argsort(ap, kind="stable")
    sorted_ap = ap[order]
    groups, start = [], 0
    while start < len(order):  # a group: up to ratio times its smallest radius
        end = int(np.searchsorted(sorted_ap, ratio * sorted_ap[start], side="right"))
        groups.append(order[start:end])
        start = end
    return groups


class ParticleCache:
    """What was built for the last ``kept`` particle sets, by identity of the
    coordinate and radius arrays (weakly referenced: they must not be changed
    in place afterwards), behind one lock."""

    def __init__(self, kept=4):
        self.kept = kept
        self._store = []
        self._lock = threading.Lock()

    def get(self, xp, ap, build):
        """``build(xp, ap)``, built once for these arrays and kept."""
        with self._lock:
            store = self._store
            store[:] = [e for e in store if e[0]() is not None and e[1]() is not None]
            for entry in store:
                if entry[0]() is xp and entry[1]() is ap:
                    return entry[2]
            built = build(xp, ap)
            try:
                store.append((weakref.ref(xp), weakref.ref(ap), built))
            except TypeError:  # not weakly referable (not an ndarray): not cached
                return built
            del store[:-self.kept]
            return built

    def drop(self, xp=None):
        """Forget what was built for particles ``xp`` (everything if None)."""
        with self._lock:
            self._store[:] = [e for e in self._store
                              if xp is not None and e[0]() is not xp]

    def __len__(self):
        return len(self._store)


#: The groups and trees of the last few particle sets searched
#: (:func:`group_trees`); the same for the bucket grids (:func:`.grid.group_grids`).
TREES = ParticleCache()
GRIDS = ParticleCache()


def _build_trees(xp, ap):
    groups = []
    for grp in support_groups(ap):
        xg, ag = xp[grp], ap[grp]
        R = ag.max(axis=0) if ap.ndim == 2 else None
        tree = cKDTree(xg / R) if R is not None else cKDTree(xg)
        box = ((xg - ag).min(axis=0), (xg + ag).max(axis=0)) if R is not None else None
        groups.append((grp, R, tree, box))
    return groups


def group_trees(xp, ap):
    """Groups of similar support (:func:`support_groups`) as tuples ``(grp, R,
    tree, box)``: the particle indices, the largest radii ``R`` (per
    coordinate for ``(npart, dim)`` radii, else None), the tree of the
    group's particles (in coordinates divided by ``R`` where per coordinate)
    and their bounding box grown by the radii (None for isotropic radii).

    Built once for given arrays ``xp`` and ``ap`` and kept in :data:`TREES`
    (a basis built in blocks of cells searches the same particles once per
    block; :func:`release_trees` drops them).
    """
    return TREES.get(xp, ap, _build_trees)


def release_trees(xp=None):
    """Drop the cached search trees and grids of particles ``xp`` (all if None)."""
    for cache in (TREES, GRIDS):
        cache.drop(xp)


def scaled_query_radius(rs, spherical):
    """Query radius, in coordinates divided by a group's largest radii, that
    holds every pair a row with scaled reach ``rs`` (nrows, dim) may keep."""
    if rs.size == 0:
        return 1.0
    r = np.sqrt((rs * rs).sum(axis=1)).max() if spherical else rs.max()
    return (1.0 + float(r)) * (1.0 + 1e-9)  # + round-off of the scaled coordinates
