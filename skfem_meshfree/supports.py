r"""Nodal spacings, support radii and the support-overlap diagnosis.

A particle's support is :math:`a_I = c\,h_I` (isotropic, :func:`nodal_spacing`)
or :math:`a_{I,d} = c\,h_{I,d}` (directional, :func:`nodal_extent`), with the
normalized support ``c`` of :func:`normalized_support`.  :func:`support_rows`
and :func:`support_overlap` measure how many node rows the supports span;
:func:`overlap_warning` compares that with the limits of :data:`OVERLAP_ROWS`.
"""
import numpy as np

from ._csr import scatter_max, scatter_min
from .errors import SupportOverlapWarning
from .topology import mesh_edges

__all__ = ["DEFAULT_SUPPORT", "SUPPORT_SHAPES", "OVERLAP_ROWS", "OVERLAP_SAMPLE",
           "normalized_support", "check_support_shape", "nodal_spacing", "nodal_extent",
           "nodal_lengths", "support_radii", "radii_table", "support_rows",
           "support_overlap", "overlap_warning"]

#: Support rules of a zone (:func:`nodal_lengths`, :class:`~skfem_meshfree.zones.Zone`).
SUPPORT_SHAPES = ("isotropic", "directional")

#: Default normalized support c by order.  n = 2 takes 3.2, not 3: with the box
#: window on a uniform grid c = 3 puts particles exactly on their support's
#: edge at the boundary, where the moment matrix is singular.
DEFAULT_SUPPORT = {0: 1.0, 1: 2.0, 2: 3.2}

#: Largest median supports, in node rows (:func:`support_rows`), before
#: :class:`~skfem_meshfree.errors.SupportOverlapWarning`, by dimension and
#: order: ``(along the longest direction, along the shortest)``.  Set where the
#: condensed stiffness of a pure meshfree Poisson problem becomes
#: ill-conditioned (see docs/performance.md, benchmarks/bench_aniso.py).
OVERLAP_ROWS = {1: {0: (3.5, 3.5), 1: (3.5, 3.5), 2: (3.9, 3.9)},
                2: {0: (2.9, 3.4), 1: (2.9, 3.4), 2: (3.4, 3.8)},
                3: {0: (2.9, 3.4), 1: (2.9, 3.4), 2: (3.4, 3.8)}}

#: Particles whose supports :func:`support_overlap` measures, at most: the
#: medians of an evenly spaced sample.
OVERLAP_SAMPLE = 20000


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


def check_support_shape(support_shape):
    """``support_shape`` checked against :data:`SUPPORT_SHAPES`."""
    if not isinstance(support_shape, str) or support_shape not in SUPPORT_SHAPES:
        raise ValueError(
            f"support_shape={support_shape!r}; use 'isotropic' (a_I = c h_I, h_I the "
            "longest mesh edge at node I, the same radius along every axis; the default) "
            "or 'directional' (a_Id = c h_Id, h_Id the node's extent along axis d, for "
            "stretched cells).")
    return support_shape


def nodal_spacing(mesh, nodes=None, edges=None):
    r"""Nodal spacing :math:`h_I`: the longest mesh edge that ends at node I.

    This is the length that the normalized support multiplies,
    :math:`a_I = c\,h_I`.  On a uniform quadrilateral or hexahedral grid it is
    the grid step; on triangles and tetrahedra made by splitting a grid it is
    the longest (diagonal) edge, so a given ``c`` means a larger support there.

    Parameters
    ----------
    mesh : skfem.Mesh
    nodes : ndarray, optional
        Node indices; all nodes if omitted.
    edges : ndarray, optional
        ``(2, n)`` edges to use instead of :func:`~skfem_meshfree.topology.mesh_edges`
        (any set that holds every edge at ``nodes`` gives the same result, e.g.
        those of the elements around them:
        :class:`~skfem_meshfree.topology.ZoneTopology`).
    """
    e = mesh_edges(mesh) if edges is None else edges
    length = np.linalg.norm(mesh.p[:, e[0]] - mesh.p[:, e[1]], axis=0)
    h = np.zeros(mesh.nvertices)
    scatter_max(h, np.ascontiguousarray(e[0]), length)
    scatter_max(h, np.ascontiguousarray(e[1]), length)
    return h if nodes is None else h[nodes]


def nodal_extent(mesh, nodes=None, edges=None):
    r"""Per-direction nodal spacing :math:`h_{I,d}`: the largest extent
    :math:`|x_{J,d} - x_{I,d}|` along axis d of the mesh edges IJ at node I.

    The lengths that directional supports multiply,
    :math:`a_{I,d} = c\,h_{I,d}` (``support_shape="directional"``).  On a
    grid of ``hx`` by ``hy`` cells (quadrilaterals, or triangles made by
    splitting them: the diagonals add nothing) it is ``(hx, hy)`` at every
    node, so a support spans ``c`` node rows in each direction whatever the
    aspect ratio.  It never exceeds :func:`nodal_spacing`; on cells rotated
    against the axes it is the edges' projections (on a uniform grid rotated by
    45 degrees :math:`h/\sqrt 2` per axis, the spacing of the node rows along
    each axis), so the axis-aligned windows follow stretched cells only as far
    as they are aligned with the axes.

    Parameters
    ----------
    mesh : skfem.Mesh
    nodes : ndarray, optional
        Node indices; all nodes if omitted.
    edges : ndarray, optional
        As :func:`nodal_spacing`'s.

    Returns
    -------
    ndarray, (nnodes, dim)
    """
    e = mesh_edges(mesh) if edges is None else edges
    ext = np.abs(mesh.p[:, e[0]] - mesh.p[:, e[1]]).T  # (nedges, dim)
    h = np.zeros((mesh.nvertices, mesh.dim()))
    scatter_max(h, np.ascontiguousarray(e[0]), np.ascontiguousarray(ext))
    scatter_max(h, np.ascontiguousarray(e[1]), np.ascontiguousarray(ext))
    return h if nodes is None else h[nodes]


def nodal_lengths(mesh, nodes, support_shape="isotropic", edges=None):
    """The lengths that the normalized support multiplies at ``nodes``:
    :func:`nodal_spacing` ``(n,)`` for ``"isotropic"``, :func:`nodal_extent`
    ``(n, dim)`` for ``"directional"`` (over ``edges``, default the mesh's)."""
    if check_support_shape(support_shape) == "isotropic":
        return nodal_spacing(mesh, nodes, edges=edges)
    return nodal_extent(mesh, nodes, edges=edges)


def support_radii(ap, npart, dim):
    """Support radii ``(npart,)`` (isotropic) or ``(npart, dim)`` (one per
    coordinate), checked; a one-column table is isotropic.  Float arrays come
    back as they are (the searches cache by the array's identity)."""
    ap = np.asarray(ap, dtype=np.float64)
    if ap.ndim == 2 and ap.shape[1] == 1:
        ap = ap[:, 0]
    if ap.shape not in ((npart,), (npart, dim)):
        raise ValueError(f"support radii of shape {ap.shape}: expected ({npart},) or "
                         f"({npart}, {dim}).")
    return ap


def radii_table(ap, npart, dim):
    """Support radii as the kernels read them: a contiguous ``(npart, 1)``
    (isotropic) or ``(npart, dim)`` array, checked as :func:`support_radii`."""
    ap = support_radii(ap, npart, dim)
    return np.ascontiguousarray(ap.reshape(-1, 1) if ap.ndim == 1 else ap)


def support_rows(mesh, nodes, a, edges=None):
    r"""How many node rows the support of each node spans along its shortest and
    its longest direction.

    For the nodes ``nodes`` with radii ``a`` (``(n,)`` or ``(n, dim)``) the
    smaller of two estimates, both exact on axis-aligned grids (``c`` on
    uniform grids; ``c A`` across and ``c`` along cells of aspect ratio A with
    isotropic supports; ``c`` with directional ones):

    - per axis, :math:`a_{I,d} / h_{I,d}` with :math:`h_{I,d}` the node's extent
      along axis d (:func:`nodal_extent`); it overestimates on grids rotated
      against the axes (by up to :math:`\sqrt 2`, at 45 degrees);
    - per edge, :math:`\|(u_d a_{I,d})_d\| / |e|` for the mesh edges :math:`e`
      at the node, :math:`u = e / |e|`: the window's reach along the edge (a box
      window's second moment along a unit direction u grows as
      :math:`\sum_d u_d^2 a_d^2`, whatever the rotation) in edge lengths; it
      overestimates where a node has one short edge (jittered, graded meshes).

    ``edges`` (2, n): the edges to use, default the mesh's
    (:func:`~skfem_meshfree.topology.mesh_edges`); any set holding every
    edge at ``nodes`` gives the same result (a zone's particles: the edges of
    its elements, :attr:`~skfem_meshfree.topology.ZoneTopology.edges`).

    Returns
    -------
    short, long : ndarray, (n,)
        The largest (over axes, over edges) and the smallest.
    """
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


def support_overlap(mesh, nodes, a, edges, sample=None):
    """Medians over ``nodes`` (radii ``a``) of :func:`support_rows`, ``(short,
    long)`` (zeros without nodes), over ``edges`` (every edge at ``nodes``).
    Above ``sample`` nodes (default :data:`OVERLAP_SAMPLE`) the medians are
    those of that many, evenly spaced in ``nodes`` (each one's rows exact: the
    edges at it are all kept)."""
    sample = OVERLAP_SAMPLE if sample is None else int(sample)
    n = len(nodes)
    if n == 0:
        return 0.0, 0.0
    sel = np.arange(n)
    e = edges
    if n > sample:
        sel = np.unique(np.linspace(0, n - 1, sample).astype(np.int64))
        mark = np.zeros(mesh.nvertices, dtype=bool)
        mark[nodes[sel]] = True
        e = e[:, mark[e[0]] | mark[e[1]]]
    short, long = support_rows(mesh, nodes[sel], a[sel], edges=e)
    return float(np.median(short)), float(np.median(long))


def _fitting_supports(order, support, support_shape, short, long, short_max, long_max):
    """The supports that :func:`overlap_warning` names: ``support_shape=
    "directional"`` where that suffices, and a smaller ``support``."""
    c = support
    fits = []
    if support_shape == "isotropic" and c <= long_max and short > short_max:
        fits.append(f"support_shape='directional' (a_Id = c h_Id, h_Id the node's "
                    f"extent along axis d: about {c:g} rows each way with "
                    f"support={c:g})")
    scale = min(short_max / short, long_max / max(long, 1e-300))
    c_fit = np.floor(10.0 * c * scale + 1e-6) / 10.0
    minimum = 0.5 * DEFAULT_SUPPORT[order] + 0.5  # n = 1: 1.5, n = 2: 2.1
    if c_fit >= minimum:
        fits.append(f"support <= {c_fit:g} with support_shape={support_shape!r}")
    elif fits:
        fits[-1] += (f"; an isotropic support small enough here (<= {c_fit:g}) "
                     f"would leave too few particles for order {order}")
    else:
        fits.append(f"support_shape='directional' with support <= {long_max:g}")
    return fits


def overlap_warning(dim, order, support, support_shape, short, long):
    """``(message, SupportOverlapWarning)`` if supports spanning ``(short,
    long)`` node rows (:func:`support_overlap`) are likely to make the
    stiffness nearly singular for ``order`` in ``dim`` dimensions, else None.

    The cheap estimate: the medians against :data:`OVERLAP_ROWS`, along the
    shortest direction (stretched cells with isotropic supports) and along the
    longest (too large a support anyway); the message names the supports that
    would fit.
    """
    order = int(order)
    long_max, short_max = OVERLAP_ROWS[min(max(dim, 1), 3)][order]
    if short <= short_max and long <= long_max:
        return None
    c = support
    fits = _fitting_supports(order, c, support_shape, short, long, short_max, long_max)
    return (
        f"The supports span {short:.3g} node rows along the nodes' shortest direction "
        f"and {long:.3g} along their longest (medians over the particles; "
        f"support={c:g}, support_shape={support_shape!r}), above {short_max:g} "
        f"or {long_max:g} for order {order} in {dim}D: the shape functions are "
        f"nearly linearly dependent, so the stiffness is likely nearly singular "
        f"(direct solvers pivot and fill in, AMG stalls). Use "
        + " or ".join(fits) + ".", SupportOverlapWarning)
