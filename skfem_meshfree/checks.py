"""Input checks of a meshfree zone: the mesh and element, the zone's elements, its mesh.

- :func:`check_mesh_element`: the mesh and element are one of :data:`SUPPORTED`.
- :func:`zone_elements`: the zone's element indices from what ``CellBasis``
  takes (indices, boolean mask, subdomain name, callable, a list of those),
  refusing what would silently give another zone (a mask cast to integers,
  duplicated or out-of-range indices, an empty selection by accident).
- :func:`check_zone_mesh`: non-finite coordinates, coincident nodes (an
  unmerged seam), zero-measure and tangled (folded) elements of the zone, each
  named (:class:`InvalidMeshError`).

Point location (``diameters``, ``inverse_map``) is :mod:`skfem_meshfree.geometry`'s
(re-exported here).
"""
import numbers

import numba
import numpy as np
from scipy.spatial import cKDTree
from skfem import (
    ElementHex1,
    ElementLineP1,
    ElementQuad1,
    ElementTetP1,
    ElementTriP1,
    ElementVector,
    MeshHex1,
    MeshLine1,
    MeshQuad1,
    MeshTet1,
    MeshTri1,
)

from .errors import InvalidMeshError
from .geometry import diameters, inverse_map, same_side_of_facets  # noqa: F401
from .neighbours import bucket_grid, grid_count
from .topology import ZoneTopology, zone_f2t

#: Meshes and the (scalar) element each one takes.
SUPPORTED = {
    MeshLine1: ElementLineP1,
    MeshTri1: ElementTriP1,
    MeshQuad1: ElementQuad1,
    MeshTet1: ElementTetP1,
    MeshHex1: ElementHex1,
}


#: Elements whose (normalized) Jacobian determinant is below this are degenerate.
DEGENERATE_TOL = 1e-10
#: Nodes closer than this times the median edge length of the zone coincide.
COINCIDENT_TOL = 1e-8

_MEASURE = {1: "length", 2: "area", 3: "volume"}


def _fmt(v):
    return np.array2string(np.asarray(v, dtype=np.float64), precision=6)


def check_mesh_element(mesh, elem):
    """The scalar element of ``elem`` if ``mesh`` and ``elem`` are supported
    (:data:`SUPPORTED`, or ``ElementVector`` of the element); else a
    ``ValueError`` listing what is."""
    scalar = elem.elem if isinstance(elem, ElementVector) else elem
    for mtype, etype in SUPPORTED.items():
        if type(mesh) is mtype:
            if type(scalar) is not etype:
                raise ValueError(
                    f"MeshfreeBasis on {type(mesh).__name__} takes "
                    f"{etype.__name__} or ElementVector({etype.__name__}()), "
                    f"not {type(elem).__name__}"
                    + (f"({type(scalar).__name__})" if scalar is not elem else "")
                    + ".")
            return scalar
    names = ", ".join(f"{m.__name__}/{e.__name__}" for m, e in SUPPORTED.items())
    raise ValueError(f"MeshfreeBasis does not support {type(mesh).__name__}; "
                     f"supported meshes and elements: {names} (and ElementVector "
                     "of each).")


def zone_elements(mesh, elements):
    """Element indices (int64, one-dimensional) of a zone given as ``elements``.

    Accepts ``None`` (every element), an integer, an array or list of element
    indices, a boolean mask with one entry per element, a subdomain name, a
    callable of the element centres (``Mesh.elements_satisfying``), or a list of
    names and callables (their union).  An explicitly empty index array (e.g.
    ``np.array([], dtype=int)``) gives an empty zone; any other selection that
    picks no element is refused, as are duplicated, negative and out-of-range
    indices.
    """
    ne = mesh.nelements
    if elements is None:
        return np.arange(ne, dtype=np.int64)
    if isinstance(elements, (bool, np.bool_)):
        if elements:
            return np.arange(ne, dtype=np.int64)
        raise ValueError("elements=False selects no element; give element indices, a "
                         "boolean mask, a subdomain name or a callable (None: the whole "
                         "mesh).")
    if isinstance(elements, str):
        subs = mesh.subdomains or {}
        if elements not in subs:
            names = ", ".join(repr(k) for k in subs)
            have = (f"the mesh's subdomains are {names}" if names
                    else "the mesh has no subdomains")
            raise ValueError(f"elements={elements!r}: no such subdomain; {have} "
                             "(add some with mesh.with_subdomains).")
        return _indices(np.asarray(subs[elements]), ne, f"subdomain {elements!r}",
                        empty_ok=False)
    if callable(elements):
        return _indices(np.asarray(mesh.elements_satisfying(elements)), ne,
                        "the callable elements", empty_ok=False)
    if isinstance(elements, numbers.Integral):
        return _indices(np.array([elements]), ne, f"elements={elements!r}", empty_ok=False)
    if isinstance(elements, (set, frozenset)):
        elements = sorted(elements)
    if isinstance(elements, (list, tuple)):
        if len(elements) == 0:
            raise ValueError(f"elements={elements!r} selects no element; give element "
                             "indices, a boolean mask, a subdomain name or a callable "
                             "(None: the whole mesh; np.array([], dtype=int) for a "
                             "deliberately empty zone).")
        if all(isinstance(e, (numbers.Number, np.bool_)) for e in elements):
            return _indices(np.asarray(elements), ne, "elements", empty_ok=False)
        # a list of criteria: the union of what each selects
        parts = [zone_elements(mesh, e) for e in elements]
        return np.unique(np.concatenate(parts)).astype(np.int64)
    if isinstance(elements, np.ndarray):
        return _indices(elements, ne, "elements", empty_ok=True)
    raise ValueError(f"elements of type {type(elements).__name__} is not understood; give "
                     "None (the whole mesh), element indices, a boolean mask with one "
                     "entry per element, a subdomain name or a callable of the element "
                     "centres.")


def _indices(arr, ne, what, empty_ok):
    """Checked int64 element indices from an index array or a boolean mask."""
    if arr.ndim != 1:
        raise ValueError(f"{what}: expected a one-dimensional array of element indices "
                         f"or a boolean mask of length {ne}, got shape {arr.shape}.")
    if arr.dtype == bool:
        if len(arr) != ne:
            raise ValueError(f"{what}: a boolean mask needs one entry per element "
                             f"({ne}), got {len(arr)}.")
        idx = np.flatnonzero(arr).astype(np.int64)
        if len(idx) == 0:
            raise ValueError(f"{what}: the boolean mask selects no element (all False); "
                             "pass np.array([], dtype=int) for a deliberately empty zone.")
        return idx
    if len(arr) == 0:
        if empty_ok:
            return np.zeros(0, dtype=np.int64)
        raise ValueError(f"{what} selects no element; pass np.array([], dtype=int) for a "
                         "deliberately empty zone.")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{what}: element indices must be integers (or a boolean mask), "
                         f"got dtype {arr.dtype}.")
    idx = arr.astype(np.int64)
    if idx.min() < 0:
        raise ValueError(f"{what}: negative element index {int(idx.min())}; indices count "
                         f"from 0 to {ne - 1} (negative indices are not accepted).")
    if idx.max() >= ne:
        raise ValueError(f"{what}: element index {int(idx.max())} is out of range; the mesh "
                         f"has {ne} elements (0 to {ne - 1}).")
    uniq, counts = np.unique(idx, return_counts=True)
    if len(uniq) < len(idx):
        dup = uniq[counts > 1]
        raise ValueError(f"{what}: element {int(dup[0])} is listed {int(counts.max())} "
                         f"times ({len(dup)} duplicated index(es)); each element of the "
                         "zone must appear once, e.g. pass np.unique(elements).")
    return idx


def _reference_gradients(elem, X, nloc):
    """Gradients of the element's ``nloc`` nodal functions at reference points
    X (dim, npts): array (nloc, dim, npts)."""
    return np.array([np.broadcast_to(np.asarray(elem.lbasis(X, k)[1], dtype=np.float64),
                                     X.shape) for k in range(nloc)])


@numba.njit(cache=True, nogil=True)
def _jacobian_dets(p, t, G, diam):
    """Jacobian determinants ``(ne, nref)`` of cells ``t`` (nv, ne) at the
    reference points of the gradients ``G`` (nv, dim, nref), in coordinates
    relative to vertex 0 scaled by the cell's diameter (0 for zero diameter)."""
    dim = p.shape[0]
    nv, ne = t.shape
    nref = G.shape[2]
    det = np.zeros((ne, nref))
    J = np.empty((3, 3))
    for e in range(ne):
        if diam[e] <= 0.0:
            continue
        for k in range(nref):
            for i in range(dim):
                for j in range(dim):
                    acc = 0.0
                    for v in range(nv):
                        acc += (p[i, t[v, e]] - p[i, t[0, e]]) / diam[e] * G[v, j, k]
                    J[i, j] = acc
            if dim == 1:
                det[e, k] = J[0, 0]
            elif dim == 2:
                det[e, k] = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            else:
                det[e, k] = (J[0, 0] * (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1])
                             - J[0, 1] * (J[1, 0] * J[2, 2] - J[1, 2] * J[2, 0])
                             + J[0, 2] * (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]))
    return det


def check_zone_mesh(mesh, elem, tind, topology=None):
    """Refuse zone meshes that would give wrong shape functions silently.

    Checks, in this order: finite coordinates of the zone nodes; no two zone
    nodes at the same place (an unmerged seam would be a hidden crack);
    every zone element of nonzero measure and untangled (quadrilaterals and
    hexahedra: the Jacobian determinant keeps one sign over the vertices and
    the centre, so non-convex quadrilaterals are refused: LBI's patch test
    fails on them); no two neighbouring simplices on the same
    side of their shared facet (an inverted simplex: a fold).  Raises
    :class:`InvalidMeshError` naming the node or element.

    ``topology``: the zone's :class:`~skfem_meshfree.topology.ZoneTopology`
    (built here if not given): edges and facets are those of the zone's
    elements, so nothing is built over the whole mesh.
    """
    if len(tind) == 0:
        return
    if topology is None:
        topology = ZoneTopology(mesh, tind)
    dim = mesh.dim()
    present = np.zeros(mesh.nvertices, dtype=bool)
    present[mesh.t[:, tind]] = True
    nodes = np.flatnonzero(present)  # the zone's nodes, ascending
    p = mesh.p
    bad = ~np.all(np.isfinite(p[:, nodes]), axis=0)
    if bad.any():
        n = nodes[bad][0]
        raise InvalidMeshError(
            f"node {n} of the meshfree zone has non-finite coordinates {_fmt(p[:, n])} "
            f"({int(bad.sum())} such node(s)); fix the mesh's coordinates.")
    diam = diameters(mesh, tind)
    _check_coincident(mesh, nodes, topology.edges)
    # Jacobians in coordinates relative to vertex 0 and scaled by the cell's
    # diameter (O(1) for a well-shaped cell): simplices at a vertex (constant),
    # quadrilaterals and hexahedra at their vertices (for a bilinear map the
    # extremes; a reflex corner gives a negative one) and at the centre
    nloc = mesh.t.shape[0]
    ref = mesh.init_refdom().p
    if nloc == dim + 1:
        Xr = ref[:, :1]
    else:
        Xr = np.hstack([ref, np.full((dim, 1), 0.5)])
    G = _reference_gradients(elem, Xr, nloc)  # (nloc, dim, nref)
    det = _jacobian_dets(np.ascontiguousarray(p, dtype=np.float64),
                         np.ascontiguousarray(mesh.t[:, tind]), np.ascontiguousarray(G), diam)
    big = np.abs(det).max(axis=1)
    what = _MEASURE[dim]
    zero = big <= DEGENERATE_TOL
    if zero.any():
        k = np.flatnonzero(zero)[0]
        raise InvalidMeshError(
            f"element {tind[k]} of the meshfree zone has zero {what} (nodes "
            f"{mesh.t[:, tind[k]].tolist()} at {_fmt(p[:, mesh.t[:, tind[k]]].T)}; "
            f"{int(zero.sum())} such element(s)); remove or repair degenerate elements.")
    tangled = ((det.min(axis=1) < -DEGENERATE_TOL * big)
               & (det.max(axis=1) > DEGENERATE_TOL * big))
    if tangled.any():
        k = np.flatnonzero(tangled)[0]
        sgn = np.sign(det[k, -1] if nloc > dim + 1 else det[k].sum())
        corner = int(np.argmin(sgn * det[k, :nloc]))
        raise InvalidMeshError(
            f"element {tind[k]} of the meshfree zone is tangled (folded): its Jacobian "
            f"determinant changes sign inside it, at node {mesh.t[corner, tind[k]]} (nodes "
            f"{mesh.t[:, tind[k]].tolist()}; {int(tangled.sum())} such element(s); a "
            "non-convex quadrilateral folds at its reflex corner); untangle or remesh it.")
    if nloc == dim + 1:  # simplices: no neighbour may overlap (exact test)
        _check_folds(mesh, topology)


def _any_within(x, r):
    """Whether two of the points ``x (n, dim)`` (finite) lie within ``r`` of
    each other (Euclidean, distance at most ``r``, as ``cKDTree.query_pairs``),
    counted in a bucket grid (:func:`~skfem_meshfree.neighbours.grid_count`;
    a tree then only runs to name the pairs); None where the grid would be
    crowded (:attr:`~skfem_meshfree.neighbours.BucketGrid.crowded`: nodes
    clustered in a wide box, e.g. a refined spot) or cannot be built."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if len(x) < 2:
        return False
    grid = bucket_grid(x, np.full(len(x), float(r)), np.arange(len(x)))
    if grid is None or grid.crowded:
        return None
    return bool((grid_count(x, float(r), True, *grid[:6]) > 1).any())


def _check_coincident(mesh, nodes, e):
    """No two of the zone's ``nodes`` closer than :data:`COINCIDENT_TOL` times
    the median length of the edges ``e`` (2, n) between them (the zone
    elements' edges)."""
    x = mesh.p[:, nodes].T
    inzone = np.zeros(mesh.nvertices, dtype=bool)
    inzone[nodes] = True
    e = e[:, inzone[e[0]] & inzone[e[1]]]
    length = np.linalg.norm(mesh.p[:, e[0]] - mesh.p[:, e[1]], axis=0)
    scale = np.median(length) if len(length) else 0.0
    if scale > 0 and _any_within(x, COINCIDENT_TOL * scale) is not False:  # find them
        tree = cKDTree(x, balanced_tree=False, compact_nodes=False)  # faster to build
        pairs = tree.query_pairs(COINCIDENT_TOL * scale, output_type="ndarray")
    else:
        pairs = np.zeros((0, 2), dtype=np.int64)
    zero_edge = np.flatnonzero(length == 0)
    if len(pairs) == 0 and len(zero_edge):
        pairs = np.array([[np.searchsorted(nodes, e[0, zero_edge[0]]),
                           np.searchsorted(nodes, e[1, zero_edge[0]])]])
    if len(pairs):
        a, b = sorted(nodes[pairs[0]].tolist())
        raise InvalidMeshError(
            f"nodes {a} and {b} of the meshfree zone coincide (x = {_fmt(mesh.p[:, a])}; "
            f"{len(pairs)} such pair(s)): an unmerged seam is a hidden crack for "
            "meshfree functions. Merge them (mesh.remove_duplicate_nodes()); cracks are "
            "not supported inside a meshfree zone.")


def _check_folds(mesh, topology):
    """Two zone simplices sharing a facet must lie on its two sides (an
    inverted simplex overlaps its neighbour: the mesh is folded)."""
    f2t = zone_f2t(topology)
    find = np.flatnonzero(f2t[1] >= 0)
    if len(find) == 0:
        return
    t0, t1 = f2t[0, find], f2t[1, find]
    facets = topology.facets
    fold = same_side_of_facets(mesh.p, mesh.t, mesh.p[:, facets[:, find]], t0, t1)
    if fold.any():
        k = np.flatnonzero(fold)[0]
        raise InvalidMeshError(
            f"elements {t0[k]} and {t1[k]} of the meshfree zone lie on the same side of "
            f"their shared facet (nodes {facets[:, find[k]].tolist()}): the mesh is "
            f"folded (tangled) there ({int(fold.sum())} such facet(s)); untangle or "
            "remesh it.")
