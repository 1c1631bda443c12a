r"""The critical time step :math:`\Delta t_{crit} = 2 / \sqrt{\lambda_{max}(M^{-1}K)}`.

Element-size rules do not exist for particles and are unsafe at large strain
(see docs/method.md, section 3), so the largest eigenvalue is estimated from
the model itself, matrix-free: :math:`K v` is the directional derivative of
the internal force (differences of the fused force kernel in *probe* mode: no
history update, J2 answers with its elastic trial response, i.e. the elastic
tangent at the current plastic state).

The iteration is Lanczos in the M-inner product with full
reorthogonalization.  Its Ritz value :math:`\theta` lies *below*
:math:`\lambda_{max}`; the returned value is :math:`\theta + \rho` with
:math:`\rho = \beta_k |s_k|` the residual norm of the Ritz pair: an
eigenvalue lies in :math:`[\theta - \rho, \theta + \rho]`
(Krylov-Bogoliubov), so once the pair has converged on the top of the
spectrum the estimate is an upper bound of :math:`\lambda_{max}` and the
step a lower bound of the critical one.  A warm start from the previous Ritz
vector makes re-estimates cheap; since it converges on the old mode, the run
adds to it as much again of random motion on the cells whose frequency proxy
has grown most (``focus`` of :meth:`StableStep.estimate`).

Between estimates :class:`StepFollower` predicts the step from a per-cell
frequency proxy that the force kernels return every step (at no extra pass),
and asks for a new estimate once the prediction has fallen by
``reestimate_strain``.  :class:`StableStep` holds the estimate's state (warm
start, last info, the run's follower); :func:`collapse_error` names the cell
where the step collapsed.
"""
import numba
import numpy as np
from scipy.linalg import eigh_tridiagonal

from .errors import StableStepCollapseError

__all__ = ["lanczos_max", "StepFollower", "StableStep", "collapse_error"]

# The vector operations of the iteration are numba loops, not BLAS: a
# multithreaded BLAS spins its threads after every call, taking the cores from
# the force kernels that follow.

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


@numba.njit(cache=True)
def _max_product(k, om):
    """``max(k * om)``, 0 for empty arrays (the proxies are >= 0)."""
    top = 0.0
    for i in range(len(k)):
        top = max(top, k[i] * om[i])
    return top


class StepFollower:
    r"""The stable step between Lanczos estimates (:func:`.run.run`).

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
        R = 0.0
        for k, om in zip(self.kappa, omegas):
            R = max(R, _max_product(k, om))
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


class StableStep:
    """The stable-step estimate of a model: Lanczos on :math:`M^{-1}K` with a
    warm start from the last Ritz vector.

    Parameters
    ----------
    force : callable
        ``force(d)``: the internal force (nnodes, dim) at coefficients d,
        history untouched (probe mode).
    mass : Mass
        Its ``active`` nodes and ``on_free(free)`` products.
    contacts : list
        Contact methods (the live list of the model): their
        ``stiffness_times(d, v)`` enter every product, and ``estimated(d)`` is
        called once after each estimate.
    extent : float
        The model's largest extent (the scale of the difference step).

    Attributes
    ----------
    follower : StepFollower or None
        The step prediction of the last run.
    """

    def __init__(self, force, mass, contacts, extent):
        self.force, self.mass, self.contacts, self.extent = force, mass, contacts, extent
        self._ritz = None
        self._info = None
        self.follower = None
        self._books_contacts = True  # a fork's estimates leave the contacts alone

    @property
    def ritz(self):
        """The last Ritz vector (over the free DOFs; the next warm start) or ``None``."""
        return self._ritz

    @property
    def info(self):
        """``theta``, ``rho``, ``iterations`` of the last estimate (``None`` before one)."""
        return self._info

    def forget(self):
        """Start the next estimate cold (the model changed)."""
        self._ritz = None

    def fork(self):
        """A :class:`StableStep` on the same model with its own copy of the warm
        start, whose estimates change neither this one's nor the contacts'
        springs of record (:meth:`~.contact.ContactMethod.estimated`)."""
        other = StableStep(self.force, self.mass, self.contacts, self.extent)
        other._ritz = self._ritz
        other._books_contacts = False
        return other

    def estimate(self, d, fixed, maxiter=40, tol=1e-3, f0=None, focus=None):
        r"""Critical step :math:`2/\sqrt{\lambda_{max}(M^{-1}K)}` at coefficients
        ``d`` with the DOFs ``fixed`` (nnodes, dim) held, no safety factor.
        ``f0``: the internal force at ``d`` if known; ``focus`` (nnodes,):
        weights of a random part added to the warm start."""
        free = self.mass.active[:, None] & ~fixed
        nfree = int(free.sum())
        if nfree == 0:
            return np.inf
        ext = self.extent
        d0 = d.copy()
        if f0 is None:
            f0 = self.force(d0)

        def apply_K(v):  # forward difference: one force evaluation per product
            vv = np.zeros(fixed.shape)
            vv[free] = v
            h = 1e-7 * ext / max(np.abs(v).max(), 1e-300)
            out = (self.force(d0 + h * vv) - f0) / h
            for ct in self.contacts:
                out += ct.stiffness_times(d, vv)
            return out[free]

        mass_apply, mass_solve = self.mass.on_free(free)
        v0 = self._start_vector(nfree, free, focus, mass_apply)
        lam, vec, info = lanczos_max(apply_K, mass_apply, mass_solve, v0, maxiter, tol)
        self._ritz = vec
        self._info = info
        if self._books_contacts:
            for ct in self.contacts:
                ct.estimated(d)
        if not lam > 0:
            return np.inf
        return 2.0 / np.sqrt(lam)

    def _start_vector(self, nfree, free, focus, mass_apply):
        """Random (cold), or the last Ritz vector plus a tenth of random motion
        and, with ``focus``, as much again on the focused nodes (warm)."""
        rng = np.random.default_rng(0)
        v0 = rng.standard_normal(nfree)
        ritz = self._ritz
        if ritz is not None and len(ritz) == nfree:
            v1 = ritz + 0.1 * np.abs(ritz).max() * v0
            if focus is not None:
                w = np.broadcast_to(np.asarray(focus, dtype=np.float64)[:, None],
                                    free.shape)[free] * rng.standard_normal(nfree)
                nw = np.sqrt(np.sum(w * mass_apply(w)))  # not BLAS: see above
                nr = np.sqrt(np.sum(v1 * mass_apply(v1)))
                if nw > 0:
                    v1 = v1 + (nr / nw) * w  # as much again, on the hot cells
            v0 = v1
        return v0


def collapse_error(follower, omegas, cells, mesh, pred, first, dt_min, t, nstep):
    """The :class:`StableStepCollapseError` of a step ``pred`` below ``dt_min``
    times the ``first`` estimate at time t, naming the zone that sets the
    predicted step (largest :math:`\\kappa\\omega`) and in it the cell with the
    highest frequency proxy (``omegas``, ``cells``: per zone, the proxies and
    the mesh element of each cell)."""
    zone = cell = None
    where = ""
    if follower.monitor and follower.kappa is not None:
        drive = [float((k * om).max()) if len(om) else -np.inf
                 for k, om in zip(follower.kappa, omegas)]
        if max(drive) > -np.inf:
            zone = int(np.argmax(drive))
            cell = int(cells[zone][int(np.argmax(omegas[zone]))])
    if cell is not None:
        where = (f"; the critical cell is mesh element {cell} (basis {zone}), at "
                 f"{np.round(mesh.p[:, mesh.t[:, cell]].mean(axis=1), 6)} in "
                 "the reference configuration")
    return StableStepCollapseError(
        f"the stable step {pred:.4g} fell below dt_min={dt_min:g} times its first "
        f"estimate {first:.4g} at t = {t:.6g} (step {nstep}){where}: the model is "
        "too distorted to go on at a bearable cost.", time=t, step=pred, first=first,
        zone=zone, cell=cell)
