"""The central difference step (explicit/integrator.py), driven by hand."""
import numpy as np
import skfem

from skfem_meshfree.explicit import LinearElastic, Model, smooth_ramp
from skfem_meshfree.explicit.integrator import CentralDifference, work

from .common import vec


def _bar(mass="lumped"):
    """A 1D bar fixed at 0, pulled at 1 by a ramped load, its root moved."""
    m = skfem.MeshLine1.init_tensor(np.linspace(0, 1, 21))
    b = skfem.Basis(m, vec("line"), intorder=3)
    md = Model([b], material=LinearElastic(E=1.0, nu=0.0), density=1.0, mass=mass)
    md.fix(b.get_dofs(lambda x: x[0] == 0.0).all(), displacement=lambda t: 1e-4 * t)
    f = np.zeros(b.N)
    f[b.get_dofs(lambda x: x[0] == 1.0).all()] = 1e-3
    md.add_force(f, amplitude=smooth_ramp(0.5))
    return md


def _by_hand(md, dt, steps, full=True):
    t_end = md.t + steps * dt
    cd = CentralDifference(md.zone_forces, md.mass, md.fixed, md.prescribed, md.loads,
                           md.contacts, md.energy)

    def next_step(t):
        rem = t_end - t
        return rem if 0.0 < rem < 1.5 * dt else dt
    state = md.state
    dt_now = next_step(state.t)
    seen = []
    cd.start(state, dt_now, on_ready=lambda s: seen.append(s.t))
    while state.t < t_end - 1e-12 * dt:
        dt_next = next_step(state.t + dt_now)
        cd.step(state, dt_now, dt_next, dt, full=full)
        dt_now = dt_next
    return state, seen


def test_step_by_hand_is_the_run_bitwise():
    """start + step, with loads and prescribed motion, lumped and consistent
    mass: the state and energies of Model.run with the same fixed dt."""
    for mass in ("lumped", "consistent"):
        a, b = _bar(mass), _bar(mass)
        dt = 0.5 * a.stable_time_step()
        r = a.run(40 * dt, dt=dt, progress=False)
        state, seen = _by_hand(b, dt, 40)
        assert seen == [0.0] and state.steps == r.steps == 40
        np.testing.assert_array_equal(a.d, b.d)
        np.testing.assert_array_equal(a.vel, b.vel)
        np.testing.assert_array_equal(a.state.reactions, b.state.reactions)
        assert (a.energy.internal, a.energy.external) == (b.energy.internal, b.energy.external)
        assert a.energy.external != 0.0


def test_velocity_only_where_asked():
    """full=False leaves state.v as it was (the run computes it where it samples)."""
    md = _bar()
    dt = 0.5 * md.stable_time_step()
    state, _ = _by_hand(md, dt, 3, full=False)
    v0 = state.v
    assert np.array_equal(v0, md.state.v) and state.t > 0
    assert not np.array_equal(state.v_half, v0)


def test_work_is_the_trapezoid():
    rng = np.random.default_rng(0)
    f0, f1, dd = (rng.standard_normal((7, 2)) for _ in range(3))
    assert abs(work(f0, f1, dd) - 0.5 * np.sum((f0 + f1) * dd)) < 1e-14
