r"""The critical time step :math:`\Delta t_{crit} = 2 / \sqrt{\lambda_{max}(M^{-1}K)}`.

Element-size rules do not exist for particles and are unsafe at large strain
(METHOD.md, section 3), so the largest eigenvalue is estimated from the model
itself, matrix-free: :math:`K v` is the directional derivative of the internal
force (central differences of the fused force kernel in *probe* mode: no
history update, J2 answers with its elastic trial response, i.e. the elastic
tangent at the current plastic state).

The iteration is Lanczos in the M-inner product (power iteration on
:math:`M^{-1}K` with the Krylov space kept, which converges on the extreme
eigenvalue many times faster), with full reorthogonalization.  Its Ritz value
:math:`\theta` lies *below* :math:`\lambda_{max}`, so a plain power iteration
gives a step that is too large.  The returned value is :math:`\theta + \rho`
with :math:`\rho = \beta_k |s_k|` the residual norm of the Ritz pair: an
eigenvalue lies in :math:`[\theta - \rho, \theta + \rho]` (Krylov-Bogoliubov),
so once the pair has converged on the top of the spectrum the estimate is an
upper bound of :math:`\lambda_{max}` and the step a lower bound of the
critical one.  A warm start from the previous Ritz vector makes re-estimates
cheap.
"""
import numpy as np
from scipy.linalg import eigh_tridiagonal


def lanczos_max(apply_K, mass_apply, mass_solve, v0, maxiter=40, tol=1e-3):
    """Upper estimate of :math:`\\lambda_{max}` of :math:`M^{-1}K`.

    Parameters
    ----------
    apply_K : callable
        ``K v`` for a vector of the free DOFs.
    mass_apply, mass_solve : callable
        ``M v`` and ``M^{-1} v``.
    v0 : ndarray
        Starting vector (any nonzero vector of the free DOFs).
    maxiter : int
        Largest Krylov dimension.
    tol : float
        Stop when the residual :math:`\\rho \\le` ``tol`` :math:`\\theta`.

    Returns
    -------
    lam : float
        :math:`\\theta + \\rho`.
    vec : ndarray
        The Ritz vector (a warm start for the next call).
    info : dict
        ``theta``, ``rho``, ``iterations`` (products with K).
    """
    n = len(v0)
    maxiter = max(1, min(maxiter, n))
    Q = np.zeros((maxiter, n))
    MQ = np.zeros((maxiter, n))
    alpha, beta = [], []
    q = np.asarray(v0, dtype=np.float64)
    nq = np.sqrt(q @ mass_apply(q))
    if not nq > 0:
        raise ValueError("lanczos_max: the starting vector is zero.")
    q = q / nq
    theta, rho, s = 0.0, np.inf, np.ones(1)
    for j in range(maxiter):
        Q[j] = q
        MQ[j] = mass_apply(q)
        Kq = apply_K(q)
        a = float(q @ Kq)
        w = mass_solve(Kq) - a * q
        if j > 0:
            w -= beta[-1] * Q[j - 1]
        for _ in range(2):  # full reorthogonalization (M-inner product)
            w -= (MQ[:j + 1] @ w) @ Q[:j + 1]
        b = float(np.sqrt(max(w @ mass_apply(w), 0.0)))
        alpha.append(a)
        beta.append(b)
        if j == 0:
            evals, evecs = np.array([a]), np.ones((1, 1))
        else:
            evals, evecs = eigh_tridiagonal(np.array(alpha), np.array(beta[:-1]))
        theta = float(evals[-1])
        s = evecs[:, -1]
        rho = b * abs(s[-1])
        if rho <= tol * abs(theta) or b <= 1e-14 * abs(theta):
            break
        q = w / b
    k = len(alpha)
    vec = s @ Q[:k]
    return theta + rho, vec, {"theta": theta, "rho": rho, "iterations": k}
