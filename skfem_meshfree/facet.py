r"""Meshfree shape functions on boundary facets: tractions, fluxes, Nitsche.

With ``boundary="fe"`` and n = 1 every particle function vanishes on the zone
boundary, so a plain :class:`skfem.FacetBasis` on the FE functions is all a
boundary integral needs.  With n = 2 (or ``boundary="interface"``) particle
functions do *not* vanish there (paper, "Comment"): tractions and fluxes then
need the meshfree trace, and essential conditions imposed on the FE nodes
alone leave the weak form's boundary term :math:`\int_\Gamma \Psi_I\,
\partial_n u` in the equations, so even a linear field is not reproduced.
:class:`MeshfreeFacetBasis` supplies that trace (values and point gradients
at facet quadrature points), and :mod:`skfem_meshfree.nitsche` the forms that
impose essential conditions weakly with it.

Its default quadrature on a 2D zone with smoothed integration (``"lbi"``,
``"scni"``) is the sub-cell sides' rule (each facet cut at its midpoint,
``segment_points`` Gauss points per half), so boundary integrals see exactly
the points the smoothed gradients see and the telescoping identity of eq. (15)
extends to the boundary terms: linear patch tests stay exact with Nitsche.

:class:`MeshfreeFacetBasis` is a sibling of :class:`~skfem_meshfree.MeshfreeBasis`
(both are :class:`~skfem_meshfree.layout.LayoutBasis`): it holds its parent's
shape functions (:class:`~skfem_meshfree.shape.CoupledShapeFunctions`) and
evaluates them at its own points.  Point arrays passed to the shape functions
are point-major, ``(npts, dim)``; scikit-fem's mapping and normals keep
``(dim, nfacets, nq)``.
"""
import logging

import numpy as np
from skfem.assembly.basis.abstract_basis import AbstractBasis
from skfem.element import DiscreteField

from .basis import MeshfreeBasis
from .errors import InconsistentMomentError
from .integration.pieces import segment_rule
from .layout import CellLayout, LayoutBasis
from .shape import monomial_exponents

logger = logging.getLogger(__name__)


def side_rule(segment_points=2):
    """The facet rule matching smoothed cells' sides on [0, 1]: each half of
    the facet gets the ``segment_points``-point Gauss rule.  Returns ``(X, W)``
    with ``X`` of shape (1, nq)."""
    g = segment_rule(segment_points)
    X = np.concatenate([0.5 * g, 0.5 + 0.5 * g])[None, :]
    W = np.full(X.shape[1], 1.0 / X.shape[1])
    return X, W


class MeshfreeFacetBasis(LayoutBasis):
    r"""The shape functions of a :class:`MeshfreeBasis` on facets of its zone.

    Assembles like :class:`skfem.FacetBasis` (forms see ``w.n``, the outward
    normal of the zone, ``w.x`` and ``w.h``, the facet size), with the DOFs
    of the parent basis, so its matrices add to the parent's and to FE
    matrices.  Values are :math:`\tilde\Psi_I` and :math:`\Phi_J` at the
    facet points, gradients the point gradients (not smoothed).

    Parameters
    ----------
    basis : MeshfreeBasis
        The zone's basis (particles, supports, order, kernel).
    facets : optional
        Facet indices (or anything ``Mesh.normalize_facets`` takes: a boundary
        name, a boolean mask).  Default: the facets of the zone's boundary that
        lie on the mesh boundary.  Each must be a facet of a zone element.
    intorder : int, optional
        Gauss order on the facets.  Default: the sub-cell sides' composite rule
        (:func:`side_rule`) for smoothed 2D zones, else ``2 (order + 1)``.

    Examples
    --------
    >>> import numpy as np, skfem
    >>> from skfem_meshfree import MeshfreeBasis, MeshfreeFacetBasis
    >>> m = skfem.MeshQuad1.init_tensor(np.linspace(0, 1, 6), np.linspace(0, 1, 6))
    >>> mf = MeshfreeBasis(m, skfem.ElementQuad1(), order=2, support=3.2)
    >>> fb = MeshfreeFacetBasis(mf)
    >>> perimeter = skfem.Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(fb)
    >>> bool(np.isclose(perimeter, 4.0))
    True
    """

    def __init__(self, basis, facets=None, intorder=None):
        if not isinstance(basis, MeshfreeBasis):
            raise TypeError("MeshfreeFacetBasis takes the zone's MeshfreeBasis, got "
                            f"{type(basis).__name__}; for FE zones use skfem.FacetBasis.")
        mesh = basis.mesh
        dim = mesh.dim()
        quadrature = None
        if intorder is None:
            if dim == 2 and basis.integration in ("lbi", "scni"):
                quadrature = side_rule(basis.segment_points)
            else:
                intorder = 2 * (basis.order + 1)
        AbstractBasis.__init__(self, mesh, basis.elem, None, intorder, quadrature,
                               mesh.brefdom)
        self.parent = basis
        self.facet_intorder = intorder
        find, tind = self._zone_facets(facets)
        self.find, self.facet_elements = find, tind
        nq = self.X.shape[1]
        shape = basis.shape
        if len(find):
            x = self.mapping.G(self.X, find=find)  # (dim, nf, nq)
            xp = np.ascontiguousarray(x.reshape(dim, -1).T)  # (npts, dim)
            cells = np.repeat(tind, nq)
            local = basis.zone.local_coordinates(xp, cells)
            Y = local.T.reshape(dim, len(find), nq)
            self.normals = DiscreteField(self.mapping.normals(Y, tind, find, mesh.t2f))
            table = shape.evaluate(xp, cells, local)
            dx = (np.abs(self.mapping.detDG(self.X, find=find))
                  * np.broadcast_to(self.W, (len(find), nq)))
        else:
            x = np.zeros((dim, 0, nq))
            self.normals = DiscreteField(np.zeros((dim, 0, nq)))
            table = (np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64),
                     np.zeros(0), np.zeros((0, dim)))
            dx = np.zeros((0, nq))
        self._attach(CellLayout.from_points(x, dx, np.repeat(tind, nq), *table))
        self._check_gradients()
        logger.info("MeshfreeFacetBasis: %d facets, %d points each, %d local functions.",
                    self.nelems, nq, self.Nbfun)

    shape = property(lambda self: self.parent.shape,
                     doc="The parent's :class:`~skfem_meshfree.shape.CoupledShapeFunctions`.")
    zone = property(lambda self: self.parent.zone, doc="The parent's zone.")
    order = property(lambda self: self.parent.order, doc="Reproducing order n.")
    support = property(lambda self: self.parent.support, doc="Normalized support c.")

    def _check_gradients(self, tol=1e-6):
        """Refuse facet points where the gradients do not reproduce degree n.

        On the boundary the moment matrix can be singular yet consistent (the
        values are right) while its derivative system is not: with the box
        window, n = 2 and c = 3 on a uniform grid the particles 3 h away sit
        exactly on their support's edge, so the boundary sees two particle
        columns for a quadratic.  Values at interior points are unaffected.
        """
        if self.nelems == 0 or self.order == 0:
            return
        lay = self.layout
        p = self.mesh.p
        lo, span = p.min(axis=1), np.ptp(p, axis=1).max()
        s = (p - lo[:, None]) / span
        xs = (lay.x - lo[:, None, None]) / span
        worst = 0.0
        for e in monomial_exponents(self.mesh.dim(), self.order)[1:]:
            nodal = np.prod(s ** e[:, None], axis=0)
            g = np.einsum("kdeq,ke->deq", lay.G, nodal[lay.loc_nodes])
            for d in range(len(e)):
                if e[d] == 0:
                    exact = np.zeros(xs.shape[1:])
                else:
                    ee = e.copy()
                    ee[d] -= 1
                    exact = e[d] * np.prod(xs ** ee[:, None, None], axis=0)
                worst = max(worst, float(np.abs(g[d] * span - exact).max()))
        if worst > tol:
            raise InconsistentMomentError(
                f"The shape function gradients on these facets do not reproduce degree "
                f"{self.order} (error {worst:.2e} relative): the moment matrix is singular "
                f"on the boundary with support={self.support:g} (particles exactly on "
                f"their support's edge there). A slightly larger support works, e.g. "
                f"support={self.support + 0.2:g}.")

    def _zone_facets(self, facets):
        """Facets and, for each, the zone element it bounds."""
        mesh = self.mesh
        inzone = np.zeros(mesh.nelements, dtype=bool)
        inzone[self.parent.tind] = True
        f2t = mesh.f2t
        if facets is None:
            b = f2t[1] == -1
            find = np.nonzero(b & inzone[f2t[0]])[0]
        else:
            find = np.asarray(mesh.normalize_facets(facets), dtype=np.int64)
        t0, t1 = f2t[0, find], f2t[1, find]
        ok0 = inzone[t0]
        ok1 = (t1 >= 0) & inzone[np.maximum(t1, 0)]
        bad = ~(ok0 | ok1)
        if bad.any():
            raise ValueError(
                f"{int(bad.sum())} of the {len(find)} facets (e.g. facet {find[bad][0]}) "
                "are not facets of the meshfree zone; use skfem.FacetBasis for facets "
                "of FE elements.")
        return find.astype(np.int64), np.where(ok0, t0, t1).astype(np.int64)

    def default_parameters(self):
        """``x`` (points), ``h`` (facet size) and ``n`` (outward normals)."""
        return {"x": self.global_coordinates(), "h": self.mesh_parameters(),
                "n": self.normals}

    def mesh_parameters(self):
        """Facet size :math:`|F|^{1/(d-1)}` (1D: the element length)."""
        dim = self.mesh.dim()
        if dim == 1:
            p = self.mesh.p[0, self.mesh.t[:, self.facet_elements]]
            h = np.abs(p[1] - p[0])[:, None]
        else:
            h = self.dx.sum(axis=1, keepdims=True) ** (1.0 / (dim - 1))
        return DiscreteField(np.broadcast_to(h, self.dx.shape).copy())

    def with_element(self, elem):
        """The same facets for the parent zone with another element."""
        return type(self)(self.parent.with_element(elem), facets=self.find,
                          intorder=self.facet_intorder)
