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
import numpy as np

from .checks import inverse_map
from .neighbours import nodal_spacing

BOUNDARY_MODES = ("fe", "interface")

#: Default normalized support c by order.  n = 2 takes 3.2, not 3: with the box
#: window on a uniform grid c = 3 puts particles exactly on their support's
#: edge at the boundary, where the moment matrix is then singular and the
#: gradients are off by h (values stay right).
DEFAULT_SUPPORT = {0: 1.0, 1: 2.0, 2: 3.2}


class Order2BoundaryWarning(UserWarning):
    """n = 2 particle functions do not vanish on the boundary (see the README).

    Silence it with ``warnings.simplefilter("ignore", Order2BoundaryWarning)``
    once boundary terms go through :class:`~skfem_meshfree.MeshfreeFacetBasis`.
    """


class InterfaceOrderWarning(UserWarning):
    """Order n above the FE order 1 with FE nodes on an interface: the field is
    discontinuous across the FE/meshfree interface (paper, "Comment").

    A ``UserWarning``, so existing filters keep working; silence it alone with
    ``warnings.simplefilter("ignore", InterfaceOrderWarning)``.
    """


def zone_nodes(mesh, tind):
    """Nodes of the elements ``tind``, ascending."""
    return np.unique(mesh.t[:, tind])


def interface_nodes(mesh, tind):
    """Nodes of the zone ``tind`` that also belong to an element outside it."""
    inside = np.zeros(mesh.nelements, dtype=bool)
    inside[tind] = True
    outside_nodes = np.unique(mesh.t[:, ~inside])
    return np.intersect1d(zone_nodes(mesh, tind), outside_nodes)


def zone_boundary_nodes(mesh, tind):
    """Nodes on the boundary of the zone ``tind`` (its facets seen once)."""
    if len(tind) == 0:
        return np.zeros(0, dtype=np.int64)
    facets = mesh.t2f[:, tind].ravel()
    uniq, counts = np.unique(facets, return_counts=True)
    bfacets = uniq[counts == 1]
    return np.union1d(np.unique(mesh.facets[:, bfacets]),
                      interface_nodes(mesh, tind))


def classify_nodes(mesh, tind, boundary="fe"):
    """Split the nodes of a meshfree zone into particles and FE nodes.

    Parameters
    ----------
    mesh : skfem.Mesh
    tind : ndarray
        Elements of the zone.
    boundary : {"fe", "interface"}
        ``"fe"``: eq. (17), every zone-boundary node keeps its FE function;
        ``"interface"``: eq. (1)-(4), only nodes shared with other zones do.

    Returns
    -------
    particles, fe_nodes : ndarray
        Node indices, ascending.
    """
    if boundary not in BOUNDARY_MODES:
        raise ValueError(f"boundary={boundary!r}; use 'fe' (eq. 17, FE functions "
                         "on the whole zone boundary) or 'interface' (eq. 1-4).")
    nodes = zone_nodes(mesh, tind)
    if boundary == "fe":
        fe = zone_boundary_nodes(mesh, tind)
    else:
        fe = interface_nodes(mesh, tind)
    return np.setdiff1d(nodes, fe), fe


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

    Attributes
    ----------
    particles, fe_nodes : ndarray
        Node indices, ascending.
    is_fe : ndarray of bool, (nvertices,)
    h, a : ndarray, (nparticles,)
        Nodal spacing and support radius of every particle.
    xp : ndarray, (nparticles, dim)
        Particle coordinates.
    xf : ndarray, (nvertices, dim)
        All node coordinates (what FE functions are attached to).
    interface : ndarray
        Zone nodes shared with elements outside the zone.
    """

    def __init__(self, mesh, elem, tind, boundary, support, mapping):
        self.mesh, self.elem, self.mapping = mesh, elem, mapping
        self.tind = np.asarray(tind, dtype=np.int64)
        self.boundary = boundary
        self.support = float(support)
        self.dim = mesh.dim()
        self.particles, self.fe_nodes = classify_nodes(mesh, self.tind, boundary)
        self.is_fe = np.zeros(mesh.nvertices, dtype=bool)
        self.is_fe[self.fe_nodes] = True
        self.h = nodal_spacing(mesh, self.particles)
        self.a = self.support * self.h
        self.xp = np.ascontiguousarray(mesh.p[:, self.particles].T)
        self.xf = np.ascontiguousarray(mesh.p.T)
        self.interface = interface_nodes(mesh, self.tind)
        self.simplex = mesh.refdom.nnodes == self.dim + 1
        self._diam = None
        self._centroid_tree = None

    def cell_diameter(self, cells):
        """Largest vertex distance of each cell (the monomial scale's base);
        computed once for the whole mesh, then looked up."""
        if self._diam is None:
            pv = self.mesh.p[:, self.mesh.t]  # (dim, nverts, nelements)
            nv = pv.shape[1]
            d = np.zeros(pv.shape[2])
            for i in range(nv):
                for j in range(i + 1, nv):
                    d = np.maximum(d, np.sqrt(((pv[:, i] - pv[:, j]) ** 2).sum(axis=0)))
            self._diam = d
        return self._diam[cells]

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

    def order_warnings(self, order):
        """``(message, category)`` of the warnings that ``order`` calls for on
        this zone (the basis issues them at its caller)."""
        out = []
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
