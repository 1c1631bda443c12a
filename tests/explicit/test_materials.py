"""Material laws of the explicit solver (explicit/materials): return maps, closed
forms, eigen-solvers."""
import numpy as np
import pytest

from skfem_meshfree.explicit import (
    J2Plasticity,
    LinearElastic,
    NeoHookean,
    StVenantKirchhoff,
)
from skfem_meshfree.explicit.materials import initial_history, stress_at

from .common import STEEL, SY


def test_j2_return_map_on_yield_surface():
    """After the return map the Kirchhoff stress is on the yield surface (1e-10)."""
    mat = J2Plasticity(**STEEL, yield_stress=SY, hardening=1000.0)
    rng = np.random.default_rng(1)
    for _ in range(20):
        F = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
        if np.linalg.det(F) <= 0.2:
            continue
        h = initial_history(1)[0]
        sigma, ep = stress_at(mat, F, h)
        tau = sigma * np.linalg.det(F)
        dev = tau - np.trace(tau) / 3 * np.eye(3)
        q = np.sqrt(1.5 * (dev * dev).sum())
        assert ep > 0
        assert abs(q - (SY + 1000.0 * ep)) < 1e-10 * SY
        # plastic flow is isochoric: det Cp^-1 = 1
        C = np.array([[h[0], h[3], h[5]], [h[3], h[1], h[4]], [h[5], h[4], h[2]]])
        assert abs(np.linalg.det(C) - 1.0) < 1e-12


def _lateral_free_path(mat, stretches, plane):
    """Stretch F11 along ``stretches`` with sigma_22 (and sigma_33 in 3D) = 0."""
    h = initial_history(1)[0]
    lat = 1.0
    for s1 in stretches:
        for _ in range(40):
            def F(lt, s1=s1):
                return np.diag([s1, lt, 1.0 if plane else lt])
            sg = stress_at(mat, F(lat), h.copy())[0][1, 1]
            dsg = (stress_at(mat, F(lat + 1e-7), h.copy())[0][1, 1] - sg) / 1e-7
            step = -sg / dsg
            lat += step
            if abs(step) < 1e-15:
                break
        sigma, ep = stress_at(mat, F(lat), h)
    return sigma, ep, np.linalg.det(F(lat))


def test_uniaxial_tension_50_percent():
    """3D uniaxial tension to 50% stretch, free lateral stress: the Kirchhoff
    stress is sigma_y to 1e-8; the Cauchy stress is sigma_y / J (J - 1 = 5e-4:
    the yield condition is on the Kirchhoff stress, see docs/method.md)."""
    mat = J2Plasticity(**STEEL, yield_stress=SY)
    sigma, ep, J = _lateral_free_path(mat, np.linspace(1, 1.5, 51)[1:], plane=False)
    assert abs(sigma[0, 0] * J - SY) < 1e-8 * SY
    assert abs(sigma[0, 0] - SY / J) < 1e-8 * SY
    assert abs(sigma[1, 1]) < 1e-8 * SY and abs(sigma[2, 2]) < 1e-8 * SY
    assert abs(ep - np.log(1.5)) < 2e-3  # plastic strain ~ log strain


def test_plane_strain_compression():
    """Plane-strain compression (F33 = 1, sigma_22 = 0): 2 sigma_y / sqrt(3)."""
    mat = J2Plasticity(**STEEL, yield_stress=SY)
    sigma, ep, J = _lateral_free_path(mat, np.linspace(1, 0.8, 41)[1:], plane=True)
    assert abs(sigma[0, 0] * J + 2 * SY / np.sqrt(3)) < 1e-8 * SY
    assert abs(sigma[2, 2] / sigma[0, 0] - 0.5) < 1e-8


@pytest.mark.parametrize("mat", [LinearElastic(**STEEL), StVenantKirchhoff(**STEEL),
                                 NeoHookean(**STEEL), J2Plasticity(**STEEL, yield_stress=SY)])
def test_elastic_laws_agree_at_small_strain(mat):
    """Every law reduces to linear elasticity at small strain (rel. 1e-5 at 1e-6)."""
    H = 1e-6 * np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.2, 0.0, 0.7]])
    sigma = stress_at(mat, np.eye(3) + H)[0]
    eps = 0.5 * (H + H.T)
    ref = mat.lam * np.trace(eps) * np.eye(3) + 2 * mat.mu * eps
    assert np.abs(sigma - ref).max() < 1e-5 * np.abs(ref).max()


def test_hyperelastic_laws():
    """Closed forms at a finite stretch: SVK and neo-Hookean, uniaxial strain."""
    lam = 1.4
    F = np.diag([lam, 1.0, 1.0])
    m = StVenantKirchhoff(E=1.0, nu=0.25)
    E11 = 0.5 * (lam ** 2 - 1)
    s = stress_at(m, F)[0]
    assert abs(s[0, 0] - lam * (m.lam + 2 * m.mu) * E11 * lam / lam) < 1e-12
    n = NeoHookean(E=1.0, nu=0.25)
    s = stress_at(n, F)[0]
    ref = (n.mu * (lam ** 2 - 1) + n.lam * np.log(lam)) / lam
    assert abs(s[0, 0] - ref) < 1e-12


@pytest.mark.parametrize("bad", [dict(E=-1, nu=0.3), dict(E=1, nu=0.5),
                                 dict(E=1, nu=0.3, yield_stress=0.0),
                                 dict(E=1, nu=0.3, yield_stress=1.0, hardening=-1.0)])
def test_material_bad_parameters(bad):
    with pytest.raises(ValueError):
        (J2Plasticity if "yield_stress" in bad else LinearElastic)(**bad)


def _eig_cases():
    rng = np.random.default_rng(3)

    def rotate(lams):
        R = np.linalg.qr(rng.standard_normal((len(lams), 3, 3)))[0]
        return np.einsum("kij,kj,klj->kil", R, lams, R)
    n = 300
    x = rng.standard_normal(n)
    X = rng.standard_normal((n, 3, 3))
    cases = {"random": X + X.transpose(0, 2, 1),
             "diagonal": np.array([np.diag(v) for v in rng.standard_normal((n, 3))]),
             "two equal": rotate(np.c_[x, x, rng.standard_normal(n)]),
             "three equal": rotate(np.c_[x, x, x]),
             "special": np.array([np.diag([2.0, 2.0, 1.0]), np.diag([1.0, 2.0, 2.0]),
                                  np.eye(3), np.zeros((3, 3)), np.diag([0.0, 0.0, 1.0]),
                                  [[1.0, 1, 0], [1, 1, 0], [0, 0, 0]], np.ones((3, 3))])}
    for d in (1e-6, 1e-10, 1e-14):
        cases[f"near pair {d:g}"] = rotate(np.c_[x, x + d * rng.standard_normal(n),
                                                 rng.standard_normal(n)])
        cases[f"near triple {d:g}"] = rotate(x[:, None] + d * rng.standard_normal((n, 3)))
    for sc in (1e-150, 1e150):
        cases[f"scaled {sc:g}"] = sc * (X + X.transpose(0, 2, 1))
    F = np.eye(3) + 0.5 * rng.standard_normal((n, 3, 3))
    cases["F F^T"] = np.einsum("kij,klj->kil", F, F)
    return cases


@pytest.mark.parametrize("case", list(_eig_cases()))
def test_closed_form_eigen_against_eigh(case):
    """sym_eig3_closed against numpy.linalg.eigh on random, diagonal, repeated,
    nearly repeated and scaled symmetric matrices: eigenvalues, reconstruction
    Q diag(l) Q^T and orthonormality to 1e-12 of the largest entry (measured
    below 3e-15)."""
    from skfem_meshfree.explicit.materials import sym_eig3_closed
    A = _eig_cases()[case]
    for a in A:
        r = sym_eig3_closed(a[0, 0], a[1, 1], a[2, 2], a[0, 1], a[1, 2], a[0, 2])
        lam = np.array(r[:3])
        Q = np.array(r[3:]).reshape(3, 3).T  # columns: eigenvectors
        scale = max(np.abs(a).max(), 1e-300)
        assert np.abs(np.sort(lam) - np.linalg.eigh(a)[0]).max() <= 1e-12 * scale
        assert np.abs(Q @ np.diag(lam) @ Q.T - a).max() <= 1e-12 * scale
        assert np.abs(Q.T @ Q - np.eye(3)).max() <= 1e-12



def test_radial_return_against_the_direct_formulas():
    """radial_return (one division) gives box 14.3's return: dg = (q - sy) /
    (3 mu + H), factor 1 - 3 mu dg / q, the Kirchhoff deviator 2 mu fac d on
    the yield surface (1e-13); an elastic point and probe: factor 1, dg 0."""
    from skfem_meshfree.explicit.materials import principal_return
    from skfem_meshfree.explicit.materials.j2 import radial_return
    mu, sy0, H, ep = 2.6e4, 60.0, 500.0, 0.01
    e = np.array([4e-3, -1e-3, -2.5e-3])
    tr, d0, d1, d2, q, fac, dg = radial_return(*e, ep, mu, sy0, H, False)
    dev = e - e.sum() / 3
    q_direct = 2 * mu * np.sqrt(1.5 * (dev * dev).sum())
    sy = sy0 + H * ep
    dg_direct = (q_direct - sy) / (3 * mu + H)
    assert abs(tr - e.sum()) < 1e-18
    np.testing.assert_allclose([d0, d1, d2], dev, rtol=0, atol=1e-18)
    assert abs(q - q_direct) < 1e-13 * q_direct
    assert abs(dg - dg_direct) < 1e-13 * dg_direct
    assert abs(fac - (1 - 3 * mu * dg_direct / q_direct)) < 1e-13
    assert abs(fac * q - (sy + H * dg)) < 1e-13 * sy  # on the hardened yield surface
    t0, t1, t2, tr2, q2, yielded, dg2 = principal_return(*e, ep, mu, sy0, H, False)
    assert yielded and dg2 == dg and q2 == q * fac
    np.testing.assert_array_equal([t0, t1, t2], 2 * mu * fac * np.array([d0, d1, d2]))
    for small, probe in ((1e-4, False), (1.0, True)):
        out = radial_return(*(small * e), ep, mu, sy0, H, probe)
        assert out[5] == 1.0 and out[6] == 0.0


@pytest.mark.parametrize("dim", [2, 3])
def test_scalar_j2_update_probe_and_elastic_leave_history_bitwise(dim):
    """The scalar J2 updates write the history back in one place: a probe of
    a plastic state, and an elastic step, leave every bit of it as it was; a
    plastic step moves it, with det Cp^-1 = 1 (1e-12)."""
    from skfem_meshfree.explicit.materials import plane_stress_update, solid_stress_update
    mat = J2Plasticity(**STEEL, yield_stress=SY, hardening=1000.0)
    prm = mat.params()
    F = np.array([[1.01, 0.004, 0.0], [-0.002, 0.992, 0.0], [0.0, 0.0, 1.0]])
    if dim == 3:
        F[2, 2], F[0, 2], F[2, 1] = 0.997, 0.003, -0.001

    def update(F, h, probe):
        if dim == 2:
            return plane_stress_update(mat.kind, prm, F[0, 0], F[0, 1], F[1, 0], F[1, 1], h,
                                       0, probe)
        return solid_stress_update(mat.kind, prm, *F.ravel(), np.linalg.det(F), h, 0, probe)

    h = initial_history(1)
    update(F, h, False)  # plastic
    assert h[0, 6] > 0
    C = np.array([[h[0, 0], h[0, 3], h[0, 5]], [h[0, 3], h[0, 1], h[0, 4]],
                  [h[0, 5], h[0, 4], h[0, 2]]])
    assert abs(np.linalg.det(C) - 1.0) < 1e-12
    before = h.copy()
    update(1.001 * F, h, True)  # probe, past the yield stress
    np.testing.assert_array_equal(h, before)
    update(np.eye(3) + 0.999 * (F - np.eye(3)), h, False)  # unloading: elastic
    np.testing.assert_array_equal(h, before)
