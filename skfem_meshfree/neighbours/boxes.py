"""Bounding boxes of mesh cells (numba) and the support-edge tolerance of the
searches."""
import numba
import numpy as np

__all__ = ["EDGE_TOL", "cell_boxes"]

#: A particle sees a point if their distance is below ``a_I (1 - EDGE_TOL)``:
#: points that lie on a support's edge up to round-off (cell edges and nodes of
#: regular grids, where ``c h`` is a multiple of the step) would otherwise
#: keep particles whose window there is ~1e-30, which double the local
#: functions of smoothed schemes for nothing.
EDGE_TOL = 1e-9


@numba.njit(cache=True, nogil=True)
def _bounding_boxes(p, t):
    """Lowest and highest vertex coordinates ``(dim, ne)`` of the cells ``t``
    (nv, ne) of the points ``p`` (dim, n); NaN where a vertex has one."""
    dim = p.shape[0]
    nv, ne = t.shape
    lo = np.empty((dim, ne))
    hi = np.empty((dim, ne))
    for e in range(ne):
        for d in range(dim):
            a = b = p[d, t[0, e]]
            for v in range(1, nv):
                c = p[d, t[v, e]]
                if c < a or np.isnan(c):  # NaN propagates, as numpy's min and max
                    a = c
                if c > b or np.isnan(c):
                    b = c
            lo[d, e], hi[d, e] = a, b
    return lo, hi


def cell_boxes(mesh, cells, spherical, directional=False):
    """The distinct ``cells`` (ascending), the slot of each entry of ``cells``
    among them, their bounding-box centres (dim, nc) and reach: half diagonal
    (``spherical``) or half width, (nc,); with ``directional`` the half widths
    per coordinate, (nc, dim)."""
    cells = np.asarray(cells, dtype=np.int64)
    # distinct cells without sorting, over the range the cells span (a block of
    # a zone: not the whole mesh)
    lo = int(cells.min()) if cells.size else 0
    hi = int(cells.max()) + 1 if cells.size else 0
    present = np.zeros(hi - lo, dtype=bool)
    present[cells - lo] = True
    ucells = np.flatnonzero(present) + lo
    cell_slot = (np.cumsum(present) - 1)[cells - lo]
    lo, hi = _bounding_boxes(np.ascontiguousarray(mesh.p, dtype=np.float64),
                             np.ascontiguousarray(mesh.t[:, ucells], dtype=np.int64))
    centre = 0.5 * (lo + hi)
    half = (0.5 * (hi - lo)).T  # (nc, dim)
    if directional:
        return ucells, cell_slot, centre, half
    reach = np.linalg.norm(half, axis=1) if spherical else half.max(axis=1)
    return ucells, cell_slot, centre, reach
