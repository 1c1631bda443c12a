"""The stable step (explicit/stable.py): Lanczos against eigsh, prediction between
estimates, collapse."""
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
from skfem_meshfree.mass import lumped_mass

from ..helpers import make_mesh
from .common import _taylor, bases_of, vec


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


@pytest.mark.slow
@pytest.mark.parametrize("integration", ["lbi", "gauss"])
def test_stable_step_1d_supports(integration):
    """Delta t_crit c / h of a uniform 1D meshfree bar (n = 1, row-sum mass)
    for supports 1.5-3, against eigsh.  The Gauss prototype of docs/method.md:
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


@pytest.mark.parametrize("model", ["fe", "coupled", "mf"])
def test_taylor_bar_step_never_exceeds_stable_step(model):
    """Taylor bar, coarse level, 20 us (the impact, where the stable step falls
    from 0.094 to 0.057 us): every 10 steps a separate Lanczos estimate (40
    products, tol 1e-3, its own warm start) of the current state; the step in
    use never exceeds 0.93 of it (safety 0.9; measured 0.900-0.904; a fixed
    policy of an estimate every 10 steps from the edge strains gave
    0.964-0.994 over 80 us), with fewer than 40 estimates (measured 15-16;
    that fixed policy needs 33-34)."""
    from skfem_meshfree.explicit.record import Observer
    from skfem_meshfree.explicit.run import StepControl, run
    tb, (m, bases, md) = _taylor(model)
    shadow = []
    estimate = md.stable_step.fork()  # its own warm start: the run's is not touched

    class Shadow(Observer):
        every = 1
        count = 0

        def on_start(self, state):
            self.count += 1

        def on_sample(self, state):  # once per step, at the new state
            self.count += 1
            if self.count % 10 == 0:
                shadow.append((state.t, estimate.estimate(state.d, md.fixed, 40, 1e-3)))
    r = run(md, 20e-6, StepControl(), progress=False, record_every=1, observers=[Shadow()])
    sh = np.array(shadow)
    used = np.interp(sh[:, 0], r.time[1:], r.dt[:-1])  # the step into each state
    assert sh[:, 1].min() < 0.7 * sh[0, 1]  # the stable step did fall
    assert (used / sh[:, 1]).max() <= 0.93
    assert max(md.stable_step.follower.used_ratio) <= 0.93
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
    from skfem_meshfree.explicit.zone_force import internal_force_into
    m = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    for send, iso in ((0.7, True), (1.3, True), (0.8, False), (1.2, False)):
        md = Model([skfem.Basis(m, vec("hex"), intorder=3)], material=mat, density=1.0)
        f = np.zeros((md.nnodes, 3))
        internal_force_into(md.zone_forces, md.d, f, False, md.t, monitor=True)
        dt0 = md.stable_time_step()
        fol = StepFollower(dt0, 0.9, 0.5, 10 ** 9)
        fol.calibrate([zf.proxies for zf in md.zone_forces])
        for k in range(1, 31):
            s = 1 + (send - 1) * k / 30
            lat = s ** -0.5 if iso else 1.0
            md.d = np.c_[(lat - 1) * m.p[0], (lat - 1) * m.p[1], (s - 1) * m.p[2]]
            internal_force_into(md.zone_forces, md.d, f, False, md.t, monitor=True)
        pred, true = fol.factor([zf.proxies for zf in md.zone_forces]), md.stable_time_step() / dt0
        assert pred <= 1.05 * true
        if mat.kind == LinearElastic.kind:
            assert pred == 1.0 and abs(true - 1) < 1e-3
        if mat.plastic and mat.yield_stress < 10 and iso and send < 1:
            assert pred > 0.9 * true  # follows the fall, 0.70 against 0.75


def test_stable_step_collapse_stops_the_run():
    """dt_min (LS-DYNA's DTMIN): a spike pressed slowly into a Neo-Hookean block
    crushes the cells at its tip; the predicted step falls to 0.34 of the first
    by t = 20 (with the fold check off: the cells at the tip fold at t = 18.08,
    which stops a default run).  With dt_min=0.5 the run stops where it first
    falls below half, names a cell at the spike, and keeps what it recorded."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    b = skfem.Basis(m, vec("quad"), intorder=3)
    node = np.argmin((m.p[0] - 0.5) ** 2 + (m.p[1] - 1.0) ** 2)
    spike = b.nodal_dofs[1, [node]]

    def model():
        md = Model([b], material=NeoHookean(E=1.0, nu=0.3), density=1.0)
        md.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
        md.fix(spike, velocity=-0.02)
        return md

    free = model().run(20.0, progress=False, fold_check="off")
    assert free.stable_dt[-1][2] < 0.4 * free.stable_dt[0][2]
    with pytest.raises(InvertedElementError) as fold:
        model().run(20.0, progress=False, fold_check_every=1)
    assert 18.0 < fold.value.time < 18.1 and node in m.t[:, fold.value.cell]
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

