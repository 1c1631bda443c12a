"""A material law defined outside the package, run through Model.

The extension point: one ``Material`` subclass with a numba-jitted point update
``stress(prm, F, hist, probe, P) -> von_mises`` (and optionally ``proxy``);
nothing is registered.  A neo-Hooke clone must give the built-in NeoHookean's
Result to round-off (2D and 3D, coupled FE / meshfree, with and without
F-bar); a compressible Mooney-Rivlin law is checked against closed forms and,
pulled slowly in uniaxial strain through Model, against its analytical stress.
"""
import math

import numba
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import Material, Model, NeoHookean
from skfem_meshfree.explicit.force import zone_kernels
from skfem_meshfree.explicit.materials import Range, check_law, stress_at
from skfem_meshfree.explicit.materials.proxy import neohooke_proxy
from skfem_meshfree.explicit.model import smooth_ramp

from ..helpers import with_zones


@numba.njit
def _cof_t(F, W):
    """W = cof F = J F^{-T}; returns J."""
    W[0, 0] = F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]
    W[0, 1] = F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]
    W[0, 2] = F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]
    W[1, 0] = F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]
    W[1, 1] = F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]
    W[1, 2] = F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]
    W[2, 0] = F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]
    W[2, 1] = F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]
    W[2, 2] = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    return F[0, 0] * W[0, 0] + F[0, 1] * W[0, 1] + F[0, 2] * W[0, 2]


@numba.njit
def _von_mises_of(P, F, J):
    """Von Mises stress of sigma = P F^T / J."""
    s = P @ F.T / J
    m = (s[0, 0] + s[1, 1] + s[2, 2]) / 3.0
    d0, d1, d2 = s[0, 0] - m, s[1, 1] - m, s[2, 2] - m
    return math.sqrt(1.5 * (d0 * d0 + d1 * d1 + d2 * d2)
                     + 3.0 * (s[0, 1] ** 2 + s[1, 2] ** 2 + s[0, 2] ** 2))


@numba.njit
def neo_hooke_clone(prm, F, hist, probe, P):
    """P = mu (F - F^{-T}) + lam ln J F^{-T}."""
    lam, mu = prm[0], prm[1]
    W = np.empty((3, 3))
    J = _cof_t(F, W)
    lj = math.log(J)
    for i in range(3):
        for j in range(3):
            P[i, j] = mu * (F[i, j] - W[i, j] / J) + lam * lj * W[i, j] / J
    return _von_mises_of(P, F, J)


class NeoHookeClone(Material):
    """The built-in neo-Hooke law, written as a user would."""

    stress = neo_hooke_clone
    proxy = neohooke_proxy


@numba.njit
def mooney_rivlin(prm, F, hist, probe, P):
    """psi = C1 (I1 - 3) + C2 (I2 - 3) - 2 (C1 + 2 C2) ln J + lam / 2 (ln J)^2:
    P = 2 C1 F + 2 C2 (I1 F - F F^T F) + (lam ln J - 2 C1 - 4 C2) F^{-T}."""
    c1, c2, lam = prm[0], prm[1], prm[2]
    W = np.empty((3, 3))
    J = _cof_t(F, W)
    i1 = 0.0
    for i in range(3):
        for j in range(3):
            i1 += F[i, j] * F[i, j]
    FFtF = F @ F.T @ F
    k = (lam * math.log(J) - 2.0 * c1 - 4.0 * c2) / J
    for i in range(3):
        for j in range(3):
            P[i, j] = 2.0 * c1 * F[i, j] + 2.0 * c2 * (i1 * F[i, j] - FFtF[i, j]) + k * W[i, j]
    return _von_mises_of(P, F, J)


class MooneyRivlin(Material):
    """Compressible Mooney-Rivlin: shear modulus 2 (C1 + C2), Lame lam."""

    stress = mooney_rivlin
    PARAMETERS = {"C1": Range("the first Mooney-Rivlin constant", gt=0.0),
                  "C2": Range("the second Mooney-Rivlin constant", ge=0.0),
                  "lame": Range("the first Lame constant", gt=0.0)}

    def __init__(self, C1, C2, lame):
        self.C1, self.C2, self.lame = self.checked(C1=C1, C2=C2, lame=lame)
        mu = 2.0 * (self.C1 + self.C2)
        super().__init__(mu * (3 * lame + 2 * mu) / (lame + mu), lame / (2 * (lame + mu)))

    def params(self):
        return np.array([self.C1, self.C2, self.lame])


def _psi(mat, F):
    J = np.linalg.det(F)
    C = F.T @ F
    i1, i2 = np.trace(C), 0.5 * (np.trace(C) ** 2 - np.trace(C @ C))
    return (mat.C1 * (i1 - 3) + mat.C2 * (i2 - 3) - 2 * (mat.C1 + 2 * mat.C2) * np.log(J)
            + 0.5 * mat.lame * np.log(J) ** 2)


def test_user_laws_pass_check_law_and_get_kernels():
    mr = MooneyRivlin(C1=0.3, C2=0.1, lame=2.0)
    check_law(mr)
    assert abs(mr.mu - 0.8) < 1e-14 and abs(mr.lam - 2.0) < 1e-12
    for dim in (1, 2, 3):
        k = zone_kernels(mr, dim)
        assert (k.stresses is None) == (dim == 1)
        assert zone_kernels(mr, dim) is k  # made once per law class
    assert zone_kernels(NeoHookean(1.0, 0.3), 2).fused is not zone_kernels(mr, 2).fused
    assert "MooneyRivlin(C1=0.3, C2=0.1, lame=2)" == repr(mr)


def test_mooney_rivlin_stress_closed_forms():
    """Uniaxial strain F = diag(s, 1, 1): P11 = 2 (C1 + 2 C2)(s - 1/s) + lam ln s / s,
    P22 = 2 C2 (s^2 - 1) + lam ln s; and P = dpsi/dF at a general F."""
    mat = MooneyRivlin(C1=0.3, C2=0.1, lame=2.0)
    for s in (0.7, 1.0, 1.3, 1.8):
        sigma = stress_at(mat, np.diag([s, 1.0, 1.0]))[0]  # Cauchy = P F^T / J
        p11 = 2 * (mat.C1 + 2 * mat.C2) * (s - 1 / s) + mat.lame * np.log(s) / s
        p22 = 2 * mat.C2 * (s * s - 1) + mat.lame * np.log(s)
        assert abs(sigma[0, 0] - p11) < 1e-13 * max(1, abs(p11))
        assert abs(sigma[1, 1] - p22 / s) < 1e-13 * max(1, abs(p22))
    F = np.eye(3) + 0.2 * np.array([[0.5, 0.3, -0.2], [0.1, -0.4, 0.6], [0.2, 0.0, 0.7]])
    P = np.empty((3, 3))
    mooney_rivlin(mat.params(), F, np.zeros(7), False, P)
    h, dP = 1e-6, np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            E = np.zeros((3, 3))
            E[i, j] = h
            dP[i, j] = (_psi(mat, F + E) - _psi(mat, F - E)) / (2 * h)
    assert np.abs(P - dP).max() < 1e-8


def _bases(dim, coupled):
    if dim == 2:
        m, e = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, 5)] * 2), skfem.ElementQuad1()
    else:
        m, e = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 4)] * 3), skfem.ElementHex1()
    e = skfem.ElementVector(e)
    if not coupled:
        return [skfem.Basis(m, e)]
    m = with_zones(m, cut=0.5)
    return [skfem.Basis(m, e, elements="fe"), MeshfreeBasis(m, e, elements="mf", support=2.0)]


def _pull(mat, dim, coupled, stretch, T, fbar=None, lateral="free", dt=None):
    bases = _bases(dim, coupled)
    md = Model(bases, material=mat, density=1.0, fbar=fbar)
    b = bases[0]
    names = ["u^1", "u^2", "u^3"][:dim]
    for c, name in enumerate(names):
        md.fix(b.get_dofs(lambda x, c=c: x[c] == 0.0).nodal[name], displacement=0.0)
        if lateral == "rollers" and c > 0:
            md.fix(b.get_dofs(lambda x, c=c: x[c] == 1.0).nodal[name], displacement=0.0)
    right = b.get_dofs(lambda x: x[0] == 1.0).nodal["u^1"]
    md.fix(right, displacement=lambda t: (stretch - 1) * smooth_ramp(T)(t))
    return md.run(T, dt=dt, record={"right": right}, progress=False, record_every=5)


@pytest.mark.parametrize("dim, fbar", [(2, False), (2, True),  # 3D: a cold compile of ~20 s
                                       pytest.param(3, False, marks=pytest.mark.slow),
                                       pytest.param(3, True, marks=pytest.mark.slow)])
def test_neo_hooke_clone_gives_the_builtin_result(dim, fbar):
    """The clone (generic 3 x 3 update in kernels compiled for it) and the
    built-in neo-Hooke (scalar switch kernels): the same Result to round-off
    at a fixed step (1e-12, velocities 1e-11); with the stable step estimated,
    Lanczos carries the round-off to about 1e-10 (bound 1e-8)."""
    E, nu = 10.0, 0.3
    T = 3.0 if dim == 2 else 2.0
    ref = _pull(NeoHookean(E, nu), dim, True, 1.3, T, fbar, dt=0.02)
    new = _pull(NeoHookeClone(E, nu), dim, True, 1.3, T, fbar, dt=0.02)
    assert ref.steps == new.steps and np.array_equal(ref.time, new.time)
    assert np.abs(ref.u).max() > 0.1

    def rel(a, b):
        return np.abs(a - b).max() / np.abs(b).max()
    assert rel(new.u, ref.u) < 1e-12 and rel(new.v, ref.v) < 1e-11
    assert rel(new.force["right"], ref.force["right"]) < 1e-12
    for k in ("kinetic", "internal", "external"):
        assert rel(new.energy[k], ref.energy[k]) < 1e-12
    for a, b in zip(new.von_mises, ref.von_mises):
        assert rel(a, b) < 1e-12
    ref = _pull(NeoHookean(E, nu), dim, True, 1.3, T, fbar)
    new = _pull(NeoHookeClone(E, nu), dim, True, 1.3, T, fbar)
    assert ref.steps == new.steps and rel(new.dt, ref.dt) < 1e-8
    assert rel(new.u, ref.u) < 1e-8 and rel(new.v, ref.v) < 1e-8


@pytest.mark.parametrize("dim", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_mooney_rivlin_through_model_uniaxial_strain(dim):
    """A slowly pulled block on rollers (uniaxial strain, F = diag(s, 1, 1)):
    the reaction over the reference area is the analytical P11 within 1%; the
    energy balance holds."""
    mat = MooneyRivlin(C1=30.0, C2=10.0, lame=200.0)
    s = 1.25
    r = _pull(mat, dim, False, s, 20.0, lateral="rollers")
    p11 = 2 * (mat.C1 + 2 * mat.C2) * (s - 1 / s) + mat.lame * np.log(s) / s
    assert abs(r.force["right"][-1].sum() / p11 - 1) < 0.01
    assert r.energy["balance"][5:].max() < 5e-3
    assert r.energy["kinetic"][-1] < 1e-3 * r.energy["internal"][-1]


def test_mooney_rivlin_through_coupled_model():
    """The user law in a coupled FE / meshfree model, 2D and 3D: it runs, the
    energy balance holds."""
    mat = MooneyRivlin(C1=3.0, C2=1.0, lame=20.0)
    for dim in (2, 3):
        r = _pull(mat, dim, True, 1.2, 2.0)
        assert np.isfinite(r.u).all()
        assert r.energy["balance"][5:].max() < 1e-2
