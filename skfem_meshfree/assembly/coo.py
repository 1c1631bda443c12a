"""COO blocks that keep their sparsity pattern, and their sums, for ``asm``.

``skfem.asm(form, [fe_basis, mf_basis])`` sums one :class:`~skfem.assembly.COOData`
per basis: ``COOData.__add__`` stacks the blocks' index and value arrays, and
``tocsr`` then sorts and sums every entry again.  For a meshfree block that
work is wasted: the fast path already has its entries in CSR order (a
node-pair pattern, each row's nodes ascending, no duplicates), and a CSR sum
of the blocks costs one merge per row instead of a sort of all of them.

So the fast path returns a :class:`PatternCOO`: a ``COOData`` whose ``tocsr``
builds the matrix straight from the pattern (no sort), and whose ``indices``
and ``data`` (the COO triplets, the layout scikit-fem's path would give) are
made only when something reads them.  Adding it to another block, in either
order, gives a :class:`COOSum`, whose ``tocsr`` adds the blocks' CSR
matrices.  (Python calls the right operand's reflected ``__radd__`` first when
its type is a subclass of the left operand's: ``COOData + PatternCOO`` comes
here too.)  Everything else a ``COOData`` offers works on the triplets, made
on first use.

The matrices equal those of the stacked route to round-off: a meshfree block's
entries are the same numbers (it has no duplicates to sum); in a sum, each
block's duplicates are summed within the block first.  Entries that cancel to
exactly zero across blocks are dropped (scipy's CSR sum drops them; the
stacked route keeps them as explicit zeros).
"""
import numba
import numpy as np
from scipy.sparse import csr_matrix
from skfem.assembly.form.coo_data import COOData

__all__ = ["BlockCOO", "COOSum", "PatternCOO"]


class BlockCOO(COOData):
    """A ``COOData`` block whose sums with other blocks stay apart until
    ``tocsr`` (see the module docstring); subclasses give ``tocsr``."""

    def __new__(cls, *args, **kwargs):
        # dataclasses.replace(block, ...) calls cls(**fields): a plain COOData
        if not args and "data" in kwargs:
            return COOData(**kwargs)
        return super().__new__(cls)

    def __add__(self, other):
        if isinstance(other, int):
            return self
        return COOSum(_parts(self) + _parts(other))

    def __radd__(self, other):
        if isinstance(other, int):
            return self
        return COOSum(_parts(other) + _parts(self))

    def __getattr__(self, name):
        # ``indices`` and ``data`` are made on first use (then kept)
        if name in ("indices", "data"):
            self.indices, self.data = self._triplets()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _plain(self):
        """The same block as a plain ``COOData`` (its triplets)."""
        return COOData(self.indices, self.data, self.shape, self.local_shape)

    def todefault(self):
        if len(self.shape) == 2:
            return self.tocsr()
        return self._plain().todefault()


def _parts(block):
    return list(block.parts) if isinstance(block, COOSum) else [block]


class COOSum(BlockCOO):
    """The sum of COO blocks, kept as its blocks: ``tocsr`` adds the blocks'
    CSR matrices (each block's duplicates summed within it); the triplets
    (``indices``, ``data``) are the blocks' stacked, as ``COOData.__add__``
    stacks them, made on first use."""

    def __init__(self, parts):
        self.parts = tuple(parts)
        ndim = {len(p.shape) for p in self.parts}
        if len(ndim) != 1:
            raise ValueError(f"cannot add COO blocks of {sorted(ndim)} dimensions")
        self.shape = tuple(max(p.shape[i] for p in self.parts) for i in range(ndim.pop()))
        self.local_shape = None

    def _triplets(self):
        return (np.hstack([p.indices for p in self.parts]),
                np.hstack([p.data for p in self.parts]))

    def tocsr(self):
        if len(self.shape) != 2:
            return self._plain().tocsr()
        K = None
        for p in self.parts:
            # a sum makes new arrays: the blocks' own CSR may keep their values
            A = p._tocsr(copy=False) if isinstance(p, PatternCOO) and len(self.parts) > 1 \
                else p.tocsr()
            if A.shape != self.shape:
                A.resize(self.shape)
            K = A if K is None else K + A
        return K


class PatternCOO(BlockCOO):
    """A bilinear form's matrix block on a node-pair pattern (the meshfree
    fast path's output).

    Parameters
    ----------
    indptr, indices
        The node-pair pattern (CSR over mesh nodes, each row's nodes
        ascending, no duplicates).
    values
        ``(nnz, ncomp, ncomp)``: entry ``p`` of the pattern, test component
        ``cv``, trial component ``cu``.
    nodal_dofs
        ``(ncomp, nnodes)``: the DOF of each component at each node (one to
        one).
    shape
        ``(N, N)``, the basis' DOF count.
    """

    def __init__(self, indptr, indices, values, nodal_dofs, shape):
        self.pattern = (indptr, indices, values, nodal_dofs)
        self.shape = tuple(shape)
        self.local_shape = None

    def _triplets(self):
        """COO rows and columns in blocks (cv, cu), cv outer, each the pattern's
        order; the values alike."""
        indptr, indices, values, nd = self.pattern
        nc = nd.shape[0]
        ij = np.empty((2, nc * nc * len(indices)), dtype=np.int64)
        _pattern_dofs(indptr, indices, nd, ij)
        return ij, np.transpose(values, (1, 2, 0)).ravel()

    def tocsr(self):
        """The block as a CSR matrix, built from the pattern (no sort); exact
        zeros dropped, as scikit-fem's ``tocsr`` drops them.  The matrix owns
        its arrays."""
        return self._tocsr(copy=True)

    def _tocsr(self, copy):
        """:meth:`tocsr`; ``copy=False`` lets the matrix keep the block's value
        array where it can (the block is dropped after: ``form.assemble``, a
        sum's term)."""
        indptr, indices, values, nd = self.pattern
        N = self.shape[0]
        nnz = values.size
        itype = np.int32 if max(N, nnz) < np.iinfo(np.int32).max else np.int64
        nc = nd.shape[0]
        if nd.size and (nd.min() < 0 or nd.max() >= N):  # not DOFs of this shape
            return self._plain().tocsr()
        if nc == 1 and N == len(indptr) - 1 and np.array_equal(nd[0], np.arange(N)):
            # one DOF per node, numbered as the nodes: the pattern itself
            vals = values.reshape(-1)
            if copy or not vals.all():  # eliminate_zeros below compacts in place
                vals = vals.copy()
            K = csr_matrix((vals, indices.astype(itype), indptr.astype(itype)), shape=self.shape)
            ordered = True
        else:
            dptr = np.zeros(N + 1, dtype=itype)
            cols = np.empty(nnz, dtype=itype)
            vals = np.empty(nnz)
            status = _dof_csr(indptr, indices, values, nd, dptr, cols, vals)
            if status < 0:  # two components or nodes share a DOF: sum the triplets
                return self._plain().tocsr()
            K = csr_matrix((vals, cols, dptr), shape=self.shape)
            ordered = status == 1
        if ordered:  # rows ascending, no duplicates (a one-to-one DOF map)
            K.has_sorted_indices = True
            K.has_canonical_format = True
        else:
            K.sort_indices()
        if not K.data.all():
            K.eliminate_zeros()
        return K


@numba.njit(cache=True, nogil=True)
def _pattern_dofs(indptr, indices, nd, ij):
    """Rows and columns (DOFs) of the node-pair pattern's entries, written
    into ``ij (2, ncomp^2 nnz)`` in blocks (cv, cu), cv outer: rows of
    component cv, columns of component cu (``nd (ncomp, nnodes)``, the nodal
    DOFs).  One pass, no temporaries."""
    nc = nd.shape[0]
    nnz = len(indices)
    for cv in range(nc):
        for cu in range(nc):
            base = (cv * nc + cu) * nnz
            for r in range(len(indptr) - 1):
                dr = nd[cv, r]
                for p in range(indptr[r], indptr[r + 1]):
                    ij[0, base + p] = dr
                    ij[1, base + p] = nd[cu, indices[p]]


@numba.njit(cache=True, nogil=True)
def _dof_csr(indptr, indices, values, nd, dptr, cols, vals):
    """The DOF-level CSR arrays of a node-pair pattern's block: row
    ``nd[cv, r]`` holds, for each pattern entry ``p`` of node row ``r`` and
    each trial component ``cu``, column ``nd[cu, indices[p]]`` and value
    ``values[p, cv, cu]``.  Fills ``dptr (N + 1)``, ``cols`` and ``vals``
    (``nnz ncomp^2``); returns 1 where every row's columns ascend, 0 where
    some do not (sort them), -1 where two (component, node) pairs share a DOF
    (the arrays are then not a matrix)."""
    nc, nn = nd.shape
    N = len(dptr) - 1
    seen = np.zeros(N, dtype=np.uint8)
    for cv in range(nc):
        for r in range(nn):
            d = nd[cv, r]
            if seen[d]:
                return -1
            seen[d] = 1
            dptr[d + 1] = nc * (indptr[r + 1] - indptr[r])
    for i in range(N):
        dptr[i + 1] += dptr[i]
    ordered = 1
    for cv in range(nc):
        for r in range(nn):
            k = dptr[nd[cv, r]]
            prev = -1
            for p in range(indptr[r], indptr[r + 1]):
                for cu in range(nc):
                    c = nd[cu, indices[p]]
                    if c <= prev:
                        ordered = 0
                    prev = c
                    cols[k] = c
                    vals[k] = values[p, cv, cu]
                    k += 1
    return ordered
