"""Window functions (:mod:`skfem_meshfree.shape.windows`): values, smoothness,
derivatives, supports."""
import numpy as np
import pytest

from skfem_meshfree.shape.windows import KERNELS, parse_kernel, window


def test_cubic_spline_values():
    z = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.5])
    w = window(z, "cubic")
    ref = [2 / 3, 2 / 3 - 4 * 0.0625 + 4 * 0.015625, 1 / 6,
           4 / 3 - 3 + 4 * 0.5625 - 4 / 3 * 0.421875, 0.0, 0.0]
    assert np.allclose(w, ref, atol=1e-15)


def test_quadratic_spline_values():
    # t = 1.5 z: 3/4 - t^2 for t <= 1/2, (3/2 - t)^2 / 2 up to 3/2
    w = window(np.array([0.0, 1 / 3, 2 / 3, 1.0]), "quadratic")
    assert np.allclose(w, [0.75, 0.5, 0.125, 0.0], atol=1e-15)


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_gradient_matches_finite_differences(kernel):
    rng = np.random.default_rng(0)
    dx = rng.uniform(-0.9, 0.9, (50, 2))
    w, g = window(dx, kernel, a=1.0, gradient=True)
    eps = 1e-6
    for d in range(2):
        e = np.zeros(2)
        e[d] = eps
        fd = (window(dx + e, kernel) - window(dx - e, kernel)) / (2 * eps)
        assert np.abs(fd - g[:, d]).max() < 1e-7


@pytest.mark.parametrize("kernel", ["cubic", "quadratic"])
def test_continuity_at_breakpoints(kernel):
    zb = 0.5 if kernel == "cubic" else 1 / 3
    e = 1e-9
    w0, g0 = window(np.array([zb - e]), kernel, gradient=True)
    w1, g1 = window(np.array([zb + e]), kernel, gradient=True)
    assert abs(w0[0] - w1[0]) < 1e-8 and abs(g0[0, 0] - g1[0, 0]) < 1e-7


def test_box_is_tensor_product_and_sphere_is_radial():
    dx = np.array([[0.3, 0.4]])
    wb = window(dx, "cubic", a=1.0)[0]
    assert np.isclose(wb, window(np.array([0.3]), "cubic")[0]
                      * window(np.array([0.4]), "cubic")[0])
    ws = window(dx, "cubic-sphere", a=1.0)[0]
    assert np.isclose(ws, window(np.array([0.5]), "cubic")[0])


def test_support_radius_scales():
    assert window(np.array([1.5]), "cubic", a=2.0)[0] > 0
    assert window(np.array([2.0]), "cubic", a=2.0)[0] == 0.0
    assert window(np.array([[0.9, 1.05]]), "cubic", a=1.0)[0] == 0.0


def test_unknown_kernel_is_refused():
    with pytest.raises(ValueError, match="cubic"):
        parse_kernel("gaussian")
