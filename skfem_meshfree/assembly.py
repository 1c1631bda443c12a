r"""The assembly fast path that ``skfem.asm`` takes for a MeshfreeBasis.

scikit-fem's :class:`~skfem.BilinearForm` calls the form once per pair of
local functions of a cell.  A meshfree cell has many (32 for a 2D vector field
with ``c = 2``, against 8 for Q1), so the generic loop costs ``Nbfun**2`` form
calls and as many COO entries per cell.  A bilinear form is, at every
integration point, a bilinear function of the *jets* of ``u`` and ``v``
(value and gradient components):

.. math::

    a(u, v)(\mathbf{x}_g) = \sum_{\alpha\beta} u_\alpha D_{\alpha\beta}(\mathbf{x}_g) v_\beta ,
    \qquad D_{\alpha\beta} = a(e_\alpha, e_\beta),

so this module calls the user's form only on the unit jets :math:`e_\alpha`
(``(ncomp (1 + dim))**2`` calls: 9 for a 2D scalar, 36 for 2D elasticity), and
contracts :math:`D` with the shape functions in numba, straight into the
matrix's sparsity pattern (node-pair blocks, computed once per basis).

It is installed by wrapping ``BilinearForm._assemble``: a call whose trial
basis is a :class:`~skfem_meshfree.MeshfreeBasis` (test basis the same or
omitted, real dtype) goes here; every other call goes to scikit-fem unchanged.
``set_fast_assembly(False)`` switches it off (the generic path gives the same
matrix to round-off; a test checks it).  Forms must be bilinear in ``(u, v)``
and use ``u``, ``grad(u)`` (and helpers built on them), as for any scikit-fem
basis without higher derivatives.
"""
import logging

import numba
import numpy as np
from skfem.assembly.form.bilinear_form import BilinearForm
from skfem.assembly.form.form import FormExtraParams
from skfem.element import DiscreteField

logger = logging.getLogger(__name__)

_STATE = {"enabled": True}


def set_fast_assembly(enabled=True):
    """Switch the meshfree assembly fast path on (default) or off.

    Returns the previous setting.
    """
    prev = _STATE["enabled"]
    _STATE["enabled"] = bool(enabled)
    return prev


def unit_jets(basis):
    r"""The unit jets :math:`e_\alpha` as argument tuples for a form.

    Jet ``alpha = c * (1 + dim) + t``: component ``c``; ``t = 0`` the value,
    ``t = 1 + d`` the derivative along ``d``.
    """
    nc, dim = basis.ncomp, basis.mesh.dim()
    sh = basis.dx.shape
    jets = []
    for c in range(nc):
        for t in range(1 + dim):
            if nc == 1:
                val, grad = np.zeros(sh), np.zeros((dim,) + sh)
                if t == 0:
                    val[...] = 1.0
                else:
                    grad[t - 1] = 1.0
            else:
                val, grad = np.zeros((nc,) + sh), np.zeros((nc, dim) + sh)
                if t == 0:
                    val[c] = 1.0
                else:
                    grad[c, t - 1] = 1.0
            jets.append((DiscreteField(val, grad),))
    return jets


def jet_matrix(form, basis, wdict):
    r""":math:`D_{\alpha\beta}` times the point measure, (nj, nj, ncells, nq)."""
    jets = unit_jets(basis)
    nj = len(jets)
    D = np.empty((nj, nj) + basis.dx.shape)
    for a in range(nj):
        for b in range(nj):
            D[a, b] = form.form(*jets[a], *jets[b], wdict)
    D *= basis.dx
    return D


@numba.njit(cache=True)
def _pattern(loc_nodes, counts, nnodes):
    """Node-pair sparsity pattern (CSR) of the cells' local functions."""
    nb, nt = loc_nodes.shape
    # node -> cells incidence
    cnt = np.zeros(nnodes + 1, dtype=np.int64)
    for e in range(nt):
        for k in range(counts[e]):
            cnt[loc_nodes[k, e] + 1] += 1
    for i in range(nnodes):
        cnt[i + 1] += cnt[i]
    cells = np.empty(cnt[nnodes], dtype=np.int64)
    fill = np.empty(nnodes, dtype=np.int64)
    for i in range(nnodes):
        fill[i] = cnt[i]
    for e in range(nt):
        for k in range(counts[e]):
            n = loc_nodes[k, e]
            cells[fill[n]] = e
            fill[n] += 1
    mark = np.full(nnodes, -1, dtype=np.int64)
    indptr = np.zeros(nnodes + 1, dtype=np.int64)
    for r in range(nnodes):
        c = 0
        for p in range(cnt[r], cnt[r + 1]):
            e = cells[p]
            for k in range(counts[e]):
                n = loc_nodes[k, e]
                if mark[n] != r:
                    mark[n] = r
                    c += 1
        indptr[r + 1] = indptr[r] + c
    indices = np.empty(indptr[nnodes], dtype=np.int64)
    for i in range(nnodes):
        mark[i] = -1
    for r in range(nnodes):
        pos = indptr[r]
        for p in range(cnt[r], cnt[r + 1]):
            e = cells[p]
            for k in range(counts[e]):
                n = loc_nodes[k, e]
                if mark[n] != r:
                    mark[n] = r
                    indices[pos] = n
                    pos += 1
        for i in range(indptr[r] + 1, indptr[r + 1]):  # insertion sort of the row
            v = indices[i]
            j = i
            while j > indptr[r] and indices[j - 1] > v:
                indices[j] = indices[j - 1]
                j -= 1
            indices[j] = v
    return indptr, indices


@numba.njit(cache=True)
def _accumulate(loc_nodes, counts, V, G, D, ncomp, indptr, indices, out):
    """out[pos(l, k), cv, cu] += sum_q sum_ts S_k[t] D[(cu,t),(cv,s)] S_l[s]."""
    nb, nt = loc_nodes.shape
    dim = G.shape[1]
    nq = V.shape[2]
    ntj = 1 + dim
    S = np.empty((nb, ntj))
    P = np.empty((nb, ncomp, ntj, ncomp))
    Lb = np.empty((nb, nb, ncomp, ncomp))
    for e in range(nt):
        n = counts[e]
        for k in range(n):
            for l in range(n):
                for cv in range(ncomp):
                    for cu in range(ncomp):
                        Lb[k, l, cv, cu] = 0.0
        for q in range(nq):
            for k in range(n):
                S[k, 0] = V[k, e, q]
                for d in range(dim):
                    S[k, 1 + d] = G[k, d, e, q]
            for k in range(n):
                for cu in range(ncomp):
                    for cv in range(ncomp):
                        for s in range(ntj):
                            v = 0.0
                            for t in range(ntj):
                                v += S[k, t] * D[cu * ntj + t, cv * ntj + s, e, q]
                            P[k, cv, s, cu] = v
            for k in range(n):
                for l in range(n):
                    for cv in range(ncomp):
                        for cu in range(ncomp):
                            v = 0.0
                            for s in range(ntj):
                                v += S[l, s] * P[k, cv, s, cu]
                            Lb[k, l, cv, cu] += v
        for l in range(n):
            row = loc_nodes[l, e]
            a = indptr[row]
            b = indptr[row + 1]
            for k in range(n):
                col = loc_nodes[k, e]
                lo, hi = a, b
                while lo < hi:  # binary search of the column in the row
                    mid = (lo + hi) // 2
                    if indices[mid] < col:
                        lo = mid + 1
                    else:
                        hi = mid
                pos = lo
                for cv in range(ncomp):
                    for cu in range(ncomp):
                        out[pos, cv, cu] += Lb[k, l, cv, cu]


def node_pattern(basis):
    """The node-pair CSR pattern of a basis (cached on it)."""
    if getattr(basis, "_pattern", None) is None:
        basis._pattern = _pattern(basis._loc_nodes, basis._counts,
                                  basis.mesh.nvertices)
    return basis._pattern


def assemble_bilinear(form, basis, **kwargs):
    """COO triplets of a bilinear form on a MeshfreeBasis (the fast path).

    Returns what ``BilinearForm._assemble`` returns: ``(indices, data, shape,
    local_shape)`` with ``local_shape=None`` (no elemental matrices).
    """
    wdict = FormExtraParams({
        **basis.default_parameters(),
        **form._normalize_asm_kwargs(kwargs, basis),
    })
    D = jet_matrix(form, basis, wdict)
    indptr, indices = node_pattern(basis)
    nc = basis.ncomp
    out = np.zeros((len(indices), nc, nc))
    _accumulate(basis._loc_nodes, basis._counts, basis._V, basis._G, D, nc,
                indptr, indices, out)
    rnode = np.repeat(np.arange(basis.mesh.nvertices), np.diff(indptr))
    nd = basis.dofs.nodal_dofs
    rows = np.concatenate([nd[cv][rnode] for cv in range(nc) for cu in range(nc)])
    cols = np.concatenate([nd[cu][indices] for cv in range(nc) for cu in range(nc)])
    data = np.concatenate([out[:, cv, cu] for cv in range(nc) for cu in range(nc)])
    return np.array([rows, cols]), data, (basis.N, basis.N), None


_generic_assemble = BilinearForm._assemble


def _assemble(self, ubasis, vbasis=None, **kwargs):
    from .basis import MeshfreeBasis
    if (_STATE["enabled"] and isinstance(ubasis, MeshfreeBasis)
            and (vbasis is None or vbasis is ubasis)
            and np.dtype(self.dtype) == np.float64):
        logger.debug("meshfree fast path for '%s'", self.form.__name__)
        return assemble_bilinear(self, ubasis, **kwargs)
    return _generic_assemble(self, ubasis, vbasis, **kwargs)


_assemble.__doc__ = _generic_assemble.__doc__
_assemble.__wrapped__ = _generic_assemble
BilinearForm._assemble = _assemble
