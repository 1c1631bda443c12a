"""Nodal spacings, support radii and the particle neighbour search.

Kernels are Lagrangian: supports and neighbour lists are built once, in the
reference configuration, with :class:`scipy.spatial.cKDTree`.
"""
from itertools import chain

import numpy as np
from scipy.spatial import cKDTree


def mesh_edges(mesh):
    """Edges of a scikit-fem mesh as a ``(2, nedges)`` node array."""
    dim = mesh.dim()
    if dim == 1:
        return mesh.t[:2]
    if dim == 2:
        return mesh.facets
    return mesh.edges


def nodal_spacing(mesh, nodes=None):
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
    """
    e = mesh_edges(mesh)
    length = np.linalg.norm(mesh.p[:, e[0]] - mesh.p[:, e[1]], axis=0)
    h = np.zeros(mesh.nvertices)
    np.maximum.at(h, e[0], length)
    np.maximum.at(h, e[1], length)
    return h if nodes is None else h[nodes]


def find_neighbours(x, xp, ap, spherical=False):
    """Particles whose support contains each point, in CSR layout by point.

    A particle is a neighbour of ``x`` if ``|x - x_I| < a_I`` in the max norm
    (box support) or the Euclidean norm (spherical support); the window is
    zero on and beyond the support's edge, so such particles are left out.

    Parameters
    ----------
    x : ndarray, (npts, dim)
        Points.
    xp : ndarray, (npart, dim)
        Particle coordinates.
    ap : ndarray, (npart,)
        Support radii.
    spherical : bool
        Spherical (Euclidean) instead of box support.

    Returns
    -------
    ptr : ndarray, (npts + 1,)
    nbr : ndarray
        Particle indices; those of point g are ``nbr[ptr[g]:ptr[g + 1]]``,
        ascending.
    """
    npts = x.shape[0]
    if len(xp) == 0 or npts == 0:
        return np.zeros(npts + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    p = 2 if spherical else np.inf
    tree = cKDTree(x)
    lists = tree.query_ball_point(xp, r=ap, p=p, return_sorted=False)
    counts = np.fromiter(map(len, lists), dtype=np.int64, count=len(lists))
    pts = np.fromiter(chain.from_iterable(lists), dtype=np.int64,
                      count=int(counts.sum()))
    part = np.repeat(np.arange(len(xp), dtype=np.int64), counts)
    d = x[pts] - xp[part]
    dist = np.linalg.norm(d, axis=1) if spherical else np.max(np.abs(d), axis=1)
    keep = dist < ap[part]
    pts, part = pts[keep], part[keep]
    order = np.lexsort((part, pts))
    pts, part = pts[order], part[order]
    ptr = np.zeros(npts + 1, dtype=np.int64)
    np.add.at(ptr, pts + 1, 1)
    return np.cumsum(ptr), part
