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
    md.energy.internal = 5.0  # out of balance
    rec.on_sample(md.state)
    md.state.steps = 5
    check.on_sample(md.state)  # not before step 10
    md.state.steps = 11
    with pytest.raises(SimulationError, match="energy balance error"):
        check.on_sample(md.state)
    bar = Progress(3, rec)
    bar.on_sample(md.state)
    bar.on_end(md.state)
