r"""Essential boundary conditions on nodal values: the transformation method.

Particle coefficients are not nodal values, so ``u(x_I) = g_I`` at a particle
is a constraint :math:`\sum_J \Psi_J(\mathbf{x}_I) d_J = g_I` on several
coefficients (eq. 13).  :func:`condense_nodal` imposes
:math:`\hat{u}_D = (A d)_D = g_D` exactly by eliminating :math:`d_D`:

.. math::

    d_D = A_{DD}^{-1}(g_D - A_{DF} d_F), \qquad
    d = S d_F + d_0,

and returns the reduced system :math:`S^T K S\, d_F = S^T (f - K d_0)` in the
form :func:`skfem.solve` takes, so that ``solve(*condense_nodal(...))`` gives
the full coefficient vector ``d``.  This is the "boundary='interface'" route;
with ``boundary="fe"`` (eq. 17) all zone-boundary nodes keep FE functions and
plain :func:`skfem.condense` does the same job.
"""
import numpy as np
from scipy.sparse import coo_matrix, csr_matrix, spmatrix
from scipy.sparse.linalg import splu


def _flatten(D):
    """DOF indices of ``D`` as one int64 array; empty containers mean none."""
    if D is None:
        return np.zeros(0, dtype=np.int64)
    if isinstance(D, dict):
        return _concat([_flatten(v) for v in D.values()])
    if hasattr(D, "flatten") and not isinstance(D, np.ndarray):
        return np.asarray(D.flatten())
    if isinstance(D, (list, tuple)):
        if all(np.isscalar(v) for v in D):
            return np.asarray(D, dtype=np.int64).ravel()
        return _concat([_flatten(v) for v in D])
    return np.asarray(D).ravel()


def _concat(parts):
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def condense_nodal(A, b, *args, basis=None, D=None, x=None, I=None):
    """Impose nodal values ``x[D]`` on the DOFs ``D`` of a (coupled) system.

    Two calling forms, the same result:

    - ``condense_nodal(A, b, basis, D, x=None)``;
    - the argument order of :func:`skfem.condense`, with the basis as a
      keyword: ``condense_nodal(A, b, x=None, I=None, D=None, *, basis)``,
      e.g. ``condense_nodal(A, b, x=g, D=dofs, basis=mf)`` or with the
      DOFs to keep, ``I=...`` (then ``D`` is every other DOF).

    Parameters
    ----------
    A : sparse matrix
        Global matrix on ``basis``' DOF numbering.
    b : ndarray or sparse matrix
        Right-hand side, or the mass matrix of an eigenvalue problem (then
        ``x`` must be zero).
    basis : MeshfreeBasis
        Supplies the nodal transformation (:meth:`MeshfreeBasis.nodal_matrix`).
        DOFs outside its particles are ordinary (their nodal value is the
        coefficient), so FE and FE-node DOFs may be in ``D`` too.
    D : array_like or skfem DofsView
        DOFs whose nodal values are prescribed.
    I : array_like or skfem DofsView, optional
        Instead of ``D``, the DOFs that are not prescribed (keyword, or the
        fourth positional argument in :func:`skfem.condense`'s order).
    x : ndarray, optional
        Full-length vector; ``x[D]`` are the prescribed nodal values (zero if
        omitted).

    Returns
    -------
    tuple
        ``(A_r, b_r, x0, I)`` for ``skfem.solve(*...)``, which returns the full
        coefficient vector ``d`` (use :meth:`MeshfreeBasis.nodal_values` for
        nodal values).

    Examples
    --------
    >>> import numpy as np, skfem
    >>> from skfem.models.poisson import laplace
    >>> from skfem_meshfree import MeshfreeBasis, condense_nodal
    >>> m = skfem.MeshLine(np.linspace(0, 1, 11))
    >>> mf = MeshfreeBasis(m, skfem.ElementLineP1(), boundary="interface")
    >>> K = skfem.asm(laplace, mf)
    >>> g = np.zeros(mf.N); g[-1] = 1.0            # u(0) = 0, u(1) = 1
    >>> d = skfem.solve(*condense_nodal(K, np.zeros(mf.N), mf, [0, 10], x=g))
    >>> bool(np.allclose(mf.nodal_values(d), m.p[0]))
    True
    >>> e = skfem.solve(*condense_nodal(K, np.zeros(mf.N), g, D=[0, 10], basis=mf))
    >>> bool(np.array_equal(d, e))                # skfem.condense's order
    True
    """
    basis, D, x = _condense_arguments(args, basis, D, x, I, A.shape[0])
    N = A.shape[0]
    D = _checked_dofs(D, N)
    x = np.zeros(N) if x is None else np.asarray(x, dtype=np.float64)
    if x.shape != (N,):
        raise ValueError(f"x must be a full-length vector of shape ({N},), "
                         f"got {x.shape}.")
    F = np.setdiff1d(np.arange(N), D)
    S, d0 = _elimination(basis.nodal_matrix().tocsr(), D, F, x, N)
    St = S.T.tocsr()
    Ar = (St @ A @ S).tocsr()
    if isinstance(b, spmatrix) or hasattr(b, "tocsr"):
        if np.any(x[D] != 0):
            raise ValueError("Eigenvalue problems take homogeneous constraints "
                             "only (x[D] = 0).")
        br = (St @ b @ S).tocsr()
    else:
        br = St @ (np.asarray(b, dtype=np.float64) - A @ d0)

    def expand(z):
        return S @ z + d0

    return Ar, br, np.zeros(N), (np.arange(N), expand)


def _condense_arguments(args, basis, D, x, I, N):
    """``(basis, D, x)`` of either calling form of :func:`condense_nodal`:
    ``(basis, D, x)`` after ``A, b`` or, like :func:`skfem.condense`,
    ``(x, I, D)`` with ``basis=`` a keyword."""
    given = {"basis": basis, "D": D, "x": x, "I": I}
    if args and hasattr(args[0], "nodal_matrix"):
        names = ("basis", "D", "x")  # condense_nodal(A, b, basis, D, x)
    else:
        names = ("x", "I", "D")  # skfem.condense(A, b, x, I, D)
    if len(args) > len(names):
        raise TypeError(f"condense_nodal takes at most {2 + len(names)} positional "
                        f"arguments (A, b, {', '.join(names)}), got {2 + len(args)}.")
    for name, value in zip(names, args):
        if given[name] is not None:
            raise TypeError(f"condense_nodal got {name!r} twice (by position and keyword).")
        given[name] = value
    basis, D, x, I = given["basis"], given["D"], given["x"], given["I"]
    if basis is None or not hasattr(basis, "nodal_matrix"):
        raise TypeError("condense_nodal needs the MeshfreeBasis: condense_nodal(A, b, basis, "
                        "D, x) or, in skfem.condense's order, condense_nodal(A, b, x, "
                        "D=..., basis=...).")
    if (D is None) == (I is None):
        raise ValueError("condense_nodal takes either D (the prescribed DOFs) or I (the "
                         "others), not " + ("both." if D is not None else "neither."))
    if I is not None:
        D = np.setdiff1d(np.arange(N), _checked_dofs(I, N))
    return basis, D, x


def _checked_dofs(D, N):
    """The constrained DOFs ``D`` (indices, a boolean mask, skfem DOF views)
    as sorted unique int64 indices, checked to lie in ``[0, N)``."""
    D = _flatten(D)
    if len(D) and not (np.issubdtype(D.dtype, np.integer) or D.dtype == bool):
        raise ValueError(f"D must hold integer DOF indices (or a boolean mask of length "
                         f"{N}), got dtype {D.dtype}.")
    if D.dtype == bool:
        if len(D) != N:
            raise ValueError(f"A boolean mask D needs one entry per DOF ({N}), got {len(D)}.")
        D = np.flatnonzero(D)
    D = np.unique(D.astype(np.int64))
    if len(D) and (D.min() < 0 or D.max() >= N):
        raise ValueError(f"DOF indices in D must lie in [0, {N}).")
    return D


def _elimination(T, D, F, x, N):
    """``S`` (N x len(F)) and ``d0`` of :math:`d = S d_F + d_0`, from the
    nodal transformation ``T`` (CSR) with nodal values ``x[D]`` on ``D``."""
    TD = T[D]
    TDD = TD[:, D].tocsc()
    TDF = TD[:, F].tocsr()
    try:
        lu = splu(TDD) if len(D) else None
    except RuntimeError as err:
        raise ValueError("The nodal transformation restricted to the constrained "
                         "DOFs is singular: some prescribed nodal values are not "
                         "independent (support too small at the boundary?).") from err
    g = lu.solve(x[D]) if len(D) else np.zeros(0)
    cols = np.unique(TDF.indices) if len(D) else np.zeros(0, dtype=np.int64)  # CSR: columns
    if len(cols):
        Gc = lu.solve(TDF[:, cols].toarray())
        Gc[np.abs(Gc) < 1e-15 * np.abs(Gc).max(initial=1.0)] = 0.0
        G = coo_matrix(Gc)
        G = csr_matrix((G.data, (G.row, cols[G.col])), shape=(len(D), len(F)))
    else:
        G = csr_matrix((len(D), len(F)))
    # S maps d_F to the full vector: rows F identity, rows D -G
    PF = coo_matrix((np.ones(len(F)), (F, np.arange(len(F)))), shape=(N, len(F)))
    PD = coo_matrix((np.ones(len(D)), (D, np.arange(len(D)))), shape=(N, len(D)))
    S = (PF - PD @ G).tocsr()
    d0 = np.zeros(N)
    d0[D] = g
    return S, d0
