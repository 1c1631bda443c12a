r"""Sparse value and gradient operators of a point table.

From a :class:`~skfem_meshfree.tables.PointTable` (FE or meshfree alike):

- :func:`value_operator`: :math:`V` (npoints x nnodes), :math:`V_{gJ} = \Psi_J(x_g)`;
- :func:`gradient_operators`: :math:`B_d` (npoints x nnodes),
  :math:`(B_d)_{gJ} = \partial_d \Psi_J(x_g)` (smoothed for LBI and SCNI).

A vector field with nodal coefficients ``u`` (nnodes, ncomp) has the
displacement gradient :math:`H_{cd} = (B_d u)_c` at every point, and a first
Piola stress :math:`P` gives the nodal forces
:math:`f = \sum_d B_d^T (P_{:, d}\, dx)`: one precomputed operator per
basis serves the static stiffness (:func:`stiffness`, equal to
``asm(linear_elasticity)``) and every explicit time step.

Examples
--------
>>> import numpy as np, skfem
>>> from skfem_meshfree.tables import point_table
>>> from skfem_meshfree.operators import gradient_operators
>>> m = skfem.MeshTri().refined(2)
>>> Bx, By = gradient_operators(point_table(skfem.Basis(m, skfem.ElementTriP1())))
>>> bool(np.allclose(Bx @ (2 * m.p[0] + m.p[1]), 2.0))
True
"""
import numpy as np
from scipy.sparse import coo_matrix, csr_matrix


def value_operator(table):
    """:math:`V` (npoints x nnodes): the shape functions at the points."""
    return csr_matrix((table.val, table.nodes, table.ptr),
                      shape=(table.npoints, table.nnodes))


def gradient_operators(table):
    """:math:`[B_0, ..., B_{dim-1}]`, each (npoints x nnodes)."""
    return [csr_matrix((np.ascontiguousarray(table.grad[:, d]), table.nodes, table.ptr),
                       shape=(table.npoints, table.nnodes))
            for d in range(table.dim)]


def nodal_dof_map(basis):
    """``nodal_dofs`` of a basis as (ncomp, nnodes): DOF of node J, component c."""
    return np.atleast_2d(np.asarray(basis.dofs.nodal_dofs))


def stiffness(tables, C, dofs, N):
    r"""Small-strain stiffness :math:`\sum_g B_g^T C B_g\, dx_g` of point tables.

    Parameters
    ----------
    tables : list of PointTable
        One per basis of the model (their points are summed).
    C : callable or ndarray
        Elasticity tensor ``C[i, j, k, l]`` (dim^4), or a function of the
        table returning one per point, (npoints, dim, dim, dim, dim).
    dofs : ndarray, (dim, nnodes)
        Global DOF of each node and component (``basis.nodal_dofs``).
    N : int
        Number of global DOFs.

    Returns
    -------
    scipy.sparse.csr_matrix, (N, N)
        Equal to scikit-fem's ``asm(linear_elasticity(lam, mu), bases)`` for
        the same bases (to round-off).
    """
    rows, cols, vals = [], [], []
    for t in tables:
        dim = t.dim
        Cg = C(t) if callable(C) else np.broadcast_to(C, (t.npoints,) + (dim,) * 4)
        B = gradient_operators(t)
        for i in range(dim):
            for j in range(dim):
                for k in range(dim):
                    for m in range(dim):
                        w = Cg[:, i, j, k, m] * t.dx
                        if not np.any(w):
                            continue
                        Kb = (B[j].T.multiply(w[None, :]) @ B[m]).tocoo()
                        rows.append(dofs[i][Kb.row])
                        cols.append(dofs[k][Kb.col])
                        vals.append(Kb.data)
    if not rows:
        return csr_matrix((N, N))
    return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(N, N)).tocsr()


def isotropic_tensor(lam, mu, dim):
    """The isotropic elasticity tensor :math:`\\lambda \\delta_{ij}\\delta_{kl} +
    \\mu(\\delta_{ik}\\delta_{jl} + \\delta_{il}\\delta_{jk})`, (dim,)*4."""
    d = np.eye(dim)
    return (lam * np.einsum("ij,kl->ijkl", d, d)
            + mu * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)))
