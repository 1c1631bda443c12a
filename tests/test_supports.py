"""Spacings, radii and the support-overlap diagnosis (supports.py)."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import SupportOverlapWarning
from skfem_meshfree import supports as S


def grid(n, A=1.0):
    """n x n nodes on [0, A] x [0, 1]: cells A / (n - 1) by 1 / (n - 1)."""
    return skfem.MeshQuad.init_tensor(np.linspace(0, A, n), np.linspace(0, 1, n))


def test_normalized_support_defaults_and_refusals():
    assert [S.normalized_support(n, None) for n in (0, 1, 2)] == [1.0, 2.0, 3.2]
    assert S.normalized_support(1, "2.5") == 2.5
    for order in (3, True, "1"):
        with pytest.raises(ValueError, match="reproducing order"):
            S.normalized_support(order, None)
    for bad in (0.0, -1.0, np.inf, np.nan, "wide", [1.0]):
        with pytest.raises(ValueError, match="positive number"):
            S.normalized_support(1, bad)
    assert S.check_support_shape("directional") == "directional"
    with pytest.raises(ValueError, match="'isotropic'"):
        S.check_support_shape("elliptic")


def test_spacing_and_extent_on_a_stretched_grid():
    m = grid(5, 4.0)
    h = S.nodal_spacing(m)
    ext = S.nodal_extent(m)
    assert np.allclose(h, 1.0) and np.allclose(ext, [1.0, 0.25])
    nodes = np.array([3, 0, 7])
    assert np.array_equal(S.nodal_lengths(m, nodes), h[nodes])
    assert np.array_equal(S.nodal_lengths(m, nodes, "directional"), ext[nodes])
    tri = skfem.MeshTri.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    assert np.allclose(S.nodal_spacing(tri)[6], np.sqrt(2) / 4)  # the diagonal
    assert np.allclose(S.nodal_extent(tri), 0.25)  # the diagonals add nothing


def test_one_radii_normalizer_for_the_search_and_the_kernels():
    """support_radii: (n,) or (n, dim), a one-column table made isotropic,
    float64 arrays passed through (the search caches by identity);
    radii_table: the kernels' contiguous (n, 1) or (n, dim)."""
    a = np.linspace(1.0, 2.0, 6)
    assert S.support_radii(a, 6, 2) is a
    assert np.array_equal(S.support_radii(a[:, None], 6, 2), a)
    d = np.ones((6, 2))
    assert S.support_radii(d, 6, 2) is d
    t = S.radii_table(a, 6, 2)
    assert t.shape == (6, 1) and t.flags.c_contiguous and np.array_equal(t[:, 0], a)
    assert S.radii_table(d[:, :1], 6, 2).shape == (6, 1)
    assert S.radii_table(np.zeros(0), 0, 2).shape == (0, 1)
    for bad in (np.ones(5), np.ones((6, 3)), np.ones((6, 2, 1))):
        for f in (S.support_radii, S.radii_table):
            with pytest.raises(ValueError, match=r"expected \(6,\) or \(6, 2\)"):
                f(bad, 6, 2)


def test_support_rows_and_their_sampled_medians():
    """c rows each way on a square grid; c A across stretched cells with
    isotropic supports, c with directional ones; the sampled medians equal
    the full ones on a uniform grid."""
    m = grid(21, 3.0)
    nodes = np.arange(m.nvertices)
    short, long = S.support_rows(m, nodes, 2.0 * S.nodal_spacing(m))
    assert np.allclose(np.median(short), 6.0) and np.allclose(np.median(long), 2.0)
    short, long = S.support_rows(m, nodes, 2.0 * S.nodal_extent(m))
    assert np.allclose(short, 2.0) and np.allclose(long, 2.0)
    e = S.mesh_edges(m)
    a = 2.0 * S.nodal_spacing(m)
    full = S.support_overlap(m, nodes, a, e)
    assert np.allclose(full, S.support_overlap(m, nodes, a, e, sample=40), rtol=1e-12)
    assert S.support_overlap(m, nodes[:0], a[:0], e) == (0.0, 0.0)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_overlap_warning_names_supports_that_fit(dim):
    long_max, short_max = S.OVERLAP_ROWS[dim][1]
    assert S.overlap_warning(dim, 1, 2.0, "isotropic", short_max, long_max) is None
    msg, cls = S.overlap_warning(dim, 1, 2.0, "isotropic", 2 * short_max, 2.0)
    assert cls is SupportOverlapWarning
    assert "support_shape='directional'" in msg and f"in {dim}D" in msg
    msg, _ = S.overlap_warning(dim, 1, 2.0 * long_max, "directional", 2 * long_max,
                               2 * long_max)
    assert "support <= " in msg and "support_shape='directional'" in msg
