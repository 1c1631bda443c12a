r"""Nodal values of a meshfree field, eq. (13): :math:`\hat{u} = A d`.

Particle coefficients are generalized (RK functions have no Kronecker delta),
so the value at particle I is :math:`\hat u_I = \sum_J \Psi_J(\mathbf{x}_I) d_J`.
:class:`NodalTransform` builds :math:`A` (rows of particle DOFs: the shape
functions at the particle; every other row the identity) and solves for
coefficients with given nodal values.  Vectors of length N, the DOFs of the
basis; point arrays point-major like :mod:`.shape`.
"""
import numpy as np
from scipy.sparse import coo_matrix, csr_matrix

from .layout import expand_components, node_dofs


class NodalTransform:
    """:math:`A` of eq. (13) for shape functions on a zone.

    Parameters
    ----------
    shape : CoupledShapeFunctions
        The zone's shape functions (``shape.zone`` gives the particles).
    nodal_dofs : ndarray, (ncomp, nnodes)
        DOFs of every node, component by component.
    N : int
        Number of DOFs.
    """

    def __init__(self, shape, nodal_dofs, N):
        self.shape, self.nodal_dofs, self.N = shape, nodal_dofs, int(N)
        self._A = None

    def particle_dofs(self):
        """DOFs of the particles, component by component."""
        return node_dofs(self.nodal_dofs, self.shape.zone.particles)

    def matrix(self):
        """:math:`A` (N x N, CSR), built once."""
        if self._A is None:
            zone = self.shape.zone
            nodes = zone.particles
            if len(nodes):
                cells, local = zone.node_cells(nodes)
                S = self.shape.matrices(zone.xp, cells, local)
            else:
                S = csr_matrix((0, zone.mesh.nvertices))
            T = expand_components(S, self.nodal_dofs, self.N).tocsr()
            rows = self.particle_dofs()
            keep = np.ones(self.N, dtype=bool)
            keep[rows] = False
            eye = np.nonzero(keep)[0]
            P = coo_matrix((np.ones(len(rows)), (rows, np.arange(len(rows)))),
                           shape=(self.N, len(rows)))
            E = coo_matrix((np.ones(len(eye)), (eye, eye)), shape=(self.N, self.N))
            self._A = (P @ T + E).tocsr()
        return self._A

    def values(self, d):
        """Nodal values :math:`A d` of coefficients ``d`` (N, ...)."""
        d = np.asarray(d)
        if d.ndim == 0 or d.shape[0] != self.N:
            raise ValueError(f"nodal_values: d must be a coefficient vector of length "
                             f"N = {self.N} (the basis' DOFs), got shape {d.shape}.")
        return self.matrix() @ d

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
        A = self.matrix()
        P = self.particle_dofs()
        if len(P) == 0:
            return u.copy()
        O = np.setdiff1d(np.arange(self.N), P)
        d = u.copy()
        App = A[P][:, P].tocsc()
        d[P] = np.atleast_1d(spsolve(App, u[P] - A[P][:, O] @ u[O]))
        return d
