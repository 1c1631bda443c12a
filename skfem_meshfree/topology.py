"""A zone's facets, edges and node sets, built from its elements alone.

:class:`ZoneTopology` numbers the facets and edges of a set of elements in the
mesh's own order, so results built on them equal those built on the whole
mesh's entities; :func:`zone_nodes`, :func:`interface_nodes` and
:func:`zone_boundary_nodes` are the node sets of eq. (1)-(4) and (17).
"""
import numba
import numpy as np

from ._csr import counting_sort

__all__ = ["ZoneTopology", "unique_edges", "mesh_edges", "zone_nodes", "interface_nodes",
           "zone_boundary_nodes", "zone_f2t"]


def mesh_edges(mesh):
    """Edges of a scikit-fem mesh as a ``(2, nedges)`` node array."""
    dim = mesh.dim()
    if dim == 1:
        return mesh.t[:2]
    if dim == 2:
        return mesh.facets
    return mesh.edges


@numba.njit(cache=True, nogil=True)
def _unique_edges(lo, hi, nnodes):
    """:func:`unique_edges` in one counting sort by ``lo`` and a small sort of
    each node's ``hi`` values."""
    m = len(lo)
    start, order = counting_sort(lo, np.arange(m), nnodes)
    ent = np.empty((2, m), dtype=np.int64)
    inv = np.empty(m, dtype=np.int64)
    k = -1
    for r in range(nnodes):
        a, b = start[r], start[r + 1]
        if b - a > 32:  # a node of many edges: a sort, not insertion
            seg = order[a:b]
            order[a:b] = seg[np.argsort(hi[seg], kind="mergesort")]
        else:
            for i in range(a + 1, b):
                v = order[i]
                key = hi[v]
                j = i - 1
                while j >= a and hi[order[j]] > key:
                    order[j + 1] = order[j]
                    j -= 1
                order[j + 1] = v
        prev = -1
        for i in range(a, b):
            v = order[i]
            if hi[v] != prev:
                prev = hi[v]
                k += 1
                ent[0, k] = r
                ent[1, k] = prev
            inv[v] = k
    return ent[:, :k + 1].copy(), inv


def unique_edges(lo, hi, nnodes):
    """The distinct edges of the pairs ``lo[i] <= hi[i]`` (node numbers below
    ``nnodes``), in lexicographic order, and each pair's edge: what
    ``np.unique(lo * nnodes + hi, return_inverse=True)`` gives, as ``(2,
    nedges)`` nodes and the inverse, in linear time.  Node numbers outside
    ``[0, nnodes)`` raise ValueError.

    Examples
    --------
    >>> import numpy as np
    >>> e, inv = unique_edges(np.array([1, 0, 0, 1]), np.array([2, 3, 1, 2]), 4)
    >>> e.tolist(), inv.tolist()
    ([[0, 0, 1], [1, 3, 2]], [2, 1, 0, 2])
    """
    lo = np.ascontiguousarray(lo, dtype=np.int64)
    hi = np.ascontiguousarray(hi, dtype=np.int64)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ValueError(f"unique_edges: lo and hi must be 1D of one length; got shapes "
                         f"{lo.shape} and {hi.shape}.")
    if lo.size and (min(lo.min(), hi.min()) < 0 or max(lo.max(), hi.max()) >= nnodes):
        raise ValueError(f"unique_edges: node numbers must lie in [0, {int(nnodes)}); got "
                         f"{int(min(lo.min(), hi.min()))} to {int(max(lo.max(), hi.max()))}.")
    return _unique_edges(lo, hi, int(nnodes))


class ZoneTopology:
    """Facets and edges of a set of elements alone, not of the whole mesh.

    The entities are those of ``tind``, numbered in the mesh's own order
    (lexicographic in their sorted nodes, as scikit-fem numbers them), so that
    ranks among any subset of them are the mesh's ranks and every result built
    on them (zone boundary nodes, LBI's side keys, nodal spacings) is the same
    as with the mesh's entities, to the last bit.  Each entity lists its nodes
    ascending (scikit-fem lists a hexahedron's facets in their cycle order
    instead; only their node sets are read here).  Rationale: scikit-fem's
    ``mesh.facets``/``t2f``/``edges`` cover every element of the mesh.

    Parameters
    ----------
    mesh : skfem.Mesh
    tind : ndarray
        The elements.
    """

    def __init__(self, mesh, tind):
        self.mesh = mesh
        self.tind = np.asarray(tind, dtype=np.int64)
        self._facets = self._t2f = self._edges = self._pos = None

    def _build(self, indices):
        """Sorted entities (nv, n) of the elements and their element map
        (len(indices), nelems), as ``Mesh.build_entities``."""
        t = self.mesh.t[:, self.tind]
        if t.shape[1] == 0:
            return (np.zeros((len(indices[0]), 0), dtype=np.int64),
                    np.zeros((len(indices), 0), dtype=np.int64))
        if len(indices[0]) == 2:  # one integer key per edge: no row sort
            a = np.concatenate([t[i] for i, _ in indices])
            b = np.concatenate([t[j] for _, j in indices])
            ent, inv = unique_edges(np.ascontiguousarray(np.minimum(a, b), dtype=np.int64),
                                    np.ascontiguousarray(np.maximum(a, b), dtype=np.int64),
                                    self.mesh.nvertices)
            return ent, inv.reshape(len(indices), t.shape[1])
        return type(self.mesh).build_entities(t, indices)

    @property
    def facets(self):
        """Facets ``(nfv, nfacets)`` of the elements, nodes ascending."""
        if self._facets is None:
            self.t2f()
        return self._facets

    def t2f(self, cells=None):
        """Facets (numbers into :attr:`facets`) of ``cells`` (mesh element
        indices, all of ``tind`` by default), ``(facets per element, ncells)``."""
        if self._t2f is None:
            self._facets, self._t2f = self._build(self.mesh.elem.refdom.facets)
        if cells is None:
            return self._t2f
        return self._t2f[:, self.positions(cells)]

    def positions_or_missing(self, cells):
        """Positions of mesh elements ``cells`` in ``tind``, -1 for others."""
        if self._pos is None:
            self._pos = np.full(self.mesh.nelements, -1, dtype=np.int64)
            self._pos[self.tind] = np.arange(len(self.tind))
        return self._pos[np.asarray(cells, dtype=np.int64)]

    def positions(self, cells):
        """Positions of mesh elements ``cells`` in ``tind`` (ValueError for a
        cell that is not one of them)."""
        pos = self.positions_or_missing(cells)
        if pos.size and pos.min() < 0:
            raise ValueError("ZoneTopology: a cell is not one of its elements.")
        return pos

    @property
    def edges(self):
        """Edges ``(2, nedges)`` of the elements, as :func:`mesh_edges` gives
        the mesh's."""
        if self._edges is None:
            dim = self.mesh.dim()
            if dim == 1:
                self._edges = self.mesh.t[:2, self.tind]
            elif dim == 2:
                self._edges = self.facets
            else:
                self._edges = self._build(self.mesh.elem.refdom.edges)[0]
        return self._edges


def zone_f2t(topology):
    """Elements on either side of each facet of a :class:`ZoneTopology`'s
    elements, ``(2, nfacets)`` (-1 for one side): scikit-fem's ``mesh.f2t``
    for the zone's elements alone (mesh element indices)."""
    t2f = topology.t2f()
    e = np.ascontiguousarray(t2f.ravel(), dtype=np.int64)
    tix = np.tile(topology.tind, t2f.shape[0]).astype(np.int64)
    f2t = np.full((2, topology.facets.shape[1]), -1, dtype=np.int64)
    _first_last(e, tix, f2t)
    f2t[1, f2t[0] == f2t[1]] = -1
    return f2t


@numba.njit(cache=True, nogil=True)
def _first_last(e, tix, f2t):
    """``f2t[0, f] = tix[i]`` at the first ``i`` with ``e[i] == f``, ``f2t[1, f]``
    at the last (one pass; ``f2t`` starts at -1)."""
    for i in range(len(e)):
        f = e[i]
        if f2t[0, f] < 0:
            f2t[0, f] = tix[i]
        f2t[1, f] = tix[i]


def _node_mask(mesh, cells):
    """Boolean mask over the mesh's nodes: the nodes of ``cells`` (indices or
    a mask over the elements); a mask, not ``np.unique``: O(N) on big meshes."""
    mask = np.zeros(mesh.nvertices, dtype=bool)
    mask[mesh.t[:, cells]] = True
    return mask


def zone_nodes(mesh, tind):
    """Nodes of the elements ``tind``, ascending."""
    return np.flatnonzero(_node_mask(mesh, tind))


def interface_nodes(mesh, tind):
    """Nodes of the zone ``tind`` that also belong to an element outside it."""
    inside = np.zeros(mesh.nelements, dtype=bool)
    inside[tind] = True
    return np.flatnonzero(_node_mask(mesh, tind) & _node_mask(mesh, ~inside))


def zone_boundary_nodes(mesh, tind, topology=None, interface=None):
    """Nodes on the boundary of the zone ``tind`` (its facets seen once).

    ``topology`` (a :class:`ZoneTopology` of ``tind``) and ``interface``
    (:func:`interface_nodes`) are computed here if not given; with the
    zone's own facets nothing is built over the whole mesh."""
    if len(tind) == 0:
        return np.zeros(0, dtype=np.int64)
    top = ZoneTopology(mesh, tind) if topology is None else topology
    facets = top.facets
    counts = np.bincount(top.t2f().ravel(), minlength=facets.shape[1])
    bfacets = np.flatnonzero(counts == 1)
    mask = np.zeros(mesh.nvertices, dtype=bool)
    mask[facets[:, bfacets]] = True
    mask[interface_nodes(mesh, tind) if interface is None else interface] = True
    return np.flatnonzero(mask)
