"""Point location and evaluation of a meshfree basis at arbitrary points.

:class:`PointEvaluation` gives :class:`~skfem_meshfree.MeshfreeBasis` the
methods of scikit-fem's ``CellBasis`` that take points: ``locate``,
``evaluate``, ``probes``, ``interpolator``, ``point_source``.  It reads the
basis' ``zone`` (:meth:`~skfem_meshfree.zones.Zone.locate`) and ``shape``
(:class:`~skfem_meshfree.shape.CoupledShapeFunctions`).

Orientation: points are ``(dim, npts)`` here, like scikit-fem's API, and
point-major ``(npts, dim)`` in the zone and the shape functions.
"""
import numpy as np

from .layout import expand_components


class PointEvaluation:
    """Point evaluation for a basis with ``zone``, ``shape``, ``mesh``,
    ``dofs``, ``N`` and ``ncomp``."""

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
        cells, local = self.zone.locate(self._as_points(x, "locate").T, tol)
        return cells, local.T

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
        xp = self._as_points(x, "evaluate").T
        if cells is None:
            cells, local = self.zone.locate(xp)
        else:
            cells, local = self.zone.in_cells(xp, cells, "evaluate")
        return self.shape.matrices(xp, cells, local, gradient=True)

    def probes(self, x):
        """Matrix of all shape functions at points ``x`` (dim, npts) of the zone.

        Acts on a coefficient vector to give the field at the points, like
        :meth:`skfem.CellBasis.probes` (vector elements: rows component by
        component).
        """
        xp = self._as_points(x, "probes").T
        S = self.shape.matrices(xp, *self.zone.locate(xp))
        return expand_components(S, self.dofs.nodal_dofs, self.N)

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
