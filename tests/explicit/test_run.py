"""Runs (explicit/run.py): waves, plastic limits, energies, failures and the output they keep."""
import meshio
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    InvertedElementError,
    J2Plasticity,
    LinearElastic,
    Model,
    SimulationError,
    StVenantKirchhoff,
)
from skfem_meshfree.explicit.model import smooth_ramp

from ..helpers import make_mesh
from .common import bases_of, vec


def test_user_dt_above_stable_step_is_refused():
    m = make_mesh("quad", 4)
    md = Model(bases_of(m, "quad", "fe"), material=LinearElastic(1.0, 0.3), density=1.0)
    dt = md.stable_time_step()
    with pytest.raises(ValueError, match="exceeds the stable step"):
        md.run(1.0, dt=1.2 * dt, progress=False)
    r = md.run(20 * dt, dt=1.2 * dt, unsafe_dt=True, progress=False, energy_tolerance=None)
    assert r.steps > 0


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



def test_observers_and_the_failure_flush():
    """The driver calls observers: on_start once, on_sample every ``every``
    steps and at the last, on_end; a failure calls on_failure and the error
    carries the result recorded until then."""
    from skfem_meshfree.explicit.record import Observer
    from skfem_meshfree.explicit.run import StepControl, run
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)

    def model():
        md = Model([b], material=LinearElastic(1.0, 0.3), density=1.0)
        v = np.zeros(md.N)
        v[b.nodal_dofs[0]] = 1e-3 * m.p[1]
        md.set_initial_velocity(v)
        return md
    events = []

    class Watch(Observer):
        every = 3

        def on_start(self, state):
            events.append(("start", state.steps))

        def on_sample(self, state):
            events.append(("sample", state.steps))

        def on_failure(self, state, error):
            events.append(("failure", type(error).__name__))

        def on_end(self, state):
            events.append(("end", state.steps))
    md = model()
    dt = 0.5 * md.stable_time_step()
    r = run(md, 7.5 * dt, StepControl(dt=dt), progress=False, observers=[Watch()])
    assert events == [("start", 0), ("sample", 3), ("sample", 6), ("sample", 8), ("end", 8)]
    assert r.steps == 8 and len(r.time) == 9
    events.clear()
    with pytest.raises(SimulationError, match="max_steps=4") as err:
        run(model(), 10 * dt, StepControl(dt=dt), progress=False, max_steps=4,
            observers=[Watch()])
    assert events == [("start", 0), ("sample", 3), ("failure", "SimulationError")]
    assert err.value.result.steps == 4 and err.value.result.time[-1] == err.value.time


def test_step_control_checks_its_arguments():
    from skfem_meshfree.explicit.run import StepControl
    with pytest.raises(ValueError, match="safety"):
        StepControl(safety=1.5)
    with pytest.raises(ValueError, match="dt_min"):
        StepControl(dt_min=2.0)
    c = StepControl(dt=0.1)
    with pytest.raises(ValueError, match="exceeds the stable step"):
        c.begin(0.0, 1.0, 0.05)
    c = StepControl()
    c.begin(0.0, 1.0, 0.05)
    assert c.step == 0.9 * 0.05 and c.next_step(1.0 - 0.06) == pytest.approx(0.06)


def test_a_failing_observer_does_not_hide_the_error():
    """Every observer is told of a failure, and one that fails itself does not
    replace the run's error."""
    from skfem_meshfree.explicit.record import Observer
    from skfem_meshfree.explicit.run import StepControl, run

    class Broken(Observer):
        def on_failure(self, state, error):
            raise RuntimeError("broken observer")

    class Told(Observer):
        errors = []

        def on_failure(self, state, error):
            self.errors.append(error)
    m = make_mesh("quad", 4)
    md = Model([skfem.Basis(m, vec("quad"), intorder=3)], material=LinearElastic(1.0, 0.3),
               density=1.0)
    told = Told()
    with pytest.raises(SimulationError, match="max_steps=3") as err:
        run(md, 10.0, StepControl(), progress=False, max_steps=3, observers=[Broken(), told])
    assert told.errors == [err.value] and err.value.result.steps == 3
