r"""Window (kernel) functions of the reproducing kernel approximation.

A window :math:`w_a(\mathbf{x} - \mathbf{x}_I)` has compact support of radius
:math:`a_I` around particle :math:`I`.  It is a one-dimensional B-spline
:math:`\phi(z)` of the normalized distance :math:`z = r / a_I`, combined over
the coordinates in one of two ways:

- *box* (tensor-product) support, LS-DYNA's default:
  :math:`w = \prod_k \phi(|x_k - x_{Ik}| / a_I)`;
- *spherical* support: :math:`w = \phi(\|\mathbf{x} - \mathbf{x}_I\| / a_I)`.

With per-direction (directional) supports :math:`a_{I,k}` (``support_shape=
"directional"`` of :class:`~skfem_meshfree.zones.Zone`) the box window is
:math:`\prod_k \phi(|x_k - x_{Ik}| / a_{I,k})` and the spherical one
:math:`\phi(z)` of the scaled distance
:math:`z = (\sum_k ((x_k - x_{Ik}) / a_{I,k})^2)^{1/2}` (an axis-aligned
ellipse or ellipsoid).  The compiled functions take the radii as an array of
length 1 (one radius, isotropic) or ``dim`` (one per coordinate).

The cubic B-spline follows the RKPM2D convention, :math:`\phi(0) = 2/3`:

.. math::

    \phi(z) = \begin{cases}
        2/3 - 4z^2 + 4z^3 & 0 \le z \le 1/2 \\
        4/3 - 4z + 4z^2 - (4/3) z^3 & 1/2 < z \le 1 \\
        0 & z > 1
    \end{cases}

The quadratic B-spline is the standard one on :math:`[-3/2, 3/2]` rescaled to
:math:`[-1, 1]` (:math:`t = 3z/2`): :math:`3/4 - t^2` for :math:`t \le 1/2`,
:math:`(3/2 - t)^2 / 2` for :math:`1/2 < t \le 3/2`.  It is only
:math:`C^1`; prefer the cubic spline unless you study the kernel's effect.

Examples
--------
>>> import numpy as np
>>> from skfem_meshfree.shape.windows import window
>>> float(window(np.array([0.0]), "cubic")[0])
0.6666666666666666
>>> float(window(np.array([1.0]), "cubic")[0])
0.0
"""
import numba
import numpy as np

#: LLVM fast-math flags of the hot loops: reassociation and fused multiply-add,
#: but no assumption that values are finite (so NaN/inf still propagate).
FASTMATH = {"contract", "reassoc", "nsz", "arcp"}

#: Kernel names accepted by :class:`~skfem_meshfree.MeshfreeBasis`, mapped to
#: ``(spline id, spherical support?)``.
KERNELS = {
    "cubic": (0, False),
    "quadratic": (1, False),
    "cubic-sphere": (0, True),
    "quadratic-sphere": (1, True),
}


def parse_kernel(kernel):
    """Return ``(spline id, spherical)`` for a kernel name, or raise.

    Parameters
    ----------
    kernel : str
        One of ``"cubic"`` (default of the package, box support),
        ``"quadratic"`` (box), ``"cubic-sphere"``, ``"quadratic-sphere"``.
    """
    try:
        return KERNELS[kernel]
    except (KeyError, TypeError):
        raise ValueError(
            f"Unknown kernel {kernel!r}; use one of {sorted(KERNELS)} "
            "('cubic' is the box-support cubic B-spline, the default)."
        ) from None


@numba.njit(cache=True, fastmath=FASTMATH)
def spline(z, kind):
    """Value and derivative of the 1D B-spline window at ``z >= 0``.

    ``kind`` 0 is the cubic spline, 1 the quadratic one (see module doc).
    """
    if kind == 0:
        if z <= 0.5:
            return 2.0 / 3.0 - 4.0 * z * z + 4.0 * z * z * z, -8.0 * z + 12.0 * z * z
        if z < 1.0:
            return (4.0 / 3.0 - 4.0 * z + 4.0 * z * z - 4.0 / 3.0 * z * z * z,
                    -4.0 + 8.0 * z - 4.0 * z * z)
        return 0.0, 0.0
    t = 1.5 * z
    if t <= 0.5:
        return 0.75 - t * t, -2.0 * t * 1.5
    if t < 1.5:
        return 0.5 * (1.5 - t) ** 2, -(1.5 - t) * 1.5
    return 0.0, 0.0


@numba.njit(cache=True, fastmath=FASTMATH)
def window_and_gradient(dx, a, kind, spherical, grad):
    """Window value ``w`` and its gradient ``grad`` (filled in place).

    ``dx = x - x_I`` (length dim), ``a`` the particle's support radii: an
    array of length 1 (isotropic) or dim (one radius per coordinate).
    Returns ``w``.
    """
    if a.shape[0] == 1:
        return _iso_window_and_gradient(dx, a[0], kind, spherical, grad)
    return _directional_window_and_gradient(dx, a, kind, spherical, grad)


@numba.njit(cache=True, fastmath=FASTMATH)
def window_value(dx, a, kind, spherical):
    """Window value only (no gradient), as :func:`window_and_gradient`."""
    if a.shape[0] == 1:
        return _iso_window_value(dx, a[0], kind, spherical)
    return _directional_window_value(dx, a, kind, spherical)


@numba.njit(cache=True, fastmath=FASTMATH)
def _iso_window_and_gradient(dx, a, kind, spherical, grad):
    """:func:`window_and_gradient` with one radius ``a`` (a number)."""
    dim = dx.shape[0]
    if spherical:
        r = 0.0
        for k in range(dim):
            r += dx[k] * dx[k]
        r = np.sqrt(r)
        w, dw = spline(r / a, kind)
        for k in range(dim):
            grad[k] = dw * dx[k] / (r * a) if r > 0.0 else 0.0
        return w
    w = 1.0
    for k in range(dim):
        grad[k] = 1.0
    for k in range(dim):
        z = abs(dx[k]) / a
        wk, dwk = spline(z, kind)
        sgn = 1.0 if dx[k] >= 0.0 else -1.0
        for j in range(dim):
            if j == k:
                grad[j] *= dwk * sgn / a
            else:
                grad[j] *= wk
        w *= wk
    return w


@numba.njit(cache=True, fastmath=FASTMATH)
def _iso_window_value(dx, a, kind, spherical):
    """:func:`window_value` with one radius ``a`` (a number)."""
    dim = dx.shape[0]
    if spherical:
        r = 0.0
        for k in range(dim):
            r += dx[k] * dx[k]
        return spline(np.sqrt(r) / a, kind)[0]
    w = 1.0
    for k in range(dim):
        w *= spline(abs(dx[k]) / a, kind)[0]
    return w


@numba.njit(cache=True, fastmath=FASTMATH)
def _directional_window_and_gradient(dx, a, kind, spherical, grad):
    """:func:`window_and_gradient` with one radius per coordinate, ``a[k]``."""
    dim = dx.shape[0]
    if spherical:  # the scaled distance z = |(dx_k / a_k)_k|
        z = 0.0
        for k in range(dim):
            t = dx[k] / a[k]
            z += t * t
        z = np.sqrt(z)
        w, dw = spline(z, kind)
        for k in range(dim):  # dz/dx_k = dx_k / (a_k^2 z)
            grad[k] = dw * dx[k] / (z * a[k] * a[k]) if z > 0.0 else 0.0
        return w
    w = 1.0
    for k in range(dim):
        grad[k] = 1.0
    for k in range(dim):
        wk, dwk = spline(abs(dx[k]) / a[k], kind)
        sgn = 1.0 if dx[k] >= 0.0 else -1.0
        for j in range(dim):
            if j == k:
                grad[j] *= dwk * sgn / a[k]
            else:
                grad[j] *= wk
        w *= wk
    return w


@numba.njit(cache=True, fastmath=FASTMATH)
def _directional_window_value(dx, a, kind, spherical):
    """:func:`window_value` with one radius per coordinate, ``a[k]``."""
    dim = dx.shape[0]
    if spherical:
        z = 0.0
        for k in range(dim):
            t = dx[k] / a[k]
            z += t * t
        return spline(np.sqrt(z), kind)[0]
    w = 1.0
    for k in range(dim):
        w *= spline(abs(dx[k]) / a[k], kind)[0]
    return w


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _window_many(dx, a, kind, spherical, w, dw):
    """:func:`window_and_gradient` at every row of ``dx`` and ``a``.  The error
    model is the kernels' (numba compiles the window once per signature under
    its first caller's error model and fastmath flags)."""
    g = np.empty(dx.shape[1])
    for i in range(dx.shape[0]):
        w[i] = window_and_gradient(dx[i], a[i], kind, spherical, g)
        dw[i, :] = g


def window(dx, kernel="cubic", a=1.0, gradient=False):
    """Evaluate a window on an array of offsets (a vectorized helper).

    Parameters
    ----------
    dx : ndarray
        Offsets ``x - x_I``, shape ``(npoints,)`` in 1D or ``(npoints, dim)``.
    kernel : str
        Kernel name, see :data:`KERNELS`.
    a : float or ndarray
        Support radius: a number, one per offset ``(npoints,)``, or one per
        offset and coordinate ``(npoints, dim)`` (directional supports).
    gradient : bool
        Also return the gradient, shape ``(npoints, dim)``.
    """
    kind, spherical = parse_kernel(kernel)
    dx = np.asarray(dx, dtype=np.float64)
    if dx.ndim == 1:
        dx = dx[:, None]
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 2:
        a = np.broadcast_to(a, dx.shape).copy()
    else:
        a = np.broadcast_to(a, dx.shape[:1]).reshape(-1, 1).copy()
    w = np.empty(dx.shape[0])
    dw = np.empty(dx.shape)
    _window_many(np.ascontiguousarray(dx), a, kind, spherical, w, dw)
    return (w, dw) if gradient else w
