"""The scikit-fem basis of coupled FE / meshfree shape functions."""
import logging
import warnings

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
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
from skfem.assembly.basis.abstract_basis import AbstractBasis
from skfem.element import DiscreteField

from .checks import (
    InvalidMeshError,  # noqa: F401  (re-exported)
    check_zone_mesh,
    inverse_map,
    zone_elements,
)
from .integration import integration_points
from .integration.smoothing import segment_rule, smoothed_gradients
from .kernels import parse_kernel
from .layout import cell_layout, component_views, merge_by_point
from .neighbours import (
    SupportTooLargeError,
    estimate_neighbour_memory,
    find_neighbours_in_cells,
    memory_limit,
    nodal_spacing,
)
from .rk import coupled_shape_functions, monomial_exponents
from .tables import PointTable
from .zones import classify_nodes, interface_nodes

logger = logging.getLogger(__name__)

#: Meshes and the (scalar) element each one takes.
SUPPORTED = {
    MeshLine1: ElementLineP1,
    MeshTri1: ElementTriP1,
    MeshQuad1: ElementQuad1,
    MeshTet1: ElementTetP1,
    MeshHex1: ElementHex1,
}

#: Largest accepted violation of the reproducing conditions, ``|M c - b|``.
CONSISTENCY_TOL = 1e-8
#: Largest accepted error of the reproduced gradients (relative, see
#: :meth:`MeshfreeBasis._gradient_errors`) where the moment matrix is singular.
GRADIENT_TOL = 1e-6
#: Default normalized support c by order.  n = 2 takes 3.2, not 3: with the box
#: window on a uniform grid c = 3 puts particles exactly on their support's
#: edge at the boundary, where the moment matrix is then singular and the
#: gradients are off by h (values stay right).
DEFAULT_SUPPORT = {0: 1.0, 1: 2.0, 2: 3.2}


class InconsistentMomentError(ValueError):
    """The reproducing conditions have no solution at some point."""


def _check_mesh_element(mesh, elem):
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


class MeshfreeBasis(AbstractBasis):
    r"""Coupled FE / RKPM shape functions on a zone of a scikit-fem mesh.

    Usable wherever scikit-fem takes a basis (``asm``, ``interpolate``,
    ``project``, ``get_dofs``, ``probes``): the number of DOFs and their
    numbering are those of ``skfem.Basis(mesh, elem)``, a particle's DOFs are
    its node's DOFs, and matrices of an FE basis on the rest of the mesh add
    to this basis' matrices into one global system.

    Inside the zone the field is eq. (3): reproducing kernel functions
    :math:`\tilde\Psi_I` (eq. 4) of the *particles*, plus the FE functions
    :math:`\Phi_J` of the *FE nodes*, evaluated in the background element that
    contains the point.  The FE nodes are the zone's interface nodes
    (``boundary="interface"``, eq. 1-4) or its whole boundary
    (``boundary="fe"``, eq. 17, the default).  The coefficients of particles
    are generalized (no Kronecker delta); see :meth:`nodal_values`.

    Parameters
    ----------
    mesh : skfem.Mesh
        MeshLine1, MeshTri1, MeshQuad1, MeshTet1 or MeshHex1.
    elem : skfem.Element
        The mesh's linear element (ElementLineP1, ElementTriP1, ElementQuad1,
        ElementTetP1, ElementHex1) or ``ElementVector`` of it.
    elements : optional
        The zone: anything ``CellBasis`` takes (indices, boolean mask,
        subdomain name, callable, a list of names and callables); ``None`` is
        the whole mesh.  Checked by :func:`~skfem_meshfree.checks.zone_elements`:
        a selection of no element (except an explicit empty index array, an
        empty zone), duplicated, negative or out-of-range indices, a mask of
        the wrong length or an unknown subdomain name are refused.
    order : int
        Reproducing order n, 0, 1 or 2.  With FE nodes present, n larger than
        the FE order (1) makes the field discontinuous across the interface
        (paper, "Comment"); a warning says so.
    support : float, optional
        Normalized support c (LS-DYNA's DX): :math:`a_I = c\,h_I` with
        :math:`h_I` the longest mesh edge at node I
        (:func:`~skfem_meshfree.neighbours.nodal_spacing`).  Default
        ``order + 1`` for n = 0, 1 and 3.2 for n = 2 (:data:`DEFAULT_SUPPORT`:
        at c = 3 the box window's moment matrix is singular on the boundary of a
        uniform grid and the gradients there are wrong).
    kernel : str
        ``"cubic"`` (box-support cubic B-spline, default), ``"quadratic"``,
        ``"cubic-sphere"``, ``"quadratic-sphere"``.
    integration : str, optional
        ``"lbi"``: the modified local boundary integration (one smoothing
        sub-cell per point of the element's low-order Gauss rule; linearly
        exact and stable); ``"scni"``: stabilized conforming nodal integration
        (one point per node); ``"gauss"``: the background element's Gauss
        rule (not linearly exact, the baseline).  Default: ``"lbi"``, or
        ``"gauss"`` if ``intorder`` is given.
    intorder : int, optional
        Gauss integration order (``integration="gauss"`` only); default
        ``2 * elem.maxdeg`` like ``CellBasis``, so that the points coincide
        with an FE zone's.
    boundary : {"fe", "interface"}
        Which zone nodes keep FE functions, see above.  ``"fe"`` makes every
        particle function vanish on the zone boundary (n = 1), so essential
        conditions go through :func:`skfem.condense` and tractions through a
        plain :class:`skfem.FacetBasis`; with ``"interface"`` use
        :func:`~skfem_meshfree.condense_nodal`.  With n = 2 (2D, 3D) particle
        functions reach the boundary in either mode: assemble boundary terms on
        a :class:`~skfem_meshfree.MeshfreeFacetBasis` and impose essential
        conditions with :mod:`skfem_meshfree.nitsche` (an
        :class:`Order2BoundaryWarning` says so).
    segment_points : {2, 1}
        Gauss points per straight side of a 2D smoothing cell (``"lbi"``,
        ``"scni"``).  Both rules integrate linear functions exactly, so patch
        tests and eq. (15) hold to round-off with either, and both are stable.
        2 (METHOD.md, the default) also integrates the quadratics of n = 2
        exactly; 1, the midpoint rule, builds an LBI basis about 1.5x faster
        with the same energy errors for n = 1 but up to 2x larger L2 errors on
        graded meshes and 20-40% larger energy errors for n = 2 (README,
        "Integration").  1D cells have points, 3D faces always get 2 x 2.

    Raises
    ------
    InconsistentMomentError
        If the reproducing conditions cannot be met at an integration point
        (too few particles in view), or the gradients are not reproduced
        where the moment matrix is singular; the message names the point, its
        element, what it sees and the smallest support that works there.
    InvalidMeshError
        Non-finite coordinates, coincident nodes, zero-measure or tangled
        elements in the zone (the node or element is named).
    SupportTooLargeError
        If the neighbour lists of the support would not fit in memory (the
        estimate and a support that fits are given).
    ValueError
        For any other bad argument (the message names it and what works).

    Examples
    --------
    >>> import numpy as np, skfem
    >>> from skfem.models.poisson import laplace
    >>> from skfem_meshfree import MeshfreeBasis
    >>> m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    >>> m = m.with_subdomains({"fe": lambda x: x[0] < 0.5,
    ...                        "mf": lambda x: x[0] >= 0.5})
    >>> e = skfem.ElementQuad1()
    >>> fe = skfem.Basis(m, e, elements="fe")
    >>> mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)
    >>> K = skfem.asm(laplace, [fe, mf])
    >>> K.shape == (fe.N, fe.N)
    True
    """

    def __init__(self, mesh, elem, elements=None, *, order=1, support=None,
                 kernel="cubic", integration=None, intorder=None,
                 boundary="fe", segment_points=2):
        scalar = _check_mesh_element(mesh, elem)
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
        self.kind, self.spherical = parse_kernel(kernel)
        if integration is None:  # LBI, unless a Gauss order is asked for
            integration = "gauss" if intorder is not None else "lbi"
        tind = zone_elements(mesh, elements)
        check_zone_mesh(mesh, scalar, tind)  # before scikit-fem maps the mesh
        super().__init__(mesh, elem, None, intorder, None, mesh.refdom)
        self.tind = tind
        self.scalar_elem = scalar
        self.ncomp = elem.dim if isinstance(elem, ElementVector) else 1
        self.order = int(order)
        self.support = support
        self.kernel = kernel
        self.boundary = boundary
        self.integration = integration
        self.intorder = intorder
        segment_rule(segment_points)  # validates
        self.segment_points = int(segment_points)

        self.particles, self.fe_nodes = classify_nodes(mesh, self.tind, boundary)
        self._is_fe = np.zeros(mesh.nvertices, dtype=bool)
        self._is_fe[self.fe_nodes] = True
        self.h = nodal_spacing(mesh, self.particles)
        self.a = self.support * self.h
        self._xp = np.ascontiguousarray(mesh.p[:, self.particles].T)
        self._xf = np.ascontiguousarray(mesh.p.T)
        if self.order > 1 and len(interface_nodes(mesh, self.tind)) > 0:
            warnings.warn(
                f"order={self.order} exceeds the FE order 1: particle functions no "
                "longer vanish on interface edges, so the field is discontinuous "
                "across the FE/meshfree interface (paper, 'Comment').",
                InterfaceOrderWarning, stacklevel=2)
        if self.order > 1 and mesh.dim() > 1:
            warnings.warn(
                f"order={self.order}: particle functions do not vanish on the zone's "
                "boundary, so values imposed on boundary nodes (condense, "
                "condense_nodal) are not a consistent essential condition and a plain "
                "skfem.FacetBasis misses part of a traction; use MeshfreeFacetBasis "
                "and skfem_meshfree.nitsche (README, 'Essential boundary conditions').",
                Order2BoundaryWarning, stacklevel=2)

        pts = integration_points(self, integration)
        self.X, self.W = pts.X, pts.W
        self.dx = pts.dx
        self.nelems = self.dx.shape[0]  # cells of the assembly layout
        self._xq = pts.x
        self._point_cells = np.asarray(pts.cells, dtype=np.int64)
        nq = self.dx.shape[1]
        xg = pts.x.reshape(mesh.dim(), -1).T
        if pts.smoothing is None:
            ptr, nodes, val, grad = self._evaluate(xg, pts.cells, pts.local)
        else:
            ptr, nodes, val, grad = self._smooth(xg, pts.cells, pts.local, pts.smoothing,
                                                 self.dx.ravel())
        loc_nodes, V, G, counts = cell_layout(ptr, nodes, val, grad, self.nelems, nq)
        self._set_layout(loc_nodes, V, G, counts)
        logger.info("MeshfreeBasis: %d particles, %d FE nodes, %d cells, "
                    "%d local functions per cell.", len(self.particles),
                    len(self.fe_nodes), self.nelems, self.Nbfun)

    # -- construction ---------------------------------------------------------

    def _cell_diameter(self, cells):
        """Largest vertex distance of each cell (the monomial scale's base);
        computed once for the whole mesh, then looked up."""
        if getattr(self, "_diam", None) is None:
            pv = self.mesh.p[:, self.mesh.t]  # (dim, nverts, nelements)
            nv = pv.shape[1]
            d = np.zeros(pv.shape[2])
            for i in range(nv):
                for j in range(i + 1, nv):
                    d = np.maximum(d, np.sqrt(((pv[:, i] - pv[:, j]) ** 2).sum(axis=0)))
            self._diam = d
        return self._diam[cells]

    def _fe_functions(self, cells, local):
        """FE functions of the cells' nodes at local points, shapes
        ``(nloc, npts)`` and ``(nloc, dim, npts)``."""
        X = local[:, :, None]
        nloc = self.mesh.t.shape[0]
        phi = np.empty((nloc, len(cells)))
        dphi = np.empty((nloc, self.mesh.dim(), len(cells)))
        for k in range(nloc):
            f = self.scalar_elem.gbasis(self.mapping, X, k, tind=cells)[0]
            phi[k] = f[:, 0]
            dphi[k] = f.grad[:, :, 0]
        return phi, dphi

    def _moment_solution(self, x, cells, local, support, gradient):
        """Eq. (1)-(4) at points ``x`` (npts, dim) in ``cells`` (local coordinates
        ``local``, (dim, npts)) for a normalized ``support``: the particles and
        FE nodes seen (CSR by point), their function values and gradients, the
        residual of the reproducing conditions at each point and the numerical
        rank of each moment matrix."""
        npts, dim = x.shape
        a = support * self.h
        try:
            pptr, pnbr = find_neighbours_in_cells(x, cells, self.mesh, self._xp, a,
                                                  self.spherical)
        except SupportTooLargeError as err:
            raise self._support_too_large(err, x, cells, support) from None
        # FE nodes of the containing element, eq. (1); the FE functions are
        # evaluated only at points whose element has FE nodes
        tn = self.mesh.t[:, cells]  # (nloc, npts)
        mask = self._is_fe[tn].T  # (npts, nloc)
        phi = np.zeros(tn.shape)
        dphi = np.zeros((tn.shape[0], dim, npts))
        some = np.nonzero(mask.any(axis=1))[0]
        if len(some):
            phi[:, some], dphi[:, :, some] = self._fe_functions(cells[some], local[:, some])
        fptr = np.concatenate(([0], np.cumsum(mask.sum(axis=1))))
        fnod = tn.T[mask].astype(np.int64)
        fphi = phi.T[mask]
        fdphi = np.ascontiguousarray(np.moveaxis(dphi, 2, 0)[mask])  # (n, dim)
        scale = support * self._cell_diameter(cells)
        psi, dpsi, rank, resid = coupled_shape_functions(
            x, scale, pptr, pnbr, self._xp, a, fptr, fnod, self._xf,
            fphi, fdphi, self.order, self.kind, self.spherical, gradient)
        return pptr, pnbr, psi, dpsi, fptr, fnod, fphi, fdphi, resid, rank

    def _support_too_large(self, err, x, cells, support):
        """:class:`SupportTooLargeError` naming the support that would fit (half
        the memory limit, found by bisection on the estimate)."""
        limit = memory_limit()
        lo, hi = 0.0, support
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            if estimate_neighbour_memory(x, cells, self.mesh, self._xp, mid * self.h,
                                         self.spherical) <= 0.5 * limit:
                lo = mid
            else:
                hi = mid
        fit = (f"support <= {lo:.3g} would fit (about half the limit)" if lo > 0 else
               "even the smallest support would not fit: use fewer cells")
        return SupportTooLargeError(
            f"support={support:g} is too large for this zone: its neighbour lists would "
            f"take about {err.estimate / 1e9:.3g} GB ({err.pairs:.3g} point-particle "
            f"pairs at {len(x)} points, {err.pairs / max(len(x), 1):.0f} particles per "
            f"point), above the limit of {limit / 1e9:.3g} GB "
            f"(skfem_meshfree.neighbours.MEMORY_LIMIT, default half the memory); {fit}. "
            "Typical supports: 1.5-2.5 for order 1, 2.5-3.5 for order 2.",
            estimate=err.estimate, pairs=err.pairs, limit=limit)

    def _checked_solution(self, x, cells, local, gradient):
        """:meth:`_moment_solution` at the basis' support, refusing points where
        eq. (2) cannot be met, and (with gradients) points whose singular moment
        matrix gives gradients that do not reproduce degree n
        (:class:`InconsistentMomentError`)."""
        out = self._moment_solution(x, cells, local, self.support, gradient)
        pptr, pnbr, _, dpsi, fptr, fnod, _, fdphi, resid, rank = out
        bad = np.nonzero(resid > CONSISTENCY_TOL)[0]
        if len(bad):
            self._raise_inconsistent(x, cells, pptr, fptr, resid, bad)
        if gradient and self.order > 0:
            m = len(monomial_exponents(self.mesh.dim(), self.order))
            sing = np.nonzero(rank < m)[0]
            if len(sing):
                err = self._gradient_errors(x, cells, pptr, pnbr, dpsi, fptr, fnod, fdphi,
                                            sing)
                gbad = err > GRADIENT_TOL
                if gbad.any():
                    self._raise_inconsistent(x, cells, pptr, fptr, resid, sing[gbad],
                                             gradient_error=err[gbad], rank=rank)
        return out[:9]

    def _gradient_errors(self, x, cells, pptr, pnbr, dpsi, fptr, fnod, fdphi, pts):
        r"""Error of the reproduced gradients at points ``pts``:
        :math:`\max_{\alpha,k} |s \sum_I \partial_k N_I(x)\, ((x_I - x)/s)^\alpha -
        \delta_{\alpha, e_k}|` over the monomials of degree <= n, with ``s`` the
        containing cell's diameter (0 up to round-off when the gradients of
        every monomial are reproduced)."""
        dim = x.shape[1]
        exps = monomial_exponents(dim, self.order)
        s = self._cell_diameter(cells[pts])
        S = np.zeros((len(pts), len(exps), dim))
        for ptr, idx, xs, dN in ((pptr, pnbr, self._xp, dpsi), (fptr, fnod, self._xf, fdphi)):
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

    def _evaluate(self, x, cells, local, gradient=True):
        """All nonzero shape functions at points ``x`` (npts, dim) lying in
        ``cells`` at local coordinates ``local`` (dim, npts).

        Returns CSR by point: ``ptr``, global ``nodes``, values and gradients
        ``(nentries, dim)``; particles first, then the FE nodes of the cell.
        Raises :class:`InconsistentMomentError` where eq. (2) cannot be met.
        """
        pptr, pnbr, psi, dpsi, fptr, fnod, fphi, fdphi, _ = self._checked_solution(
            x, cells, local, gradient)
        if not gradient:  # zero-width gradients: nothing to copy
            dpsi, fdphi = dpsi[:, :0], fdphi[:, :0]
        return merge_by_point(pptr, self.particles[pnbr], psi, dpsi, fptr, fnod, fphi,
                              fdphi)

    def _smooth(self, x, cells, local, sm, vol):
        """Values at the points and gradients smoothed over their cells (eq. 15),
        from the shape functions at the cells' boundary quadrature points; all
        points are evaluated in one pass, values only."""
        lb = (sm.local if sm.local is not None
              else self._local_coordinates(sm.xb.T, sm.cells))
        npts = len(x)
        xa = np.vstack([x, sm.xb])
        ca = np.concatenate([cells, sm.cells])
        pptr, pnbr, psi, _, fptr, fnod, fphi, _, _ = self._checked_solution(
            xa, ca, np.hstack([local, lb]), False)
        return smoothed_gradients(npts, pptr, pnbr, self.particles, psi, fptr, fnod, fphi,
                                  sm.ptr, sm.idx, np.ascontiguousarray(sm.nw), vol,
                                  self.mesh.nvertices)

    def _raise_inconsistent(self, x, cells, pptr, fptr, resid, bad, gradient_error=None,
                            rank=None):
        g = bad[0]
        nseen = int(pptr[g + 1] - pptr[g])
        nfe = int(fptr[g + 1] - fptr[g])
        m = len(monomial_exponents(self.mesh.dim(), self.order))
        grad = gradient_error is not None
        cmin = self._smallest_working_support(x[g], cells[g], grad)
        if cmin is None:
            hint = f"no support up to {self.support * 1.05 ** 59:.3g} works"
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
                f"{where}: its moment matrix is singular (rank {int(rank[g])} of {m}) with "
                f"support={self.support:g}, so the values are right but the gradients are "
                f"not (error {gradient_error[0]:.2e} relative). This happens when "
                f"particles sit exactly on their support's edge (box window, n = 2, c = 3 "
                f"on a uniform grid: on the boundary). At this point {hint}.")
        raise InconsistentMomentError(
            f"Reproducing conditions of order {self.order} cannot be met at "
            f"{where}: it sees {nseen} "
            f"particle(s) and {nfe} FE node(s) for {m} monomial terms "
            f"(residual {resid[g]:.2e}) with support={self.support:g}. "
            f"At this point {hint}; alternatively lower the order, or use "
            f"boundary='interface' so that fewer nodes are FE nodes.")

    def _working_support(self, x, cells, bad, cmin, gradient, tries=8):
        """A round support (one decimal) >= ``cmin`` that works at all points
        ``bad`` (at most 20000 of them tried), or None."""
        pts = bad[np.linspace(0, len(bad) - 1, min(len(bad), 20000)).astype(np.int64)]
        c = np.ceil(cmin * 10.0 - 1e-9) / 10.0
        for _ in range(tries):
            if self._consistent_with_support(x[pts], cells[pts], c, gradient).all():
                return float(c)
            c = np.ceil(c * 1.05 * 10.0) / 10.0
        return None

    def _smallest_working_support(self, x, cell, gradient=False):
        """Smallest normalized support at which one point is consistent."""
        for c in self.support * 1.05 ** np.arange(1, 60):
            if self._consistent_with_support(x[None, :], np.array([cell]), c, gradient)[0]:
                return float(c)
        return None

    def _consistent_with_support(self, x, cells, c, gradient=False):
        """Whether points ``x`` (npts, dim) in ``cells`` are consistent (and, with
        ``gradient``, reproduce gradients) with normalized support ``c``."""
        cells = np.asarray(cells, dtype=np.int64)
        local = self._local_coordinates(x.T, cells)
        out = self._moment_solution(x, cells, local, c, gradient)
        ok = out[8] <= CONSISTENCY_TOL
        if gradient and self.order > 0:
            pts = np.arange(len(x))
            err = self._gradient_errors(x, cells, out[0], out[1], out[3], out[4], out[5],
                                        out[7], pts)
            ok &= err <= GRADIENT_TOL
        return ok

    def _local_coordinates(self, x, cells):
        """Reference coordinates (dim, npts) of points ``x`` (dim, npts) in
        ``cells``: :func:`~skfem_meshfree.checks.inverse_map`, relative to each
        cell (translation and scale invariant)."""
        X = inverse_map(self.mesh, self.scalar_elem, x, cells)
        bad = np.nonzero(np.isnan(X).any(axis=0))[0]
        if len(bad):
            g = bad[0]
            raise ValueError(
                f"{len(bad)} point(s) could not be mapped to their element, e.g. x = "
                f"{np.array2string(np.asarray(x)[:, g], precision=6)} in element "
                f"{int(cells[g])}: the point lies far outside it or the element is "
                "strongly distorted.")
        return X

    def _set_layout(self, loc_nodes, V, G, counts):
        nd = self.dofs.nodal_dofs  # (ncomp, nnodes)
        nc = self.ncomp
        # scalar node functions by cell: what the assembly fast path reads
        self._loc_nodes, self._V, self._G, self._counts = loc_nodes, V, G, counts
        if nc == 1:
            self._element_dofs = nd[0][loc_nodes]
            self.basis = [(DiscreteField(V[k], G[k]),) for k in range(len(V))]
        else:
            ed = np.empty((nc * len(loc_nodes), self.nelems), dtype=nd.dtype)
            for c in range(nc):
                ed[c::nc] = nd[c][loc_nodes]
            self._element_dofs = ed
            vals = component_views(V, nc)
            grads = component_views(G, nc)
            self.basis = [(DiscreteField(v, g),) for v, g in zip(vals, grads)]
        self.Nbfun = len(self.basis)

    def point_table(self):
        """The integration points and scalar shape functions as a
        :class:`~skfem_meshfree.tables.PointTable` (built from the layout that
        ``asm`` reads, so static assembly and the time loop share it), with the
        background element of every point."""
        return PointTable.from_layout(self._xq, self.dx, self._point_cells,
                                      self._loc_nodes, self._V, self._G, self._counts,
                                      self.mesh.nvertices)

    # -- the AbstractBasis interface -------------------------------------------

    @property
    def element_dofs(self):
        """Global DOFs of the local functions of each cell, (Nbfun, nelems)."""
        return self._element_dofs

    def default_parameters(self):
        """Default ``w`` of the forms: ``x`` (points) and ``h`` (cell size)."""
        return {"x": self.global_coordinates(), "h": self.mesh_parameters()}

    def global_coordinates(self):
        """Integration point coordinates as a DiscreteField (dim, nelems, nqp)."""
        return DiscreteField(self._xq)

    def mesh_parameters(self):
        """Cell size :math:`|\\Omega_e|^{1/d}` at the integration points."""
        vol = self.dx.sum(axis=1, keepdims=True)
        return DiscreteField(np.broadcast_to(vol ** (1.0 / self.mesh.dim()),
                                             self.dx.shape).copy())

    def split_bases(self):
        """Scalar bases of the components (for ``basis.split``)."""
        if self.ncomp == 1:
            return [self]
        b = self.with_element(self.scalar_elem)
        return [b] * self.ncomp

    def with_element(self, elem):
        """The same zone and parameters with another supported element."""
        return type(self)(self.mesh, elem, elements=self.tind, order=self.order,
                          support=self.support, kernel=self.kernel,
                          integration=self.integration, intorder=self.intorder,
                          boundary=self.boundary, segment_points=self.segment_points)

    def project(self, interp, elements=None, dtype=None):
        """L2 projection onto the basis (coefficients, zero off the zone)."""
        from skfem.utils import condense, solve
        M, f = self._projection(interp, dtype=dtype)
        els = self.tind if elements is None else elements
        return solve(*condense(M, f, I=self.get_dofs(elements=els)))

    # -- point evaluation -------------------------------------------------------

    def locate(self, x, tol=1e-9):
        """Element of the zone containing each point, and local coordinates.

        Candidates are the zone cells with the nearest centroids; a point on
        a shared edge goes to any cell that holds it, a point within ``tol``
        (in reference coordinates) outside the zone to the nearest cell.

        Parameters
        ----------
        x : ndarray, (dim, npts)

        Returns
        -------
        cells : ndarray, (npts,)
        local : ndarray, (dim, npts)

        Raises
        ------
        ValueError
            If a point lies outside the meshfree zone, or ``x`` is not
            (dim, npts) or not finite.
        """
        x = self._as_points(x, "locate")
        npts = x.shape[1]
        if len(self.tind) == 0:
            raise ValueError("locate: the meshfree zone is empty, no point lies in it.")
        if not hasattr(self, "_centroid_tree"):
            from scipy.spatial import cKDTree
            c = self.mesh.p[:, self.mesh.t[:, self.tind]].mean(axis=1)
            self._centroid_tree = cKDTree(c.T)
        k = min(12, len(self.tind))
        _, cand = self._centroid_tree.query(x.T, k=k)
        cand = self.tind[np.asarray(cand).reshape(npts, k)]
        cells, local, margin = self._best_cell(x, cand)
        bad = np.nonzero(margin < -tol)[0]
        if len(bad):  # search the whole zone for the rest
            for g in bad:
                allc = self.tind[None, :]
                cg, lg, mg = self._best_cell(x[:, [g]], allc)
                cells[g], local[:, g], margin[g] = cg[0], lg[:, 0], mg[0]
        bad = np.nonzero(margin < -tol)[0]
        if len(bad):
            raise ValueError(
                f"{len(bad)} point(s) lie outside the meshfree zone, e.g. x = "
                f"{np.array2string(x[:, bad[0]], precision=6)}; probes and "
                "evaluation of a MeshfreeBasis work only inside its elements "
                "(use the FE basis elsewhere).")
        return cells, local

    def _best_cell(self, x, cand):
        """Among candidate cells (npts, k), the one holding each point best.

        Returns the cell, the local coordinates and the margin (the smallest
        reference coordinate distance to the element's boundary, negative
        outside).
        """
        npts, k = cand.shape
        dim = x.shape[0]
        pv = self.mesh.p[:, self.mesh.t[:, cand.ravel()]]  # (dim, nv, npts*k)
        lo, hi = pv.min(axis=1), pv.max(axis=1)
        pad = 1e-8 * (hi - lo).max(axis=0)
        xr = np.repeat(x, k, axis=1)
        inbox = np.all((xr >= lo - pad) & (xr <= hi + pad), axis=0)
        X = np.full((dim, npts * k), np.nan)
        idx = np.nonzero(inbox)[0]
        if len(idx):  # NaN where Newton does not converge (not in that cell)
            X[:, idx] = inverse_map(self.mesh, self.scalar_elem, xr[:, idx],
                                    cand.ravel()[idx])
        if self.mesh.refdom.nnodes == dim + 1:  # simplex: barycentric margin
            margin = np.minimum(X.min(axis=0), 1.0 - X.sum(axis=0))
        else:  # [0, 1]^d
            margin = np.minimum(X.min(axis=0), (1.0 - X).min(axis=0))
        margin = np.where(np.isnan(margin), -np.inf, margin).reshape(npts, k)
        best = np.argmax(margin, axis=1)
        rows = np.arange(npts)
        Xb = X.reshape(dim, npts, k)[:, rows, best]
        return cand[rows, best], Xb, margin[rows, best]

    def _as_points(self, x, who):
        """``x`` as a finite float array of shape (dim, npts), or a clear error."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        dim = self.mesh.dim()
        if x.ndim != 2 or x.shape[0] != dim:
            hint = ("; it looks like (npts, dim): pass x.T" if x.ndim == 2
                    and x.shape[1] == dim else "")
            raise ValueError(f"{who}: points x must have shape (dim, npts) = ({dim}, npts), "
                             f"got {x.shape}{hint}.")
        bad = np.nonzero(~np.all(np.isfinite(x), axis=0))[0]
        if len(bad):
            raise ValueError(f"{who}: point {bad[0]} is not finite "
                             f"({np.array2string(x[:, bad[0]])}).")
        return x

    def _csr_at(self, x, cells, local, gradient=False):
        """Scalar shape functions at points as (values, gradients) CSR matrices
        over nodes: ``npts x nvertices`` (gradients: one matrix per direction)."""
        ptr, nodes, val, grad = self._evaluate(x.T, cells, local, gradient)
        shape = (x.shape[1], self.mesh.nvertices)
        V = csr_matrix((val, nodes, ptr), shape=shape)
        if not gradient:
            return V
        return V, [csr_matrix((grad[:, d], nodes, ptr), shape=shape)
                   for d in range(x.shape[0])]

    def _expand_components(self, S):
        """Node matrix (npts x nnodes) to DOF matrix (ncomp*npts x N),
        rows ordered component by component like ``CellBasis.probes``."""
        S = S.tocoo()
        nd = self.dofs.nodal_dofs
        npts = S.shape[0]
        rows = np.concatenate([S.row + c * npts for c in range(self.ncomp)])
        cols = np.concatenate([nd[c][S.col] for c in range(self.ncomp)])
        data = np.tile(S.data, self.ncomp)
        return coo_matrix((data, (rows, cols)),
                          shape=(self.ncomp * npts, self.N))

    def evaluate(self, x, cells=None):
        r"""Scalar shape functions and gradients at points ``x`` (dim, npts).

        ``cells`` optionally names the zone element containing each point
        (otherwise it is searched for, see :meth:`locate`).

        Returns
        -------
        values : scipy.sparse.csr_matrix, (npts, nvertices)
            Entry ``(g, J)`` is the shape function of node ``J`` at point g:
            :math:`\tilde\Psi_J` for a particle, :math:`\Phi_J` for an FE node.
        gradients : list of csr_matrix
            One matrix like ``values`` per coordinate direction.
        """
        x = self._as_points(x, "evaluate")
        if cells is None:
            cells, local = self.locate(x)
        else:
            cells = np.asarray(cells, dtype=np.int64).ravel()
            if cells.shape != (x.shape[1],):
                raise ValueError(f"evaluate: cells must name one element per point "
                                 f"({x.shape[1]}), got {cells.shape[0]}.")
            if not np.all(np.isin(cells, self.tind)):
                raise ValueError("evaluate: every cell must be an element of the "
                                 "meshfree zone.")
            local = inverse_map(self.mesh, self.scalar_elem, x, cells)
            if self.mesh.refdom.nnodes == x.shape[0] + 1:
                margin = np.minimum(local.min(axis=0), 1.0 - local.sum(axis=0))
            else:
                margin = np.minimum(local.min(axis=0), (1.0 - local).min(axis=0))
            out = np.nonzero(~(margin >= -1e-9))[0]
            if len(out):
                g = out[0]
                raise ValueError(
                    f"evaluate: point {g} (x = {np.array2string(x[:, g], precision=6)}) "
                    f"does not lie in its given element {cells[g]} ({len(out)} such "
                    "point(s)); leave cells=None to search for the elements.")
        return self._csr_at(x, cells, local, gradient=True)

    def probes(self, x):
        """Matrix of all shape functions at points ``x`` (dim, npts) of the zone.

        Acts on a coefficient vector to give the field at the points, like
        :meth:`skfem.CellBasis.probes` (vector elements: rows component by
        component).
        """
        x = self._as_points(x, "probes")
        cells, local = self.locate(x)
        return self._expand_components(self._csr_at(x, cells, local))

    def interpolator(self, y):
        """Function that evaluates coefficient vector ``y`` at points (dim, npts)."""
        def interp(x):
            out = self.probes(x) @ y
            return out if self.ncomp == 1 else out.reshape(self.ncomp, -1)
        return interp

    def point_source(self, x):
        """Right-hand side of a unit point source at ``x`` (dim,)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.mesh.dim(),):
            raise ValueError(f"point_source: x must be one point of shape "
                             f"({self.mesh.dim()},), got {x.shape}.")
        return self.probes(x[:, None]).toarray()[0]

    # -- nodal values, eq. (13) -------------------------------------------------

    def _node_cells(self, nodes):
        """A zone element containing each node, and the node's local coordinates
        (exactly its reference vertex: no inverse mapping)."""
        t = self.mesh.t[:, self.tind]
        cell_of = np.full(self.mesh.nvertices, -1, dtype=np.int64)
        vertex_of = np.full(self.mesh.nvertices, -1, dtype=np.int64)
        for k in range(t.shape[0]):
            cell_of[t[k]] = self.tind
            vertex_of[t[k]] = k
        cells = cell_of[nodes]
        local = self.mesh.init_refdom().p[:, vertex_of[nodes]].astype(np.float64)
        return cells, local

    def nodal_matrix(self):
        r"""The transformation :math:`\hat{u} = A d` of eq. (13), (N x N).

        Rows of particle DOFs hold :math:`\Psi_J(\mathbf{x}_I)`; every other
        row (FE nodes, nodes outside the zone) is the identity.
        """
        if getattr(self, "_A", None) is None:
            nodes = self.particles
            if len(nodes):
                cells, local = self._node_cells(nodes)
                S = self._csr_at(self.mesh.p[:, nodes], cells, local)
            else:
                S = csr_matrix((0, self.mesh.nvertices))
            T = self._expand_components(S).tocsr()
            nd = self.dofs.nodal_dofs
            rows = np.concatenate([nd[c][nodes] for c in range(self.ncomp)])
            keep = np.ones(self.N, dtype=bool)
            keep[rows] = False
            eye = np.nonzero(keep)[0]
            P = coo_matrix((np.ones(len(rows)), (rows, np.arange(len(rows)))),
                           shape=(self.N, len(rows)))
            E = coo_matrix((np.ones(len(eye)), (eye, eye)), shape=(self.N, self.N))
            self._A = (P @ T + E).tocsr()
        return self._A

    def nodal_values(self, d):
        r"""Nodal values :math:`\hat{u} = A d` (eq. 13) of coefficients ``d``.

        FE-node and out-of-zone DOFs pass through unchanged.
        """
        d = np.asarray(d)
        if d.ndim == 0 or d.shape[0] != self.N:
            raise ValueError(f"nodal_values: d must be a coefficient vector of length "
                             f"N = {self.N} (the basis' DOFs), got shape {d.shape}.")
        return self.nodal_matrix() @ d

    def coefficients(self, u):
        r"""Coefficients ``d`` with nodal values ``u``: :math:`d = A^{-1}\hat{u}`."""
        from scipy.sparse.linalg import spsolve
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (self.N,):
            raise ValueError(f"coefficients: u must be a vector of nodal values of length "
                             f"N = {self.N} (the basis' DOFs), got shape {u.shape}.")
        bad = np.nonzero(~np.isfinite(u))[0]
        if len(bad):
            raise ValueError(f"coefficients: u[{bad[0]}] = {u[bad[0]]} is not finite "
                             f"({len(bad)} such value(s)); every nodal value enters "
                             "every coefficient, so one NaN would make all of them NaN.")
        A = self.nodal_matrix()
        nd = self.dofs.nodal_dofs
        P = np.concatenate([nd[c][self.particles] for c in range(self.ncomp)])
        if len(P) == 0:
            return u.copy()
        O = np.setdiff1d(np.arange(self.N), P)
        d = u.copy()
        App = A[P][:, P].tocsc()
        d[P] = np.atleast_1d(spsolve(App, u[P] - A[P][:, O] @ u[O]))
        return d
