r"""Folded maps: the check that sees a cell turn inside out, and its history.

A step's integration points do not see a fold.  A bilinear quadrilateral's
:math:`\det J` is affine in each reference coordinate, so along a diagonal
:math:`J_{corner} = \bar J + \sqrt 3\,(J_{gp} - \bar J)`: with isochoric
(plastic) flow, :math:`\bar J \approx 1`, a corner reaches 0 while the Gauss
point next to it is still at :math:`1 - 1/\sqrt 3 \approx 0.42`, and F-bar
hides even that from the material.  What each zone checks instead:

* **FE quadrilaterals**: the 4 corner Jacobians, current over reference
  (:func:`corner_jacobians`).  Exact: det J of a bilinear map is affine in
  each coordinate, so its smallest value is at a corner.
* **FE triangles, tetrahedra and lines**: det F of the cell (exact: constant).
* **FE hexahedra**: det J at the 27 points of the lattice {0, 1/2, 1}^3,
  the 8 corners among them (a corner value is 6 times the volume of the
  corner tetrahedron: necessary), and the 27 Bernstein coefficients of the
  triquadratic det J (:func:`bernstein_bound`; all positive is sufficient).
  A cell folds where a lattice value is not positive; a cell with a
  non-positive Bernstein coefficient but positive values is counted as
  *uncertified*.
* **Meshfree zones**: det F of the displacement interpolant
  :math:`x = X + \sum_J \Psi_J(X) d_J` itself (not the smoothed F the
  material sees), at a lattice of ``samples`` points per edge of every
  background cell, edges and corners included, each cell's points taken from
  inside it (the coupled functions are only C0 across cell edges):
  :func:`skfem_meshfree.tables.sample_gradients`.

:class:`FoldCheck` runs the check every ``every`` steps of a run and keeps the
history (:attr:`Result.distortion <.record.Result>`).
"""
import warnings

import numba
import numpy as np
from scipy import sparse

from ..tables import reference_lattice, sample_gradients
from .errors import FoldWarning, InvertedElementError
from .record import Observer

__all__ = ["FoldCheck", "corner_jacobians", "jacobians", "bernstein_bound", "check_points",
           "SAMPLES", "EVERY"]

#: Default lattice points per edge of a meshfree zone's cells.
SAMPLES = 5
#: Default steps between checks.
EVERY = 20


def _element(kind):
    """The linear scikit-fem element of a mesh (instance or class) or element."""
    if hasattr(kind, "elem") and isinstance(kind.elem, type):
        return kind.elem()
    if isinstance(kind, type):
        return kind()
    return kind


def check_points(elem):
    """The reference points (dim, npts) where an FE cell's det J is checked."""
    name = elem.refdom.__name__
    if name == "RefQuad":
        return elem.doflocs.T.copy()
    if name == "RefHex":
        return reference_lattice(elem, 3)
    if name in ("RefTri", "RefTet", "RefLine"):
        return elem.doflocs.mean(axis=0)[:, None]
    raise ValueError(f"no fold check for {type(elem).__name__}: use triangles, "
                     "quadrilaterals, tetrahedra, hexahedra or lines.")


def _shape_gradients(elem, X):
    """Reference gradients of the element's nodal functions (npts, nverts, dim)."""
    return np.stack([np.asarray(elem.lbasis(X, i)[1]).T for i in range(elem.doflocs.shape[0])],
                    axis=1)


def _det(J):
    """det of J[i, ..., j] (the matrix indices first and last)."""
    n = J.shape[0]
    if n == 1:
        return J[0, ..., 0]
    if n == 2:
        return J[0, ..., 0] * J[1, ..., 1] - J[0, ..., 1] * J[1, ..., 0]
    return (J[0, ..., 0] * (J[1, ..., 1] * J[2, ..., 2] - J[1, ..., 2] * J[2, ..., 1])
            - J[0, ..., 1] * (J[1, ..., 0] * J[2, ..., 2] - J[1, ..., 2] * J[2, ..., 0])
            + J[0, ..., 2] * (J[1, ..., 0] * J[2, ..., 1] - J[1, ..., 1] * J[2, ..., 0]))


def _cell_dets(x, t, D):
    """det J (ncells, npts) from vertex coordinates x (dim, nnodes), cells t
    (nverts, ncells) and the reference gradients D (npts, nverts, dim)."""
    if x.shape[0] in (2, 3) and x.shape[0] == D.shape[2]:
        return _cell_dets_loop(np.ascontiguousarray(x, dtype=np.float64),
                               np.ascontiguousarray(t, dtype=np.int64),
                               np.ascontiguousarray(D, dtype=np.float64))
    return _det(np.tensordot(x[:, t], D, axes=([1], [1])))  # J[i, cell, pt, j]


@numba.njit(cache=True)
def _cell_dets_loop(x, t, D):
    """:func:`_cell_dets` in 2D and 3D, cell by cell."""
    dim, nv, nc, npt = x.shape[0], t.shape[0], t.shape[1], D.shape[0]
    out = np.empty((nc, npt))
    xv = np.empty((nv, 3))
    for c in range(nc):
        for v in range(nv):
            for i in range(dim):
                xv[v, i] = x[i, t[v, c]]
        for p in range(npt):
            if dim == 2:
                j00 = j01 = j10 = j11 = 0.0
                for v in range(nv):
                    d0, d1 = D[p, v, 0], D[p, v, 1]
                    j00 += xv[v, 0] * d0
                    j01 += xv[v, 0] * d1
                    j10 += xv[v, 1] * d0
                    j11 += xv[v, 1] * d1
                out[c, p] = j00 * j11 - j01 * j10
                continue
            j00 = j01 = j02 = j10 = j11 = j12 = j20 = j21 = j22 = 0.0
            for v in range(nv):
                d0, d1, d2 = D[p, v, 0], D[p, v, 1], D[p, v, 2]
                a, b, e = xv[v, 0], xv[v, 1], xv[v, 2]
                j00 += a * d0
                j01 += a * d1
                j02 += a * d2
                j10 += b * d0
                j11 += b * d1
                j12 += b * d2
                j20 += e * d0
                j21 += e * d1
                j22 += e * d2
            out[c, p] = (j00 * (j11 * j22 - j12 * j21) - j01 * (j10 * j22 - j12 * j20)
                         + j02 * (j10 * j21 - j11 * j20))
    return out


def jacobians(x, t, elem, X):
    """det J (ncells, npts) of the map from the reference element of ``elem``
    to the cells ``t`` (nverts, ncells) with vertex coordinates ``x``
    (dim, nnodes), at the reference points ``X`` (dim, npts)."""
    return _cell_dets(np.asarray(x, dtype=np.float64), np.asarray(t),
                      _shape_gradients(elem, X))


def corner_jacobians(x, t, kind):
    """det J (ncells, ncorners) at the corners of each cell ``t`` (nverts,
    ncells) of vertex coordinates ``x`` (dim, nnodes): ``kind`` names the
    mesh type (a scikit-fem mesh, its class, or its linear element).  On
    simplices (constant det J) one column.

    Examples
    --------
    >>> import numpy as np, skfem
    >>> m = skfem.MeshQuad()
    >>> corner_jacobians(m.p, m.t, m).round(3).tolist()
    [[1.0, 1.0, 1.0, 1.0]]
    >>> x = m.p.copy(); x[:, 2] = [0.2, 0.2]    # corner (1, 1) pulled past the diagonal
    >>> corner_jacobians(x, m.t, m).round(3).tolist()
    [[1.0, 0.2, -0.6, 0.2]]
    """
    elem = _element(kind)
    name = elem.refdom.__name__
    X = elem.doflocs.T if name in ("RefQuad", "RefHex") else elem.doflocs.mean(axis=0)[:, None]
    return jacobians(np.asarray(x, dtype=np.float64), np.asarray(t), elem, X)


#: The inverse of the quadratic Bernstein basis at t = 0, 1/2, 1.
_BERNSTEIN_1D = np.array([[1.0, 0.0, 0.0], [-0.5, 2.0, -0.5], [0.0, 0.0, 1.0]])


def bernstein_bound(values):
    """The smallest Bernstein coefficient of each hexahedron's triquadratic
    det J from its values (ncells, 27) at :func:`reference_lattice`\\ (hex, 3)
    (lexicographic, first coordinate slowest): a lower bound of det J over
    the cell (det J > 0 throughout where it is positive)."""
    B = _BERNSTEIN_1D
    c = values.reshape(-1, 3, 3, 3)
    c = np.einsum("ai,nijk->najk", B, c)  # one axis at a time: 3 x 81 products a cell
    c = np.einsum("bj,najk->nabk", B, c)
    c = np.einsum("ck,nabk->nabc", B, c)
    return c.reshape(len(values), -1).min(axis=1)


class _FECells:
    """One FE zone: det J at its check points, current over reference."""

    kind = "corner"

    def __init__(self, zone, basis):
        mesh = basis.mesh
        self.zone, self.mesh = zone, mesh
        self.cells = (np.arange(mesh.nelements) if basis.tind is None
                      else np.asarray(basis.tind, dtype=np.int64))
        self.elem = _element(mesh)
        self.X = check_points(self.elem)
        self.hex = self.elem.refdom.__name__ == "RefHex"
        self.t = mesh.t[:, self.cells]
        self.D = _shape_gradients(self.elem, self.X)
        self.J0 = self._det(mesh.p)
        self.orientation = np.sign(self.J0.mean(axis=1))[:, None]  # scikit-fem allows either
        self.uncertified = 0

    def _det(self, x):
        return _cell_dets(x, self.t, self.D)

    def measure(self, d):
        """The ratios (ncells, npts) at coefficients d (nnodes, dim)."""
        J = self._det(self.mesh.p + d.T)
        ratio = J / self.J0
        if self.hex:
            bound = bernstein_bound(J * self.orientation)
            self.uncertified = int(np.sum((bound <= 0) & (ratio.min(axis=1) > 0)))
        return ratio

    def where(self, d, c, k):
        """Reference and current coordinates of check point k of cell row c."""
        X = self.mesh.p[:, self.t[:, c]] @ self._values(k)
        u = d[self.t[:, c]].T @ self._values(k)
        return X, X + u

    def _values(self, k):
        return np.array([np.asarray(self.elem.lbasis(self.X[:, k:k + 1], i)[0]).ravel()[0]
                         for i in range(self.elem.doflocs.shape[0])])


class _MeshfreeCells:
    """One meshfree zone: det F of its interpolant at the sample lattice."""

    kind = "sample"
    uncertified = 0

    def __init__(self, zone, basis, samples):
        self.zone = zone
        local = reference_lattice(_element(basis.mesh), samples)
        self.ns = local.shape[1]
        cell, self.x, self.V, G = sample_gradients(basis, local)
        self.cells = cell[::self.ns]
        self.dim = len(G)
        self.G = sparse.vstack(G, format="csr")  # direction-major rows: one product

    def measure(self, d):
        """det F (ncells, ns) at coefficients d (nnodes, dim)."""
        # one product per component (scipy's one-vector product is twice as fast
        # as its many-vector one, and as a numba loop over the rows, here)
        G = self.G
        g = np.stack([G @ d[:, i] for i in range(self.dim)], axis=-1)
        g = g.reshape(self.dim, -1, self.dim)  # [j, sample, i] = du_i/dX_j
        F = np.transpose(g, (2, 1, 0)) + np.eye(self.dim)[:, None, :]  # F[i, sample, j]
        return _det(F).reshape(-1, self.ns)

    def where(self, d, c, k):
        g = c * self.ns + k
        X = self.x[g]
        return X, X + np.asarray(self.V[g] @ d).ravel()


def _zone_cells(zf, samples):
    """The check's data of one zone (a ZoneForce), made once per lattice size."""
    meshfree = hasattr(zf.basis, "particles")
    key = ("samples", samples) if meshfree else "corners"
    if key not in zf.fold_data:
        zf.fold_data[key] = (_MeshfreeCells(zf.index, zf.basis, samples) if meshfree
                             else _FECells(zf.index, zf.basis))
    return zf.fold_data[key]


class FoldCheck(Observer):
    """The fold check of a run (``Model.run(fold_check=..., fold_check_every=...)``).

    Parameters
    ----------
    zone_forces : list of ZoneForce
        The model's zones (their bases).
    mode : {"error", "warn", "off"}
        A fold stops the run with :class:`InvertedElementError` (the default;
        ``.result`` keeps what was recorded, the output is flushed), warns
        (:class:`FoldWarning`, at each check that finds cells no earlier
        check reported, per zone) or is not looked for (no history either).
    every : int, optional
        Steps between checks (default :data:`EVERY`); also at the first and
        the last step.
    samples : int
        Lattice points per cell edge in meshfree zones (default
        :data:`SAMPLES`, 5: corners, three points on each edge, the inside;
        2 is the corners only).  Measured on the coupled forging example
        (40 x 30, 600 meshfree cells): with ``boundary="fe"`` the fold is at
        a surface node, a corner, and 2, 3, 5 and 11 find it at the same
        stroke (0.672 in); with a particle surface it comes between nodes:
        11 finds it at 0.811 in, 5 at 0.812, 3 at 0.827, the corners not
        at all.  One check costs 0.1, 0.2, 0.6 and 4.0 ms there (and 0.08
        ms for the FE zone's corners) against about 1 ms for a step: the
        default adds about 3% checked every 20 steps, plus the sample
        table's set-up (0.4 s, once per model).

    Attributes
    ----------
    history : dict of ndarray
        ``"time"``, ``"step"`` (nchecks,); ``"min_ratio"``: the smallest FE
        corner (check-point) Jacobian ratio, current over reference (NaN
        without FE zones); ``"min_det_F"``: the smallest det F of the meshfree
        interpolants at the samples (NaN without meshfree zones);
        ``"folded_cells"``: cells with a non-positive value; ``"zone_min"``
        (nchecks, nzones): each zone's smallest value; ``"uncertified"``:
        hexahedra whose Bernstein bound is not positive though their lattice
        values are.
    """

    def __init__(self, zone_forces, mode="error", every=None, samples=SAMPLES):
        if mode not in ("error", "warn", "off"):
            raise ValueError(f"fold_check={mode!r}; use 'error', 'warn' or 'off'.")
        self.mode = mode
        self.every = None if mode == "off" else (EVERY if every is None else int(every))
        self.zones = [] if mode == "off" else [_zone_cells(zf, samples) for zf in zone_forces]
        self._rows = []
        self._warned = set()

    def on_start(self, state):
        if self.zones:
            self.on_sample(state)

    def on_sample(self, state):
        d = state.d
        mins, found = [], []
        for z in self.zones:
            m = z.measure(d)
            mins.append(float(m.min()) if m.size else np.inf)
            rows = np.nonzero((m <= 0.0).any(axis=1))[0]
            if len(rows):
                found.append((z, m, rows))
        folded = sum(len(rows) for _, _, rows in found)
        fe = [v for z, v in zip(self.zones, mins) if z.kind == "corner"]
        mf = [v for z, v in zip(self.zones, mins) if z.kind == "sample"]
        self._rows.append((state.t, state.steps, min(fe) if fe else np.nan,
                           min(mf) if mf else np.nan, folded, mins,
                           sum(z.uncertified for z in self.zones)))
        if not found:
            return
        if self.mode == "error":
            raise self._error(state, *found[0], folded)
        for z, m, rows in found:  # warn: the cells no check has reported yet, every zone
            new = np.array([r for r in rows if (z.zone, int(z.cells[r])) not in self._warned],
                           dtype=np.int64)
            if len(new):
                self._warned |= {(z.zone, int(z.cells[r])) for r in new}
                err = self._error(state, z, m, new, folded)
                warnings.warn(f"{err} ({len(new)} newly folded in zone {z.zone}.)",
                              FoldWarning, stacklevel=5)

    def _error(self, state, z, m, rows, folded):
        """The :class:`InvertedElementError` of the smallest value of cells
        ``rows`` of zone ``z`` (values ``m``)."""
        c = int(rows[np.argmin(m[rows].min(axis=1))])
        k = int(np.argmin(m[c]))
        value = float(m[c, k])
        cell = int(z.cells[c])
        X, x = z.where(state.d, c, k)
        what = (f"FE element {cell}: a corner Jacobian (current over reference)"
                if z.kind == "corner" else
                f"meshfree zone, element {cell}: det F of the interpolant between the "
                "integration points")
        msg = (f"folded map at t = {state.t:.6g} (step {state.steps}): zone {z.zone}, {what} "
               f"is {value:.4g} at X = {np.array2string(X, precision=4)} (now at x = "
               f"{np.array2string(x, precision=4)}); {folded} cell(s) folded.  The "
               "integration points do not see this yet (a cell's corner folds while its "
               "Gauss points' det F is still about 0.42, and F-bar hides it from the "
               "material): the results from here on are not to be trusted.")
        return InvertedElementError(msg, time=state.t, zone=z.zone, cell=cell, x=X,
                                    kind=z.kind, x_current=x, value=value, step=state.steps,
                                    folded=folded)

    @property
    def history(self):
        """The distortion history (see the class)."""
        rows = self._rows
        nz = len(self.zones)
        return {"time": np.array([r[0] for r in rows], dtype=np.float64),
                "step": np.array([r[1] for r in rows], dtype=np.int64),
                "min_ratio": np.array([r[2] for r in rows], dtype=np.float64),
                "min_det_F": np.array([r[3] for r in rows], dtype=np.float64),
                "folded_cells": np.array([r[4] for r in rows], dtype=np.int64),
                "zone_min": np.array([r[5] for r in rows], dtype=np.float64).reshape(-1, nz),
                "uncertified": np.array([r[6] for r in rows], dtype=np.int64)}
