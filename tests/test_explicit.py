"""Explicit dynamics (issue 10): materials, waves, stable step, energies, failures.

Measured figures are in the docstrings of the tests and in the README section
"Explicit dynamics"; the slow studies are in test_explicit_studies.py.
"""
import meshio
import numpy as np
import pytest
import skfem
from scipy.sparse import diags
from scipy.sparse.linalg import eigsh
from skfem.models.elasticity import linear_elasticity
from skfem.models.poisson import laplace

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    InvertedElementError,
    J2Plasticity,
    LinearElastic,
    Model,
    NeoHookean,
    SimulationError,
    StableStepCollapseError,
    StVenantKirchhoff,
)
from skfem_meshfree.explicit.force import internal_force, internal_force_plane
from skfem_meshfree.explicit.materials import initial_history, stress_at
from skfem_meshfree.explicit.model import smooth_ramp
from skfem_meshfree.mass import consistent_mass, lumped_mass
from skfem_meshfree.operators import gradient_operators
from skfem_meshfree.tables import point_table

from .helpers import make_mesh, with_zones

STEEL = dict(E=200e3, nu=0.3)
SY = 250.0


def vec(kind):
    return skfem.ElementVector({"line": skfem.ElementLineP1, "quad": skfem.ElementQuad1,
                                "hex": skfem.ElementHex1, "tri": skfem.ElementTriP1}[kind]())


def bases_of(m, kind, model, support=2.0, integration="lbi"):
    """FE-only, pure meshfree or coupled (FE x < 0.4) bases on mesh m."""
    e = vec(kind)
    if model == "fe":
        return [skfem.Basis(m, e, intorder=3)]
    if model == "mf":
        return [MeshfreeBasis(m, e, support=support, integration=integration,
                              intorder=3 if integration == "gauss" else None)]
    m = with_zones(m)
    return [skfem.Basis(m, e, elements="fe", intorder=3),
            MeshfreeBasis(m, e, elements="mf", support=support, integration=integration,
                          intorder=3 if integration == "gauss" else None)]


# -- material level ------------------------------------------------------------------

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
    the yield condition is on the Kirchhoff stress, METHOD.md)."""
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


def test_plane_kernel_equals_generic_kernel():
    """The scalar plane-strain hot path gives the generic 3 x 3 kernel's forces,
    history and von Mises stress (1e-12), for every law, with and without F-bar."""
    m = make_mesh("quad", 6, 0.2, 2)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    rng = np.random.default_rng(0)
    d = 0.01 * rng.standard_normal((m.nvertices, 2)) + 0.1 * np.c_[m.p[1], -0.5 * m.p[0]]
    for mat in [LinearElastic(1e3, 0.3), StVenantKirchhoff(1e3, 0.3), NeoHookean(1e3, 0.3),
                J2Plasticity(1e3, 0.3, 5.0, 10.0)]:
        for fbar in (False, True):
            t = point_table(b)
            out = []
            for kern in (internal_force, internal_force_plane):
                h = initial_history(t.npoints)
                vm = np.zeros(t.npoints)
                f = np.zeros((m.nvertices, 2))
                for k in range(3):  # a loading path, so that history matters
                    f[:] = 0
                    kern(d * (1 + 0.3 * k), t.ptr, t.nodes, t.grad, t.dx, t.nq, mat.kind,
                         mat.params(), h, vm, fbar, False, f)
                out.append((f, h, vm))
            assert np.abs(out[0][0] - out[1][0]).max() < 1e-12 * np.abs(out[0][0]).max()
            assert np.abs(out[0][1] - out[1][1]).max() < 1e-12
            assert np.abs(out[0][2] - out[1][2]).max() < 1e-12 * out[0][2].max()


def test_fused_force_equals_operator_products():
    """f_int of the fused kernel = sum_d B_d^T (P[:, d] dx) with the sparse
    operators, and at small strain = K u of asm(linear_elasticity)."""
    m = with_zones(make_mesh("quad", 6, 0.2, 4))
    bases = bases_of(m, "quad", "coupled")
    mat = LinearElastic(E=1.0, nu=0.3)
    model = Model(bases, material=mat, density=1.0)
    rng = np.random.default_rng(1)
    u = 1e-3 * rng.standard_normal((m.nvertices, 2))
    f = model.internal_force(u)
    # operator form, point by point
    fo = np.zeros_like(f)
    for t in model.tables:
        B = gradient_operators(t)
        H = np.stack([np.stack([B[d] @ u[:, c] for d in range(2)], axis=1)
                      for c in range(2)], axis=1)  # (npts, c, d)
        eps = 0.5 * (H + H.transpose(0, 2, 1))
        tr = eps[:, 0, 0] + eps[:, 1, 1]
        P = mat.lam * tr[:, None, None] * np.eye(2) + 2 * mat.mu * eps
        for c in range(2):
            fo[:, c] += sum(B[d].T @ (P[:, c, d] * t.dx) for d in range(2))
    assert np.abs(f - fo).max() < 1e-12 * np.abs(f).max()
    K = skfem.asm(linear_elasticity(mat.lam, mat.mu), bases)
    uf = np.zeros(model.N)
    uf[model.dofs.T] = u
    assert np.abs(K @ uf - model._from_nodes(f)).max() < 1e-12 * np.abs(f).max()


def test_point_table_keeps_point_cells():
    """Each point of a meshfree table lies in the element it names."""
    m = with_zones(make_mesh("quad", 6, 0.3, 5))
    for integration in ("lbi", "gauss", "scni"):
        mf = MeshfreeBasis(m, vec("quad"), elements="mf", integration=integration,
                           intorder=3 if integration == "gauss" else None)
        t = point_table(mf)
        assert np.all(np.isin(t.cell, mf.tind))
        X = mf.mapping.invF(t.x.T[:, :, None], tind=t.cell)[:, :, 0]
        assert X.min() > -1e-9 and X.max() < 1 + 1e-9
        assert len(np.unique(t.group)) * t.nq == t.npoints


# -- mass and the stable step --------------------------------------------------------

@pytest.mark.parametrize("model", ["fe", "mf", "coupled"])
def test_mass_matches_package_mass(model):
    """Lumped (eq. 19) and consistent (eq. 12) mass from the point tables equal
    skfem_meshfree.mass (1e-13)."""
    m = make_mesh("quad", 6, 0.2, 3)
    bases = bases_of(m, "quad", model)
    ml = Model(bases, material=LinearElastic(1.0, 0.3), density=2.5)
    assert np.abs(ml._from_nodes(np.c_[ml.lumped, ml.lumped]) -
                  lumped_mass(bases, rho=2.5)).max() < 1e-13
    mc = Model(bases, material=LinearElastic(1.0, 0.3), density=2.5, mass="consistent")
    Ms = consistent_mass([skfem.Basis(b.mesh, vec("quad").elem, elements=b.tind, intorder=3)
                          if not hasattr(b, "particles") else b.with_element(vec("quad").elem)
                          for b in bases], rho=2.5)
    assert abs(mc.Mc - Ms).max() < 1e-13


@pytest.mark.parametrize("model,integration", [("fe", "lbi"), ("mf", "lbi"), ("mf", "gauss"),
                                               ("coupled", "lbi"), ("coupled", "gauss")])
def test_stable_step_against_eigsh(model, integration):
    """Lanczos estimate against scipy's eigsh on M^-1 K: within 3% and never
    above the true critical step (measured: 0.9995-0.9997 of it)."""
    m = make_mesh("quad", 8, 0.2, 1)
    bases = bases_of(m, "quad", model, integration=integration)
    mat = LinearElastic(E=1.0, nu=0.3)
    md = Model(bases, material=mat, density=1.0)
    dt = md.stable_time_step()
    K = skfem.asm(linear_elasticity(mat.lam, mat.mu), bases)
    lam = eigsh(K, 1, M=diags(lumped_mass(bases)), which="LA")[0][0]
    ratio = dt / (2 / np.sqrt(lam))
    assert 0.97 < ratio <= 1.0


def test_user_dt_above_stable_step_is_refused():
    m = make_mesh("quad", 4)
    md = Model(bases_of(m, "quad", "fe"), material=LinearElastic(1.0, 0.3), density=1.0)
    dt = md.stable_time_step()
    with pytest.raises(ValueError, match="exceeds the stable step"):
        md.run(1.0, dt=1.2 * dt, progress=False)
    r = md.run(20 * dt, dt=1.2 * dt, unsafe_dt=True, progress=False, energy_tolerance=None)
    assert r.steps > 0


# -- waves ---------------------------------------------------------------------------

def bar_1d(n=100, mass="lumped", coupled=False, t_end=4.0, support=2.0, rise=None):
    """Bar of length 1, E = rho = 1, fixed at 0, traction 1e-3 at 1: a step, or
    a smooth ramp over ``rise``."""
    m = skfem.MeshLine1.init_tensor(np.linspace(0, 1, n + 1))
    e = vec("line")
    if coupled:  # FE | MF | FE
        m = m.with_subdomains({"mf": lambda x: (x[0] > 0.3) & (x[0] < 0.7),
                               "fe": lambda x: (x[0] <= 0.3) | (x[0] >= 0.7)})
        bases = [skfem.Basis(m, e, elements="fe", intorder=3),
                 MeshfreeBasis(m, e, elements="mf", support=support)]
    else:
        bases = [skfem.Basis(m, e, intorder=3)]
    md = Model(bases, material=LinearElastic(E=1.0, nu=0.0), density=1.0, mass=mass)
    b = bases[0]
    root = b.get_dofs(lambda x: x[0] == 0.0).all()
    tip = b.get_dofs(lambda x: x[0] == 1.0).all()
    md.fix(root, displacement=0.0)
    f = np.zeros(b.N)
    f[tip] = 1e-3
    md.add_force(f, amplitude=None if rise is None else smooth_ramp(rise))
    return md.run(t_end, record={"tip": tip, "root": root}, progress=False), b


def _peak_and_period(r):
    u = r.displacement["tip"][:, 0] / 2e-3  # peak 2 sigma L / E = 2e-3
    t = r.time
    first = t < 3.0
    k = np.argmax(u[first])
    # the triangle wave returns to zero at t = 4 L / c: the minimum after the peak
    after = (t > 3.0) & (t < 5.0)
    t0 = t[after][np.argmin(u[after])]
    return u[first][k], t[first][k], t0


@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_bar_step_load(mass):
    """u(L, t): peak 2 sigma L/E at t = 2L/c, period 4L/c (within 1%); stress
    2 sigma at the fixed end at t = L/c (mean over the plateau, within 1%).
    Measured (100 elements): consistent peak 0.9931, lumped 0.9964; energy
    balance after t = 0.5 at most 1.4e-3 (consistent) and 2.0e-3 (lumped), most
    of it the start-up error of the suddenly applied load."""
    r, b = bar_1d(mass=mass, t_end=4.5)
    peak, tpk, t0 = _peak_and_period(r)
    assert abs(peak - 1) < 0.01
    assert abs(tpk - 2.0) < 0.02 and abs(t0 - 4.0) < 0.04
    reac = -r.force["root"][:, 0] / 1e-3
    plateau = (r.time > 1.1) & (r.time < 2.9)
    assert abs(reac[plateau].mean() - 2.0) < 0.02
    assert r.energy["balance"][r.time > 0.5].max() < 3e-3


def test_bar_fe_mf_fe_same_wave():
    """A coupled FE | MF | FE bar carries the FE-only bar's wave within 1%, and
    the interfaces reflect less than 1% of the incident amplitude.  The load
    rises smoothly over 0.1 L/c (a step load rings, and the ringing differs
    between any two discretizations).  Reflection: any difference of the tip
    motion before the wave reflected at the fixed end is back (t < 2 L/c) comes
    from the interfaces (x = 0.7 returns at t = 0.6, x = 0.3 at t = 1.4)."""
    rf, _ = bar_1d(t_end=4.5, rise=0.1)
    rc, _ = bar_1d(coupled=True, t_end=4.5, rise=0.1)
    uf = rf.displacement["tip"][:, 0]
    uc = np.interp(rf.time, rc.time, rc.displacement["tip"][:, 0])
    assert np.abs(uf - uc).max() < 0.01 * np.abs(uf).max()
    before = rf.time < 1.95
    incident = np.abs(uf[before]).max()
    assert np.abs(uf - uc)[before].max() < 0.01 * incident


def test_strip_plane_strain_nu0():
    """A 2D plane-strain strip (nu = 0) under an end traction: the same peak
    and period as the 1D bar (within 1%)."""
    n = 100
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 0.04, 5))
    b = skfem.Basis(m, vec("quad"), intorder=3)
    md = Model([b], material=LinearElastic(E=1.0, nu=0.0), density=1.0, mass="consistent")
    md.fix(b.get_dofs(lambda x: x[0] == 0.0).all(), displacement=0.0)
    tip = b.get_dofs(lambda x: x[0] == 1.0).nodal["u^1"]
    f = skfem.asm(skfem.LinearForm(lambda v, w: 1e-3 * v[0]),
                  skfem.FacetBasis(m, vec("quad"), facets=m.facets_satisfying(
                      lambda x: x[0] == 1.0)))
    md.add_force(f)
    r = md.run(4.5, record={"tip": tip}, progress=False, record_every=2)
    u = r.displacement["tip"].mean(axis=1) / 2e-3
    first = r.time < 3.0
    assert abs(u[first].max() - 1) < 0.01
    after = (r.time > 3.0) & (r.time < 5.0)
    assert abs(r.time[after][np.argmin(u[after])] - 4.0) < 0.04


@pytest.mark.parametrize("model", ["fe", "mf", "coupled"])
def test_free_vibration_energy_drift(model):
    """Free elastic plate released from a bending velocity field: total energy
    drift < 0.5% over 10 periods of its lowest mode (FE, pure MF, coupled)."""
    m = make_mesh("quad", 8, 0.0)
    bases = bases_of(m, "quad", model)
    md = Model(bases, material=StVenantKirchhoff(E=1.0, nu=0.3), density=1.0)
    v = np.zeros(md.N)
    v[bases[0].nodal_dofs[1]] = 1e-3 * np.sin(np.pi * m.p[0])
    v[bases[0].nodal_dofs[0]] = 1e-3 * np.cos(np.pi * m.p[1])
    md.set_initial_velocity(v)
    # the lowest elastic period of the free unit square is about 3: run 10 periods
    r = md.run(30.0, progress=False, record_every=1)
    total = r.energy["kinetic"] + r.energy["internal"]
    first, last = total[r.time < 3.0].mean(), total[r.time > 27.0].mean()
    assert abs(last / first - 1) < 5e-3  # drift
    # the step-to-step oscillation of the measured energy is O(dt^2), not a drift
    assert np.abs(total / total[0] - 1).max() < 0.03
    assert r.energy["internal"].max() > 0.1 * total[0]  # energy did change form


# -- blocks: the plastic limit in explicit runs ----------------------------------------

@pytest.mark.parametrize("model", ["fe", "mf"])
@pytest.mark.parametrize("dim", [2, 3])
def test_block_tension_reaches_plastic_limit(model, dim):
    """Slowly pulled block (lateral faces free): Cauchy stress at the end of
    the ramp = 2 sigma_y / sqrt(3) (plane strain, 20%) or sigma_y (3D, 30%)
    within 1%; measured 0.9993 and 0.9996 of it (the rest is J != 1)."""
    n = 2
    if dim == 2:
        m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
        kind, stretch = "quad", 1.2
    else:
        m = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, n + 1)] * 3)
        kind, stretch = "hex", 1.3
    bases = bases_of(m, kind, model)
    md = Model(bases, material=J2Plasticity(E=1e3, nu=0.3, yield_stress=1.0), density=1.0)
    b = bases[0]
    for c, name in enumerate(["u^1", "u^2", "u^3"][:dim]):
        md.fix(b.get_dofs(lambda x, c=c: x[c] == 0.0).nodal[name], displacement=0.0)
    right = b.get_dofs(lambda x: x[0] == 1.0).nodal["u^1"]
    T = 40.0  # slow: the lateral vibration excited at yield stays below 1% of sigma_y
    md.fix(right, displacement=lambda t: (stretch - 1) * smooth_ramp(T)(t))
    r = md.run(T, record={"right": right}, progress=False, record_every=50)
    force = r.force["right"][-1].sum()
    area = 1 + r.u[b.get_dofs(lambda x: x[1] == 1.0).nodal["u^2"]].mean()
    if dim == 3:
        area *= 1 + r.u[b.get_dofs(lambda x: x[2] == 1.0).nodal["u^3"]].mean()
    ref = 2 / np.sqrt(3) if dim == 2 else 1.0
    assert abs(force / area / ref - 1) < 0.01
    assert r.energy["kinetic"][-1] < 1e-3 * r.energy["internal"][-1]
    assert r.energy["balance"][5:].max() < 2e-3


# -- prescribed motion and bad input --------------------------------------------------

def test_fixing_a_particle_is_refused():
    m = make_mesh("quad", 6)
    mf = MeshfreeBasis(m, vec("quad"), support=2.0)
    md = Model([mf], material=LinearElastic(1.0, 0.3), density=1.0)
    with pytest.raises(ValueError, match="particle of a meshfree zone"):
        md.fix(mf.nodal_dofs[:, mf.particles[:1]].ravel(), displacement=0.0)
    md.fix(mf.get_dofs().all(), displacement=0.0)  # boundary nodes are FE-type: fine


def test_initial_velocity_is_nodal():
    """set_initial_velocity takes nodal values: A d = v_hat for a meshfree zone."""
    m = make_mesh("quad", 6, 0.2)
    mf = MeshfreeBasis(m, vec("quad"), support=2.0)
    md = Model([mf], material=LinearElastic(1.0, 0.3), density=1.0)
    v = np.zeros(md.N)
    v[mf.nodal_dofs[0]] = np.sin(m.p[1])
    md.set_initial_velocity(v)
    assert np.abs(md._from_nodes(md.nodal(md.vel)) - v).max() < 1e-12
    assert np.abs(md._from_nodes(md.vel) - v).max() > 1e-4  # coefficients differ


@pytest.mark.parametrize("bad, match", [
    (dict(mass="diagonal"), "mass="), (dict(density=-1.0), "density"),
    (dict(mass_scale=0.5), "mass_scale"), (dict(material="steel"), "Material"),
])
def test_model_bad_arguments(bad, match):
    m = make_mesh("quad", 2)
    kw = dict(material=LinearElastic(1.0, 0.3), density=1.0)
    kw.update(bad)
    with pytest.raises((ValueError, TypeError), match=match):
        Model([skfem.Basis(m, vec("quad"))], **kw)


def test_scalar_basis_is_refused():
    m = make_mesh("quad", 2)
    with pytest.raises(ValueError, match="vector bases"):
        Model([skfem.Basis(m, skfem.ElementQuad1())], LinearElastic(1.0, 0.3), 1.0)


@pytest.mark.parametrize("bad", [dict(E=-1, nu=0.3), dict(E=1, nu=0.5),
                                 dict(E=1, nu=0.3, yield_stress=0.0),
                                 dict(E=1, nu=0.3, yield_stress=1.0, hardening=-1.0)])
def test_material_bad_parameters(bad):
    with pytest.raises(ValueError):
        (J2Plasticity if "yield_stress" in bad else LinearElastic)(**bad)


# -- failure: detection, output kept ---------------------------------------------------

@pytest.mark.parametrize("suffix", [".xdmf", ".pvd"])
def test_overdriven_mesh_stops_and_keeps_output(tmp_path, suffix):
    """An FE mesh hit far beyond its strength inverts: InvertedElementError
    names time, zone, cell and point, carries the result so far, and the output
    written until then opens in meshio."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    b = skfem.Basis(m, vec("quad"), intorder=3)
    md = Model([b], material=StVenantKirchhoff(E=1.0, nu=0.3), density=1.0)
    md.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
    node = np.argmin((m.p[0] - 0.5) ** 2 + (m.p[1] - 1.0) ** 2)
    corner = b.nodal_dofs[1, [node]]
    md.fix(corner, velocity=-0.2)  # a spike driven into the block, faster than it can follow
    out = tmp_path / f"run{suffix}"
    with pytest.raises(InvertedElementError) as err:
        md.run(10.0, output=str(out), output_every=1, progress=False,
               record={"spike": corner}, reestimate_every=5)
    e = err.value
    assert e.time < 10.0 and e.zone == 0 and 0 <= e.cell < m.nelements
    assert "det F" in str(e)
    res = e.result
    assert res.time[-1] == pytest.approx(e.time, rel=1e-9) or res.time[-1] <= e.time
    assert len(res.time) > 2 and res.displacement["spike"].shape[0] == len(res.time)
    if suffix == ".xdmf":
        with meshio.xdmf.TimeSeriesReader(str(out)) as rd:
            points, cells = rd.read_points_cells()
            assert rd.num_steps >= 2
            t, pd, cd = rd.read_data(rd.num_steps - 1)
        assert pd["displacement"].shape == (m.nvertices, 3)
    else:
        frames = sorted(tmp_path.glob("run_*.vtu"))
        assert len(frames) >= 2
        mm = meshio.read(frames[-1])
        assert mm.point_data["displacement"].shape == (m.nvertices, 3)
        assert "plastic_strain" in mm.cell_data


def test_stable_step_collapse_stops_the_run():
    """dt_min (LS-DYNA's DTMIN): a spike pressed slowly into a Neo-Hookean block
    crushes the cells at its tip; the predicted step falls to 0.34 of the first
    by t = 20.  With dt_min=0.5 the run stops where it first falls below half,
    names a cell at the spike, and keeps what it recorded."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    b = skfem.Basis(m, vec("quad"), intorder=3)
    node = np.argmin((m.p[0] - 0.5) ** 2 + (m.p[1] - 1.0) ** 2)
    spike = b.nodal_dofs[1, [node]]

    def model():
        md = Model([b], material=NeoHookean(E=1.0, nu=0.3), density=1.0)
        md.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
        md.fix(spike, velocity=-0.02)
        return md

    free = model().run(20.0, progress=False)
    assert free.stable_dt[-1][2] < 0.4 * free.stable_dt[0][2]
    with pytest.raises(StableStepCollapseError) as err:
        model().run(20.0, progress=False, record={"spike": spike}, dt_min=0.5)
    e = err.value
    assert 0.45 < e.step / e.first < 0.5 and e.first == pytest.approx(free.stable_dt[0][2])
    assert 0.0 < e.time < 20.0 and e.zone == 0 and node in m.t[:, e.cell]
    assert "dt_min=0.5" in str(e) and f"element {e.cell}" in str(e)
    res = e.result
    assert res.time[-1] == pytest.approx(e.time) and res.displacement["spike"].shape[0] > 2
    assert res.displacement["spike"][-1, 0] == pytest.approx(-0.02 * e.time, rel=1e-6)
    with pytest.raises(ValueError, match="dt_min"):
        model().run(1.0, progress=False, dt_min=1.5)


def test_stable_step_collapse_names_the_zone_and_cell():
    """In a coupled model (FE for x < 0.5, meshfree beyond) a spike pressed into
    either part: StableStepCollapseError names the zone that sets the step
    (0: the FE basis, 1: the meshfree one) and a cell at the spike."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    m = m.with_subdomains({"fe": lambda x: x[0] < 0.5, "mf": lambda x: x[0] >= 0.5})
    fe = skfem.Basis(m, vec("quad"), elements="fe", intorder=3)
    mf = MeshfreeBasis(m, vec("quad"), elements="mf", order=1, support=2.0)
    for xs, zone in ((0.25, 0), (0.75, 1)):
        md = Model([fe, mf], material=NeoHookean(E=1.0, nu=0.3), density=1.0)
        md.fix(fe.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
        node = np.argmin((m.p[0] - xs) ** 2 + (m.p[1] - 1.0) ** 2)
        md.fix(fe.nodal_dofs[1, [node]], velocity=-0.02)
        with pytest.raises(StableStepCollapseError) as err:
            md.run(25.0, progress=False, dt_min=0.8)
        assert err.value.zone == zone and node in m.t[:, err.value.cell]


def test_energy_blowup_is_detected():
    """An unstable step (unsafe_dt) is stopped by the energy check."""
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    md = Model([b], material=LinearElastic(1.0, 0.3), density=1.0)
    v = np.zeros(md.N)
    v[b.nodal_dofs[0]] = 1e-9 * m.p[1]  # tiny: the energy error shows long before inversion
    md.set_initial_velocity(v)
    dt = md.stable_time_step()
    with pytest.raises(SimulationError, match="energy balance") as err:
        md.run(500 * dt, dt=1.5 * dt, unsafe_dt=True, progress=False)
    assert err.value.result is not None and err.value.result.steps > 10


def test_result_fields_and_progress(capsys):
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    md = Model([b], material=J2Plasticity(E=1.0, nu=0.3, yield_stress=1e-4), density=1.0)
    md.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
    top = b.get_dofs(lambda x: x[1] == 1.0).nodal["u^2"]
    md.fix(top, velocity=lambda t: -0.001 * smooth_ramp(10.0)(t))
    r = md.run(20.0, record={"top": top}, progress=True)
    for k in ("kinetic", "internal", "external", "contact", "balance"):
        assert r.energy[k].shape == r.time.shape
    assert r.displacement["top"].shape == (len(r.time), len(top))
    assert r.u.shape == (md.N,) and r.v.shape == (md.N,)
    assert len(r.plastic_strain) == 1 and r.plastic_strain[0].max() > 0
    assert r.stable_dt[0][2] > 0 and r.steps > 0
    # work of the prescribed motion enters the balance
    assert r.energy["external"][-1] > 0
    assert r.energy["balance"][20:].max() < 5e-3


# -- the thick cylinder (METHOD.md): collapse pressure, locking ----------------------

def thick_cylinder(model="fe", fbar=True, nr=10, nt=12, ua=0.6):
    """Plane-strain quarter cylinder a = 100, b = 200 mm, E = 210 GPa, nu = 0.3,
    sigma_y = 240 MPa, inner radius pushed out by ``ua`` mm over 40 wave
    transits.  Returns the inner pressure (current configuration), the
    collapse pressure of the current geometry (2/sqrt 3) sigma_y ln(b/a) and
    the result."""
    a, b = 100.0, 200.0
    g = skfem.MeshQuad.init_tensor(np.linspace(0, 1, nr + 1), np.linspace(0, 1, nt + 1))
    r, th = a + (b - a) * g.p[0], 0.5 * np.pi * g.p[1]
    m = skfem.MeshQuad(np.array([r * np.cos(th), r * np.sin(th)]), g.t)
    e = vec("quad")
    if model == "fe":
        bases = [skfem.Basis(m, e, intorder=3)]
    else:  # meshfree over the inner half, where the plastic zone starts
        def inner(x):
            return np.hypot(x[0], x[1]) < 150.0
        m = m.with_subdomains({"mf": inner, "fe": lambda x: ~inner(x)})
        bases = [skfem.Basis(m, e, elements="fe", intorder=3),
                 MeshfreeBasis(m, e, elements="mf", support=2.0)]
    mat = J2Plasticity(E=210e3, nu=0.3, yield_stress=240.0)
    rho = 7.85e-9
    md = Model(bases, material=mat, density=rho, fbar=fbar)
    nd = bases[0].nodal_dofs
    rad = np.hypot(m.p[0], m.p[1])
    on_y, on_x = np.isclose(m.p[0], 0.0), np.isclose(m.p[1], 0.0)
    md.fix(nd[0, on_y], displacement=0.0)
    md.fix(nd[1, on_x], displacement=0.0)
    ring = np.nonzero(np.isclose(rad, a))[0]
    cx, cy = m.p[0, ring] / a, m.p[1, ring] / a
    T = 40 * (b - a) / np.sqrt((mat.lam + 2 * mat.mu) / rho)
    R = smooth_ramp(T)
    fx, fy = ~on_y[ring], ~on_x[ring]
    md.fix(nd[0, ring[fx]], displacement=lambda t: ua * cx[fx] * R(t))
    md.fix(nd[1, ring[fy]], displacement=lambda t: ua * cy[fy] * R(t))
    res = md.run(T, record={"x": nd[0, ring], "y": nd[1, ring]}, progress=False,
                 record_every=20)
    force = (res.force["x"] * cx + res.force["y"] * cy).sum(axis=1)
    u_a = (res.displacement["x"] * cx + res.displacement["y"] * cy).mean(axis=1)
    p = force / ((a + u_a) * np.pi / 2)
    outer = np.nonzero(np.isclose(rad, b))[0]
    u_b = (res.u[nd[0, outer]] * m.p[0, outer] + res.u[nd[1, outer]] * m.p[1, outer]).mean() / b
    return p, 2 / np.sqrt(3) * 240.0 * np.log((b + u_b) / (a + u_a[-1])), res


@pytest.mark.parametrize("model", ["fe", "coupled"])
def test_thick_cylinder_collapse(model):
    """Collapse pressure within 1% of (2/sqrt 3) sigma_y ln 2 = 192.09 MPa under
    slow loading (KE/IE < 1%).  Measured (10 x 12 Q1, F-bar, u_a = 0.6 mm):
    FE 190.76 (0.9931), coupled 190.35 (0.9909); against the collapse pressure
    of the current geometry (b and a moved) 0.9994 and 0.9972: the 0.7% below
    192.09 is the change of geometry, not error."""
    p, p_geo, res = thick_cylinder(model)
    assert abs(p[-1] / 192.09 - 1) < 0.01
    assert abs(p[-1] / p_geo - 1) < 0.005
    assert res.energy["kinetic"][-1] < 0.01 * res.energy["internal"][-1]
    assert res.energy["balance"][5:].max() < 1e-3


def test_thick_cylinder_without_fbar_overshoots():
    """Without F-bar, full-integration Q1 stiffens under plastic flow: its
    pressure exceeds the F-bar result (measured +0.41%, i.e. 1.0034 of the
    current-geometry collapse load, at nu = 0.3 and this small strain)."""
    p_bar, p_geo, _ = thick_cylinder("fe", fbar=True)
    p_lock, _, _ = thick_cylinder("fe", fbar=False)
    assert p_lock[-1] > p_bar[-1] * 1.002
    assert p_lock[-1] > p_geo


# -- the 1D stable step for meshfree supports (METHOD.md's dispersion table) ----------

@pytest.mark.slow
@pytest.mark.parametrize("integration", ["lbi", "gauss"])
def test_stable_step_1d_supports(integration):
    """Delta t_crit c / h of a uniform 1D meshfree bar (n = 1, row-sum mass)
    for supports 1.5-3, against eigsh.  METHOD.md's Gauss prototype:
    1.26, 1.93, 2.41, 2.89.  Measured values are printed; the estimate stays
    within 3% of eigsh and never above it."""
    m = skfem.MeshLine1.init_tensor(np.linspace(0, 1, 41))
    out = []
    for c in (1.5, 2.0, 2.5, 3.0):
        mf = MeshfreeBasis(m, vec("line"), support=c, integration=integration,
                           intorder=3 if integration == "gauss" else None)
        md = Model([mf], material=LinearElastic(E=1.0, nu=0.0), density=1.0)
        dt = md.stable_time_step()
        ms = mf.with_element(skfem.ElementLineP1())  # the same functions, scalar
        K = skfem.asm(laplace, ms)  # E = 1: K = int u' v'
        lam = eigsh(K, 1, M=diags(lumped_mass(ms)), which="LA")[0][0]
        true = 2 / np.sqrt(lam)
        assert 0.97 < dt / true <= 1.0
        out.append(true / (1 / 40))
    print(integration, "dt_crit c / h:", np.round(out, 3))
    assert np.all(np.diff(out) > 0)  # larger supports, larger stable steps


def test_mass_scaling_reported():
    """mass_scale multiplies the density: the stable step grows by its square
    root and the added mass is reported."""
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    m1 = Model([b], material=LinearElastic(1.0, 0.3), density=2.0)
    m4 = Model([b], material=LinearElastic(1.0, 0.3), density=2.0, mass_scale=4.0)
    assert m4.stable_time_step() == pytest.approx(2 * m1.stable_time_step(), rel=1e-3)
    assert m4.added_mass == pytest.approx(3 * 2.0 * 1.0, rel=1e-12)  # area 1, density 2
    r = m4.run(5 * m4.stable_time_step(), progress=False)
    assert r.added_mass == m4.added_mass


@pytest.mark.parametrize("model", ["fe", "mf"])
def test_tetrahedra_stable_step_and_energy(model):
    """Tetrahedral FE (P1) and meshfree (LBI) zones in the time loop: the
    stable step against eigsh, and a free vibration without energy drift."""
    m = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    e = skfem.ElementVector(skfem.ElementTetP1())
    b = skfem.Basis(m, e) if model == "fe" else MeshfreeBasis(m, e, support=2.0)
    mat = LinearElastic(E=1.0, nu=0.3)
    md = Model([b], material=mat, density=1.0)
    dt = md.stable_time_step()
    K = skfem.asm(linear_elasticity(mat.lam, mat.mu), b)
    lam = eigsh(K, 1, M=diags(lumped_mass(b)), which="LA")[0][0]
    assert 0.97 < dt / (2 / np.sqrt(lam)) <= 1.0
    v = np.zeros(md.N)
    v[b.nodal_dofs[0]] = 1e-3 * np.sin(np.pi * m.p[1])
    md.set_initial_velocity(v)
    r = md.run(30.0, progress=False)
    total = r.energy["kinetic"] + r.energy["internal"]
    third = len(total) // 3
    assert abs(total[-third:].mean() / total[:third].mean() - 1) < 5e-3  # no drift
    # the sampled total oscillates by O((omega dt)^2) on this coarse mesh: 2.1% measured
    assert r.energy["balance"][5:].max() < 0.03


def test_user_error_keeps_output(tmp_path):
    """An error in a user's amplitude function stops the run, and the frames
    written until then stay readable."""
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    md = Model([b], material=LinearElastic(1.0, 0.3), density=1.0)
    md.fix(b.get_dofs(lambda x: x[0] == 0.0).all(), displacement=0.0)
    f = np.zeros(md.N)
    f[b.get_dofs(lambda x: x[0] == 1.0).nodal["u^1"]] = 1e-3

    def amp(t):
        if t > 2.0:
            raise RuntimeError("load table ended")
        return 1.0
    md.add_force(f, amplitude=amp)
    out = tmp_path / "run.xdmf"
    with pytest.raises(RuntimeError, match="load table ended"):
        md.run(10.0, output=str(out), output_every=1, progress=False)
    with meshio.xdmf.TimeSeriesReader(str(out)) as rd:
        rd.read_points_cells()
        assert rd.num_steps > 3


# -- the 3D hot path (issue 12): closed-form eigenvalues, scalar kernel -------------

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


def _kernels_agree(m, bases, mats, steps=3, amp=0.1):
    """Generic 3 x 3 kernel against the 2D / 3D scalar one along a loading
    path: the largest difference of forces, history and von Mises stress, and
    of the cells' frequency proxies."""
    from skfem_meshfree.explicit.force import gamma_table, internal_force_solid
    dim = m.dim()
    fast = internal_force_plane if dim == 2 else internal_force_solid
    rng = np.random.default_rng(0)
    shear = np.c_[m.p[1], -0.5 * m.p[0]] if dim == 2 else \
        np.c_[m.p[1], -0.5 * m.p[0], 0.3 * m.p[2] - 0.2 * m.p[0]]
    d = 0.01 * rng.standard_normal((m.nvertices, dim)) + amp * shear
    worst, worst_proxy = 0.0, 0.0
    for b in bases:
        t = point_table(b)
        gam = gamma_table(t.ptr, t.grad)
        for mat in mats:
            for fbar in (False, True):
                out = []
                for kern in (internal_force, fast):
                    h = initial_history(t.npoints)
                    vm = np.zeros(t.npoints)
                    om = np.zeros(t.npoints // t.nq)
                    f = np.zeros((m.nvertices, dim))
                    for k in range(steps):  # a loading path, so that history matters
                        f[:] = 0
                        assert kern(d * (1 + 0.3 * k), t.ptr, t.nodes, t.grad, t.dx, t.nq,
                                    mat.kind, mat.params(), h, vm, fbar, False, f, gam,
                                    om) == -1
                    out.append((f, h, vm, om))
                (f0, h0, v0, o0), (f1, h1, v1, o1) = out
                err = max(np.abs(f0 - f1).max() / np.abs(f0).max(), np.abs(h0 - h1).max(),
                          np.abs(v0 - v1).max() / v0.max())
                worst = max(worst, err)
                worst_proxy = max(worst_proxy, np.abs(o0 - o1).max() / o0.max())
    return worst, worst_proxy


def test_solid_kernel_equals_generic_kernel():
    """The scalar 3D hot path (closed-form eigenvalues for J2, fused
    multiply-adds) gives the generic 3 x 3 kernel's forces, history and von
    Mises stress, for every law, with and without F-bar, FE and meshfree points
    (1e-12; measured 1e-14), and its frequency proxies (1e-8; measured 9e-10,
    Cardano's largest eigenvalue of a nearly isotropic cell mean)."""
    m = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    e = vec("hex")
    bases = [skfem.Basis(m, e, intorder=3), MeshfreeBasis(m, e, support=2.0)]
    mats = [LinearElastic(1e3, 0.3), StVenantKirchhoff(1e3, 0.3), NeoHookean(1e3, 0.3),
            J2Plasticity(1e3, 0.3, 5.0, 10.0)]
    err, err_proxy = _kernels_agree(m, bases, mats)
    assert err < 1e-12 and err_proxy < 1e-8


def test_plane_kernel_proxies_equal_generic():
    """The plane-strain kernel's cell frequency proxies equal the generic
    kernel's (and its forces, as in test_plane_kernel_equals_generic_kernel)."""
    m = make_mesh("quad", 6, 0.2, 2)
    mats = [LinearElastic(1e3, 0.3), StVenantKirchhoff(1e3, 0.3), NeoHookean(1e3, 0.3),
            J2Plasticity(1e3, 0.3, 5.0, 10.0)]
    err, err_proxy = _kernels_agree(m, [skfem.Basis(m, vec("quad"), intorder=3)], mats)
    assert err < 1e-12 and err_proxy < 1e-12


def _taylor(model, penalty=0.1):
    """The Taylor bar's coarse level, with the wall's penalty factor at which
    these tests' figures were measured (Contact's default 0.1; the example
    itself uses 1, ``WALL_PENALTY``)."""
    from .helpers import load_example
    tb = load_example("taylor_bar")
    tb.WALL_PENALTY = penalty
    return tb, tb.build(1, model)


@pytest.mark.parametrize("model", ["fe", "coupled"])
def test_taylor_bar_solid_kernel_equals_generic_over_steps(model, monkeypatch):
    """The Taylor bar's coarse level, 300 steps of impact (a fixed step, half the
    initial stable one: 14 us, into plastic flow): the run with the 3D scalar kernel
    and the run with the generic 3 x 3 kernel give the same displacements,
    internal forces and history (5e-10 relative; measured 2e-11, 9e-11, 8e-11)
    and von Mises stresses (5e-9 of the largest; measured 9e-10).  One call
    agrees to 1e-14; over the steps the rounding difference (Jacobi against
    closed-form eigenvalues) is amplified at points that just yield, where the
    plastic increment is (q - sigma_y) / (3 mu + H), a difference of nearly
    equal numbers."""
    from skfem_meshfree.explicit import model as model_module
    out = []
    for kern in (model_module.internal_force_solid, internal_force):
        monkeypatch.setattr(model_module, "internal_force_solid", kern)
        tb, (m, bases, md) = _taylor(model)
        dt = 0.5 * md.stable_time_step()
        md.run(300 * dt, dt=dt, progress=False, reestimate_strain=None,
               reestimate_every=10 ** 9, record_every=10 ** 9)
        out.append((md.d.copy(), md.internal_force(), [h.copy() for h in md.hist],
                    [v.copy() for v in md.vm]))
    (d0, f0, h0, v0), (d1, f1, h1, v1) = out
    assert max(h[:, 6].max() for h in h0) > 0.3  # well into plastic flow
    assert np.abs(d0 - d1).max() < 5e-10 * np.abs(d0).max()
    assert np.abs(f0 - f1).max() < 5e-10 * np.abs(f0).max()
    for a, b, va, vb in zip(h0, h1, v0, v1):
        assert np.abs(a - b).max() < 5e-10 * np.abs(a).max()
        assert np.abs(va - vb).max() < 5e-9 * va.max()


# -- the stable step between estimates (issue 12) -------------------------------------

@pytest.mark.parametrize("model", ["fe", "coupled", "mf"])
def test_taylor_bar_step_never_exceeds_stable_step(model):
    """Taylor bar, coarse level, 20 us (the impact, where the stable step falls
    from 0.094 to 0.057 us): every 10 steps a separate Lanczos estimate (40
    products, tol 1e-3, its own warm start) of the current state; the step in
    use never exceeds 0.93 of it (safety 0.9; measured 0.900-0.904, the
    previous every-10-steps edge-strain policy 0.964-0.994 over 80 us), with
    fewer than 40 estimates (measured 15-16; previously 33-34)."""
    tb, (m, bases, md) = _taylor(model)
    shadow = []
    ritz = [None]
    count = [0]
    contact = md._contact_forces

    def check(t, dt):  # called once per step, at the new state
        count[0] += 1
        if count[0] % 10 == 0:
            keep = md._ritz, md._stable_info
            md._ritz = ritz[0]
            shadow.append((t, md.stable_time_step(maxiter=40, tol=1e-3)))
            ritz[0] = md._ritz
            md._ritz, md._stable_info = keep
        return contact(t, dt)
    md._contact_forces = check
    r = md.run(20e-6, progress=False, record_every=1)
    sh = np.array(shadow)
    used = np.interp(sh[:, 0], r.time[1:], r.dt[:-1])  # the step into each state
    assert sh[:, 1].min() < 0.7 * sh[0, 1]  # the stable step did fall
    assert (used / sh[:, 1]).max() <= 0.93
    assert max(md._follower.used_ratio) <= 0.93
    assert len(r.stable_dt) < 40


def test_fixed_dt_stopped_when_the_stable_step_falls():
    """A fixed dt that is safe at the start but not after the impact: the run
    re-estimates as the predicted stable step falls below dt and stops with
    SimulationError before the step is exceeded."""
    tb, (m, bases, md) = _taylor("fe")
    dt = 0.95 * md.stable_time_step()
    with pytest.raises(SimulationError, match="exceeds the re-estimated stable step") as err:
        md.run(20e-6, dt=dt, progress=False)
    assert err.value.time < 20e-6
    assert err.value.result.energy["balance"].max() < 1e-3  # stopped while stable


@pytest.mark.parametrize("mat", [J2Plasticity(1e3, 0.3, 5.0), J2Plasticity(1e3, 0.3, 1e9),
                                 LinearElastic(1e3, 0.3), NeoHookean(1e3, 0.3),
                                 StVenantKirchhoff(1e3, 0.3)], ids=repr)
def test_frequency_proxy_under_homogeneous_deformation(mat):
    """A block of 27 hexahedra stretched homogeneously in 30 increments
    (isochoric to 0.7 and 1.3, uniaxial strain to 0.8 and 1.2 in z): the step
    the cells' frequency proxies predict against a Lanczos estimate of the
    deformed state: never above it by more than 5% (measured: J2 0.93-1.04,
    the largest for 20% elastic uniaxial compression; neo-Hooke 0.81-0.91 and
    St. Venant-Kirchhoff 0.87-0.95, conservative); linear elasticity, whose
    total-Lagrangian stiffness is constant, predicts no change."""
    from skfem_meshfree.explicit.stable import StepFollower
    m = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    for send, iso in ((0.7, True), (1.3, True), (0.8, False), (1.2, False)):
        md = Model([skfem.Basis(m, vec("hex"), intorder=3)], material=mat, density=1.0)
        f = np.zeros((md.nnodes, 3))
        md._fint(md.d, f, False, monitor=True)
        dt0 = md.stable_time_step()
        fol = StepFollower(dt0, 0.9, 0.5, 10 ** 9)
        fol.calibrate(md._omega)
        for k in range(1, 31):
            s = 1 + (send - 1) * k / 30
            lat = s ** -0.5 if iso else 1.0
            md.d = np.c_[(lat - 1) * m.p[0], (lat - 1) * m.p[1], (s - 1) * m.p[2]]
            md._fint(md.d, f, False, monitor=True)
        pred, true = fol.factor(md._omega), md.stable_time_step() / dt0
        assert pred <= 1.05 * true
        if mat.kind == LinearElastic.kind:
            assert pred == 1.0 and abs(true - 1) < 1e-3
        if mat.plastic and mat.yield_stress < 10 and iso and send < 1:
            assert pred > 0.9 * true  # follows the fall, 0.70 against 0.75


def _threaded_run(monkeypatch, threads, dim, model, t_end):
    """A J2 block (F-bar) with an initial shearing velocity, run with
    ``threads`` threads and the threaded force from any size on."""
    import skfem_meshfree.explicit.model as M
    monkeypatch.setattr(M, "THREADED_FORCE_POINTS", 0)
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", str(threads))
    m = make_mesh("quad", 8, 0.2, 2) if dim == 2 else \
        skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 5)] * 3)
    bases = bases_of(m, "quad" if dim == 2 else "hex", model)
    md = Model(bases, material=J2Plasticity(1e3, 0.3, 5.0, 10.0), density=1.0)
    nd = bases[0].nodal_dofs
    md.fix(nd[:, np.isclose(bases[0].mesh.p[1], 0.0)].ravel(), displacement=0.0)
    v = np.zeros(md.N)
    v[nd[0]] = 0.5 * bases[0].mesh.p[1]
    md.set_initial_velocity(v)
    r = md.run(t_end, progress=False)
    plans = md._force_plans
    return md, r, plans


@pytest.mark.parametrize("dim, model", [(2, "fe"), (2, "coupled"), (3, "fe"), (3, "mf")])
def test_threaded_force_is_the_one_thread_force_bitwise(monkeypatch, dim, model):
    """The internal force in threads (stresses by ranges of cells, the scatter
    by ranges of nodes over the transposed table) gives the one-thread state
    to the last bit, with 2 and 3 threads: displacements, plastic history,
    von Mises stress and the energies of a plastic run."""
    runs = [_threaded_run(monkeypatch, n, dim, model, 0.3) for n in (1, 2, 3)]
    (md1, r1, p1) = runs[0]
    assert all(p is None for p in p1.values())  # one thread: the fused kernels
    for md, r, plans in runs[1:]:
        assert all(p is not None for p in plans.values())
        assert r.steps == r1.steps > 10
        np.testing.assert_array_equal(md.d, md1.d)
        for a, b in zip(md.hist, md1.hist):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(md.vm, md1.vm):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(r.energy["internal"], r1.energy["internal"])
    assert max(h.max() for h in md1.hist) > 0  # it did yield


def test_threaded_force_finds_the_same_inverted_point(monkeypatch):
    """An inverted element found in threads is the one found in one thread
    (the first in order), at the same time."""
    import skfem_meshfree.explicit.model as M
    monkeypatch.setattr(M, "THREADED_FORCE_POINTS", 0)
    found = []
    for threads in (1, 2):
        monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", str(threads))
        m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
        b = skfem.Basis(m, vec("quad"), intorder=3)
        md = Model([b], material=StVenantKirchhoff(E=1.0, nu=0.3), density=1.0)
        md.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
        node = np.argmin((m.p[0] - 0.5) ** 2 + (m.p[1] - 1.0) ** 2)
        md.fix(b.nodal_dofs[1, [node]], velocity=-0.2)
        with pytest.raises(InvertedElementError) as err:
            md.run(10.0, progress=False)
        found.append((err.value.time, err.value.cell, err.value.point))
    assert found[0] == found[1]


def test_threaded_force_from_user_threads_and_a_forked_child(monkeypatch):
    """Forces asked for from two user threads at once are each right (the
    zone's buffer is taken in turn), and a forked child, which has none of
    the parent's threads, makes its own pool instead of waiting forever."""
    import multiprocessing
    import threading

    import skfem_meshfree.explicit.model as M
    monkeypatch.setattr(M, "THREADED_FORCE_POINTS", 0)
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", "2")
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 13), np.linspace(0, 1, 13))
    md = Model([skfem.Basis(m, vec("quad"), intorder=3)],
               material=StVenantKirchhoff(E=1.0, nu=0.3), density=1.0)
    rng = np.random.default_rng(1)
    ds = [0.01 * rng.standard_normal((m.nvertices, 2)) for _ in range(4)]
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", "1")
    ref = [md.internal_force(md.coefficients(d)) for d in ds]  # the plan is made here...
    md.__dict__.pop("_force_plans")
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", "2")  # ...and here, threaded
    assert md._force_plan(0) is not None
    wrong = []

    def work(k):
        for _ in range(30):
            i = (k + _) % 4
            if not np.array_equal(md.internal_force(md.coefficients(ds[i])), ref[i]):
                wrong.append(i)
    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wrong == []
    ctx = multiprocessing.get_context("fork")
    p = ctx.Process(target=md.internal_force, args=(md.coefficients(ds[0]),))
    p.start()
    p.join(60)
    alive = p.is_alive()
    if alive:
        p.kill()
    assert not alive and p.exitcode == 0


@pytest.mark.parametrize("env, expect", [(None, 1), ("1", 1), ("3", 3), ("0", None),
                                         ("two", None)])
def test_force_threads_setting(monkeypatch, env, expect):
    """The force runs in one thread unless SKFEM_MESHFREE_FORCE_THREADS asks
    for more; a bad value is refused, naming the variable."""
    from skfem_meshfree.explicit.model import force_threads
    if env is None:
        monkeypatch.delenv("SKFEM_MESHFREE_FORCE_THREADS", raising=False)
    else:
        monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", env)
    if expect is None:
        with pytest.raises(ValueError, match="SKFEM_MESHFREE_FORCE_THREADS"):
            force_threads()
    else:
        assert force_threads() == expect
