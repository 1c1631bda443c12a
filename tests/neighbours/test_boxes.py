"""Cell bounding boxes (neighbours/boxes.py)."""
import numpy as np

from skfem_meshfree.neighbours.boxes import cell_boxes

from ..helpers import make_mesh


def test_cell_boxes_are_numpys_boxes():
    """Distinct cells ascending, each entry's slot, box centres and reach
    (half diagonal, half width, or half widths per coordinate)."""
    m = make_mesh("tri", 6, 0.2, 1)
    cells = np.array([7, 3, 7, 12, 3])
    u, slot, centre, reach = cell_boxes(m, cells, spherical=False)
    assert u.tolist() == [3, 7, 12] and np.array_equal(u[slot], cells)
    pv = m.p[:, m.t[:, u]]
    lo, hi = pv.min(axis=1), pv.max(axis=1)
    assert np.allclose(centre, 0.5 * (lo + hi), rtol=1e-15)
    half = 0.5 * (hi - lo).T
    assert np.allclose(reach, half.max(axis=1), rtol=1e-15)
    assert np.allclose(cell_boxes(m, cells, True)[3], np.linalg.norm(half, axis=1))
    assert np.allclose(cell_boxes(m, cells, False, directional=True)[3], half)
    p = m.p.copy()
    p[1, m.t[0, 3]] = np.nan
    m2 = type(m)(p, m.t)
    assert np.isnan(cell_boxes(m2, cells, False)[2][1, 0])  # NaN propagates
    assert cell_boxes(m, np.zeros(0, dtype=np.int64), False)[0].size == 0
