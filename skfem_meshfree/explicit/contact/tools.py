"""Rigid tools: surfaces that translate with a prescribed ``velocity(t)``.

A tool's :meth:`RigidTool.gap` is its whole contract: for current points x
(npts, dim) the signed distance g (npts,; negative: penetration) and the unit
normals n (npts, dim) pointing out of the tool.
"""
import numba
import numpy as np

from ...errors import InputValueError
from ..inputs import Range, TimeFunction, real_array, show

__all__ = ["RigidTool", "RigidPlane", "RigidCircle", "RigidSphere", "RigidCylinder",
           "RigidPolyline", "checked_gap"]


def _vector(v, dim, name):
    a = real_array(name, v).ravel()
    if a.shape != (dim,) or not np.all(np.isfinite(a)):
        raise InputValueError(f"{name}={show(v)}: give a finite vector of length {dim}.")
    return a


def _radius(radius):
    return Range("the tool's radius", gt=0.0).check("radius", radius)


def _radial_gap(r, radius):
    """Distance beyond ``radius`` and unit direction of the vectors r (npts, dim)."""
    dist = np.linalg.norm(r, axis=1)
    return dist - radius, r / np.where(dist > 0, dist, 1.0)[:, None]


@numba.njit(cache=True)
def _round_gap(x, center, radius):
    """:func:`_radial_gap` of ``x - center`` for points x (npts, dim), in
    one pass (the same operations)."""
    npts, dim = x.shape
    g = np.empty(npts)
    n = np.empty((npts, dim))
    for i in range(npts):
        s = 0.0
        for c in range(dim):
            r = x[i, c] - center[c]
            n[i, c] = r
            s += r * r
        dist = np.sqrt(s)
        g[i] = dist - radius
        inv = dist if dist > 0 else 1.0
        for c in range(dim):
            n[i, c] = n[i, c] / inv
    return g, n


class RigidTool:
    """Base class: a rigid surface translating with ``velocity(t)``."""

    dim = None

    def __init__(self, velocity=None):
        if velocity is not None and not callable(velocity):
            v = _vector(velocity, self.dim, "velocity")

            def velocity(t, v=v):  # a constant velocity
                return v
        elif velocity is not None:  # checked at every call: a finite vector of length dim
            velocity = TimeFunction(f"{type(self).__name__}: velocity", velocity,
                                    ((self.dim,),), f"a vector of {self.dim} numbers (the "
                                    "tool's velocity at t; a scalar is not broadcast)")
            velocity.validate(0.0)
        self.velocity = velocity
        self._t = 0.0
        self.offset = np.zeros(self.dim)

    def advance(self, t):
        """Move the tool to time t (midpoint rule on its velocity)."""
        if self.velocity is not None and t > self._t:
            v = np.asarray(self.velocity(0.5 * (self._t + t)), dtype=np.float64)
            self.offset = self.offset + v * (t - self._t)
        self._t = max(self._t, t)

    def position(self, t=None):
        """Current position of the tool's reference point."""
        return self.reference + self.offset

    def gap(self, x):
        """Signed distance (npts,) and unit outward normals (npts, dim) of
        points x (npts, dim); negative distance is penetration."""
        raise NotImplementedError


class RigidPlane(RigidTool):
    """A rigid plane (a line in 2D) through ``point`` with unit ``normal``
    pointing toward the body."""

    def __init__(self, point, normal, velocity=None):
        point = real_array("point", point).ravel()
        self.dim = len(point)
        self.reference = _vector(point, self.dim, "point")
        n = _vector(normal, self.dim, "normal")
        if not np.linalg.norm(n) > 0:
            raise InputValueError("normal=[0, ...]: the plane's normal must be nonzero.")
        self.normal = n / np.linalg.norm(n)
        super().__init__(velocity)

    def gap(self, x):
        g = (x - self.position()) @ self.normal
        return g, np.broadcast_to(self.normal, x.shape)


class _Round(RigidTool):
    def __init__(self, center, radius, velocity=None, dim=None):
        center = real_array("center", center).ravel()
        self.dim = len(center)
        if dim is not None and self.dim != dim:
            raise InputValueError(f"{type(self).__name__} is a {dim}D tool: center needs "
                             f"{dim} coordinates, got {self.dim}.")
        self.reference = _vector(center, self.dim, "center")
        self.radius = _radius(radius)
        super().__init__(velocity)

    def gap(self, x):
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim:
            return _radial_gap(x - self.position(), self.radius)
        return _round_gap(x, self.position(), float(self.radius))


class RigidCircle(_Round):
    """A rigid circle (2D: a cylinder's section), ``center``, ``radius``."""

    def __init__(self, center, radius, velocity=None):
        super().__init__(center, radius, velocity, dim=2)


class RigidSphere(_Round):
    """A rigid sphere (3D), ``center``, ``radius``."""

    def __init__(self, center, radius, velocity=None):
        super().__init__(center, radius, velocity, dim=3)


class RigidCylinder(RigidTool):
    """An infinite rigid cylinder (3D) of ``radius`` about the line through
    ``point`` along ``axis``."""

    def __init__(self, point, axis, radius, velocity=None):
        self.dim = 3
        self.reference = _vector(point, 3, "point")
        a = _vector(axis, 3, "axis")
        self.axis = a / np.linalg.norm(a)
        self.radius = _radius(radius)
        super().__init__(velocity)

    def gap(self, x):
        r = x - self.position()
        return _radial_gap(r - np.outer(r @ self.axis, self.axis), self.radius)


class RigidPolyline(RigidTool):
    """A rigid 2D tool bounded by a polyline, its corners rounded by ``fillet``.

    ``points`` (npts, 2) run with the tool on their *left* (counter-clockwise
    about the tool: a punch above the work piece is traced down its left
    flank, along its face from left to right, up its right flank).  The tool is the
    set of points within ``fillet`` of the polyline offset inward by
    ``fillet``: convex corners become arcs of radius ``fillet``.
    """

    def __init__(self, points, fillet=0.0, velocity=None):
        P = real_array("points", points)
        if P.ndim != 2 or P.shape[1] != 2 or len(P) < 2 or not np.all(np.isfinite(P)):
            raise InputValueError(f"points={show(points)}: give a finite (npts >= 2, 2) array.")
        self.dim = 2
        self.fillet = Range("the corners' radius", ge=0.0).check("fillet", fillet)
        seg = np.diff(P, axis=0)
        L = np.linalg.norm(seg, axis=1)
        if not np.all(L > 0):
            raise InputValueError("points: two consecutive points repeat; give each corner once.")
        t = seg / L[:, None]
        nout = np.c_[t[:, 1], -t[:, 0]]  # right normal: out of the tool
        # offset every segment into the tool by the fillet, corners by intersection
        Q = P.copy()
        Q[0] -= self.fillet * nout[0]
        Q[-1] -= self.fillet * nout[-1]
        for k in range(1, len(P) - 1):
            nb = nout[k - 1] + nout[k]
            c = 1.0 + nout[k - 1] @ nout[k]
            Q[k] = P[k] - self.fillet * nb / max(c, 1e-12)
        self.reference = np.zeros(2)
        self._Q, self._t, self._n = Q, t, nout
        super().__init__(velocity)

    def gap(self, x):
        Q = self._Q + self.offset
        a, b = Q[:-1], Q[1:]
        ab = b - a
        best = np.full(len(x), np.inf)
        sign = np.ones(len(x))
        normal = np.zeros_like(x)
        for k in range(len(ab)):
            s = np.clip(((x - a[k]) @ ab[k]) / (ab[k] @ ab[k]), 0.0, 1.0)
            r = x - (a[k] + s[:, None] * ab[k])
            d = np.linalg.norm(r, axis=1)
            closer = d < best
            best = np.where(closer, d, best)
            side = np.where(r @ self._n[k] >= 0, 1.0, -1.0)
            sign = np.where(closer, side, sign)
            nk = r / np.where(d > 0, d, 1.0)[:, None]
            nk = np.where((d > 0)[:, None], nk * side[:, None], self._n[k])
            normal = np.where(closer[:, None], nk, normal)
        return sign * best - self.fillet, normal


def checked_gap(tool, x):
    """The tool's gap and normals at x as float64 arrays of the right shape
    (what the numba kernels read without bounds checks)."""
    g, n = tool.gap(x)
    g = np.ascontiguousarray(g, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    if g.shape != (len(x),) or n.shape != x.shape:
        raise ValueError(f"{type(tool).__name__}.gap returned shapes {g.shape} and "
                         f"{n.shape} for {len(x)} points; it must return the signed "
                         f"distances ({len(x)},) and the unit normals {x.shape}.")
    return g, n
