"""Linear solvers that fit the systems of RK bases, for :func:`skfem.solve`.

A meshfree zone's stiffness has several times the nonzeros per row of an FE
one, and SuperLU's fill-in grows with them, while conjugate gradients
preconditioned by smoothed-aggregation AMG (pyamg) stay near linear in the
unknowns (figures: docs/performance.md).  :func:`solver` returns a callable
for ``skfem.solve(..., solver=...)`` that picks one or the other.

Examples
--------
>>> import numpy as np, skfem
>>> from skfem.models.poisson import laplace, unit_load
>>> from skfem_meshfree import MeshfreeBasis, solver
>>> m = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, 17)] * 2)
>>> ib = MeshfreeBasis(m, skfem.ElementQuad1())
>>> K, f = skfem.asm(laplace, ib), skfem.asm(unit_load, ib)
>>> u = skfem.solve(*skfem.condense(K, f, D=ib.get_dofs()), solver=solver("amg"))
>>> bool(abs(ib.nodal_values(u).max() - 0.0737) < 1e-3)
True
"""
import logging

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from .errors import SolverError

logger = logging.getLogger(__name__)

#: Systems with at least this many unknowns go to AMG-CG with ``kind="auto"``
#: (where SuperLU on RK systems starts to cost more than AMG-CG,
#: ``benchmarks/bench_scale.py``).
AUTO_ITERATIVE = 50_000
KINDS = ("auto", "direct", "amg")
#: Strength of connection of the AMG hierarchy (pyamg's ``strength`` of
#: ``smoothed_aggregation_solver``): classical (Ruge-Stueben) strength, an
#: entry is strong if ``|a_ij| >= theta max_{k != i} |a_ik|`` (pyamg's
#: ``norm="abs"``), at ``theta = 0.1``.  pyamg's default, ``("symmetric",
#: {"theta": 0.0})``, keeps every nonzero as a strong connection, so a meshfree
#: zone's wide stencils give large aggregates there (iteration counts:
#: docs/performance.md).
AMG_STRENGTH = ("classical", {"theta": 0.1})
#: ``solver("amg", strength="anisotropic")``: evolution strength (Olson,
#: Schroder and Tuminaro) with ``k = 2`` steps and drop tolerance
#: ``epsilon = 3``, for stretched cells (directional supports, or Q1 on
#: stretched grids), where classical strength does not see the strong
#: direction.  Not the default: on isotropic RK systems its setup costs more
#: (iteration counts and timings: docs/performance.md, benchmarks/bench_aniso.py).
AMG_STRENGTH_ANISOTROPIC = ("evolution", {"k": 2, "epsilon": 3.0})
#: Names that :func:`solver` takes for ``strength`` besides pyamg's own.
AMG_PRESETS = {"default": AMG_STRENGTH, "anisotropic": AMG_STRENGTH_ANISOTROPIC}


def _pyamg():
    try:
        import pyamg
    except ImportError:
        raise ImportError("solver('amg') needs pyamg: pip install pyamg (or, in a source "
                          "checkout, pip install \".[amg]\"), or use "
                          "solver('direct').") from None
    return pyamg


def is_symmetric(A, tol=1e-10):
    """Whether sparse ``A`` equals its transpose to ``tol`` relative to its
    largest entry."""
    A = sp.csr_matrix(A)
    if A.shape[0] != A.shape[1]:
        return False
    scale = abs(A).max() if A.nnz else 0.0
    D = A - A.T
    return D.nnz == 0 or abs(D).max() <= tol * max(scale, np.finfo(float).tiny)


def solver(kind="auto", tol=1e-10, maxiter=1000, B=None, iterative_from=None,
           strength=None):
    r"""A linear solver for :func:`skfem.solve`: direct, or CG with an AMG
    preconditioner.

    Parameters
    ----------
    kind : {"auto", "direct", "amg"}
        ``"direct"``: :func:`scipy.sparse.linalg.spsolve` (scikit-fem's
        default).  ``"amg"``: conjugate gradients preconditioned by pyamg's
        smoothed-aggregation AMG (the matrix must be symmetric positive
        definite, as condensed stiffness matrices are).  ``"auto"``: ``"amg"``
        for symmetric systems of at least ``iterative_from`` unknowns when
        pyamg is installed, ``"direct"`` otherwise (logged at INFO).
    tol : float
        Relative residual :math:`\|b - A x\| / \|b\|` that CG must reach.
    maxiter : int
        Most CG iterations.
    B : ndarray, optional
        Near-null space for the AMG hierarchy, ``(n, k)`` over the unknowns
        of the system solved (e.g. the rigid body modes of a condensed
        elasticity system); default the constant vector, which suits scalar
        problems (elasticity converges with it too, in more iterations).
    iterative_from : int, optional
        Size from which ``"auto"`` goes iterative (default
        :data:`AUTO_ITERATIVE`).
    strength : str or tuple, optional
        pyamg's strength of connection (``smoothed_aggregation_solver``'s
        ``strength``), default :data:`AMG_STRENGTH`; ``"anisotropic"``:
        :data:`AMG_STRENGTH_ANISOTROPIC`, for stretched cells (directional
        supports); ``"default"``: :data:`AMG_STRENGTH`; ``"symmetric"`` is
        pyamg's own default.

    Returns
    -------
    callable
        ``solve(A, b, x0=None)``; the last solve's ``iterations`` and
        ``residual`` (``None`` for direct solves) and ``method`` are kept on
        it as attributes.

    Raises
    ------
    SolverError
        If CG does not reach ``tol`` in ``maxiter`` iterations (nothing is
        returned quietly); the message gives the residual reached and what to
        try.
    ImportError
        ``kind="amg"`` without pyamg installed (the extra ``amg``).
    """
    if kind not in KINDS:
        raise ValueError(f"solver(kind={kind!r}); use one of {KINDS}.")
    if not (np.isfinite(tol) and 0 < tol < 1):
        raise ValueError(f"solver(tol={tol!r}); use a relative residual in (0, 1), "
                         "e.g. 1e-10.")
    if int(maxiter) < 1:
        raise ValueError(f"solver(maxiter={maxiter!r}); use a positive integer.")
    if kind == "amg":
        _pyamg()
    limit = AUTO_ITERATIVE if iterative_from is None else int(iterative_from)
    if strength is None:
        strength = AMG_STRENGTH
    elif isinstance(strength, str):
        strength = AMG_PRESETS.get(strength, strength)

    def solve(A, b, x0=None, **kwargs):
        A = sp.csr_matrix(A)
        b = np.asarray(b, dtype=np.float64)
        method = _auto_method(A, b, limit) if kind == "auto" else kind
        solve.method = method
        if method == "direct":
            solve.iterations = solve.residual = None
            return spsolve(A.tocsc(), b)
        return _amg_cg(A, b, x0, tol, int(maxiter), B, solve, strength)

    solve.method = solve.iterations = solve.residual = None
    return solve


def _auto_method(A, b, limit):
    """``"amg"`` for a symmetric system of at least ``limit`` unknowns (one
    right-hand side) where pyamg is installed, else ``"direct"`` (logged)."""
    method = "direct"
    if A.shape[0] >= limit and b.ndim == 1 and is_symmetric(A):
        try:
            _pyamg()
            method = "amg"
        except ImportError:
            logger.info("solver('auto'): pyamg is not installed, so %d unknowns "
                        "go to the direct solver (pip install pyamg for AMG-CG)",
                        A.shape[0])
    logger.info("solver('auto'): %s for %d unknowns", method, A.shape[0])
    return method


def _amg_cg(A, b, x0, tol, maxiter, B, info, strength=AMG_STRENGTH):
    """CG with a smoothed-aggregation AMG preconditioner; raises
    :class:`SolverError` unless the relative residual reaches ``tol``."""
    pyamg = _pyamg()
    if b.ndim != 1:
        raise ValueError(f"solver('amg') solves one right-hand side at a time; b has "
                         f"shape {b.shape}.")
    nb = np.linalg.norm(b)
    if nb == 0.0:
        info.iterations, info.residual = 0, 0.0
        return np.zeros_like(b)
    ml = pyamg.smoothed_aggregation_solver(A, B=B, symmetry="symmetric", strength=strength)
    res = []
    x = ml.solve(b, x0=x0, tol=tol, maxiter=maxiter, accel="cg", residuals=res)
    rel = float(np.linalg.norm(b - A @ x) / nb)
    info.iterations, info.residual = len(res) - 1, rel
    logger.info("AMG-CG: %d unknowns, %d iterations, relative residual %.2e",
                A.shape[0], info.iterations, rel)
    if not rel <= 10 * tol:  # pyamg's stopping test is on the preconditioned residual
        raise SolverError(
            f"AMG-CG did not converge: relative residual {rel:.2e} after "
            f"{info.iterations} iterations (tol={tol:g}, maxiter={maxiter}). The matrix "
            "may not be symmetric positive definite (a singular stiffness: missing "
            "essential conditions, or supports so large that the RK functions are nearly "
            "dependent), or it needs more iterations; try solver('direct') or a larger "
            "maxiter.", residual=rel, iterations=info.iterations)
    return x
