r"""The coupled FE / RK shape functions of a zone at points, eq. (3).

At a point :math:`\mathbf{x}` of element :math:`e` of a meshfree zone

.. math::

    u^h(\mathbf{x}) = \sum_{I \in \text{particles}} \tilde\Psi_I(\mathbf{x}) d_I
                    + \sum_{J \in \text{FE nodes of } e} \Phi_J(\mathbf{x}) d_J ,

with the particle functions of eq. (4) (:mod:`.rk`).  :class:`CoupledShapeFunctions`
evaluates both sums (:meth:`~CoupledShapeFunctions.solve`), refuses points
where the reproducing conditions cannot be met (:class:`InconsistentMomentError`,
with the smallest support that works there), and gives the merged CSR table by
point that the layout, the point table and the nodal transform read, with
point or smoothed (eq. 15) gradients.

Orientation: everything here is point-major: points ``x`` and local
coordinates ``local`` are ``(npts, dim)``, gradients ``(nentries, dim)``.
"""
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from ..errors import InconsistentMomentError, SupportTooLargeError
from ..neighbours import (
    estimate_kept_pairs,
    estimate_neighbour_memory,
    find_neighbours_in_cells,
    memory_limit,
)
from ..tables import merge_by_point
from .moments import monomial_exponents
from .rk import coupled_shape_functions
from .smoothed import SmoothedCells, smoothed_gradients
from .windows import parse_kernel

#: Bytes per (point, local function) pair and per component of what a basis
#: keeps: its value, gradient and node (:meth:`CoupledShapeFunctions.check_memory`
#: multiplies it by 2 + dim).
KEPT_BYTES = 8
#: Largest accepted violation of the reproducing conditions, ``|M c - b|``.
CONSISTENCY_TOL = 1e-8
#: Largest accepted error of the reproduced gradients (relative, see
#: :meth:`CoupledShapeFunctions.gradient_errors`) where the moment matrix is
#: singular.
GRADIENT_TOL = 1e-6


@dataclass
class CoupledTerms:
    r"""The two sums of eq. (3) at ``npts`` points, each a CSR table by point.

    Attributes
    ----------
    pptr, pnbr : ndarray
        Particles seen by point g: ``pnbr[pptr[g]:pptr[g+1]]`` (indices into
        ``zone.particles``).
    psi, dpsi : ndarray, (n,), (n, dim)
        :math:`\tilde\Psi_I` and its gradient (width 0 without gradients).
    fptr, fnod : ndarray
        FE nodes of the containing element (global node ids).
    fphi, fdphi : ndarray, (n,), (n, dim)
        :math:`\Phi_J` and its gradient (NaN where solved without gradients).
    resid : ndarray, (npts,)
        Residual of the reproducing conditions.
    rank : ndarray, (npts,)
        Numerical rank of each moment matrix.
    """

    pptr: np.ndarray
    pnbr: np.ndarray
    psi: np.ndarray
    dpsi: np.ndarray
    fptr: np.ndarray
    fnod: np.ndarray
    fphi: np.ndarray
    fdphi: np.ndarray
    resid: np.ndarray
    rank: np.ndarray


#: The former name of :class:`CoupledTerms` (kept for one release).
Eq3Terms = CoupledTerms


class CoupledShapeFunctions:
    """Eq. (3) on a :class:`~skfem_meshfree.zones.Zone` for order n and a kernel.

    Parameters
    ----------
    zone : Zone
    order : int
        Reproducing order n (0, 1, 2).
    kernel : str
        A name of :data:`~skfem_meshfree.shape.windows.KERNELS`.
    """

    def __init__(self, zone, order, kernel="cubic"):
        self.zone = zone
        self.order = int(order)
        self.kernel = kernel
        self.kind, self.spherical = parse_kernel(kernel)
        self.nmono = len(monomial_exponents(zone.dim, self.order))
        self._cell_has_fe = None

    # -- eq. (3) ----------------------------------------------------------------

    def solve(self, x, cells, local, support=None, gradient=True):
        """Both sums of eq. (3) at points ``x`` in ``cells`` (local coordinates
        ``local``) for a normalized ``support`` (default the zone's):
        :class:`CoupledTerms`, unchecked."""
        z = self.zone
        # the zone's own radii (the same array every call: its search trees are kept)
        a = z.a if support is None or support == z.support else support * z.h
        support = z.support if support is None else support
        # the particles whose support holds each point (eq. 4)
        try:
            pptr, pnbr = find_neighbours_in_cells(x, cells, z.mesh, z.xp, a, self.spherical)
        except SupportTooLargeError as err:
            raise self._support_too_large(err, x, cells, support) from None
        # the FE nodes of the containing element and their functions (eq. 1)
        fptr, fnod, fphi, fdphi = self.fe_terms(cells, local, gradient)
        # the particle functions that complete the reproducing conditions (eq. 2, 4)
        psi, dpsi, rank, resid = coupled_shape_functions(
            x, support * z.cell_diameter(cells), pptr, pnbr, z.xp, a, fptr, fnod, z.xf,
            fphi, fdphi, self.order, self.kind, self.spherical, gradient)
        return CoupledTerms(pptr, pnbr, psi, dpsi, fptr, fnod, fphi, fdphi, resid, rank)

    def fe_terms(self, cells, local, gradient=True):
        """FE nodes of each point's element and their functions, CSR by point:
        ``ptr, nodes, phi, dphi (n, dim)``.  Evaluated only at points whose
        element has FE nodes; without ``gradient`` the values alone (from the
        reference element: the same numbers, without the mapping) and ``dphi``
        NaN."""
        z = self.zone
        if self._cell_has_fe is None:  # once per zone: blocks call this many times
            self._cell_has_fe = z.is_fe[z.mesh.t].any(axis=0)
        some = np.nonzero(self._cell_has_fe[cells])[0]  # points whose cell has FE nodes
        fptr = np.zeros(len(cells) + 1, dtype=np.int64)
        if len(some) == 0:
            return (fptr, np.zeros(0, dtype=np.int64), np.zeros(0),
                    np.zeros((0, z.dim)))
        cs = cells[some]
        mask = z.is_fe[z.mesh.t[:, cs]].T  # (nsome, nloc)
        if gradient:
            phi, dphi = self._fe_functions(cs, local[some])
        else:
            phi = self._fe_values(local[some])
            dphi = np.full((phi.shape[0], z.dim, phi.shape[1]), np.nan)
        counts = np.zeros(len(cells), dtype=np.int64)
        counts[some] = mask.sum(axis=1)
        np.cumsum(counts, out=fptr[1:])
        fnod = z.mesh.t[:, cs].T[mask].astype(np.int64)
        return fptr, fnod, phi.T[mask], np.ascontiguousarray(np.moveaxis(dphi, 2, 0)[mask])

    def _fe_functions(self, cells, local):
        """FE functions of the cells' nodes at local points (npts, dim), shapes
        ``(nloc, npts)`` and ``(nloc, dim, npts)`` (scikit-fem's ``gbasis``)."""
        z = self.zone
        X = local.T[:, :, None]
        nloc = z.mesh.t.shape[0]
        phi = np.empty((nloc, len(cells)))
        dphi = np.empty((nloc, z.dim, len(cells)))
        for k in range(nloc):
            f = z.elem.gbasis(z.mapping, X, k, tind=cells)[0]
            phi[k] = f[:, 0]
            dphi[k] = f.grad[:, :, 0]
        return phi, dphi

    def _fe_values(self, local):
        """Values of the element's nodal functions at local points (npts, dim),
        ``(nloc, npts)``: the reference functions (for H1 elements the mapped
        value is the reference one)."""
        z = self.zone
        X = np.ascontiguousarray(local.T)
        nloc = z.mesh.t.shape[0]
        phi = np.empty((nloc, len(local)))
        for k in range(nloc):
            phi[k] = z.elem.lbasis(X, k)[0]
        return phi

    def checked(self, x, cells, local, gradient=True):
        """:meth:`solve` at the zone's support, refusing points where eq. (2)
        cannot be met, and (with gradients) points whose singular moment
        matrix gives gradients that do not reproduce degree n
        (:class:`InconsistentMomentError`)."""
        t = self.solve(x, cells, local, None, gradient)
        bad = np.nonzero(t.resid > CONSISTENCY_TOL)[0]
        if len(bad):
            self._raise_inconsistent(x, cells, t, bad)
        if gradient and self.order > 0:
            sing = np.nonzero(t.rank < self.nmono)[0]
            if len(sing):
                err = self.gradient_errors(x, cells, t, sing)
                gbad = err > GRADIENT_TOL
                if gbad.any():
                    self._raise_inconsistent(x, cells, t, sing[gbad],
                                             gradient_error=err[gbad])
        return t

    # -- what the bases read ----------------------------------------------------

    def evaluate(self, x, cells, local, gradient=True):
        """All nonzero shape functions at points ``x`` lying in ``cells``.

        Returns CSR by point: ``ptr``, global ``nodes``, values and gradients
        ``(nentries, dim)`` (width 0 without ``gradient``); particles first,
        then the FE nodes of the cell.  Raises :class:`InconsistentMomentError`
        where eq. (2) cannot be met.
        """
        t = self.checked(x, cells, local, gradient)
        dpsi, fdphi = (t.dpsi, t.fdphi) if gradient else (t.dpsi[:, :0], t.fdphi[:, :0])
        return merge_by_point(t.pptr, self.zone.particles[t.pnbr], t.psi, dpsi, t.fptr,
                              t.fnod, t.fphi, fdphi)

    def smoothed(self, x, cells, local, sm, vol):
        """Values at the points and gradients smoothed over their cells (eq. 15),
        from the shape functions at the cells' boundary quadrature points
        (``sm``, :class:`~skfem_meshfree.integration.Smoothing`); all points
        are evaluated in one pass, values only.  CSR by point like
        :meth:`evaluate`."""
        z = self.zone
        lb = sm.local if sm.local is not None else z.local_coordinates(sm.xb, sm.cells)
        t = self.checked(np.vstack([x, sm.xb]), np.concatenate([cells, sm.cells]),
                         np.vstack([local, lb]), False)
        return smoothed_gradients(len(x), t.pptr, t.pnbr, z.particles, t.psi, t.fptr,
                                  t.fnod, t.fphi, sm.ptr, sm.idx,
                                  np.ascontiguousarray(sm.nw), vol, z.mesh.nvertices)

    def smoothed_cells(self, x, cells, local, sm, vol, nq):
        """:meth:`smoothed` for points ``nq`` per cell, cell by cell, planned as
        the cells' layout (:class:`~.smoothed.SmoothedCells`: the
        numbers of :func:`~.smoothed.smoothed_cell_layout`,
        without the table by point), to be written where the caller says."""
        z = self.zone
        lb = sm.local if sm.local is not None else z.local_coordinates(sm.xb, sm.cells)
        t = self.checked(np.vstack([x, sm.xb]), np.concatenate([cells, sm.cells]),
                         np.vstack([local, lb]), False)
        return SmoothedCells(len(x) // nq, nq, t.pptr, t.pnbr, z.particles, t.psi, t.fptr,
                             t.fnod, t.fphi, sm.ptr, sm.idx, np.ascontiguousarray(sm.nw),
                             vol, z.mesh.nvertices)

    def matrices(self, x, cells, local, gradient=False):
        """Shape functions at points as CSR matrices over nodes, ``npts x
        nvertices``: values, and with ``gradient`` a list of one matrix per
        direction."""
        ptr, nodes, val, grad = self.evaluate(x, cells, local, gradient)
        shape = (len(x), self.zone.mesh.nvertices)
        V = csr_matrix((val, nodes, ptr), shape=shape)
        if not gradient:
            return V
        return V, [csr_matrix((grad[:, d], nodes, ptr), shape=shape)
                   for d in range(self.zone.dim)]

    # -- consistency ------------------------------------------------------------

    def gradient_errors(self, x, cells, t, pts):
        r"""Error of the reproduced gradients of :class:`CoupledTerms` ``t`` at
        points ``pts``: :math:`\max_{\alpha,k} |s \sum_I \partial_k N_I(x)\,
        ((x_I - x)/s)^\alpha - \delta_{\alpha, e_k}|` over the monomials of
        degree <= n, with ``s`` the containing cell's diameter (0 up to
        round-off when the gradients of every monomial are reproduced)."""
        dim = x.shape[1]
        exps = monomial_exponents(dim, self.order)
        s = self.zone.cell_diameter(cells[pts])
        S = np.zeros((len(pts), len(exps), dim))
        for ptr, idx, xs, dN in ((t.pptr, t.pnbr, self.zone.xp, t.dpsi),
                                 (t.fptr, t.fnod, self.zone.xf, t.fdphi)):
            lengths = ptr[pts + 1] - ptr[pts]
            if lengths.sum() == 0:
                continue
            row = np.repeat(np.arange(len(pts)), lengths)
            ent = (np.repeat(ptr[pts] - np.cumsum(lengths) + lengths, lengths)
                   + np.arange(lengths.sum()))
            rel = (xs[idx[ent]] - x[pts[row]]) / s[row, None]
            mono = np.prod(rel[:, None, :] ** exps[None, :, :], axis=2)  # (nent, m)
            sd = s[row, None] * dN[ent]  # (nent, dim)
            for a in range(len(exps)):
                for k in range(dim):
                    S[:, a, k] += np.bincount(row, weights=sd[:, k] * mono[:, a],
                                              minlength=len(pts))
        for k in range(dim):  # the exact gradient of ((y - x)/s)^e_k is 1/s along k
            unit = np.zeros(dim, dtype=np.int64)
            unit[k] = 1
            S[:, np.all(exps == unit, axis=1), k] -= 1.0
        return np.abs(S).reshape(len(pts), -1).max(axis=1)

    def consistent_with_support(self, x, cells, c, gradient=False):
        """Whether points ``x`` in ``cells`` are consistent (and, with
        ``gradient``, reproduce gradients) with normalized support ``c``."""
        cells = np.asarray(cells, dtype=np.int64)
        t = self.solve(x, cells, self.zone.local_coordinates(x, cells), c, gradient)
        ok = t.resid <= CONSISTENCY_TOL
        if gradient and self.order > 0:
            ok &= self.gradient_errors(x, cells, t, np.arange(len(x))) <= GRADIENT_TOL
        return ok

    def _raise_inconsistent(self, x, cells, t, bad, gradient_error=None):
        """:class:`InconsistentMomentError` for the points ``bad``, naming the
        first, what it sees and the smallest support that works there."""
        g = bad[0]
        support = self.zone.support
        grad = gradient_error is not None
        cmin = self._smallest_working_support(x[g], cells[g], grad)
        if cmin is None:
            hint = f"no support up to {support * 1.05 ** 59:.3g} works"
        else:
            what = "reproduces the gradients" if grad else "makes it consistent"
            hint = f"support >= {cmin:.3g} {what}"
            nice = self._working_support(x, cells, bad, cmin, grad)
            if nice is not None:
                which = (f"all {len(bad)} such points" if len(bad) <= 20000
                         else f"20000 of the {len(bad)} such points, sampled")
                hint += f" (e.g. support={nice:g}, which works at {which})"
        where = (f"x = {np.array2string(x[g], precision=6)} (element {cells[g]} of the "
                 f"meshfree zone, {len(bad)} such points in all)")
        if grad:
            raise InconsistentMomentError(
                f"The shape function gradients do not reproduce degree {self.order} at "
                f"{where}: its moment matrix is singular (rank {int(t.rank[g])} of "
                f"{self.nmono}) with support={support:g}, so the values are right but the "
                f"gradients are not (error {gradient_error[0]:.2e} relative). This happens "
                f"when particles sit exactly on their support's edge (box window, n = 2, "
                f"c = 3 on a uniform grid: on the boundary). At this point {hint}.")
        raise InconsistentMomentError(
            f"Reproducing conditions of order {self.order} cannot be met at "
            f"{where}: it sees {int(t.pptr[g + 1] - t.pptr[g])} "
            f"particle(s) and {int(t.fptr[g + 1] - t.fptr[g])} FE node(s) for "
            f"{self.nmono} monomial terms (residual {t.resid[g]:.2e}) with "
            f"support={support:g}. At this point {hint}; alternatively lower the order, "
            f"or use boundary='interface' so that fewer nodes are FE nodes.")

    def _working_support(self, x, cells, bad, cmin, gradient, tries=8):
        """A round support (one decimal) >= ``cmin`` that works at all points
        ``bad`` (at most 20000 of them tried), or None."""
        pts = bad[np.linspace(0, len(bad) - 1, min(len(bad), 20000)).astype(np.int64)]
        c = np.ceil(cmin * 10.0 - 1e-9) / 10.0
        for _ in range(tries):
            if self.consistent_with_support(x[pts], cells[pts], c, gradient).all():
                return float(c)
            c = np.ceil(c * 1.05 * 10.0) / 10.0
        return None

    def _smallest_working_support(self, x, cell, gradient=False):
        """Smallest normalized support at which one point is consistent."""
        for c in self.zone.support * 1.05 ** np.arange(1, 60):
            if self.consistent_with_support(x[None, :], np.array([cell]), c, gradient)[0]:
                return float(c)
        return None

    def check_memory(self, cells, points_per_cell):
        """Refuse the zone's support if the cell layout of ``points_per_cell``
        integration points in each of ``cells`` (what the basis keeps: values
        and gradients of every local function, :data:`KEPT_BYTES` per pair)
        would not fit in memory: :class:`SupportTooLargeError`, with a support
        that fits.

        The basis is built in blocks of cells (:mod:`skfem_meshfree.blocks`);
        each block's search checks its own transient lists (smoothing points
        included), so this checks what all blocks keep together, first.
        """
        z = self.zone
        cells = np.asarray(cells, dtype=np.int64)
        if len(cells) == 0 or len(z.xp) == 0:
            return
        per_pair = KEPT_BYTES * (2 + z.dim)

        def kept(c):
            return per_pair * estimate_kept_pairs(len(cells), points_per_cell, cells,
                                                  z.mesh, z.xp, c * z.h, self.spherical)

        nbytes, limit = kept(z.support), memory_limit()
        if nbytes <= limit:
            return
        lo, hi = 0.0, z.support
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if kept(mid) <= 0.5 * limit else (lo, mid)
        npts = points_per_cell * len(cells)
        fit = (f"support <= {lo:.3g} would fit (about half the limit)" if lo > 0 else
               "even the smallest support would not fit: use fewer cells")
        raise SupportTooLargeError(
            f"support={z.support:g} is too large for this zone: the basis would keep "
            f"about {nbytes / 1e9:.3g} GB of shape functions ({nbytes / per_pair:.3g} "
            f"point-function pairs at {npts:.0f} points, {nbytes / per_pair / npts:.0f} "
            f"functions per point), above the limit of {limit / 1e9:.3g} GB "
            f"(skfem_meshfree.neighbours.MEMORY_LIMIT, default half the memory); {fit}. "
            "Typical supports: 1.5-2.5 for order 1, 2.5-3.5 for order 2.",
            estimate=nbytes, pairs=nbytes / per_pair, limit=limit)

    def _support_too_large(self, err, x, cells, support):
        """:class:`SupportTooLargeError` naming the support that would fit (half
        the memory limit, found by bisection on the estimate)."""
        z = self.zone
        limit = memory_limit()
        npts = len(x)
        lo, hi = 0.0, support
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            if estimate_neighbour_memory(x, cells, z.mesh, z.xp, mid * z.h,
                                         self.spherical) <= 0.5 * limit:
                lo = mid
            else:
                hi = mid
        fit = (f"support <= {lo:.3g} would fit (about half the limit)" if lo > 0 else
               "even the smallest support would not fit: use fewer cells")
        return SupportTooLargeError(
            f"support={support:g} is too large for this zone: its neighbour lists would "
            f"take about {err.estimate / 1e9:.3g} GB ({err.pairs:.3g} point-particle "
            f"pairs at {npts:.0f} points, {err.pairs / max(npts, 1):.0f} particles per "
            f"point), above the limit of {limit / 1e9:.3g} GB "
            f"(skfem_meshfree.neighbours.MEMORY_LIMIT, default half the memory); {fit}. "
            "Typical supports: 1.5-2.5 for order 1, 2.5-3.5 for order 2.",
            estimate=err.estimate, pairs=err.pairs, limit=limit)
