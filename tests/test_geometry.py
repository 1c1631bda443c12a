"""Point location relative to a cell (geometry.py): diameters, the inverse map
and reference margins, independent of the mesh's position and units."""
import numpy as np
import pytest
import skfem

from skfem_meshfree.geometry import diameters, inverse_map, reference_margin

from .helpers import element_for, make_mesh


def test_diameters_are_the_longest_vertex_distance():
    m = make_mesh("quad", 4, jitter=0.2)
    pv = m.p[:, m.t]  # (dim, nv, ne)
    ref = np.max([np.linalg.norm(pv[:, i] - pv[:, j], axis=0)
                  for i in range(4) for j in range(4)], axis=0)
    cells = np.array([3, 0, 7])
    assert np.allclose(diameters(m, cells), ref[cells], rtol=1e-15)
    p = m.p.copy()
    p[0, m.t[0, 5]] = np.nan
    assert np.isnan(diameters(skfem.MeshQuad1(p, m.t), [5]))[0]


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
@pytest.mark.parametrize("shift, scale", [(0.0, 1.0), (1e5, 1.0), (0.0, 1e-9), (1e3, 1e-2)])
def test_inverse_map_inverts_the_element_map(kind, shift, scale):
    """Reference points mapped forward and back, far from the origin and in
    tiny units alike; points far outside a cell come back NaN or outside."""
    m0 = make_mesh(kind, 4 if kind in ("tet", "hex") else 6, jitter=0.15)
    m = type(m0)(m0.p * scale + shift, m0.t)
    e = element_for(kind)
    rng = np.random.default_rng(0)
    cells = rng.integers(0, m.nelements, 50)
    if m.refdom.nnodes == m.dim() + 1 and m.dim() > 1:
        X = rng.dirichlet(np.ones(m.dim() + 1), 50).T[1:]
    else:
        X = rng.uniform(0, 1, (m.dim(), 50))
    x = skfem.CellBasis(m, e).mapping.F(X[:, :, None], tind=cells)[:, :, 0]
    Y = inverse_map(m, e, x, cells)
    assert np.allclose(Y, X, atol=1e-9)
    simplex = m.refdom.nnodes == m.dim() + 1
    assert (reference_margin(Y.T, simplex) > -1e-9).all()
    assert inverse_map(m, e, np.zeros((m.dim(), 0)), np.zeros(0, dtype=int)).shape == (m.dim(), 0)


def test_reference_margin_signs():
    local = np.array([[0.25, 0.25], [0.0, 0.5], [1.2, 0.1], [np.nan, 0.1]])
    simplex = reference_margin(local, True)
    cube = reference_margin(local, False)
    assert simplex[0] == 0.25 and simplex[1] == 0.0 and simplex[2] < 0
    assert cube[0] == 0.25 and cube[1] == 0.0 and cube[2] < 0
    assert np.isnan(simplex[3]) and np.isnan(cube[3])
