"""A meshfree zone: its elements, particles, FE nodes, spacings and supports.

Eq. (1)-(4): with ``boundary="interface"`` the FE nodes of a zone are those it
shares with elements outside it (the FE zone or another meshfree zone).
Eq. (17), ``boundary="fe"`` (the default): the FE nodes are all nodes on the
zone's boundary, interface and domain boundary alike.  Between the two, a node
selection (an array of mesh nodes or a callable on coordinates,
:func:`selected_boundary_nodes`) keeps the interface and the zone-boundary
nodes it selects (``"interface+nodes"``): essential boundaries FE-type, a free
or contact surface made of particles.  Every other node of the zone is a
particle.

:class:`Zone` gathers what the later stages read (integration schemes, shape
functions, the nodal transform): the elements ``tind``, ``particles``,
``fe_nodes``, the spacings ``h`` and supports ``a = c h``, and point location
in the zone's elements.  The zone's facets, edges and node sets are
:mod:`skfem_meshfree.topology`'s, its spacings, supports and their overlap
:mod:`skfem_meshfree.supports`'s (both re-exported here).

Orientation: point arrays are point-major, ``(npoints, dim)`` (``xp``,
``xf``, the points and local coordinates of :meth:`Zone.locate`,
:meth:`Zone.node_cells`, :meth:`Zone.local_coordinates`); scikit-fem's
``(dim, npoints)`` stays at the API of the bases and in
:func:`~skfem_meshfree.geometry.inverse_map`.
"""
import numpy as np
from scipy.spatial import cKDTree

from ._csr import scatter_max, scatter_min  # noqa: F401
from .errors import (  # noqa: F401
    InterfaceOrderWarning,
    Order2BoundaryWarning,
    SupportOverlapWarning,
)
from .geometry import diameters, inverse_map, reference_margin
from .supports import (  # noqa: F401
    DEFAULT_SUPPORT,
    OVERLAP_ROWS,
    OVERLAP_SAMPLE,
    SUPPORT_SHAPES,
    check_support_shape,
    nodal_extent,
    nodal_lengths,
    nodal_spacing,
    normalized_support,
    overlap_warning,
    support_overlap,
    support_rows,
)
from .topology import (  # noqa: F401
    ZoneTopology,
    interface_nodes,
    unique_edges,
    zone_boundary_nodes,
    zone_nodes,
)

BOUNDARY_MODES = ("fe", "interface")

#: :attr:`Zone.boundary` of a zone whose FE nodes are its interface and a node
#: selection (:func:`selected_boundary_nodes`).
SELECTED_MODE = "interface+nodes"


def _bad_boundary(boundary):
    return ValueError(
        f"boundary={boundary!r}; use 'fe' (eq. 17, FE functions on the whole zone "
        "boundary), 'interface' (eq. 1-4) or a node selection: an array of mesh node "
        "indices, a boolean mask over the mesh nodes, or a callable x -> bool on "
        "coordinates (dim, npts), choosing zone-boundary nodes that keep FE "
        "functions besides the interface.")


def selected_boundary_nodes(mesh, tind, selection, topology=None, interface=None):
    """The zone-boundary nodes a node selection keeps FE-type, beyond the interface.

    Parameters
    ----------
    mesh : skfem.Mesh
    tind : ndarray
        Elements of the zone.
    selection : array of int, array of bool or callable
        Mesh node indices (nodes outside the zone are ignored: they carry FE
        functions anyway; nodes inside the zone, off its boundary, are
        refused), a boolean mask over the mesh nodes (the same), or a
        callable ``x -> bool`` evaluated on the coordinates ``(dim, npts)``
        of the zone's boundary nodes, like the ``facets`` callable of
        scikit-fem's ``get_dofs``: ``lambda x: np.isclose(x[0], 0.0)``.
    topology, interface : optional
        The zone's :class:`ZoneTopology` and :func:`interface_nodes`.

    Returns
    -------
    ndarray
        Node indices, ascending, none of them an interface node.
    """
    if interface is None:
        interface = interface_nodes(mesh, tind)
    bnd = zone_boundary_nodes(mesh, tind, topology, interface)
    if callable(selection):
        keep = np.asarray(selection(mesh.p[:, bnd]))
        if keep.shape != bnd.shape or keep.dtype != bool:
            raise ValueError(
                f"boundary: the callable must return one bool per point of the "
                f"(dim, npts) coordinates it is given; for {len(bnd)} zone-boundary "
                f"nodes it returned {keep.dtype} of shape {keep.shape}.")
        chosen = bnd[keep]
    else:
        sel = np.asarray(selection)
        if sel.dtype == bool:
            if sel.shape != (mesh.nvertices,):
                raise ValueError(f"boundary: a boolean node mask needs one entry per mesh "
                                 f"node ({mesh.nvertices}), got shape {sel.shape}.")
            sel = np.flatnonzero(sel)
        elif sel.size and not np.issubdtype(sel.dtype, np.integer):
            raise _bad_boundary(selection)
        sel = sel.astype(np.int64).ravel()
        if sel.size and (sel.min() < 0 or sel.max() >= mesh.nvertices):
            raise ValueError(f"boundary: node indices must lie in [0, {mesh.nvertices}).")
        inzone = np.zeros(mesh.nvertices, dtype=bool)
        inzone[zone_nodes(mesh, tind)] = True
        onbnd = np.zeros(mesh.nvertices, dtype=bool)
        onbnd[bnd] = True
        inner = sel[inzone[sel] & ~onbnd[sel]]
        if len(inner):
            raise ValueError(
                f"boundary: node {inner[0]} (x = {np.round(mesh.p[:, inner[0]], 6)}) lies "
                f"inside the meshfree zone, not on its boundary ({len(inner)} such "
                "node(s)); only zone-boundary nodes can keep FE functions.")
        chosen = np.unique(sel[onbnd[sel]])
    return np.setdiff1d(chosen, interface)


def classify_nodes(mesh, tind, boundary="fe", topology=None, interface=None):
    """Split the nodes of a meshfree zone into particles and FE nodes.

    Parameters
    ----------
    mesh : skfem.Mesh
    tind : ndarray
        Elements of the zone.
    boundary : {"fe", "interface"}, array or callable
        ``"fe"``: eq. (17), every zone-boundary node keeps its FE function;
        ``"interface"``: eq. (1)-(4), only nodes shared with other zones do;
        a node selection (:func:`selected_boundary_nodes`): the interface
        nodes and the zone-boundary nodes selected do.
    topology, interface : optional
        The zone's :class:`ZoneTopology` and :func:`interface_nodes`, if
        already known.

    Returns
    -------
    particles, fe_nodes : ndarray
        Node indices, ascending.
    """
    if isinstance(boundary, str) and boundary not in BOUNDARY_MODES:
        raise _bad_boundary(boundary)
    nodes = zone_nodes(mesh, tind)
    if interface is None:
        interface = interface_nodes(mesh, tind)
    if isinstance(boundary, str) and boundary == "fe":
        fe = zone_boundary_nodes(mesh, tind, topology, interface)
    elif isinstance(boundary, str):
        fe = interface
    else:
        fe = np.union1d(interface, selected_boundary_nodes(mesh, tind, boundary, topology,
                                                           interface))
    keep = np.zeros(mesh.nvertices, dtype=bool)  # setdiff1d without sorting
    keep[nodes] = True
    keep[fe] = False
    return np.flatnonzero(keep), fe


class Zone:
    """The elements and nodes of a meshfree zone (eq. 1-4, 17) and their supports.

    Parameters
    ----------
    mesh : skfem.Mesh
    elem : skfem.Element
        The mesh's scalar linear element (for local coordinates).
    tind : ndarray
        The zone's elements (checked by :func:`~skfem_meshfree.checks.zone_elements`).
    boundary : {"fe", "interface"}, array or callable
        Which zone nodes keep FE functions (:func:`classify_nodes`): a mode,
        or a node selection (:func:`selected_boundary_nodes`).
    support : float
        Normalized support c: :math:`a_I = c\\,h_I`.
    mapping : skfem Mapping
        The mesh's mapping (what ``CellBasis.mapping`` is).
    topology : ZoneTopology, optional
        The facets and edges of ``tind`` (built here if not given).
    support_shape : {"isotropic", "directional"}
        ``"isotropic"`` (the default): one radius per particle,
        :math:`a_I = c\\,h_I` with :math:`h_I` the longest mesh edge at node I
        (:func:`~skfem_meshfree.supports.nodal_spacing`).  ``"directional"``:
        one radius per particle and axis, :math:`a_{I,d} = c\\,h_{I,d}` with
        :math:`h_{I,d}` the largest extent along axis d of the mesh edges at I
        (:func:`~skfem_meshfree.supports.nodal_extent`), so that a support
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
    boundary : str
        ``"fe"``, ``"interface"`` or, for a node selection,
        ``"interface+nodes"`` (:data:`SELECTED_MODE`).
    selected : ndarray
        The FE nodes that are not interface nodes (ascending): the zone
        boundary's for ``"fe"``, none for ``"interface"``, the selection's
        for ``"interface+nodes"``.  ``boundary=selected`` makes the same
        nodes FE-type again.
    """

    def __init__(self, mesh, elem, tind, boundary, support, mapping,
                 support_shape="isotropic", topology=None):
        self.mesh, self.elem, self.mapping = mesh, elem, mapping
        self.tind = np.asarray(tind, dtype=np.int64)
        self.boundary = boundary if isinstance(boundary, str) else SELECTED_MODE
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
        self.selected = np.setdiff1d(self.fe_nodes, self.interface)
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
        ``cells``: :func:`~skfem_meshfree.geometry.inverse_map`, relative to each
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
        out = np.nonzero(~(reference_margin(local, self.simplex) >= -tol))[0]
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
        margin = reference_margin(X.T, self.simplex)
        margin = np.where(np.isnan(margin), -np.inf, margin).reshape(npts, k)
        best = np.argmax(margin, axis=1)
        rows = np.arange(npts)
        Xb = X.reshape(dim, npts, k)[:, rows, best].T
        return cand[rows, best], np.ascontiguousarray(Xb), margin[rows, best]

    def overlap(self):
        """Medians over the particles of :func:`~skfem_meshfree.supports.support_rows`:
        how many node rows a support spans along the node's shortest and
        longest direction, ``(short, long)`` (zeros without particles); above
        :data:`OVERLAP_SAMPLE` particles those of an evenly spaced sample
        (:func:`~skfem_meshfree.supports.support_overlap`)."""
        return support_overlap(self.mesh, self.particles, self.a, self.topology.edges,
                               sample=OVERLAP_SAMPLE)

    def overlap_warning(self, order):
        """``(message, SupportOverlapWarning)`` if the supports are likely to
        make the stiffness nearly singular for ``order``, else None:
        :meth:`overlap` against the limits of :data:`OVERLAP_ROWS`
        (:func:`~skfem_meshfree.supports.overlap_warning`); the message names
        the supports that would fit."""
        short, long = self.overlap()
        return overlap_warning(self.dim, order, self.support, self.support_shape,
                               short, long)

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
                "and skfem_meshfree.nitsche (docs/static.md, 'Essential conditions').",
                Order2BoundaryWarning))
        return out
