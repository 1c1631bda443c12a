"""A meshfree zone: its elements, particles, FE nodes, spacings and supports.

Eq. (1)-(4): with ``boundary="interface"`` the FE nodes of a zone are those it
shares with elements outside it (the FE zone or another meshfree zone).
Eq. (17), ``boundary="fe"`` (the default): the FE nodes are all nodes on the
zone's boundary, interface and domain boundary alike.  Every other node of the
zone is a particle.

:class:`Zone` gathers what the later stages read (integration schemes, shape
functions, the nodal transform): the elements ``tind``, ``particles``,
``fe_nodes``, the spacings ``h`` and supports ``a = c h``, and point location
in the zone's elements.

Orientation: point arrays are point-major, ``(npoints, dim)`` (``xp``,
``xf``, the points and local coordinates of :meth:`Zone.locate`,
:meth:`Zone.node_cells`, :meth:`Zone.local_coordinates`); scikit-fem's
``(dim, npoints)`` stays at the API of the bases and in
:func:`~skfem_meshfree.checks.inverse_map`.
"""
import numba
import numpy as np

from .checks import diameters, inverse_map
from .errors import InterfaceOrderWarning, Order2BoundaryWarning, SupportOverlapWarning
from .neighbours import nodal_extent, nodal_spacing, scatter_max, scatter_min

BOUNDARY_MODES = ("fe", "interface")
#: Support rules of a zone (:func:`nodal_lengths`, :class:`Zone`).
SUPPORT_SHAPES = ("isotropic", "directional")

#: Default normalized support c by order.  n = 2 takes 3.2, not 3: with the box
#: window on a uniform grid c = 3 puts particles exactly on their support's
#: edge at the boundary, where the moment matrix is then singular and the
#: gradients are off by h (values stay right).
DEFAULT_SUPPORT = {0: 1.0, 1: 2.0, 2: 3.2}


@numba.njit(cache=True, nogil=True)
def _unique_edges(lo, hi, nnodes):
    """:func:`unique_edges` in one counting sort by ``lo`` and a small sort of
    each node's ``hi`` values."""
    m = len(lo)
    start = np.zeros(nnodes + 1, dtype=np.int64)
    for i in range(m):
        start[lo[i] + 1] += 1
    for r in range(nnodes):
        start[r + 1] += start[r]
    order = np.empty(m, dtype=np.int64)
    fill = start[:-1].copy()
    for i in range(m):
        order[fill[lo[i]]] = i
        fill[lo[i]] += 1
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
    nedges)`` nodes and the inverse, in linear time (for the 4e6 edge sides of
    a 1e6-node quadrilateral mesh 0.25 s here against 0.83 s for
    ``np.unique``).  Node numbers outside ``[0, nnodes)`` raise ValueError.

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

    scikit-fem builds ``mesh.facets``/``mesh.t2f`` (and ``mesh.edges`` in
    3D) for every element of the mesh, which at 1e6 nodes costs about as much
    as a 10% meshfree zone's own set-up; a zone needs those of its elements
    only.  The entities here are those of ``tind``, numbered in the mesh's own
    order (lexicographic in their sorted nodes, as scikit-fem numbers them), so
    that ranks among any subset of them are the mesh's ranks and every result
    built on them (zone boundary nodes, LBI's side keys, nodal spacings) is
    the same as with the mesh's entities, to the last bit.  Each entity lists
    its nodes ascending (scikit-fem lists a hexahedron's facets in their cycle
    order instead; only their node sets are read here).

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
        """Edges ``(2, nedges)`` of the elements, as
        :func:`~skfem_meshfree.neighbours.mesh_edges` gives the mesh's."""
        if self._edges is None:
            dim = self.mesh.dim()
            if dim == 1:
                self._edges = self.mesh.t[:2, self.tind]
            elif dim == 2:
                self._edges = self.facets
            else:
                self._edges = self._build(self.mesh.elem.refdom.edges)[0]
        return self._edges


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


def classify_nodes(mesh, tind, boundary="fe", topology=None, interface=None):
    """Split the nodes of a meshfree zone into particles and FE nodes.

    Parameters
    ----------
    mesh : skfem.Mesh
    tind : ndarray
        Elements of the zone.
    boundary : {"fe", "interface"}
        ``"fe"``: eq. (17), every zone-boundary node keeps its FE function;
        ``"interface"``: eq. (1)-(4), only nodes shared with other zones do.
    topology, interface : optional
        The zone's :class:`ZoneTopology` and :func:`interface_nodes`, if
        already known.

    Returns
    -------
    particles, fe_nodes : ndarray
        Node indices, ascending.
    """
    if boundary not in BOUNDARY_MODES:
        raise ValueError(f"boundary={boundary!r}; use 'fe' (eq. 17, FE functions "
                         "on the whole zone boundary) or 'interface' (eq. 1-4).")
    nodes = zone_nodes(mesh, tind)
    if interface is None:
        interface = interface_nodes(mesh, tind)
    if boundary == "fe":
        fe = zone_boundary_nodes(mesh, tind, topology, interface)
    else:
        fe = interface
    keep = np.zeros(mesh.nvertices, dtype=bool)  # setdiff1d without sorting
    keep[nodes] = True
    keep[fe] = False
    return np.flatnonzero(keep), fe


def normalized_support(order, support):
    """The normalized support c for ``order`` (default :data:`DEFAULT_SUPPORT`),
    checked to be a positive number."""
    if isinstance(order, bool) or order not in (0, 1, 2):
        raise ValueError(f"order={order!r}; the reproducing order must be "
                         "0, 1 or 2.")
    if support is None:
        support = DEFAULT_SUPPORT[int(order)]
    try:
        support = float(support)
    except (TypeError, ValueError):
        raise ValueError(f"support={support!r} must be a positive number (typical: "
                         "1.5-2.5 for order 1, 2.5-3.5 for order 2).") from None
    if not np.isfinite(support) or support <= 0:
        raise ValueError(f"support={support!r} must be a positive number "
                         f"(typical: 1.5-2.5 for order 1, 2.5-3.5 for order 2).")
    return support


def _margin(local, simplex):
    """Smallest reference-coordinate distance of points ``local`` (npts, dim)
    to the element's boundary (negative outside, NaN if unmapped)."""
    if simplex:  # barycentric
        return np.minimum(local.min(axis=1), 1.0 - local.sum(axis=1))
    return np.minimum(local.min(axis=1), (1.0 - local).min(axis=1))  # [0, 1]^d


def check_support_shape(support_shape):
    """``support_shape`` checked against :data:`SUPPORT_SHAPES`."""
    if not isinstance(support_shape, str) or support_shape not in SUPPORT_SHAPES:
        raise ValueError(
            f"support_shape={support_shape!r}; use 'isotropic' (a_I = c h_I, h_I the "
            "longest mesh edge at node I, the same radius along every axis; the default) "
            "or 'directional' (a_Id = c h_Id, h_Id the node's extent along axis d, for "
            "stretched cells).")
    return support_shape


def nodal_lengths(mesh, nodes, support_shape="isotropic", edges=None):
    """The lengths that the normalized support multiplies at ``nodes``:
    :func:`~skfem_meshfree.neighbours.nodal_spacing` ``(n,)`` for
    ``"isotropic"``, :func:`~skfem_meshfree.neighbours.nodal_extent`
    ``(n, dim)`` for ``"directional"`` (over ``edges``, default the mesh's)."""
    if check_support_shape(support_shape) == "isotropic":
        return nodal_spacing(mesh, nodes, edges=edges)
    return nodal_extent(mesh, nodes, edges=edges)


#: Largest median supports, in node rows (:func:`support_rows`), before
#: :class:`SupportOverlapWarning`, by dimension and order: ``(along the
#: longest direction, along the shortest)``.  Measured on grids of ``hx`` by
#: ``hy`` cells (pure meshfree Poisson, LBI, ``boundary="fe"``; condition
#: numbers of the condensed stiffness on 31 x 31 nodes, AMG-CG to 1e-8 on
#: 101 x 101, benchmarks/bench_aniso.py), rows (long, short) -> condition number:
#:
#: - 2D, n = 1: (2, 2) 1.0e2, (2.5, 2.5) 5.6e3, (2.8, 2.8) 2.1e5, (3, 3) 3.7e6
#:   (the first eigenvalues below 1e-6 of the largest; AMG 461 iterations
#:   against 11 at (2, 2)), (3.2, 3.2) 9.6e7; (2, 3) 1.5e4, (2, 3.5) 1.2e6,
#:   (2, 4) 2.9e8 (AMG fails); triangles split from the grid, isotropic c = 2:
#:   (2, 2.83) 3.5e5, AMG 242.
#: - 2D, n = 0: (2.5, 2.5) 3.1e3, (3, 3) 2.0e6, (1.5, 3) 1.7e3, (1.5, 3.75) 4.3e6.
#: - 2D, n = 2: (3.2, 3.2) 2.2e5, (3.6, 3.6) 2.8e8; (3.2, 3.5) 3.2e6, (3.2, 4) 4.2e8.
#: - 3D hexahedra 11^3, n = 1: (2.5, 2.5) 7.3e4, (3, 3) 2.4e7, (2, 3) 6.0e5, (2, 4) 3.1e9.
#: - 1D, 101 nodes: n = 1: 3 1.6e3, 3.5 2.5e5, 3.7 7.4e6; n = 2: 3.8 2.7e4, 4 6.9e6.
OVERLAP_ROWS = {1: {0: (3.5, 3.5), 1: (3.5, 3.5), 2: (3.9, 3.9)},
                2: {0: (2.9, 3.4), 1: (2.9, 3.4), 2: (3.4, 3.8)},
                3: {0: (2.9, 3.4), 1: (2.9, 3.4), 2: (3.4, 3.8)}}


#: Particles whose supports :meth:`Zone.overlap` measures, at most: the medians
#: of an evenly spaced sample (on a 1e6-node grid the full count took 0.5 s).
OVERLAP_SAMPLE = 20000


def support_rows(mesh, nodes, a, edges=None):
    r"""How many node rows the support of each node spans along its shortest and
    its longest direction.

    For the nodes ``nodes`` with radii ``a`` (``(n,)`` or ``(n, dim)``) the
    smaller of two estimates, both exact on axis-aligned grids (``c`` on
    uniform grids; ``c A`` across and ``c`` along cells of aspect ratio A with
    isotropic supports; ``c`` with directional ones):

    - per axis, :math:`a_{I,d} / h_{I,d}` with :math:`h_{I,d}` the node's extent
      along axis d (:func:`~skfem_meshfree.neighbours.nodal_extent`); it
      overestimates on grids rotated against the axes (by up to
      :math:`\sqrt 2`, at 45 degrees);
    - per edge, :math:`\|(u_d a_{I,d})_d\| / |e|` for the mesh edges :math:`e`
      at the node, :math:`u = e / |e|`: the window's reach along the edge (a box
      window's second moment along a unit direction u grows as
      :math:`\sum_d u_d^2 a_d^2`, whatever the rotation) in edge lengths; it
      overestimates where a node has one short edge (jittered, graded meshes).

    ``edges`` (2, n): the edges to use, default the mesh's
    (:func:`~skfem_meshfree.neighbours.mesh_edges`); any set holding every
    edge at ``nodes`` gives the same result (a zone's particles: the edges of
    its elements, :attr:`ZoneTopology.edges`).

    Returns
    -------
    short, long : ndarray, (n,)
        The largest (over axes, over edges) and the smallest.
    """
    from .neighbours import mesh_edges
    nodes = np.asarray(nodes, dtype=np.int64)
    a = np.asarray(a, dtype=np.float64)
    dim = mesh.dim()
    ad = np.broadcast_to(a[:, None] if a.ndim == 1 else a, (len(nodes), dim))
    e = mesh_edges(mesh) if edges is None else edges
    ext = nodal_extent(mesh, nodes, edges=e)
    ratio = np.divide(ad, ext, out=np.full(ad.shape, np.inf), where=ext > 0)
    v = (mesh.p[:, e[1]] - mesh.p[:, e[0]]).T  # (nedges, dim)
    length = np.linalg.norm(v, axis=1)
    full = np.zeros((mesh.nvertices, dim))
    full[nodes] = ad
    hi = np.zeros(mesh.nvertices)
    lo = np.full(mesh.nvertices, np.inf)
    for end in (e[0], e[1]):
        reach = np.linalg.norm(v / length[:, None] * full[end], axis=1) / length
        scatter_max(hi, np.ascontiguousarray(end), reach)
        scatter_min(lo, np.ascontiguousarray(end), reach)
    return (np.minimum(ratio.max(axis=1), hi[nodes]),
            np.minimum(ratio.min(axis=1), lo[nodes]))


class Zone:
    """The elements and nodes of a meshfree zone (eq. 1-4, 17) and their supports.

    Parameters
    ----------
    mesh : skfem.Mesh
    elem : skfem.Element
        The mesh's scalar linear element (for local coordinates).
    tind : ndarray
        The zone's elements (checked by :func:`~skfem_meshfree.checks.zone_elements`).
    boundary : {"fe", "interface"}
        Which zone nodes keep FE functions (:func:`classify_nodes`).
    support : float
        Normalized support c: :math:`a_I = c\\,h_I`.
    mapping : skfem Mapping
        The mesh's mapping (what ``CellBasis.mapping`` is).
    topology : ZoneTopology, optional
        The facets and edges of ``tind`` (built here if not given).
    support_shape : {"isotropic", "directional"}
        ``"isotropic"`` (the default): one radius per particle,
        :math:`a_I = c\\,h_I` with :math:`h_I` the longest mesh edge at node I
        (:func:`~skfem_meshfree.neighbours.nodal_spacing`).  ``"directional"``:
        one radius per particle and axis, :math:`a_{I,d} = c\\,h_{I,d}` with
        :math:`h_{I,d}` the largest extent along axis d of the mesh edges at I
        (:func:`~skfem_meshfree.neighbours.nodal_extent`), so that a support
        spans about ``c`` node rows in each direction on stretched cells; box
        windows become products of 1D splines of :math:`|x_d - x_{Id}| / a_{I,d}`,
        spherical ones splines of the scaled distance (an axis-aligned
        ellipse).  The two rules agree on uniform square grids; on triangles
        split from a grid the directional radii are the grid steps, not the
        diagonal, so a given ``c`` means a smaller support than the isotropic
        rule's; on cells rotated against the axes they are the edges'
        projections (the windows stay axis-aligned).

    Attributes
    ----------
    particles, fe_nodes : ndarray
        Node indices, ascending.
    is_fe : ndarray of bool, (nvertices,)
    h, a : ndarray, (nparticles,) or (nparticles, dim)
        Nodal spacing and support radius of every particle (per axis with
        ``support_shape="directional"``); every consumer passes
        ``support * h`` on to the neighbour search and the kernels, which take
        both shapes.
    support_shape : str
    xp : ndarray, (nparticles, dim)
        Particle coordinates.
    xf : ndarray, (nvertices, dim)
        All node coordinates (what FE functions are attached to).
    interface : ndarray
        Zone nodes shared with elements outside the zone.
    """

    def __init__(self, mesh, elem, tind, boundary, support, mapping,
                 support_shape="isotropic", topology=None):
        self.mesh, self.elem, self.mapping = mesh, elem, mapping
        self.tind = np.asarray(tind, dtype=np.int64)
        self.boundary = boundary
        self.support = float(support)
        self.support_shape = check_support_shape(support_shape)
        self.dim = mesh.dim()
        # the zone's own facets and edges: nothing is built over the whole mesh
        self.topology = (ZoneTopology(mesh, self.tind) if topology is None
                         else topology)
        self.interface = interface_nodes(mesh, self.tind)
        self.particles, self.fe_nodes = classify_nodes(
            mesh, self.tind, boundary, self.topology, self.interface)
        self.is_fe = np.zeros(mesh.nvertices, dtype=bool)
        self.is_fe[self.fe_nodes] = True
        # every edge at a particle is an edge of a zone element
        self.h = nodal_lengths(mesh, self.particles, self.support_shape,
                               edges=self.topology.edges)
        self.a = self.support * self.h
        self.xp = np.ascontiguousarray(mesh.p[:, self.particles].T)
        self.xf = np.ascontiguousarray(mesh.p.T)
        self.simplex = mesh.refdom.nnodes == self.dim + 1
        self._diam = None
        self._centroid_tree = None

    def cell_diameter(self, cells):
        """Largest vertex distance of each cell (the monomial scale's base);
        computed once for the zone's cells, then looked up (other cells of the
        mesh are computed when asked for)."""
        if self._diam is None:
            self._diam = diameters(self.mesh, self.tind)
        cells = np.asarray(cells, dtype=np.int64)
        pos = self.topology.positions_or_missing(cells)
        out = self._diam[np.maximum(pos, 0)]
        missing = pos < 0
        if missing.any():
            out[missing] = diameters(self.mesh, cells[missing])
        return out

    def node_cells(self, nodes):
        """A zone element containing each node, and the node's local coordinates
        (npts, dim): exactly its reference vertex, no inverse mapping."""
        t = self.mesh.t[:, self.tind]
        cell_of = np.full(self.mesh.nvertices, -1, dtype=np.int64)
        vertex_of = np.full(self.mesh.nvertices, -1, dtype=np.int64)
        for k in range(t.shape[0]):
            cell_of[t[k]] = self.tind
            vertex_of[t[k]] = k
        cells = cell_of[nodes]
        local = self.mesh.init_refdom().p[:, vertex_of[nodes]].T.astype(np.float64)
        return cells, np.ascontiguousarray(local)

    def local_coordinates(self, x, cells):
        """Reference coordinates (npts, dim) of points ``x`` (npts, dim) in
        ``cells``: :func:`~skfem_meshfree.checks.inverse_map`, relative to each
        cell (translation and scale invariant)."""
        X = inverse_map(self.mesh, self.elem, np.asarray(x).T, cells).T
        bad = np.nonzero(np.isnan(X).any(axis=1))[0]
        if len(bad):
            g = bad[0]
            raise ValueError(
                f"{len(bad)} point(s) could not be mapped to their element, e.g. x = "
                f"{np.array2string(np.asarray(x)[g], precision=6)} in element "
                f"{int(cells[g])}: the point lies far outside it or the element is "
                "strongly distorted.")
        return np.ascontiguousarray(X)

    def in_cells(self, x, cells, who, tol=1e-9):
        """Local coordinates (npts, dim) of points ``x`` (npts, dim) in their
        given zone ``cells``; refuses cells outside the zone and points that
        do not lie in their cell."""
        cells = np.asarray(cells, dtype=np.int64).ravel()
        if cells.shape != (len(x),):
            raise ValueError(f"{who}: cells must name one element per point "
                             f"({len(x)}), got {cells.shape[0]}.")
        if not np.all(np.isin(cells, self.tind)):
            raise ValueError(f"{who}: every cell must be an element of the "
                             "meshfree zone.")
        local = inverse_map(self.mesh, self.elem, x.T, cells).T
        out = np.nonzero(~(_margin(local, self.simplex) >= -tol))[0]
        if len(out):
            g = out[0]
            raise ValueError(
                f"{who}: point {g} (x = {np.array2string(x[g], precision=6)}) "
                f"does not lie in its given element {cells[g]} ({len(out)} such "
                "point(s)); leave cells=None to search for the elements.")
        return cells, np.ascontiguousarray(local)

    def locate(self, x, tol=1e-9):
        """Element of the zone containing each point ``x`` (npts, dim), and the
        local coordinates (npts, dim).

        Candidates are the zone cells with the nearest centroids; a point on
        a shared edge goes to any cell that holds it, a point within ``tol``
        (in reference coordinates) outside the zone to the nearest cell.
        Raises ``ValueError`` for points outside the zone.
        """
        npts = len(x)
        if len(self.tind) == 0:
            raise ValueError("locate: the meshfree zone is empty, no point lies in it.")
        if self._centroid_tree is None:
            from scipy.spatial import cKDTree
            c = self.mesh.p[:, self.mesh.t[:, self.tind]].mean(axis=1)
            self._centroid_tree = cKDTree(c.T)
        k = min(12, len(self.tind))
        _, cand = self._centroid_tree.query(x, k=k)
        cand = self.tind[np.asarray(cand).reshape(npts, k)]
        cells, local, margin = self._best_cell(x, cand)
        bad = np.nonzero(margin < -tol)[0]
        for g in bad:  # search the whole zone for the rest
            cg, lg, mg = self._best_cell(x[[g]], self.tind[None, :])
            cells[g], local[g], margin[g] = cg[0], lg[0], mg[0]
        bad = np.nonzero(margin < -tol)[0]
        if len(bad):
            raise ValueError(
                f"{len(bad)} point(s) lie outside the meshfree zone, e.g. x = "
                f"{np.array2string(x[bad[0]], precision=6)}; probes and "
                "evaluation of a MeshfreeBasis work only inside its elements "
                "(use the FE basis elsewhere).")
        return cells, local

    def _best_cell(self, x, cand):
        """Among candidate cells (npts, k), the one holding each point best.

        Returns the cell, the local coordinates (npts, dim) and the margin
        (the smallest reference coordinate distance to the element's boundary,
        negative outside).
        """
        npts, k = cand.shape
        dim = self.dim
        pv = self.mesh.p[:, self.mesh.t[:, cand.ravel()]]  # (dim, nv, npts*k)
        lo, hi = pv.min(axis=1), pv.max(axis=1)
        pad = 1e-8 * (hi - lo).max(axis=0)
        xr = np.repeat(x.T, k, axis=1)
        inbox = np.all((xr >= lo - pad) & (xr <= hi + pad), axis=0)
        X = np.full((dim, npts * k), np.nan)
        idx = np.nonzero(inbox)[0]
        if len(idx):  # NaN where Newton does not converge (not in that cell)
            X[:, idx] = inverse_map(self.mesh, self.elem, xr[:, idx], cand.ravel()[idx])
        margin = _margin(X.T, self.simplex)
        margin = np.where(np.isnan(margin), -np.inf, margin).reshape(npts, k)
        best = np.argmax(margin, axis=1)
        rows = np.arange(npts)
        Xb = X.reshape(dim, npts, k)[:, rows, best].T
        return cand[rows, best], np.ascontiguousarray(Xb), margin[rows, best]

    def overlap(self):
        """Medians over the particles of :func:`support_rows`: how many node
        rows a support spans along the node's shortest and longest direction,
        ``(short, long)`` (zeros without particles).  Above
        :data:`OVERLAP_SAMPLE` particles the medians are those of that many,
        evenly spaced in the particle list (each one's rows exact: the edges
        at it are all kept)."""
        n = len(self.particles)
        if n == 0:
            return 0.0, 0.0
        sel = np.arange(n)
        e = self.topology.edges
        if n > OVERLAP_SAMPLE:
            sel = np.unique(np.linspace(0, n - 1, OVERLAP_SAMPLE).astype(np.int64))
            mark = np.zeros(self.mesh.nvertices, dtype=bool)
            mark[self.particles[sel]] = True
            e = e[:, mark[e[0]] | mark[e[1]]]
        short, long = support_rows(self.mesh, self.particles[sel], self.a[sel], edges=e)
        return float(np.median(short)), float(np.median(long))

    def overlap_warning(self, order):
        """``(message, SupportOverlapWarning)`` if the supports are likely to
        make the stiffness nearly singular for ``order``, else None.

        The cheap estimate: :meth:`overlap` against the measured limits of
        :data:`OVERLAP_ROWS`, along the shortest direction (stretched cells
        with isotropic supports) and along the longest (too large a support
        anyway).  The message names the supports that would fit:
        ``support_shape="directional"`` (about ``c`` rows each way) where that
        suffices, and a smaller ``support``.
        """
        order = int(order)
        long_max, short_max = OVERLAP_ROWS[min(max(self.dim, 1), 3)][order]
        short, long = self.overlap()
        if short <= short_max and long <= long_max:
            return None
        c = self.support
        fits = []
        if self.support_shape == "isotropic" and c <= long_max and short > short_max:
            fits.append(f"support_shape='directional' (a_Id = c h_Id, h_Id the node's "
                        f"extent along axis d: about {c:g} rows each way with "
                        f"support={c:g})")
        scale = min(short_max / short, long_max / max(long, 1e-300))
        c_fit = np.floor(10.0 * c * scale + 1e-6) / 10.0
        minimum = 0.5 * DEFAULT_SUPPORT[order] + 0.5  # n = 1: 1.5, n = 2: 2.1
        if c_fit >= minimum:
            fits.append(f"support <= {c_fit:g} with support_shape={self.support_shape!r}")
        elif fits:
            fits[-1] += (f"; an isotropic support small enough here (<= {c_fit:g}) "
                         f"would leave too few particles for order {order}")
        else:
            fits.append(f"support_shape='directional' with support <= {long_max:g}")
        return (
            f"The supports span {short:.3g} node rows along the nodes' shortest direction "
            f"and {long:.3g} along their longest (medians over the particles; "
            f"support={c:g}, support_shape={self.support_shape!r}), above {short_max:g} "
            f"or {long_max:g} for order {order} in {self.dim}D: the shape functions are "
            f"nearly linearly dependent, so the stiffness is likely nearly singular "
            f"(direct solvers pivot and fill in, AMG stalls). Use "
            + " or ".join(fits) + ".", SupportOverlapWarning)

    def order_warnings(self, order):
        """``(message, category)`` of the warnings that ``order`` calls for on
        this zone (the basis issues them at its caller), the support overlap
        (:meth:`overlap_warning`) included."""
        out = []
        overlap = self.overlap_warning(order)
        if overlap is not None:
            out.append(overlap)
        if order > 1 and len(self.interface) > 0:
            out.append((
                f"order={order} exceeds the FE order 1: particle functions no "
                "longer vanish on interface edges, so the field is discontinuous "
                "across the FE/meshfree interface (paper, 'Comment').",
                InterfaceOrderWarning))
        if order > 1 and self.dim > 1:
            out.append((
                f"order={order}: particle functions do not vanish on the zone's "
                "boundary, so values imposed on boundary nodes (condense, "
                "condense_nodal) are not a consistent essential condition and a plain "
                "skfem.FacetBasis misses part of a traction; use MeshfreeFacetBasis "
                "and skfem_meshfree.nitsche (README, 'Essential boundary conditions').",
                Order2BoundaryWarning))
        return out
