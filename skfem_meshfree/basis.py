"""The scikit-fem basis of coupled FE / meshfree shape functions: the adapter.

:class:`MeshfreeBasis` builds, in this order, a :class:`~skfem_meshfree.zones.Zone`
(particles, FE nodes, supports), the zone's integration points
(:mod:`skfem_meshfree.integration`), the shape functions of eq. (3) there
(:class:`~skfem_meshfree.shape.CoupledShapeFunctions`), their per-cell layout
(:class:`~skfem_meshfree.layout.CellLayout`) and the nodal transform of eq. (13)
(:class:`~skfem_meshfree.nodal.NodalTransform`), and presents them to
scikit-fem (evaluation at given points: :mod:`skfem_meshfree.probes`).
Orientation: points are ``(dim, npts)`` at this API, like scikit-fem's; every
module behind it is point-major, ``(npts, dim)``.
"""
import logging
import warnings

import numpy as np
from skfem.element import DiscreteField

from .blocks import build_layout
from .checks import check_mesh_element, check_zone_mesh, zone_elements
from .errors import (
    InconsistentMomentError,
    InterfaceOrderWarning,
    InvalidMeshError,
    Order2BoundaryWarning,
    SupportOverlapWarning,
)
from .integration import CELLWISE, integration_points
from .integration.pieces import segment_rule
from .layout import CellLayout, LayoutBasis
from .nodal import NodalTransform
from .probes import PointEvaluation
from .shape import CoupledShapeFunctions, parse_kernel
from .supports import check_support_shape, normalized_support
from .topology import ZoneTopology
from .zones import SELECTED_MODE, Zone

__all__ = ["MeshfreeBasis", "InconsistentMomentError", "InvalidMeshError",
           "InterfaceOrderWarning", "Order2BoundaryWarning", "SupportOverlapWarning"]
logger = logging.getLogger(__name__)


class MeshfreeBasis(PointEvaluation, LayoutBasis):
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
    (``boundary="interface"``, eq. 1-4), its whole boundary
    (``boundary="fe"``, eq. 17, the default), or the interface and the
    zone-boundary nodes of a node selection.  The coefficients of particles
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
        (:func:`~skfem_meshfree.supports.nodal_spacing`).  Default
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
    boundary : {"fe", "interface"}, array of int or bool, or callable
        Which zone nodes keep FE functions, see above.  ``"fe"`` makes every
        particle function vanish on the zone boundary (n = 1), so essential
        conditions go through :func:`skfem.condense` and tractions through a
        plain :class:`skfem.FacetBasis`; with ``"interface"`` use
        :func:`~skfem_meshfree.condense_nodal`.  A node selection keeps FE
        functions on the interface and on the zone-boundary nodes it selects:
        mesh node indices (nodes outside the zone are ignored, nodes inside
        it refused), a boolean mask over the mesh nodes, or a callable
        ``x -> bool`` on the coordinates ``(dim, npts)`` of the zone's
        boundary nodes, e.g. ``lambda x: np.isclose(x[0], 0.0)``
        (:func:`~skfem_meshfree.zones.selected_boundary_nodes`).  Select the
        essential boundaries: on an edge whose nodes are all selected the
        particle functions vanish (n = 1), so :func:`skfem.condense` and the
        explicit ``Model.fix`` work there and the patch test stays exact,
        while the rest of the boundary (a free or contact surface) is made of
        particles (tractions there need a
        :class:`~skfem_meshfree.MeshfreeFacetBasis`, values
        :func:`~skfem_meshfree.condense_nodal`).  :attr:`boundary` then reads
        ``"interface+nodes"`` and :attr:`selected_nodes` holds the
        selection.  With n = 2 (2D, 3D) particle
        functions reach the boundary in either mode: assemble boundary terms on
        a :class:`~skfem_meshfree.MeshfreeFacetBasis` and impose essential
        conditions with :mod:`skfem_meshfree.nitsche` (an
        :class:`Order2BoundaryWarning` says so).
    segment_points : {2, 1}
        Gauss points per straight side of a 2D smoothing cell (``"lbi"``,
        ``"scni"``).  Both rules integrate linear functions exactly, so patch
        tests and eq. (15) hold to round-off with either, and both are stable.
        2 (the default, see docs/method.md) also integrates the quadratics of
        n = 2 exactly; 1, the midpoint rule, is cheaper with the same energy
        errors for n = 1 but larger L2 errors on graded meshes and larger
        energy errors for n = 2 (docs/integration.md).  1D cells have
        points, 3D faces always get 2 x 2.
    support_shape : {"isotropic", "directional"}
        ``"isotropic"`` (default): :math:`a_I = c\,h_I`, :math:`h_I` the
        longest edge at node I.  ``"directional"``: :math:`a_{Id} = c\,h_{Id}`,
        :math:`h_{Id}` the node's extent along axis d (the largest
        :math:`|x_{Jd} - x_{Id}|` over its edges), so that a support spans about
        c node rows each way on stretched cells; box windows are products of
        splines of :math:`|x_d - x_{Id}| / a_{Id}`, spherical windows use the
        scaled distance (an axis-aligned ellipse).  The same radii as
        isotropic on uniform square grids; on triangles split from a grid the
        radii are the steps, not the diagonal; on rotated cells the edges'
        projections.  A :class:`SupportOverlapWarning` says when the supports
        make the stiffness nearly singular (docs/static.md, "Support shape").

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
                 boundary="fe", segment_points=2, support_shape="isotropic"):
        scalar = check_mesh_element(mesh, elem)
        support = normalized_support(order, support)
        check_support_shape(support_shape)
        parse_kernel(kernel)  # validates
        if integration is None:  # LBI, unless a Gauss order is asked for
            integration = "gauss" if intorder is not None else "lbi"
        tind = zone_elements(mesh, elements)
        topology = ZoneTopology(mesh, tind)  # the zone's facets, not the mesh's
        check_zone_mesh(mesh, scalar, tind, topology)  # before scikit-fem maps the mesh
        # the DOF locations are the nodes (one DOF per node and component):
        # written here, not mapped cell by cell over the whole mesh as scikit-fem
        # does (the same values, to the last bit: tests/test_basis.py)
        super().__init__(mesh, elem, None, intorder, None, mesh.refdom,
                         disable_doflocs=True)
        self.doflocs = np.zeros((mesh.dim(), self.N))
        for nd in self.dofs.nodal_dofs:
            self.doflocs[:, nd] = mesh.p
        self.integration, self.intorder = integration, intorder
        segment_rule(segment_points)  # validates
        self.segment_points = int(segment_points)
        self._zone = zone = Zone(mesh, scalar, tind, boundary, support, self.mapping,
                                 support_shape=support_shape, topology=topology)
        for message, category in zone.order_warnings(int(order)):
            warnings.warn(message, category, stacklevel=2)
        self._shape = shape = CoupledShapeFunctions(zone, order, kernel)
        if integration in CELLWISE and len(zone.tind):  # in blocks of cells
            self.X, self.W, layout = build_layout(
                zone, shape, integration, rule=(self.X, self.W), intorder=intorder,
                segment_points=self.segment_points)
        else:
            pts = integration_points(zone, integration, rule=(self.X, self.W),
                                     intorder=intorder, segment_points=self.segment_points)
            self.X, self.W = pts.X, pts.W
            if pts.smoothing is None:
                table = shape.evaluate(pts.x, pts.cells, pts.local)
            else:
                table = shape.smoothed(pts.x, pts.cells, pts.local, pts.smoothing,
                                       pts.dx.ravel())
            x = pts.x.T.reshape((mesh.dim(),) + pts.dx.shape)  # (dim, ncells, nq)
            layout = CellLayout.from_points(x, pts.dx, pts.cells, *table)
        self._attach(layout)
        self._nodal = NodalTransform(shape, self.dofs.nodal_dofs, self.N)
        logger.info("MeshfreeBasis: %d particles, %d FE nodes, %d cells, "
                    "%d local functions per cell.", len(self.particles),
                    len(self.fe_nodes), self.nelems, self.Nbfun)

    # -- the parts (read-only) --------------------------------------------------

    zone = property(lambda self: self._zone, doc="The :class:`~skfem_meshfree.zones.Zone`.")
    shape = property(lambda self: self._shape,
                     doc="The :class:`~skfem_meshfree.shape.CoupledShapeFunctions`.")
    nodal = property(lambda self: self._nodal,
                     doc="The :class:`~skfem_meshfree.nodal.NodalTransform` (eq. 13).")
    point_cells = property(lambda self: self.layout.cells,
                           doc="Background element of every integration point.")
    tind = property(lambda self: self._zone.tind, doc="Elements of the zone.")
    particles = property(lambda self: self._zone.particles, doc="Particle nodes.")
    fe_nodes = property(lambda self: self._zone.fe_nodes, doc="FE nodes of the zone.")
    h = property(lambda self: self._zone.h, doc="Nodal spacing of every particle, "
                 "(nparticles,), or per axis (nparticles, dim) with "
                 "support_shape='directional'.")
    a = property(lambda self: self._zone.a, doc="Support radius of every particle "
                 "(per axis with support_shape='directional').")
    support_shape = property(lambda self: self._zone.support_shape,
                             doc="``'isotropic'`` or ``'directional'``.")
    support = property(lambda self: self._zone.support, doc="Normalized support c.")
    boundary = property(lambda self: self._zone.boundary,
                        doc="``'fe'``, ``'interface'`` or ``'interface+nodes'`` (a node "
                        "selection, :attr:`selected_nodes`).")
    selected_nodes = property(lambda self: self._zone.selected,
                              doc="FE nodes of the zone off the interface, ascending: the "
                              "zone boundary's with 'fe', none with 'interface', the node "
                              "selection's with 'interface+nodes' (``boundary=`` this "
                              "array makes the same nodes FE-type).")
    order = property(lambda self: self._shape.order, doc="Reproducing order n.")
    kernel = property(lambda self: self._shape.kernel, doc="Kernel name.")

    # -- the AbstractBasis interface -------------------------------------------

    def default_parameters(self):
        """Default ``w`` of the forms: ``x`` (points) and ``h`` (cell size)."""
        return {"x": self.global_coordinates(), "h": self.mesh_parameters()}

    def mesh_parameters(self):
        """Cell size :math:`|\\Omega_e|^{1/d}` at the integration points."""
        vol = self.dx.sum(axis=1, keepdims=True)
        return DiscreteField(np.broadcast_to(vol ** (1.0 / self.mesh.dim()),
                                             self.dx.shape).copy())

    def with_element(self, elem):
        """The same zone and parameters with another supported element."""
        return type(self)(self.mesh, elem, elements=self.tind, order=self.order,
                          support=self.support, kernel=self.kernel,
                          integration=self.integration, intorder=self.intorder,
                          boundary=(self.selected_nodes if self.boundary == SELECTED_MODE
                                    else self.boundary),
                          segment_points=self.segment_points,
                          support_shape=self.support_shape)

    def project(self, interp, elements=None, dtype=None):
        """L2 projection onto the basis (coefficients, zero off the zone)."""
        from skfem.utils import condense, solve
        M, f = self._projection(interp, dtype=dtype)
        els = self.tind if elements is None else elements
        return solve(*condense(M, f, I=self.get_dofs(elements=els)))

    # -- nodal values, eq. (13) -------------------------------------------------

    def nodal_matrix(self):
        r"""The transformation :math:`\hat{u} = A d` of eq. (13), (N x N).

        Rows of particle DOFs hold :math:`\Psi_J(\mathbf{x}_I)`; every other
        row (FE nodes, nodes outside the zone) is the identity.
        """
        return self._nodal.matrix()

    def nodal_values(self, d):
        r"""Nodal values :math:`\hat{u} = A d` (eq. 13) of coefficients ``d``.

        FE-node and out-of-zone DOFs pass through unchanged.
        """
        return self._nodal.values(d)

    def coefficients(self, u):
        r"""Coefficients ``d`` with nodal values ``u``: :math:`d = A^{-1}\hat{u}`."""
        return self._nodal.coefficients(u)
