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
cheap, but it converges on the old mode: when the critical mode moves (in the
Taylor bar, from the far end to the impact face as the face flattens) the
short iteration stops on the old one, and :math:`\theta + \rho` bounds that
mode's eigenvalue, not :math:`\lambda_{max}` (measured: an estimate of 0.098
us where the stable step was 0.085).  The run therefore adds, to the warm
start, as much again of random motion on the cells whose frequency proxy has
grown most (``focus`` of :meth:`Model.stable_time_step`).

Between estimates :class:`StepFollower` predicts the step from a per-cell
frequency proxy that the force kernels return every step (at no extra pass),
and asks for a new estimate once the prediction has fallen by
``reestimate_strain``.
"""
import numba
import numpy as np
from scipy.linalg import eigh_tridiagonal

# The vector operations of the iteration are numba loops, not BLAS: a
# multithreaded BLAS spins its threads after every call, and on a machine with
# few cores they take the time of the force kernels that follow (measured: an
# iteration cost 3.9 force evaluations instead of 1.1 on 2 shared cores).

@numba.njit(cache=True)
def _dot(a, b):
    s = 0.0
    for i in range(len(a)):
        s += a[i] * b[i]
    return s


@numba.njit(cache=True)
def _reorthogonalize(w, Q, MQ, k):
    """Two passes of classical Gram-Schmidt of w against the rows Q[:k] in
    the M-inner product (MQ = M Q), in place."""
    n = len(w)
    c = np.empty(k)
    for _ in range(2):
        for i in range(k):
            s = 0.0
            for j in range(n):
                s += MQ[i, j] * w[j]
            c[i] = s
        for i in range(k):
            ci = c[i]
            for j in range(n):
                w[j] -= ci * Q[i, j]


@numba.njit(cache=True)
def _combine(s, Q, k):
    out = np.zeros(Q.shape[1])
    for i in range(k):
        si = s[i]
        for j in range(Q.shape[1]):
            out[j] += si * Q[i, j]
    return out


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
    q = np.ascontiguousarray(v0, dtype=np.float64)
    nq = np.sqrt(_dot(q, mass_apply(q)))
    if not nq > 0:
        raise ValueError("lanczos_max: the starting vector is zero.")
    q = q / nq
    theta, rho, s = 0.0, np.inf, np.ones(1)
    for j in range(maxiter):
        Q[j] = q
        MQ[j] = mass_apply(q)
        Kq = np.ascontiguousarray(apply_K(q), dtype=np.float64)
        a = _dot(q, Kq)
        w = np.ascontiguousarray(mass_solve(Kq), dtype=np.float64) - a * q
        if j > 0:
            w -= beta[-1] * Q[j - 1]
        _reorthogonalize(w, Q, MQ, j + 1)  # full reorthogonalization (M-inner product)
        b = float(np.sqrt(max(_dot(w, np.ascontiguousarray(mass_apply(w))), 0.0)))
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
    vec = _combine(np.ascontiguousarray(s), Q, k)
    return theta + rho, vec, {"theta": theta, "rho": rho, "iterations": k}


class StepFollower:
    r"""The stable step between Lanczos estimates (:meth:`Model.run`).

    Every step the force kernels give each cell's mean frequency proxy
    :math:`\omega_c` (:func:`~.materials.frequency_proxy`: the squared
    frequency of the cell's points up to a constant, from the current
    deformation gradients; for Hencky J2 :math:`\mathrm{tr}(C^{-1}\Gamma)`).  At
    an estimate each cell gets the weight :math:`\kappa_c = \min(1/\omega_c,
    1/(\rho\,\max_{zone}\omega))`; after it the stable step is predicted as
    the estimate times :math:`\min(1, R^{-1/2})`, :math:`R = \max_c \kappa_c
    \omega_c`: each cell's frequency grows with its own proxy, and every cell
    within a factor :math:`\rho` (``rho``, 0.5) of its zone's largest proxy
    counts as a candidate for the critical one (the proxy ranks cells only
    roughly).  The step in use is ``safety`` times the prediction; a new
    estimate is due once the prediction has fallen by ``fall`` (or after
    ``every`` steps).  Each estimate checks the prediction: the ratio of the
    step just used to the new estimate is kept (:attr:`used_ratio`); where it
    comes above :math:`(1 + \text{safety})/2` the threshold is halved (down to
    0.5%), and it grows back (x 1.5, up to ``fall``) while the prediction holds.
    """

    def __init__(self, dt_est, safety, fall, every, rho=0.5):
        self.safety, self.fall, self.every, self.rho = safety, fall, every, rho
        self.monitor = fall is not None and bool(np.isfinite(fall))
        self.threshold = fall if self.monitor else np.inf
        self.dt_est, self.n_est = dt_est, 0
        self.kappa = None
        self.used_ratio = []

    def calibrate(self, omegas):
        """Cell weights from the proxies ``omegas`` (one array per zone) of the
        state of the last estimate."""
        if not self.monitor:
            return
        self.kappa = []
        for om in omegas:
            top = om.max() if len(om) else 0.0
            with np.errstate(divide="ignore"):
                k = np.minimum(1.0 / om, 1.0 / (self.rho * top)) if top > 0 else \
                    np.zeros_like(om)
            self.kappa.append(np.where(om > 0, k, 0.0))

    def factor(self, omegas):
        """Predicted stable step over the last estimate (<= 1)."""
        if not self.monitor or self.kappa is None:
            return 1.0
        R = max(float((k * om).max()) if len(om) else 0.0
                for k, om in zip(self.kappa, omegas))
        return 1.0 / np.sqrt(R) if R > 1.0 else 1.0

    def focus(self, omegas, t, cells, nnodes):
        """Node weights (nnodes,) for the warm start of the next estimate: each
        cell's :math:`(\\kappa_c\\omega_c / R)^8` on its vertices (``t`` the
        mesh connectivity, ``cells`` each zone's mesh element per cell)."""
        w = np.zeros(nnodes)
        if self.kappa is None:
            return w
        R = max(float((k * om).max()) if len(om) else 0.0
                for k, om in zip(self.kappa, omegas))
        if not R > 0:
            return w
        for k, om, c in zip(self.kappa, omegas, cells):
            wc = (k * om / R) ** 8
            np.maximum.at(w, t[:, c].ravel(), np.tile(wc, t.shape[0]))
        return w

    def due(self, factor, nstep, step, auto):
        """Whether a new estimate is due at this step."""
        return (nstep - self.n_est >= self.every or factor < 1.0 - self.threshold
                or (not auto and step > self.dt_est * factor))

    def estimated(self, dt_new, nstep, step_used, omegas):
        """Book a new estimate ``dt_new`` made after a step ``step_used``, at the
        state of the proxies ``omegas``."""
        ratio = step_used / dt_new
        self.used_ratio.append(ratio)
        if self.monitor:
            if ratio > 0.5 * (1.0 + self.safety):
                self.threshold = max(0.5 * self.threshold, 0.005)
            else:
                self.threshold = min(1.5 * self.threshold, self.fall)
        self.dt_est, self.n_est = dt_new, nstep
        self.calibrate(omegas)
