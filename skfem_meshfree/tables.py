r"""What a basis knows at its integration points, as one plain table.

A :class:`PointTable` holds, for every integration point of a basis (an FE
``CellBasis`` or a :class:`~skfem_meshfree.MeshfreeBasis`): its coordinates,
its weight :math:`dx` (quadrature weight times Jacobian, or the smoothing
cell's measure), the background element it lies in, and a CSR table by point
of the *scalar* shape functions that are nonzero there: node ids, values and
gradients.  Vector fields use the scalar table per component through the
basis' ``nodal_dofs``.  :func:`merge_by_point` joins two such CSR tables by
point (the particles', then the FE nodes': eq. 3's two sums).

Orientation: the table is point-major, ``x`` is ``(npoints, dim)`` and ``grad``
``(nnz, dim)``; scikit-fem's ``(dim, npoints)`` stays at the API of the bases.

Points are ordered cell by cell of the basis' layout, ``nq`` per cell
(``group`` numbers the layout cell of each point): for FE, Gauss and LBI
bases the layout cell is the background element, so ``group`` is what F-bar
averages over.  The static assembly (``asm``) and the explicit time loop
(:mod:`skfem_meshfree.explicit`) read the same numbers: see
:mod:`skfem_meshfree.operators`.

Examples
--------
>>> import numpy as np, skfem
>>> from skfem_meshfree.tables import point_table
>>> m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 1, 3))
>>> t = point_table(skfem.Basis(m, skfem.ElementQuad1(), intorder=3))
>>> t.npoints, t.nq, bool(np.isclose(t.dx.sum(), 1.0))
(16, 4, True)
"""
from dataclasses import dataclass

import numba
import numpy as np
from skfem import ElementVector


@dataclass
class PointTable:
    """Integration points of one basis and its scalar shape functions there.

    Attributes
    ----------
    x : ndarray, (npoints, dim)
        Coordinates (reference configuration).
    dx : ndarray, (npoints,)
        Measure of each point.
    cell : ndarray, (npoints,)
        Background mesh element that holds each point.
    group : ndarray, (npoints,)
        Layout cell of each point (``nq`` consecutive points each).
    nq : int
        Points per layout cell.
    ptr, nodes : ndarray
        CSR by point: ``nodes[ptr[g]:ptr[g+1]]`` are the mesh nodes whose
        scalar shape function is nonzero at point g.
    val : ndarray, (nnz,)
        Their values.
    grad : ndarray, (nnz, dim)
        Their gradients (smoothed gradients for LBI and SCNI).
    nnodes : int
        Number of mesh nodes (columns of the operators).
    """

    x: np.ndarray
    dx: np.ndarray
    cell: np.ndarray
    group: np.ndarray
    nq: int
    ptr: np.ndarray
    nodes: np.ndarray
    val: np.ndarray
    grad: np.ndarray
    nnodes: int

    @property
    def npoints(self):
        return len(self.dx)

    @property
    def dim(self):
        return self.grad.shape[1]

    @classmethod
    def from_layout(cls, x, dx, cells, loc_nodes, V, G, counts, nnodes):
        """Table from a per-cell layout (what scikit-fem's ``asm`` reads).

        Parameters
        ----------
        x : ndarray, (dim, ncells, nq)
        dx : ndarray, (ncells, nq)
        cells : ndarray, (ncells * nq,)
            Background element of each point.
        loc_nodes : ndarray, (nbfun, ncells)
            Node of each local function of each cell.
        V : ndarray, (nbfun, ncells, nq)
        G : ndarray, (nbfun, dim, ncells, nq)
        counts : ndarray, (ncells,)
            Real (unpadded) local functions of each cell; they come first.
        nnodes : int

        Exact zeros (a cell's function that vanishes at one of its points) are
        dropped.
        """
        nb, ncells = loc_nodes.shape
        dim = G.shape[1]
        nq = dx.shape[1] if dx.ndim == 2 else 1
        real = np.arange(nb)[:, None] < counts[None, :]  # (nb, ncells)
        # entries ordered point by point: (ncells, nq, nb)
        vv = np.transpose(V, (1, 2, 0))
        gg = np.transpose(G, (2, 3, 0, 1))  # (ncells, nq, nb, dim)
        nn = np.broadcast_to(loc_nodes.T[:, None, :], (ncells, nq, nb))
        keep = real.T[:, None, :] & ((vv != 0.0) | np.any(gg != 0.0, axis=3))
        per_point = keep.reshape(ncells * nq, nb).sum(axis=1)
        ptr = np.concatenate(([0], np.cumsum(per_point))).astype(np.int64)
        return cls(x=np.ascontiguousarray(x.reshape(dim, -1).T),
                   dx=np.ascontiguousarray(dx.ravel()),
                   cell=np.asarray(cells, dtype=np.int64),
                   group=np.repeat(np.arange(ncells, dtype=np.int64), nq),
                   nq=int(nq), ptr=ptr,
                   nodes=np.ascontiguousarray(nn[keep], dtype=np.int64),
                   val=np.ascontiguousarray(vv[keep]),
                   grad=np.ascontiguousarray(gg[keep]),
                   nnodes=int(nnodes))


def _scalar_node_of_dof(basis):
    """Node of each DOF of a nodal (vertex-DOF only) scikit-fem basis, and
    the component of each; refuses elements with edge, facet or interior
    DOFs."""
    d = basis.dofs
    extra = sum(np.asarray(a).size for a in (d.edge_dofs, d.facet_dofs, d.interior_dofs))
    nd = np.asarray(d.nodal_dofs)
    if extra or nd.shape[1] != basis.mesh.nvertices:
        raise ValueError(
            f"point tables need an element with DOFs at the mesh vertices only "
            f"(ElementLineP1, ElementTriP1, ElementQuad1, ElementTetP1, ElementHex1 "
            f"or ElementVector of one); {type(basis.elem).__name__} has other DOFs.")
    node = np.empty(basis.N, dtype=np.int64)
    comp = np.empty(basis.N, dtype=np.int64)
    for c in range(nd.shape[0]):
        node[nd[c]] = np.arange(nd.shape[1])
        comp[nd[c]] = c
    return node, comp


def cell_basis_table(basis):
    """:class:`PointTable` of a scikit-fem ``CellBasis`` with a nodal element.

    For ``ElementVector`` bases the scalar functions are those of the first
    component (the others are copies).
    """
    node, comp = _scalar_node_of_dof(basis)
    vector = isinstance(basis.elem, ElementVector)
    keep = [i for i in range(basis.Nbfun)
            if not vector or np.all(comp[basis.element_dofs[i]] == 0)]
    loc_nodes = node[basis.element_dofs[keep]]
    if vector:
        V = np.array([basis.basis[i][0][0] for i in keep])
        G = np.array([basis.basis[i][0].grad[0] for i in keep])
    else:
        V = np.array([np.asarray(basis.basis[i][0]) for i in keep])
        G = np.array([basis.basis[i][0].grad for i in keep])
    ncells, nq = basis.dx.shape
    tind = (np.arange(basis.mesh.nelements) if basis.tind is None
            else np.asarray(basis.tind, dtype=np.int64))
    x = np.asarray(basis.mapping.F(basis.X, tind=tind))
    counts = np.full(ncells, len(keep), dtype=np.int64)
    return PointTable.from_layout(x, basis.dx, np.repeat(tind, nq), loc_nodes,
                                  V, G, counts, basis.mesh.nvertices)


def point_table(basis):
    """The :class:`PointTable` of any supported basis.

    A :class:`~skfem_meshfree.MeshfreeBasis` gives its own
    (:meth:`~skfem_meshfree.MeshfreeBasis.point_table`); a scikit-fem
    ``CellBasis`` with a nodal element is read from its ``basis`` and ``dx``.
    """
    if hasattr(basis, "point_table"):
        return basis.point_table()
    from skfem import CellBasis
    if not isinstance(basis, CellBasis):
        raise TypeError(f"point_table takes a CellBasis or a MeshfreeBasis, not "
                        f"{type(basis).__name__}.")
    return cell_basis_table(basis)


@numba.njit(cache=True, nogil=True)
def merge_by_point(pptr, pnodes, pval, pgrad, fptr, fnodes, fval, fgrad):
    """Concatenate two CSR-by-point tables (particles, then FE nodes)."""
    npts = len(pptr) - 1
    dim = pgrad.shape[1]
    ptr = np.empty(npts + 1, dtype=np.int64)
    ptr[0] = 0
    for g in range(npts):
        ptr[g + 1] = ptr[g] + (pptr[g + 1] - pptr[g]) + (fptr[g + 1] - fptr[g])
    n = ptr[npts]
    nodes = np.empty(n, dtype=np.int64)
    val = np.empty(n)
    grad = np.empty((n, dim))
    for g in range(npts):
        o = ptr[g]
        for p in range(pptr[g], pptr[g + 1]):
            nodes[o] = pnodes[p]
            val[o] = pval[p]
            for d in range(dim):
                grad[o, d] = pgrad[p, d]
            o += 1
        for p in range(fptr[g], fptr[g + 1]):
            nodes[o] = fnodes[p]
            val[o] = fval[p]
            for d in range(dim):
                grad[o, d] = fgrad[p, d]
            o += 1
    return ptr, nodes, val, grad


def reference_lattice(elem, m):
    """Points of the reference element of ``elem`` (dim, npts) on a lattice
    with ``m`` points per edge, vertices and edges included: a tensor lattice
    on lines, quadrilaterals and hexahedra, the simplex lattice on triangles
    and tetrahedra."""
    if m < 2:
        raise ValueError(f"a sample lattice needs at least 2 points per edge, got {m}.")
    dim = elem.dim if hasattr(elem, "dim") else elem.doflocs.shape[1]
    s = np.linspace(0.0, 1.0, m)
    grids = np.meshgrid(*([s] * dim), indexing="ij")
    pts = np.array([g.ravel() for g in grids])
    if elem.refdom.__name__ in ("RefTri", "RefTet"):
        pts = pts[:, pts.sum(axis=0) <= 1.0 + 1e-12]
    return pts


def sample_gradients(basis, local):
    """Values and gradients of the scalar shape functions of a meshfree basis
    at the points ``local`` (dim, ns) of the reference element, in every
    element of its zone: the interpolant itself (not the smoothed gradients
    of its point table), each element's points evaluated from inside it
    (one-sided at element edges and corners, where the coupled functions are
    only continuous).

    Returns
    -------
    cells : ndarray, (ncells * ns,)
        The element of each sample (``ns`` consecutive samples each).
    x : ndarray, (ncells * ns, dim)
        Reference coordinates of the samples.
    values : scipy.sparse.csr_matrix, (ncells * ns, nnodes)
    gradients : list of csr_matrix
        One like ``values`` per coordinate direction.
    """
    local = np.atleast_2d(np.asarray(local, dtype=np.float64))
    tind = np.asarray(basis.tind, dtype=np.int64)
    dim, ns = local.shape
    x = np.asarray(basis.mapping.F(local, tind=tind))  # (dim, ncells, ns)
    xp = np.ascontiguousarray(x.transpose(1, 2, 0).reshape(-1, dim))
    cells = np.repeat(tind, ns)
    values, gradients = basis.evaluate(xp.T, cells=cells)
    return cells, xp, values.tocsr(), [g.tocsr() for g in gradients]
