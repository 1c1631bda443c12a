"""What a run records (explicit/record.py): Result, Recorder, EnergyCheck, Progress."""
import dataclasses

import numpy as np
import pytest
import skfem

from skfem_meshfree.explicit import LinearElastic, Model, Result, SimulationError
from skfem_meshfree.explicit.record import EnergyCheck, Progress, Recorder

from ..helpers import make_mesh
from .common import vec


def test_result_keeps_its_fields():
    assert [f.name for f in dataclasses.fields(Result)] == [
        "time", "energy", "displacement", "force", "u", "v", "plastic_strain", "von_mises",
        "steps", "dt", "stable_dt", "wall_time", "added_mass", "output", "contact_force",
        "tool_position", "contact_penetration", "contact_penetration_history",
        "contact_nodes", "distortion"]


def _model():
    m = make_mesh("quad", 3)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    md = Model([b], material=LinearElastic(1.0, 0.3), density=1.0)
    md.state.v[:] = 1.0
    md.state.dt = 0.1
    return md


def test_recorder_samples_and_builds_the_result():
    """Kinetic energy from the mass, the probes' nodal values, a failure sample
    with zero forces where the last sample is not at the failure's time."""
    md = _model()
    node = np.array([0, 5])
    rec = Recorder(1, {"two": (node, np.array([0, 1]), md.A[node])}, [], md.mass, md.energy)
    md.state.f_int = np.ones((md.nnodes, 2))
    rec.on_start(md.state)
    assert rec.series.kinetic[0] == pytest.approx(0.5 * 2 * md.lumped.sum())
    assert rec.last_balance == 0.0 and md.energy.initial == rec.series.kinetic[0]
    md.state.t = 0.1
    rec.on_failure(md.state, SimulationError("stop", time=0.1))
    rec.on_failure(md.state, SimulationError("again", time=0.1))  # sampled once
    r = rec.result(md.state, md.nodal, md.to_vector, md.zone_forces, steps=1, stable_dt=[],
                   wall_time=0.0, added_mass=0.0, output=None)
    assert list(r.time) == [0.0, 0.1] and r.force["two"].tolist() == [[1.0, 1.0], [0.0, 0.0]]
    assert r.displacement["two"].shape == (2, 2) and r.u.shape == (md.N,)


def test_energy_check_and_progress():
    md = _model()
    rec = Recorder(1, {}, [], md.mass, md.energy)
    check = EnergyCheck(rec, 0.1)
    rec.on_start(md.state)
    check.on_start(md.state)  # in motion at the start: the onset is step 0
    md.energy.internal = 5.0  # out of balance
    rec.on_sample(md.state)
    md.state.steps = 5
    check.on_sample(md.state)  # not before step 10
    md.state.steps = 11
    with pytest.raises(SimulationError, match="energy balance error"):
        check.on_sample(md.state)
    bar = Progress(0.0, 3.0, rec)
    bar.on_sample(md.state)
    bar.on_end(md.state)


def test_energy_check_waits_ten_steps_after_the_energies_rise():
    """A body at rest: the check applies from the 10th step after the first
    nonzero energies (an impulsive first touch is out of balance for a few
    steps), then stops a run out of balance."""
    md = _model()
    md.state.v[:] = 0.0
    rec = Recorder(1, {}, [], md.mass, md.energy)
    check = EnergyCheck(rec, 0.1)
    rec.on_start(md.state)
    check.on_start(md.state)
    assert check.onset is None
    md.state.steps = 200
    rec.on_sample(md.state)
    check.on_sample(md.state)  # still at rest
    md.energy.internal = 5.0  # the first touch: out of balance
    for steps in (225, 230, 235):
        md.state.steps = steps
        rec.on_sample(md.state)
        check.on_sample(md.state)
    assert check.onset == 225
    md.state.steps = 236
    rec.on_sample(md.state)
    with pytest.raises(SimulationError, match="energy balance error"):
        check.on_sample(md.state)


def test_progress_is_over_simulated_time():
    """The bar counts simulated time from t_start to t_end (not steps), shows
    the step and the balance, and leaves the first step out of its clock."""
    md = _model()
    rec = Recorder(1, {}, [], md.mass, md.energy)
    rec.on_start(md.state)
    bar = Progress(0.5, 2.0, rec)
    assert (bar.bar.n, bar.bar.total, bar.bar.initial) == (0.5, 2.0, 0.5)
    assert "t = {n:.4g} of {total:.4g}" in bar.bar_format
    start = bar.bar.start_t
    md.state.t, md.state.steps = 0.75, 1
    bar.on_sample(md.state)
    assert bar.bar.n == 0.75 and bar.bar.start_t >= start and not bar.first
    md.state.t, md.state.steps = 2.0 + 1e-12, 100  # the last step may pass t_end
    bar.on_sample(md.state)
    assert bar.bar.n == 2.0
    assert bar.bar.postfix == "step=100, balance=0.00e+00"
    bar.on_end(md.state)


def test_balance_is_zero_while_the_energies_are_round_off():
    """Samples whose energies are at most ROUNDOFF times the run's largest have
    balance 0 (not |a - b| / max(a, b) of round-off numbers); the others keep
    theirs."""
    md = _model()
    md.state.v[:] = 0.0
    rec = Recorder(1, {}, [], md.mass, md.energy)
    rec.on_start(md.state)
    for e in (1e-20, 1.0):  # internal energy out of balance by a half
        md.energy.internal, md.energy.external = e, 0.5 * e
        rec.on_sample(md.state)
    r = rec.result(md.state, md.nodal, md.to_vector, md.zone_forces, steps=2, stable_dt=[],
                   wall_time=0.0, added_mass=0.0, output=None)
    assert rec.series.balance[:2] == [0.0, 0.5]  # what the live value says
    assert r.energy["balance"].tolist() == [0.0, 0.0, 0.5]


def test_a_run_from_rest_starts_balanced():
    """A bar pulled from rest by a smooth ramp: its first samples (energies up
    to 1e-11 of the final 6e-5) have balance 0, where they were 0.57, 0.23
    and 0.10; later the central difference's start-up error, 5% at the fifth
    sample, decays to 0.2% at the twelfth and below 1% after."""
    from skfem_meshfree.explicit import smooth_ramp
    m = make_mesh("quad", 3)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    md = Model([b], material=LinearElastic(1.0, 0.3), density=1.0)
    md.fix(b.get_dofs(lambda x: x[0] == 0.0).all(), displacement=0.0)
    right = b.get_dofs(lambda x: x[0] == 1.0).nodal["u^1"]
    md.fix(right, displacement=lambda t: 0.01 * smooth_ramp(20.0)(t))
    r = md.run(20.0, progress=False, record_every=1)
    bal = r.energy["balance"]
    assert bal[0] == 0.0 and (bal[:4] == 0).all()
    assert bal.max() < 0.06 and bal[12:].max() < 0.01
