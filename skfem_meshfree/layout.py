"""Per-cell layout of meshfree shape functions for scikit-fem's assembly.

scikit-fem's :func:`skfem.asm` loops over the pairs of *local* functions of a
cell and evaluates the form on arrays of shape ``(ncells, nqp)``.  A meshfree
cell's local functions are the union, over its integration points, of the
particles and FE nodes that are nonzero there.  This module turns the
point-wise neighbour tables (CSR by point) into that cell layout, padding cells
with fewer functions with zero functions (whose matrix entries are exact zeros
and are dropped by the assembly).

On a uniform grid the union over a cell's points is no larger than what one
point sees (for Q1 cells and ``c = 2`` both are 4 per direction), so the
layout adds little work (figures: docs/integration.md, "Cost of the
smoothed schemes").

- :class:`CellLayout`: the layout of one basis (read-only), what ``asm``, the
  fast path (:mod:`.assembly`) and :meth:`PointTable.from_layout
  <skfem_meshfree.tables.PointTable.from_layout>` read.
- :class:`LayoutBasis`: the scikit-fem basis over a :class:`CellLayout`, the
  common base of the siblings :class:`~skfem_meshfree.MeshfreeBasis` and
  :class:`~skfem_meshfree.MeshfreeFacetBasis`.
- :func:`node_dofs`, :func:`expand_components`, :func:`element_dofs`: the
  one DOF expansion (a node's DOFs are its ``nodal_dofs``, component by
  component).

Orientation: the inputs are CSR tables by point, point-major (``grad``
``(nentries, dim)``); the layout itself is in scikit-fem's orientation, since
``asm`` reads it: ``x`` ``(dim, ncells, nq)``, ``V`` ``(nbfun, ncells, nq)``,
``G`` ``(nbfun, dim, ncells, nq)``.
"""
from dataclasses import dataclass

import numba
import numpy as np
from scipy.sparse import coo_matrix
from skfem import ElementVector
from skfem.assembly.basis.abstract_basis import AbstractBasis
from skfem.element import DiscreteField

from ._csr import lower_bound, sort_run  # noqa: F401
from .tables import PointTable, merge_by_point  # noqa: F401


@numba.njit(cache=True, nogil=True)
def cell_unions(ptr, nodes, ncells, nq, slot, counts):
    """Local slot of every entry; ``counts[e]`` = functions of cell e.

    Slots number a cell's distinct nodes in ascending order (insertion sort:
    a cell has a few dozen)."""
    maxn = 0
    for e in range(ncells):
        if ptr[(e + 1) * nq] - ptr[e * nq] > maxn:
            maxn = ptr[(e + 1) * nq] - ptr[e * nq]
    u = np.empty(maxn, dtype=np.int64)
    for e in range(ncells):
        a = ptr[e * nq]
        b = ptr[(e + 1) * nq]
        n = 0
        for p in range(a, b):
            v = nodes[p]
            i = n
            while i > 0 and u[i - 1] > v:
                i -= 1
            if i > 0 and u[i - 1] == v:
                continue
            for j in range(n, i, -1):
                u[j] = u[j - 1]
            u[i] = v
            n += 1
        counts[e] = n
        for p in range(a, b):
            slot[p] = lower_bound(u, 0, n, nodes[p])


@numba.njit(cache=True, nogil=True)
def fill_entries(ptr, nodes, val, grad, slot, ncells, nq, loc_nodes, V, G):
    """Write the CSR-by-point entries of ``ncells`` cells into their local
    slots (``slot``, from :func:`cell_unions`) of ``loc_nodes``, ``V``, ``G``
    (which may be views of larger layouts); padding is left untouched."""
    dim = grad.shape[1]
    for e in range(ncells):
        for q in range(nq):
            g = e * nq + q
            for p in range(ptr[g], ptr[g + 1]):
                k = slot[p]
                loc_nodes[k, e] = nodes[p]
                V[k, e, q] = val[p]
                for d in range(dim):
                    G[k, d, e, q] = grad[p, d]


@numba.njit(cache=True, nogil=True)
def pad_local_nodes(loc_nodes, counts):
    """Padding local functions (``k >= counts[e]``, zero functions) repeat the
    cell's first node."""
    for e in range(loc_nodes.shape[1]):
        for k in range(counts[e], loc_nodes.shape[0]):
            loc_nodes[k, e] = loc_nodes[0, e]


def cell_layout(ptr, nodes, val, grad, ncells, nq):
    """Arrange point-wise shape functions by cell.

    Parameters
    ----------
    ptr, nodes, val, grad
        CSR by point (points ordered cell by cell, ``nq`` per cell): the node,
        value and gradient ``(nentries, dim)`` of each nonzero function.
    ncells, nq : int

    Returns
    -------
    loc_nodes : ndarray, (nbfun, ncells)
        Node of each local function (padding repeats a node of the cell).
    V : ndarray, (nbfun, ncells, nq)
    G : ndarray, (nbfun, dim, ncells, nq)
    counts : ndarray, (ncells,)
        Number of real (unpadded) local functions of each cell; they come
        first.
    """
    dim = grad.shape[1]
    slot = np.empty(len(nodes), dtype=np.int64)
    counts = np.zeros(ncells, dtype=np.int64)
    cell_unions(ptr, nodes, ncells, nq, slot, counts)
    nbfun = max(int(counts.max(initial=0)), 1)
    loc_nodes = np.zeros((nbfun, ncells), dtype=np.int64)
    V = np.zeros((nbfun, ncells, nq))
    G = np.zeros((nbfun, dim, ncells, nq))
    fill_entries(ptr, nodes, val, grad, slot, ncells, nq, loc_nodes, V, G)
    pad_local_nodes(loc_nodes, counts)
    return loc_nodes, V, G, counts


def component_views(blocks, ncomp):
    """Vector-valued local functions without storing their zero components.

    ``blocks[k]`` is the scalar field of local function ``k``, shape
    ``(ncells, nq)`` (values) or ``(dim, ncells, nq)`` (gradients).  Local
    function ``ncomp * k + c`` of an ``ElementVector`` is ``blocks[k]`` in
    component ``c`` and zero elsewhere.  All of them are returned as strided
    views into one buffer laid out ``Z..Z B_0 Z..Z B_1 ...`` (``ncomp - 1``
    zero blocks between data blocks), so memory is about ``ncomp`` times lower
    than storing every component.

    Returns
    -------
    list of ndarray
        ``nbfun * ncomp`` arrays of shape ``(ncomp,) + blocks.shape[1:]``.
    """
    nb = blocks.shape[0]
    sh = blocks.shape[1:]
    buf = np.zeros((ncomp * nb + ncomp - 1,) + sh)
    buf[ncomp - 1::ncomp][:nb] = blocks
    out = []
    for k in range(nb):
        base = ncomp * k + ncomp - 1
        for c in range(ncomp):
            out.append(buf[base - c:base - c + ncomp])
    return out


def node_dofs(nodal_dofs, nodes):
    """The DOFs of ``nodes``, component by component: ``nodal_dofs[c][nodes]``
    for c = 0, 1, ... concatenated."""
    return np.concatenate([nd[nodes] for nd in nodal_dofs])


def expand_components(S, nodal_dofs, N):
    """Node matrix (npts x nnodes) to DOF matrix (ncomp*npts x N), rows
    ordered component by component like ``CellBasis.probes``."""
    S = S.tocoo()
    nc, npts = len(nodal_dofs), S.shape[0]
    rows = np.concatenate([S.row + c * npts for c in range(nc)])
    return coo_matrix((np.tile(S.data, nc), (rows, node_dofs(nodal_dofs, S.col))),
                      shape=(nc * npts, N))


def element_dofs(nodal_dofs, loc_nodes):
    """Global DOFs (ncomp * nbfun, ncells) of the local functions: local
    function ``ncomp * k + c`` is component c of node ``loc_nodes[k]``."""
    nc = len(nodal_dofs)
    ed = np.empty((nc * loc_nodes.shape[0], loc_nodes.shape[1]), dtype=nodal_dofs.dtype)
    for c in range(nc):
        ed[c::nc] = nodal_dofs[c][loc_nodes]
    return ed


@dataclass(frozen=True, eq=False)
class CellLayout:
    """Scalar shape functions of a basis by cell (scikit-fem's orientation).

    Attributes
    ----------
    x : ndarray, (dim, ncells, nq)
        Integration points.
    dx : ndarray, (ncells, nq)
        Their measures.
    cells : ndarray, (ncells * nq,)
        The background element holding each point (kept for the point table:
        output, F-bar).
    loc_nodes, V, G, counts
        What :func:`cell_layout` returns.
    """

    x: np.ndarray
    dx: np.ndarray
    cells: np.ndarray
    loc_nodes: np.ndarray
    V: np.ndarray
    G: np.ndarray
    counts: np.ndarray

    @classmethod
    def from_points(cls, x, dx, cells, ptr, nodes, val, grad):
        """Layout of CSR tables by point (points cell by cell, ``dx.shape``)."""
        ncells, nq = dx.shape
        return cls(x, dx, np.asarray(cells, dtype=np.int64),
                   *cell_layout(ptr, nodes, val, grad, ncells, nq))

    @property
    def ncells(self):
        return self.dx.shape[0]


class LayoutBasis(AbstractBasis):
    """A scikit-fem basis whose local functions are a :class:`CellLayout`.

    Subclasses call ``AbstractBasis.__init__`` and then :meth:`_attach`.
    """

    def _attach(self, layout):
        """Take ``layout``: ``dx``, ``nelems``, ``basis``, ``Nbfun`` and the
        element DOFs, for a scalar element or ``ElementVector`` of one."""
        self._layout = layout
        self.dx = layout.dx
        self.nelems = layout.ncells
        nc = self.ncomp
        self._element_dofs = element_dofs(self.dofs.nodal_dofs, layout.loc_nodes)
        V, G = layout.V, layout.G
        if not isinstance(self.elem, ElementVector):
            self.basis = [(DiscreteField(V[k], G[k]),) for k in range(len(V))]
        else:
            vals, grads = component_views(V, nc), component_views(G, nc)
            self.basis = [(DiscreteField(v, g),) for v, g in zip(vals, grads)]
        self.Nbfun = len(self.basis)

    @property
    def layout(self):
        """The :class:`CellLayout` (read-only)."""
        return self._layout

    @property
    def ncomp(self):
        """Components of the field (1 for a scalar element)."""
        return self.elem.dim if isinstance(self.elem, ElementVector) else 1

    @property
    def scalar_elem(self):
        """The scalar element (``elem``, or the element of an ``ElementVector``)."""
        return self.elem.elem if isinstance(self.elem, ElementVector) else self.elem

    @property
    def element_dofs(self):
        """Global DOFs of the local functions of each cell, (Nbfun, nelems)."""
        return self._element_dofs

    def point_table(self):
        """The integration points and scalar shape functions as a
        :class:`~skfem_meshfree.tables.PointTable` (built from the layout that
        ``asm`` reads, so static assembly and the time loop share it), with the
        background element of every point."""
        lay = self._layout
        return PointTable.from_layout(lay.x, lay.dx, lay.cells, lay.loc_nodes, lay.V, lay.G,
                                      lay.counts, self.mesh.nvertices)

    def global_coordinates(self):
        """Integration point coordinates as a DiscreteField (dim, nelems, nqp)."""
        return DiscreteField(self._layout.x)

    def split_bases(self):
        """Scalar bases of the components (for ``basis.split``)."""
        if self.ncomp == 1:
            return [self]
        return [self.with_element(self.scalar_elem)] * self.ncomp
