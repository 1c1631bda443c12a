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
matrix's sparsity pattern (node-pair blocks, computed once per basis and kept
here, in a weak dictionary keyed by the basis' read-only
:class:`~skfem_meshfree.layout.CellLayout`).

Linear forms take the same route (``LinearForm._assemble`` wrapped; the form
called on the unit jets of ``v``, see "linear forms" below); their entries
keep scikit-fem's layout and equal its values to round-off.

It is installed by wrapping ``BilinearForm._assemble``: a call whose trial
basis is a :class:`~skfem_meshfree.layout.LayoutBasis` (a
:class:`~skfem_meshfree.MeshfreeBasis` or
:class:`~skfem_meshfree.MeshfreeFacetBasis`; test basis the same or omitted,
real dtype) goes here; every other call goes to scikit-fem unchanged.
``BilinearForm.coo_data`` (what ``asm`` calls) and ``BilinearForm.assemble``
are wrapped too, so that they return the fast path's block itself, a
:class:`~skfem_meshfree.coo.PatternCOO`: its CSR matrix comes straight from the
pattern, and ``asm(form, [fe_basis, mf_basis])`` adds the blocks' CSR matrices
instead of stacking and re-sorting their triplets (:mod:`skfem_meshfree.coo`).
``set_fast_assembly(False)`` switches it off (the generic path gives the same
matrix to round-off; a test checks it).  Forms must use ``u``, ``grad(u)``
(and helpers built on them, ``div``, ``sym_grad``, ...): a form that reads
second or higher derivatives (``hess``/``dd``, ``grad3``, ...) raises
:class:`MeshfreeDerivativeError`, on either path.

Guards of the dispatch:

- *Bilinearity*, checked once per form function and basis (the verdict is
  cached in weak dictionaries, so neither is kept alive): the form is evaluated
  on a random combination of unit jets for ``u`` and for ``v`` and compared
  with the contraction of :math:`D`.  A mismatch (e.g. ``np.maximum(u, 0) * v``)
  sends the form to scikit-fem's generic path with a
  :class:`NonBilinearFormWarning`.  A form whose bilinearity depends on the
  values in ``w`` is judged on the first call's values.
- *Elemental matrices* (``form.elemental(basis)``, then ``.tolocal()``) always
  come from the generic path: the fast path has no per-cell matrices.
  (``form.coo_data``, the alias that ``asm`` calls, keeps the fast path.)
- *scikit-fem's private API* it relies on (``BilinearForm._assemble``'s
  signature and return value, ``COOData``'s fields and ``Form.coo_data``,
  ``Form._normalize_asm_kwargs``,
  ``FormExtraParams``, ``DiscreteField(value, grad)``) is pinned to
  ``scikit-fem>=12,<13`` and checked by ``tests/test_dispatch.py``.
"""
import logging
import sys
import warnings
import weakref

import numba
import numpy as np
from skfem.assembly.form.bilinear_form import BilinearForm
from skfem.assembly.form.coo_data import COOData
from skfem.assembly.form.form import FormExtraParams
from skfem.assembly.form.linear_form import LinearForm
from skfem.element import DiscreteField

from ._csr import lower_bound, row_ranges, sort_run
from ._threads import default_threads
from .coo import PatternCOO
from .errors import MeshfreeDerivativeError, NonBilinearFormWarning
from .layout import LayoutBasis

logger = logging.getLogger(__name__)

_STATE = {"enabled": True}

#: the derivatives a DiscreteField can carry that a MeshfreeBasis does not give
HIGHER_DERIVATIVES = ("hess", "grad3", "grad4", "grad5", "grad6")
#: relative tolerance of the bilinearity check
BILINEAR_RTOL = 1e-10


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


def _jet_combination(coef, basis):
    r"""The field :math:`\sum_\alpha c_\alpha e_\alpha`, ``coef`` (nj, ncells, nq)
    in the order of :func:`unit_jets`."""
    nc, dim = basis.ncomp, basis.mesh.dim()
    c = coef.reshape((nc, 1 + dim) + coef.shape[1:])
    if nc == 1:
        return DiscreteField(c[0, 0], c[0, 1:])
    return DiscreteField(c[:, 0], c[:, 1:])


def check_bilinear(form, basis, D, wdict, seed=0):
    r"""Whether ``form`` is bilinear on ``basis``: ``(ok, detail)``.

    Evaluates the form on random combinations :math:`u = \sum a_\alpha
    e_\alpha`, :math:`v = \sum b_\beta e_\beta` (independent coefficients,
    uniform in [-1, 1], at every point) and compares with
    :math:`\sum a_\alpha D_{\alpha\beta} b_\beta` (``D`` from :func:`jet_matrix`,
    point measure included), pointwise, to ``BILINEAR_RTOL`` of
    :math:`\max|D| \sum|a| \sum|b|`.  One form call and :math:`O(n_j^2)` work
    per point.
    """
    rng = np.random.default_rng(seed)
    nj = D.shape[0]
    dx = basis.dx
    a = rng.uniform(-1.0, 1.0, (nj,) + dx.shape)
    b = rng.uniform(-1.0, 1.0, (nj,) + dx.shape)
    with np.errstate(all="ignore"):
        try:
            lhs = form.form(_jet_combination(a, basis), _jet_combination(b, basis), wdict)
            lhs = np.broadcast_to(np.asarray(lhs, dtype=np.float64) * dx, dx.shape)
        except Exception as exc:  # noqa: BLE001 - any failure means: not verified
            return False, (f"it raised {type(exc).__name__} ({exc}) on a random "
                           "combination of unit jets")
        rhs = np.einsum("ab...,a...,b...->...", D, a, b)
        # a bound of sum |a_i D_ij b_j| that needs no copy of D
        scale = (np.maximum(D.max(axis=(0, 1)), -D.min(axis=(0, 1)))
                 * np.abs(a).sum(axis=0) * np.abs(b).sum(axis=0))
        err = np.abs(lhs - rhs)
        tol = BILINEAR_RTOL * (scale + np.abs(lhs)) + 1e-14 * scale.max(initial=0.0)
        bad = ~(err <= tol)  # NaN counts as a mismatch
    if bad.any():
        rel = float(np.nanmax(err / np.maximum(scale, np.finfo(float).tiny)))
        return False, (f"at {int(bad.sum())} of {bad.size} integration points its value "
                       f"differs from the jet contraction (largest relative "
                       f"difference {rel:.2g})")
    return True, ""


@numba.njit(cache=True, nogil=True)
def _incidence(loc_nodes, counts, nnodes):
    """Node -> cells incidence of the cells' local functions, CSR: ``cells[
    cnt[n]:cnt[n+1]]`` (ascending) are the cells that hold node ``n``."""
    nb, nt = loc_nodes.shape
    cnt = np.zeros(nnodes + 1, dtype=np.int64)
    for e in range(nt):
        for k in range(counts[e]):
            cnt[loc_nodes[k, e] + 1] += 1
    for i in range(nnodes):
        cnt[i + 1] += cnt[i]
    cells = np.empty(cnt[nnodes], dtype=np.int64)
    fill = cnt[:-1].copy()
    for e in range(nt):
        for k in range(counts[e]):
            n = loc_nodes[k, e]
            cells[fill[n]] = e
            fill[n] += 1
    return cnt, cells


@numba.njit(cache=True, nogil=True)
def _pattern_rows(loc_nodes, counts, cnt, cells, rlo, rhi, indptr, indices):
    """Rows ``rlo:rhi`` of the node-pair pattern: without ``indices`` (an
    empty array) each row's count into ``indptr[r + 1]``; with it, the row's
    nodes, ascending, into ``indices[indptr[r]:indptr[r + 1]]``."""
    fill = len(indices) > 0
    mark = np.full(len(cnt) - 1, -1, dtype=np.int64)
    for r in range(rlo, rhi):
        c = 0
        for p in range(cnt[r], cnt[r + 1]):
            e = cells[p]
            for k in range(counts[e]):
                n = loc_nodes[k, e]
                if mark[n] != r:
                    mark[n] = r
                    if fill:
                        indices[indptr[r] + c] = n
                    c += 1
        if fill:
            sort_run(indices, indptr[r], indptr[r] + c)
        else:
            indptr[r + 1] = c


def _pattern(loc_nodes, counts, nnodes, threads=None):
    """Node-pair sparsity pattern (CSR) of the cells' local functions, each
    row's nodes ascending: two passes over ranges of rows (of about equal
    incidence), one per thread; the result does not depend on the threads."""
    from concurrent.futures import ThreadPoolExecutor

    cnt, cells = _incidence(loc_nodes, counts, nnodes)
    threads = max(1, default_threads() if threads is None else int(threads))
    bounds = row_ranges(cnt, threads)
    indptr = np.zeros(nnodes + 1, dtype=np.int64)

    def each(indices):
        if len(bounds) == 1:
            _pattern_rows(loc_nodes, counts, cnt, cells, 0, nnodes, indptr, indices)
            return
        with ThreadPoolExecutor(max_workers=len(bounds)) as pool:
            for f in [pool.submit(_pattern_rows, loc_nodes, counts, cnt, cells, lo, hi,
                                  indptr, indices) for lo, hi in bounds]:
                f.result()

    each(np.zeros(0, dtype=np.int64))  # the row counts
    np.cumsum(indptr, out=indptr)
    indices = np.empty(indptr[-1], dtype=np.int64)
    if len(indices):
        each(indices)
    return indptr, indices


@numba.njit(cache=True, nogil=True)
def _accumulate_rows(loc_nodes, counts, V, G, D, ncomp, indptr, indices, out, cells,
                     rlo, rhi):
    """out[pos(l, k), cv, cu] += sum_q sum_ts S_k[t] D[(cu,t),(cv,s)] S_l[s], for
    the cells ``cells`` (ascending) and the rows (nodes) ``rlo:rhi`` only.

    The loops run with the local function innermost (contiguous, so they
    vectorize: 2x faster than with the jets innermost), each sum still taken
    in the order ``t``, then ``s``, as written above.  A cell's columns are
    found by walking its row of the pattern where they ascend (the layout's
    unions do), by bisection where they do not."""
    nb = loc_nodes.shape[0]
    dim = G.shape[1]
    nq = V.shape[2]
    ntj = 1 + dim
    St = np.zeros((ntj, nb))
    P = np.zeros((ncomp, ntj, ncomp, nb))
    Lb = np.empty((ncomp, ncomp, nb, nb))
    tmp = np.empty(nb)
    for e in cells:
        n = counts[e]
        mine = False
        for l in range(n):
            row = loc_nodes[l, e]
            if rlo <= row < rhi:
                mine = True
        if not mine:
            continue
        for cv in range(ncomp):
            for cu in range(ncomp):
                for k in range(n):
                    for l in range(n):
                        Lb[cv, cu, k, l] = 0.0
        for q in range(nq):
            for k in range(n):
                St[0, k] = V[k, e, q]
            for d in range(dim):
                for k in range(n):
                    St[1 + d, k] = G[k, d, e, q]
            for cu in range(ncomp):  # P_k(cv, s, cu) = sum_t S_k[t] D[(cu,t),(cv,s)]
                for cv in range(ncomp):
                    for s in range(ntj):
                        for k in range(n):
                            P[cv, s, cu, k] = 0.0
                        for t in range(ntj):
                            dv = D[cu * ntj + t, cv * ntj + s, e, q]
                            for k in range(n):
                                P[cv, s, cu, k] += St[t, k] * dv
            for cv in range(ncomp):  # Lb(k, l) += sum_s S_l[s] P_k(cv, s, cu)
                for cu in range(ncomp):
                    for k in range(n):
                        for l in range(n):
                            tmp[l] = 0.0
                        for s in range(ntj):
                            p = P[cv, s, cu, k]
                            for l in range(n):
                                tmp[l] += St[s, l] * p
                        for l in range(n):
                            Lb[cv, cu, k, l] += tmp[l]
        for l in range(n):
            row = loc_nodes[l, e]
            if not (rlo <= row < rhi):
                continue
            a = indptr[row]
            b = indptr[row + 1]
            pos = a
            prev = -1
            for k in range(n):
                col = loc_nodes[k, e]
                if col > prev:  # ascending columns: walk on from the last one
                    while indices[pos] < col:
                        pos += 1
                else:  # bisection of the row
                    pos = lower_bound(indices, a, b, col)
                prev = col
                for cv in range(ncomp):
                    for cu in range(ncomp):
                        out[pos, cv, cu] += Lb[cv, cu, k, l]


def _accumulate(loc_nodes, counts, V, G, D, ncomp, indptr, indices, out, threads=None):
    """out[pos(l, k), cv, cu] += sum_q sum_ts S_k[t] D[(cu,t),(cv,s)] S_l[s].

    With several ``threads`` each takes a range of rows (nodes, of about equal
    pattern entries) and the cells that touch it, in ascending order, and adds
    only into its rows (a cell on the edge of two ranges has its cell matrix
    computed by both, each for its own rows).  Every entry of ``out`` so
    receives its cells' terms in ascending cell order, by the same operations,
    as one thread adding cell by cell: the result does not depend on the
    thread count, to the last bit.
    """
    from concurrent.futures import ThreadPoolExecutor

    nb, nt = loc_nodes.shape
    if nt == 0:
        return
    nrows = len(indptr) - 1
    threads = max(1, default_threads() if threads is None else int(threads))
    args = (loc_nodes, counts, V, G, D, ncomp, indptr, indices, out)
    if threads == 1 or nt < 2 * threads:
        _accumulate_rows(*args, np.arange(nt), 0, nrows)
        return
    # padding repeats a cell's first node, so these are the cells' node ranges
    cmin, cmax = loc_nodes.min(axis=0), loc_nodes.max(axis=0)
    with ThreadPoolExecutor(max_workers=threads) as pool:
        futs = [pool.submit(_accumulate_rows, *args,
                            np.flatnonzero((cmax >= lo) & (cmin < hi)), lo, hi)
                for lo, hi in row_ranges(indptr, threads)]
        for f in futs:
            f.result()


#: layout -> its node-pair pattern, kept while the layout (its basis) lives
_PATTERNS = weakref.WeakKeyDictionary()


def node_pattern(basis):
    """The node-pair CSR pattern of a basis (cached here, per layout)."""
    lay = basis.layout
    pat = _PATTERNS.get(lay)
    if pat is None:
        pat = _PATTERNS[lay] = _pattern(lay.loc_nodes, lay.counts, basis.mesh.nvertices)
    return pat


def _parameters(form, basis, kwargs):
    """The forms' ``w``, as scikit-fem builds it."""
    return FormExtraParams({
        **basis.default_parameters(),
        **form._normalize_asm_kwargs(kwargs, basis),
    })


def _contract(basis, D):
    """The contraction of ``D`` with the basis' functions, as a
    :class:`~skfem_meshfree.coo.PatternCOO` on the node-pair pattern."""
    indptr, indices = node_pattern(basis)
    nc = basis.ncomp
    lay = basis.layout
    out = np.zeros((len(indices), nc, nc))
    _accumulate(lay.loc_nodes, lay.counts, lay.V, lay.G, D, nc, indptr, indices, out)
    nd = np.ascontiguousarray(basis.dofs.nodal_dofs, dtype=np.int64)
    if nd.shape != (nc, basis.mesh.nvertices):
        raise NotImplementedError(
            f"the meshfree fast path needs one DOF per component and node (nodal DOFs "
            f"{nd.shape}, expected {(nc, basis.mesh.nvertices)}).")
    return PatternCOO(indptr, indices, out, nd, (basis.N, basis.N))


def assemble_bilinear(form, basis, **kwargs):
    """COO triplets of a bilinear form on a MeshfreeBasis (the fast path).

    Returns what ``BilinearForm._assemble`` returns: ``(indices, data, shape,
    local_shape)`` with ``local_shape=None`` (no elemental matrices).  No
    checks: ``asm`` goes through the guarded dispatch (module docstring).
    """
    wdict = _parameters(form, basis, kwargs)
    return _contract(basis, jet_matrix(form, basis, wdict)).astuple() + (None,)


# -- the dispatch ---------------------------------------------------------------

#: basis -> {form function -> (bilinear, detail)}, weak on both keys
_VERDICTS = weakref.WeakKeyDictionary()


def _verdict_cache(form, basis):
    """The verdict dictionary of ``basis`` and the key of ``form`` in it, or
    ``(None, None)`` where either cannot be weakly referenced."""
    try:
        table = _VERDICTS.get(basis)
        if table is None:
            table = _VERDICTS[basis] = weakref.WeakKeyDictionary()
    except TypeError:
        return None, None
    for key in (form.form, form):
        try:
            weakref.ref(key)
            hash(key)
        except TypeError:
            continue
        return table, key
    return None, None


class _Missing:
    """Stands in for a derivative a MeshfreeBasis lacks when a failed form is
    probed: any use of it raises :class:`_MissingUsed`."""

    def __init__(self, name):
        self._name = name

    def _used(self, *args, **kwargs):
        raise _MissingUsed(self._name)

    __array_ufunc__ = __array_function__ = _used  # numpy operations on it

    def __getattr__(self, attr):
        if attr.startswith("__") and attr.endswith("__"):
            raise AttributeError(attr)
        self._used()

    __array__ = __getitem__ = __iter__ = __len__ = __float__ = __neg__ = _used
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _used
    __truediv__ = __rtruediv__ = __matmul__ = __rmatmul__ = __pow__ = _used


class _MissingUsed(Exception):
    pass


def _probe(basis):
    """Arguments for the form from ``basis``: for a MeshfreeBasis a field of
    ones whose higher derivatives are :class:`_Missing`."""
    if not isinstance(basis, LayoutBasis):
        return basis.basis[0]
    f = _jet_combination(np.ones((basis.ncomp * (1 + basis.mesh.dim()),) + basis.dx.shape),
                         basis)
    return (DiscreteField(np.asarray(f), f.grad,
                          **{k: _Missing(k) for k in HIGHER_DERIVATIVES}),)


def _raise_if_missing_derivatives(exc, form, ubasis, vbasis, kwargs):
    """After ``form`` raised ``exc`` on ``ubasis``/``vbasis``: if one of them is
    a MeshfreeBasis and the form reads a derivative it lacks, raise
    :class:`MeshfreeDerivativeError` from ``exc``; otherwise return."""
    vbasis = ubasis if vbasis is None else vbasis
    if not (isinstance(ubasis, LayoutBasis) or isinstance(vbasis, LayoutBasis)):
        return
    try:
        form.form(*_probe(ubasis), *_probe(vbasis), _parameters(form, ubasis, dict(kwargs)))
    except _MissingUsed as used:
        name = getattr(form.form, "__name__", "form")
        raise MeshfreeDerivativeError(
            f"form '{name}' uses '{used.args[0]}' of its arguments on a MeshfreeBasis, but "
            "meshfree bases have no second (or higher) derivatives here: they give values "
            "and first derivatives only (u, grad(u) and what skfem.helpers builds from "
            "them: div, curl, sym_grad, ...); hess/dd and grad3... are not available"
        ) from exc
    except Exception:  # noqa: BLE001 - the probe failed otherwise: keep exc
        return


def _generic(form, ubasis, vbasis, kwargs):
    """scikit-fem's generic path, with a clear error for missing derivatives."""
    try:
        return _generic_assemble(form, ubasis, vbasis, **kwargs)
    except Exception as exc:
        _raise_if_missing_derivatives(exc, form, ubasis, vbasis, kwargs)
        raise


def _fast(form, basis, kwargs):
    """The fast path, or ``None`` when the form is not bilinear (warned)."""
    table, key = _verdict_cache(form, basis)
    verdict = None if table is None else table.get(key)
    if verdict is None or verdict[0]:
        wdict = _parameters(form, basis, kwargs)
        try:
            D = jet_matrix(form, basis, wdict)
        except Exception as exc:
            _raise_if_missing_derivatives(exc, form, basis, None, kwargs)
            raise
        if verdict is None:
            verdict = check_bilinear(form, basis, D, wdict)
            if table is not None:
                table[key] = verdict
    if verdict[0]:
        logger.debug("meshfree fast path for '%s'", getattr(form.form, "__name__", "form"))
        return _contract(basis, D)
    warnings.warn(
        f"form '{getattr(form.form, '__name__', 'form')}' is not bilinear in (u, v) on "
        f"this MeshfreeBasis: {verdict[1]}. It is assembled by scikit-fem's generic path "
        "(one form call per pair of local functions; slow).", NonBilinearFormWarning,
        stacklevel=_caller_stacklevel())
    return None


def _caller_stacklevel():
    """``stacklevel`` of the first caller outside scikit-fem and this module."""
    frame, level = sys._getframe(2), 2  # the caller of the function that warns
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if not (name == __name__ or name == "skfem" or name.startswith("skfem.")):
            break
        frame, level = frame.f_back, level + 1
    return level


_generic_assemble = getattr(BilinearForm._assemble, "__wrapped__", BilinearForm._assemble)
_generic_elemental = getattr(BilinearForm.elemental, "__wrapped__", BilinearForm.elemental)


def _fast_block(form, ubasis, vbasis, kwargs):
    """The fast path's :class:`~skfem_meshfree.coo.PatternCOO` where it applies
    (a LayoutBasis, test basis the same or omitted, real dtype, a bilinear
    form), else ``None``."""
    if (isinstance(ubasis, LayoutBasis) and _STATE["enabled"]
            and (vbasis is None or vbasis is ubasis) and np.dtype(form.dtype) == np.float64):
        return _fast(form, ubasis, kwargs)
    return None


def _assemble(self, ubasis, vbasis=None, **kwargs):
    if isinstance(ubasis, LayoutBasis):
        out = _fast_block(self, ubasis, vbasis, kwargs)
        if out is not None:
            return out.astuple() + (None,)
        return _generic(self, ubasis, vbasis, kwargs)
    try:
        return _generic_assemble(self, ubasis, vbasis, **kwargs)
    except Exception as exc:
        if vbasis is not None:  # an FE trial basis with a meshfree test basis
            _raise_if_missing_derivatives(exc, self, ubasis, vbasis, kwargs)
        raise


def _bases_of(args, kwargs):
    """``(ubasis, vbasis, other kwargs)`` of a form call, the bases given by
    position or by keyword."""
    rest = dict(kwargs)
    ubasis = args[0] if args else rest.pop("ubasis", None)
    vbasis = args[1] if len(args) > 1 else rest.pop("vbasis", None)
    return ubasis, vbasis, rest


def _coo_data(self, *args, **kwargs):
    ubasis, vbasis, rest = _bases_of(args, kwargs)
    if isinstance(ubasis, LayoutBasis):
        out = _fast_block(self, ubasis, vbasis, rest)
        return out if out is not None else COOData(*_generic(self, ubasis, vbasis, rest))
    return COOData(*self._assemble(*args, **kwargs))


def _assemble_matrix(self, *args, **kwargs):
    assert self.form is not None
    out = _coo_data(self, *args, **kwargs)
    # a block made here and dropped: its CSR may keep the block's value array
    return out._tocsr(copy=False) if isinstance(out, PatternCOO) else out.tocsr()


def _elemental(self, *args, **kwargs):
    ubasis, vbasis, rest = _bases_of(args, kwargs)
    if isinstance(ubasis, LayoutBasis):
        return COOData(*_generic(self, ubasis, vbasis, rest))
    return _generic_elemental(self, *args, **kwargs)


_assemble.__doc__ = _generic_assemble.__doc__
_assemble.__wrapped__ = _generic_assemble
_elemental.__doc__ = ((_generic_elemental.__doc__ or "")
                      + "\n\n(On a MeshfreeBasis: scikit-fem's generic path, which has them.)")
_elemental.__wrapped__ = _generic_elemental
BilinearForm._assemble = _assemble
BilinearForm.elemental = _elemental
# the COO block itself (a PatternCOO, summed as CSR: skfem_meshfree.coo) for
# what ``asm`` and ``form.assemble`` call
_generic_coo_data = getattr(BilinearForm.coo_data, "__wrapped__", BilinearForm.coo_data)
_generic_matrix = getattr(BilinearForm.assemble, "__wrapped__", BilinearForm.assemble)
_coo_data.__doc__, _coo_data.__wrapped__ = _generic_coo_data.__doc__, _generic_coo_data
_assemble_matrix.__doc__, _assemble_matrix.__wrapped__ = _generic_matrix.__doc__, _generic_matrix
BilinearForm.coo_data = _coo_data
BilinearForm.assemble = _assemble_matrix


# -- linear forms ------------------------------------------------------------------
#
# A linear form is, at every point, a linear function of the jet of v:
# l(v)(x_g) = sum_b c_b(x_g) v_b with c_b = l(e_b), so it is called on the
# (ncomp (1 + dim)) unit jets (3 calls for a 2D scalar field, against one per
# local function, 16 for n = 1, c = 2, on scikit-fem's path) and contracted with
# the shape functions in numba.  The entries keep scikit-fem's layout (one per
# local function and cell, local function by local function), so elemental
# vectors and the COO sums of several bases are unchanged; the values equal the
# generic path's to round-off (c_b carries the point measure, so the product
# is rounded in another order: 1e-16 relative per entry).  Guarded like the
# bilinear path: a form that is not linear in v (a random combination of unit
# jets against the contraction) or that fails on the jets goes to scikit-fem's
# generic path, quietly (that path gives what it gave before).

#: basis -> {form function -> (linear, detail)}, weak on both keys
_LINEAR_VERDICTS = weakref.WeakKeyDictionary()


@numba.njit(cache=True, nogil=True)
def _contract_linear(counts, V, G, C, ncomp, out):
    """out[ncomp k + cv, e] = sum_q sum_s C[cv (1 + dim) + s, e, q] S_k[s](e, q)."""
    nt = V.shape[1]
    dim = G.shape[1]
    nq = V.shape[2]
    ntj = 1 + dim
    for e in range(nt):
        for k in range(counts[e]):
            for cv in range(ncomp):
                acc = 0.0
                for q in range(nq):
                    v = C[cv * ntj, e, q] * V[k, e, q]
                    for d in range(dim):
                        v += C[cv * ntj + 1 + d, e, q] * G[k, d, e, q]
                    acc += v
                out[ncomp * k + cv, e] = acc


def jet_vector(form, basis, wdict):
    r""":math:`c_\beta = l(e_\beta)` times the point measure, (nj, ncells, nq)."""
    jets = unit_jets(basis)
    dx = basis.dx
    C = np.empty((len(jets),) + dx.shape)
    for b, jet in enumerate(jets):
        C[b] = np.broadcast_to(np.asarray(form.form(*jet, wdict), dtype=np.float64), dx.shape)
    C *= dx
    return C


def check_linear(form, basis, C, wdict, seed=0):
    """Whether ``form`` is linear in ``v`` on ``basis``: ``(ok, detail)``, as
    :func:`check_bilinear` (one form call on a random combination of unit
    jets, compared pointwise with the contraction of ``C``)."""
    rng = np.random.default_rng(seed)
    nj = C.shape[0]
    dx = basis.dx
    b = rng.uniform(-1.0, 1.0, (nj,) + dx.shape)
    with np.errstate(all="ignore"):
        try:
            lhs = form.form(_jet_combination(b, basis), wdict)
            lhs = np.broadcast_to(np.asarray(lhs, dtype=np.float64) * dx, dx.shape)
        except Exception as exc:  # noqa: BLE001 - any failure means: not verified
            return False, f"it raised {type(exc).__name__} ({exc})"
        rhs = np.einsum("a...,a...->...", C, b)
        scale = np.abs(C).max(axis=0) * np.abs(b).sum(axis=0)
        err = np.abs(lhs - rhs)
        tol = BILINEAR_RTOL * (scale + np.abs(lhs)) + 1e-14 * scale.max(initial=0.0)
        bad = ~(err <= tol)
    if bad.any():
        return False, f"not linear in v at {int(bad.sum())} of {bad.size} points"
    return True, ""


def _fast_linear(form, basis, kwargs):
    """COO triplets of a linear form by the jet contraction, or None (the
    form is not linear in v, or fails on the jets: the generic path)."""
    try:
        table = _LINEAR_VERDICTS.get(basis)
        if table is None:
            table = _LINEAR_VERDICTS[basis] = weakref.WeakKeyDictionary()
        key = form.form
        verdict = table.get(key)
    except TypeError:
        table = key = verdict = None
    if verdict is not None and not verdict[0]:
        return None
    wdict = _parameters(form, basis, kwargs)
    try:
        C = jet_vector(form, basis, wdict)
    except Exception:  # noqa: BLE001 - the generic path raises what it raises
        return None
    if verdict is None:
        verdict = check_linear(form, basis, C, wdict)
        if table is not None:
            try:
                table[key] = verdict
            except TypeError:
                pass
        if not verdict[0]:
            logger.debug("linear form '%s' takes the generic path: %s",
                         getattr(form.form, "__name__", "form"), verdict[1])
            return None
    lay = basis.layout
    nc = basis.ncomp
    out = np.zeros((nc * lay.loc_nodes.shape[0], lay.ncells))
    _contract_linear(lay.counts, lay.V, lay.G, C, nc, out)
    rows = np.asarray(basis.element_dofs).ravel()
    return np.array([rows]), out.ravel(), (basis.N,), (basis.Nbfun,)


_generic_linear = getattr(LinearForm._assemble, "__wrapped__", LinearForm._assemble)


def _assemble_linear(self, ubasis, vbasis=None, **kwargs):
    if (isinstance(ubasis, LayoutBasis) and vbasis is None and _STATE["enabled"]
            and np.dtype(self.dtype) == np.float64):
        out = _fast_linear(self, ubasis, kwargs)
        if out is not None:
            return out
    return _generic_linear(self, ubasis, vbasis, **kwargs)


_assemble_linear.__doc__ = _generic_linear.__doc__
_assemble_linear.__wrapped__ = _generic_linear
LinearForm._assemble = _assemble_linear
