"""Supports that follow stretched cells: ``support_shape="directional"``.

Directional supports a_Id = c h_Id (h_Id the node's extent along axis d) keep
the neighbours per point and the conditioning of a grid of A-by-1 cells at
those of square cells; the isotropic rule a_I = c h_I (h_I the longest edge)
spans c A node rows across them.  benchmarks/bench_aniso.py has the full
figures (101^2 nodes, solvers); here small grids and bounds with margins.
"""
import contextlib
import functools
import inspect
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import skfem
from skfem.models.poisson import laplace

import skfem_meshfree.basis as mfb
from skfem_meshfree import MeshfreeFacetBasis, SupportTooLargeError
from skfem_meshfree import neighbours as nb
from skfem_meshfree.errors import InconsistentMomentError
from skfem_meshfree.nitsche import nitsche_laplace, nitsche_laplace_load
from skfem_meshfree.shape.rk import coupled_kernel, coupled_shape_functions
from skfem_meshfree.shape.rk_linear import values_2d_linear, values_3d_linear
from skfem_meshfree.shape.windows import window
from skfem_meshfree.zones import (
    SupportOverlapWarning,
    Zone,
    check_support_shape,
    support_rows,
)


def meshfree(mesh, elem, support_shape="isotropic", **kw):
    """A MeshfreeBasis with ``support_shape`` (passed on where MeshfreeBasis
    takes it, else set on the Zone it builds)."""
    if "support_shape" in inspect.signature(mfb.MeshfreeBasis.__init__).parameters:
        return mfb.MeshfreeBasis(mesh, elem, support_shape=support_shape, **kw)
    zone = mfb.Zone
    mfb.Zone = functools.partial(Zone, support_shape=support_shape)
    try:
        return mfb.MeshfreeBasis(mesh, elem, **kw)
    finally:
        mfb.Zone = zone


def grid(n, A, jitter=0.0, tri=False, seed=0):
    """n x n nodes on [0, A] x [0, 1] (cells A times wider than high)."""
    cls = skfem.MeshTri1 if tri else skfem.MeshQuad1
    m = cls.init_tensor(np.linspace(0, A, n), np.linspace(0, 1, n))
    if jitter:
        rng = np.random.default_rng(seed)
        p = m.p.copy()
        inner = np.setdiff1d(np.arange(m.nvertices), m.boundary_nodes())
        p[:, inner] += jitter / (n - 1) * np.array([[A], [1.0]]) * rng.uniform(
            -1, 1, (2, len(inner)))
        m = cls(p, m.t)
    return m


def linear(x):
    return 1.0 + 2.0 * x[0] - 3.0 * x[1] + (0.5 * x[2] if len(x) > 2 else 0.0)


def patch_error(mesh, elem, **kw):
    """Strong linear patch test (Poisson, boundary values by condense)."""
    b = meshfree(mesh, elem, **kw)
    K = skfem.asm(laplace, b)
    D = mesh.boundary_nodes()
    x = np.zeros(K.shape[0])
    x[D] = linear(mesh.p[:, D])
    d = skfem.solve(*skfem.condense(K, np.zeros(K.shape[0]), x=x, D=D))
    u = linear(mesh.p)
    return np.abs(b.nodal_values(d) - u).max() / np.abs(u).max()


def condensed(mesh, elem, **kw):
    K = skfem.asm(laplace, meshfree(mesh, elem, **kw) if kw else skfem.Basis(mesh, elem))
    free = np.setdiff1d(np.arange(K.shape[0]), mesh.boundary_nodes())
    return K, K[free][:, free]


@contextlib.contextmanager
def quiet():
    """No SupportOverlapWarning (isotropic supports on stretched cells)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SupportOverlapWarning)
        yield


# -- the support rule -------------------------------------------------------------

def test_bad_support_shape_is_refused():
    for bad in ("box", "Directional", None, 2):
        with pytest.raises(ValueError, match="'isotropic'.*'directional'"):
            check_support_shape(bad)
    with pytest.raises(ValueError, match="support_shape='anisotropic'"):
        meshfree(grid(4, 1), skfem.ElementQuad1(), support_shape="anisotropic")


def test_directional_radii_are_the_node_extents():
    m = grid(6, 4.0, tri=True)  # cells 0.8 x 0.2, diagonals add nothing
    b = meshfree(m, skfem.ElementTriP1(), "directional", order=1, support=2.0)
    assert b.zone.h.shape == (len(b.particles), 2)
    assert np.allclose(b.zone.h, [0.8, 0.2]) and np.allclose(b.a, [1.6, 0.4])
    with quiet():
        iso = meshfree(m, skfem.ElementTriP1(), order=1, support=2.0)
    assert iso.zone.h.shape == (len(iso.particles),)
    assert np.allclose(iso.zone.h, np.hypot(0.8, 0.2))


def test_isotropic_rule_is_the_default_and_unchanged():
    m = grid(7, 3.0, jitter=0.2)
    e = skfem.ElementQuad1()
    with quiet():
        a = mfb.MeshfreeBasis(m, e, order=1, support=2.0)
        b = meshfree(m, e, "isotropic", order=1, support=2.0)
    assert a.zone.support_shape == "isotropic"
    for name in ("V", "G", "loc_nodes"):
        assert np.array_equal(getattr(a.layout, name), getattr(b.layout, name))
    assert np.array_equal(skfem.asm(laplace, a).toarray(), skfem.asm(laplace, b).toarray())


def test_directional_equals_isotropic_where_the_radii_agree():
    """1D: the extent is the longest edge (bitwise the same basis); a uniform
    square grid: the same radii, so the same functions up to round-off."""
    x = np.sort(np.r_[0.0, np.random.default_rng(1).uniform(0.05, 0.95, 9), 1.0])
    m1 = skfem.MeshLine1(x[None, :], np.array([np.arange(10), np.arange(1, 11)]))
    e1 = skfem.ElementLineP1()
    K1 = [skfem.asm(laplace, meshfree(m1, e1, s, order=1, support=1.5)).toarray()
          for s in ("isotropic", "directional")]
    assert np.array_equal(K1[0], K1[1])
    m2, e2 = grid(7, 1.0), skfem.ElementQuad1()
    K2 = [skfem.asm(laplace, meshfree(m2, e2, s, order=1, support=2.0)).toarray()
          for s in ("isotropic", "directional")]
    assert np.abs(K2[0] - K2[1]).max() <= 1e-12 * np.abs(K2[0]).max()


# -- exactness ----------------------------------------------------------------------

@pytest.mark.parametrize("A", [1, 4, 10])
@pytest.mark.parametrize("tri", [False, True])
def test_linear_patch_is_exact_on_stretched_cells(A, tri):
    e = skfem.ElementTriP1() if tri else skfem.ElementQuad1()
    m = grid(9, A, jitter=0.2, tri=tri)
    assert patch_error(m, e, support_shape="directional", order=1, support=2.0) < 1e-12


@pytest.mark.parametrize("kernel", ["cubic-sphere", "quadratic"])
def test_linear_patch_other_windows(kernel):
    """Spherical windows take the scaled distance (an axis-aligned ellipse)."""
    m = grid(9, 10.0, jitter=0.2)
    err = patch_error(m, skfem.ElementQuad1(), support_shape="directional", order=1,
                      support=2.0, kernel=kernel)
    assert err < 1e-12


def test_linear_patch_hexahedra():
    g = np.linspace(0, 1, 5)
    m = skfem.MeshHex1.init_tensor(4.0 * g, g, g)
    err = patch_error(m, skfem.ElementHex1(), support_shape="directional", order=1,
                      support=2.0)
    assert err < 1e-12


@pytest.mark.parametrize("A", [1, 4, 10])
def test_order2_linear_patch_with_nitsche(A):
    m = grid(9, A, jitter=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # Order2BoundaryWarning
        b = meshfree(m, skfem.ElementQuad1(), "directional", order=2, support=3.2)
    fb = MeshfreeFacetBasis(b)
    K = skfem.asm(laplace, b) + skfem.asm(nitsche_laplace(), fb)
    f = skfem.asm(nitsche_laplace_load(linear), fb)
    u = linear(m.p)
    err = np.abs(b.nodal_values(skfem.solve(K, f)) - u).max() / np.abs(u).max()
    assert err < 1e-12


def test_order2_values_and_gradients_reproduce_quadratics():
    """Per-direction monomial scales: n = 2 reproduces x y and y^2 on A = 10
    cells (the isotropic scale would put the y terms 1/A^2 below the pivots)."""
    m = grid(9, 10.0, jitter=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        b = meshfree(m, skfem.ElementQuad1(), "directional", order=2, support=3.2,
                     integration="gauss", intorder=3)
    for f, gx, gy in ((lambda x: x[0] * x[1], lambda x: x[1], lambda x: x[0]),
                      (lambda x: x[1] ** 2, lambda x: 0 * x[0], lambda x: 2 * x[1]),
                      (lambda x: x[0] ** 2, lambda x: 2 * x[0], lambda x: 0 * x[0])):
        uh = b.interpolate(b.coefficients(f(m.p)))
        x = b.global_coordinates()
        scale = np.abs(f(x)).max()
        assert np.abs(np.asarray(uh) - f(x)).max() < 1e-10 * scale
        assert np.abs(uh.grad[0] - gx(x)).max() < 1e-9 * scale / 10.0
        assert np.abs(uh.grad[1] - gy(x)).max() < 1e-9 * scale


# -- what the issue asks: bounded neighbours and conditioning ------------------------

def test_neighbours_and_conditioning_do_not_grow_with_the_aspect_ratio():
    """15^2 nodes, n = 1, c = 2, LBI.  Measured cond: directional 45 / 75 /
    270 at A = 1 / 4 / 10 (FE Q1 40 / 74 / 78), 32.9 nonzeros per row at every
    A; isotropic 1.3e7 and 74 nonzeros per row at A = 4, 4.2e9 and 81 at A = 10."""
    e = skfem.ElementQuad1()
    nnz, cond = {}, {}
    for A in (1, 4, 10):
        K, Kc = condensed(grid(15, A), e, support_shape="directional", order=1, support=2.0)
        ev = np.linalg.eigvalsh(Kc.toarray())
        nnz[A], cond[A] = K.nnz / K.shape[0], ev[-1] / ev[0]
    assert nnz[4] == nnz[1] and nnz[10] == nnz[1]
    assert cond[4] < 3 * cond[1] and cond[10] < 10 * cond[1]
    with quiet():
        K, Kc = condensed(grid(15, 4), e, support_shape="isotropic", order=1, support=2.0)
    ev = np.linalg.eigvalsh(Kc.toarray())
    assert K.nnz / K.shape[0] > 2 * nnz[1] and ev[-1] / ev[0] > 1e4 * cond[1]


def test_search_does_not_over_fetch_on_stretched_cells():
    """The memory estimate (an upper bound) stays within a small factor of the
    true pairs on A = 10 cells: the candidates are searched in coordinates
    divided by each group's radii."""
    m = grid(31, 10.0)
    b = meshfree(m, skfem.ElementQuad1(), "directional", order=1, support=2.0,
                 integration="gauss", intorder=3)
    z = b.zone
    x = b.global_coordinates().reshape(2, -1).T
    cells = np.repeat(np.arange(m.nelements), b.dx.shape[1])
    ptr, _ = nb.find_neighbours_in_cells(x, cells, m, z.xp, z.a)
    est = nb.estimate_neighbour_memory(x, cells, m, z.xp, z.a)
    true = ptr[-1] * 8.0 * (4 + 2 * 2)
    assert true <= est < 4.0 * true


# -- the neighbour search and the windows with radii per coordinate -----------------

@pytest.mark.parametrize("spherical", [False, True])
def test_directional_search_matches_brute_force(spherical):
    rng = np.random.default_rng(3)
    m = grid(12, 5.0, jitter=0.3)
    xp = m.p.T
    ap = nb.nodal_extent(m) * rng.uniform(1.0, 3.0, (m.nvertices, 2))
    cells = rng.integers(0, m.nelements, 300)
    lam = rng.uniform(0, 1, (300, 4))
    lam /= lam.sum(axis=1, keepdims=True)
    x = np.einsum("gk,dkg->gd", lam, m.p[:, m.t[:, cells]])
    z = np.abs(x[:, None, :] - xp[None, :, :]) / ap[None, :, :]
    inside = (np.sqrt((z * z).sum(axis=2)) if spherical else z.max(axis=2)) < 1 - nb.EDGE_TOL
    for ptr, nbr in (nb.find_neighbours(x, xp, ap, spherical),
                     nb.find_neighbours_in_cells(x, cells, m, xp, ap, spherical)):
        for g in range(len(x)):
            assert np.array_equal(nbr[ptr[g]:ptr[g + 1]], np.flatnonzero(inside[g]))


@pytest.mark.parametrize("kernel", ["cubic", "quadratic", "cubic-sphere", "quadratic-sphere"])
def test_directional_window_gradient_and_shape(kernel):
    rng = np.random.default_rng(0)
    a = np.array([[2.0, 0.5]])
    dx = rng.uniform(-1, 1, (60, 2)) * a
    w, g = window(dx, kernel, a=np.repeat(a, 60, axis=0), gradient=True)
    eps = 1e-7
    for d in range(2):
        e = np.zeros(2)
        e[d] = eps
        fd = (window(dx + e, kernel, a=a) - window(dx - e, kernel, a=a)) / (2 * eps)
        assert np.abs(fd - g[:, d]).max() < 1e-6
    # the window of the scaled offsets with a unit radius; the spherical ones
    # round r differently, and (1 - r)^3 near the support's edge turns that into
    # 2e-13 relative (6e-16 absolute, measured on an AMD EPYC)
    assert np.allclose(w, window(dx / a, kernel, a=1.0), rtol=1e-14, atol=2e-15)


def test_kernels_release_the_gil_and_threads_give_the_same_functions():
    for f in (coupled_kernel, values_2d_linear, values_3d_linear, nb.filter_candidates):
        assert f.targetoptions.get("nogil") is True
    m = grid(21, 4.0, jitter=0.2)
    xp = m.p.T
    ap = 2.0 * nb.nodal_extent(m)
    rng = np.random.default_rng(0)
    x = rng.uniform([0, 0], [4, 1], (4000, 2))
    ptr, nbr = nb.find_neighbours(x, xp, ap)
    scale = np.full(len(x), 0.5)
    empty = (np.zeros(len(x) + 1, dtype=np.int64), np.zeros(0, dtype=np.int64),
             np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))

    def run(lo, hi, gradient):
        p = ptr[lo:hi + 1] - ptr[lo]
        return coupled_shape_functions(x[lo:hi], scale[lo:hi], p, nbr[ptr[lo]:ptr[hi]], xp,
                                       ap, empty[0][:hi - lo + 1], empty[1], empty[2],
                                       empty[3], empty[4], 1, gradient=gradient)
    for gradient in (False, True):
        whole = run(0, len(x), gradient)
        with ThreadPoolExecutor(2) as ex:
            parts = list(ex.map(lambda r, g=gradient: run(*r, g), [(0, 2000), (2000, 4000)]))
        for k in (0, 1):
            assert np.array_equal(whole[k], np.concatenate([p[k] for p in parts]))


def test_explicit_per_direction_scale_gives_the_same_functions():
    m = grid(11, 10.0, jitter=0.2)
    xp = m.p.T
    ap = 2.0 * nb.nodal_extent(m)
    x = np.random.default_rng(2).uniform([0, 0], [10, 1], (200, 2))
    ptr, nbr = nb.find_neighbours(x, xp, ap)
    z = (np.zeros(201, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 2)),
         np.zeros(0), np.zeros((0, 2)))
    psi0, d0, _, r0 = coupled_shape_functions(x, np.full(200, 2.0), ptr, nbr, xp, ap, *z, 1)
    psi1, d1, _, r1 = coupled_shape_functions(x, np.tile([2.0, 0.2], (200, 1)), ptr, nbr,
                                              xp, ap, *z, 1)
    assert np.abs(psi0 - psi1).max() < 1e-12 and np.abs(d0 - d1).max() < 1e-10
    assert r0.max() < 1e-12 and r1.max() < 1e-12


# -- the overlap warning and the error messages --------------------------------------

@pytest.mark.parametrize("A, shape, c, fires", [
    (1, "isotropic", 2.0, False), (1, "isotropic", 2.5, False), (1.5, "isotropic", 2.0, False),
    (10, "directional", 2.0, False), (2, "isotropic", 2.0, True),
    (10, "isotropic", 2.0, True), (1, "isotropic", 3.0, True), (10, "directional", 3.0, True),
])
def test_overlap_warning(A, shape, c, fires):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        meshfree(grid(9, A), skfem.ElementQuad1(), shape, order=1, support=c)
    got = [str(w.message) for w in rec if issubclass(w.category, SupportOverlapWarning)]
    assert bool(got) == fires
    if fires and shape == "isotropic" and A > 1:
        assert "support_shape='directional'" in got[0]
    if fires and c == 3.0:
        assert "support <= 2.9" in got[0]


def test_overlap_warning_quiet_on_triangles_and_rotated_grids():
    """Triangles split from a grid (isotropic: the diagonal, 2.83 rows) and a
    grid rotated by 45 degrees (per axis 2.83 rows, per edge 2) stay quiet."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", SupportOverlapWarning)
        meshfree(grid(9, 1.0, jitter=0.2, tri=True), skfem.ElementTriP1(), order=1)
        m = grid(9, 1.0)
        c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
        meshfree(skfem.MeshQuad1(np.array([[c, -s], [s, c]]) @ m.p, m.t),
                 skfem.ElementQuad1(), order=1)


def test_support_rows_on_a_stretched_grid():
    m = grid(6, 3.0)  # cells 0.6 x 0.2
    nodes = np.arange(m.nvertices)
    short, long = support_rows(m, nodes, 2.0 * nb.nodal_spacing(m))
    assert np.allclose(short, 6.0) and np.allclose(long, 2.0)
    short, long = support_rows(m, nodes, 2.0 * nb.nodal_extent(m))
    assert np.allclose(short, 2.0) and np.allclose(long, 2.0)


def test_inconsistent_support_names_one_that_works():
    m = grid(9, 10.0, jitter=0.2)
    with pytest.raises(InconsistentMomentError, match=r"support >= [\d.]+ makes") as err:
        meshfree(m, skfem.ElementQuad1(), "directional", order=1, support=0.8)
    c = float(err.value.args[0].split("e.g. support=")[1].split(",")[0])
    meshfree(m, skfem.ElementQuad1(), "directional", order=1, support=c)


def test_support_too_large_names_one_that_fits(monkeypatch):
    """Directional supports on A = 10 cells cost what isotropic ones cost on
    square cells: the same estimates, the same suggested supports (followed
    until one builds)."""
    monkeypatch.setattr(nb, "MEMORY_LIMIT", 8e6)
    named = {}
    for shape, A in (("isotropic", 1.0), ("directional", 10.0)):
        c, named[shape] = 6.0, []
        for _ in range(3):
            try:
                with quiet():
                    meshfree(grid(21, A), skfem.ElementQuad1(), shape, order=1, support=c)
                break
            except SupportTooLargeError as err:
                c = float(str(err).split("support <= ")[1].split(" ")[0])
                named[shape].append(c)
        else:
            raise AssertionError(f"no suggested support builds: {named[shape]}")
    assert named["isotropic"] == named["directional"] and 0.5 < c < 6.0


def test_overlap_medians_of_a_sample(monkeypatch):
    """Above ``OVERLAP_SAMPLE`` particles the overlap is measured on an evenly
    spaced sample of them, every sampled particle's rows exact (the edges at
    it are all kept): the medians equal the full count's on a uniform grid and
    on a jittered, stretched one to a few percent."""
    from skfem_meshfree import zones
    for m in (grid(20, 1.0), grid(20, 2.0, jitter=0.3)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SupportOverlapWarning)
            zone = meshfree(m, skfem.ElementQuad1(), order=1).zone
        full = zone.overlap()
        monkeypatch.setattr(zones, "OVERLAP_SAMPLE", 50)
        short, long = zone.overlap()
        monkeypatch.setattr(zones, "OVERLAP_SAMPLE", 10 ** 9)
        assert len(zone.particles) > 5 * 50
        if m.p[0].max() == 1.0:  # the uniform grid: every particle alike
            assert (short, long) == full
        else:
            assert short == pytest.approx(full[0], rel=0.05)
            assert long == pytest.approx(full[1], rel=0.05)
