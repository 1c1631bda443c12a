"""Point location relative to a cell: diameters, the inverse element map, margins.

Everything here works in coordinates relative to the cell (shifted by its first
vertex, scaled by its diameter), so that location does not depend on where the
mesh sits or on its units (scikit-fem's ``invF`` has an absolute tolerance).
Orientation: :func:`inverse_map` takes and returns scikit-fem's ``(dim,
npts)``; :func:`reference_margin` takes point-major ``(npts, dim)``.
"""
import numba
import numpy as np

__all__ = ["diameters", "inverse_map", "reference_margin", "same_side_of_facets"]


@numba.njit(cache=True, nogil=True)
def _vertex_distances(p, t):
    """Largest vertex distance of each cell ``t`` (nv, ne) of the points ``p``
    (dim, n); NaN where a vertex has a NaN coordinate."""
    dim = p.shape[0]
    nv, ne = t.shape
    d = np.zeros(ne)
    for e in range(ne):
        for i in range(nv):
            for j in range(i + 1, nv):
                r = 0.0
                for k in range(dim):
                    r += (p[k, t[i, e]] - p[k, t[j, e]]) ** 2
                r = np.sqrt(r)
                if r > d[e] or np.isnan(r):  # NaN propagates, as np.maximum
                    d[e] = r
    return d


def diameters(mesh, cells):
    """Largest vertex distance of each of the elements ``cells`` of ``mesh``."""
    return _vertex_distances(np.ascontiguousarray(mesh.p, dtype=np.float64),
                             np.ascontiguousarray(mesh.t[:, cells], dtype=np.int64))


def reference_margin(local, simplex):
    """Smallest reference-coordinate distance of points ``local`` (npts, dim)
    to the element's boundary: negative outside, NaN if unmapped.  Barycentric
    for a ``simplex``, else the unit cube ``[0, 1]^d``."""
    if simplex:  # barycentric
        return np.minimum(local.min(axis=1), 1.0 - local.sum(axis=1))
    return np.minimum(local.min(axis=1), (1.0 - local).min(axis=1))  # [0, 1]^d


def _newton_steps(elem, X, q, y, nloc, iters):
    """Newton's method on the relative map ``sum_i q_i phi_i(X) = y`` for
    ``iters`` steps at most, in place on ``X`` (dim, npts)."""
    dim, npts = X.shape
    active = np.arange(npts)
    for _ in range(iters):
        Xa = X[:, active]
        F = np.zeros((dim, len(active)))
        J = np.zeros((len(active), dim, dim))
        for i in range(nloc):
            phi, dphi = elem.lbasis(Xa, i)
            qi = q[:, i, active]
            F += qi * phi
            J += qi.T[:, :, None] * np.broadcast_to(dphi, Xa.shape).T[:, None, :]
        r = (y[:, active] - F).T  # (na, dim)
        det = np.linalg.det(J)
        ok = np.abs(det) > 1e-14
        dX = np.full((len(active), dim), np.nan)
        if ok.any():
            dX[ok] = np.linalg.solve(J[ok], r[ok][:, :, None])[:, :, 0]
        Xn = X[:, active] + dX.T
        # keep iterates bounded: a point far outside is not in this cell anyway
        X[:, active] = np.clip(Xn, -2.0, 3.0)
        step = np.abs(dX).max(axis=1)
        active = active[~(step < 1e-14) & np.isfinite(step)]
        if len(active) == 0:
            break


def inverse_map(mesh, elem, x, cells, maxiter=30):
    """Reference coordinates of points ``x`` (dim, npts) in ``cells`` (npts,).

    Newton's method on the element map written relative to the cell: vertices
    and points are shifted by the cell's first vertex and divided by its
    diameter, so the iteration, its tolerance and the result do not depend on
    the mesh's position or units.  Affine cells converge in one step.

    Returns
    -------
    X : ndarray, (dim, npts)
        Reference coordinates, NaN where the iteration did not converge (a
        point far outside a distorted cell).
    """
    x = np.asarray(x, dtype=np.float64)
    cells = np.asarray(cells, dtype=np.int64)
    dim, npts = x.shape
    ref = mesh.init_refdom().p
    nloc = ref.shape[1]
    X = np.repeat(ref.mean(axis=1)[:, None], npts, axis=1)
    if npts == 0:
        return X
    pv = mesh.p[:, mesh.t[:, cells]]  # (dim, nv, npts)
    p0 = pv[:, 0]
    s = diameters(mesh, cells)
    s = np.where(s > 0, s, 1.0)
    q = (pv - p0[:, None]) / s
    y = (x - p0) / s
    affine = nloc == dim + 1
    _newton_steps(elem, X, q, y, nloc, 1 if affine else maxiter)
    # accept converged points only: the residual of the relative map
    F = np.zeros((dim, npts))
    for i in range(nloc):
        phi, _ = elem.lbasis(np.nan_to_num(X), i)
        F += q[:, i] * phi
    resid = np.abs(y - F).max(axis=0)
    X[:, ~(resid < 1e-10)] = np.nan
    return X


def same_side_of_facets(p, t, fp, t0, t1):
    """Whether the two cells of each shared facet lie on one side of it (the
    mesh is folded there): the centroids of cells ``t0`` and ``t1`` (of the
    cells ``t`` (nverts, ncells) with vertex coordinates ``p`` (dim, n))
    against the facets with vertex coordinates ``fp`` (dim, nfv, nf)."""
    dim = p.shape[0]
    if dim == 1:
        n = np.ones((1, fp.shape[2]))
    elif dim == 2:
        d = fp[:, 1] - fp[:, 0]
        n = np.array([d[1], -d[0]])
    else:
        n = np.cross((fp[:, 1] - fp[:, 0]).T, (fp[:, 2] - fp[:, 0]).T).T
    n = n / np.maximum(np.linalg.norm(n, axis=0), np.finfo(float).tiny)
    f0 = fp.mean(axis=1)
    s0 = (n * (p[:, t[:, t0]].mean(axis=1) - f0)).sum(axis=0)
    s1 = (n * (p[:, t[:, t1]].mean(axis=1) - f0)).sum(axis=0)
    return s0 * s1 > 0
