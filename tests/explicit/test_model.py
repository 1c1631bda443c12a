"""Model set-up (explicit/model.py): arguments, prescribed motion, nodal values, public faces."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    InvertedElementError,
    LinearElastic,
    Model,
    SimulationError,
    StableStepCollapseError,
)

from ..helpers import make_mesh
from .common import vec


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
    assert np.abs(md.to_vector(md.nodal(md.vel)) - v).max() < 1e-12
    assert np.abs(md.to_vector(md.vel) - v).max() > 1e-4  # coefficients differ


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



def _small(material=None, **kw):
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    return Model([b], material=material or LinearElastic(1.0, 0.3), density=1.0, **kw), b


def test_a_material_without_a_law_is_refused():
    """The Material base class, or a subclass with no law of its own, is refused
    at construction (it used to run a law nobody asked for)."""
    from skfem_meshfree.explicit import Material

    class Mine(Material):
        pass
    for mat in (Material(1.0, 0.3), Mine(1.0, 0.3)):
        with pytest.raises(TypeError, match=type(mat).__name__):
            _small(mat)


def test_old_import_paths():
    """skfem_meshfree.explicit.model still exports what it exported."""
    from skfem_meshfree.errors import MeshfreeError
    from skfem_meshfree.explicit import model as old
    from skfem_meshfree.explicit import record, zone_force
    from skfem_meshfree.explicit.errors import SimulationError as S
    for name in ("Model", "Result", "smooth_ramp", "SimulationError", "InvertedElementError",
                 "StableStepCollapseError", "THREADED_FORCE_POINTS", "force_threads",
                 "frame_safe", "OutputWriter", "StepFollower", "lanczos_max"):
        assert hasattr(old, name), name
    assert old.Result is record.Result and old.SimulationError is S is SimulationError
    assert old.THREADED_FORCE_POINTS == zone_force.THREADED_FORCE_POINTS
    for err in (SimulationError, InvertedElementError, StableStepCollapseError):
        assert issubclass(err, MeshfreeError) and issubclass(err, RuntimeError)


def test_public_faces_and_no_attributes_outside_init():
    """The read-only faces tests and benchmarks use; a run adds no attribute to
    the Model (its state lives in model.state, the estimate's in stable_step)."""
    md, b = _small()
    md.fix(b.get_dofs(lambda x: x[0] == 0.0).all(), displacement=0.0)
    names = set(vars(md))
    assert md.stable_step.info is None and md.stable_step.ritz is None
    dt = md.stable_time_step()
    info = md.stable_step.info
    assert info["iterations"] > 1 and info["rho"] <= 1e-3 * info["theta"]
    assert len(md.stable_step.ritz) == int((md.active[:, None] & ~md.fixed).sum())
    assert md.stable_step.fork().ritz is md.stable_step.ritz
    md.stable_step.forget()
    assert md.stable_step.ritz is None
    assert md.particle_mask.shape == (md.nnodes,) and not md.particle_mask.flags.writeable
    assert md.Mc is None and md.lumped.shape == (md.nnodes,)
    assert md.zone_forces[0].proxies is None
    r = md.run(10 * dt, progress=False)
    assert set(vars(md)) == names
    assert md.zone_forces[0].proxies.shape == (md.tables[0].npoints // md.tables[0].nq,)
    assert md.stable_step.follower.dt_est == r.stable_dt[-1][2]
    assert md.state.t == md.t == r.time[-1] and md.state.steps == r.steps
    assert md.energy.internal == r.energy["internal"][-1]
    np.testing.assert_array_equal(md.to_vector(md.nodal(md.d)), r.u)


def test_the_per_zone_faces_are_read_only():
    """``tables``, ``params``, ``hist``, ``vm`` are tuples: assigning an item fails
    instead of being silently ignored (the arrays themselves are the zones')."""
    m = make_mesh("quad", 3)
    md = Model([skfem.Basis(m, vec("quad"), intorder=3)], material=LinearElastic(1.0, 0.3),
               density=1.0)
    for face in (md.tables, md.params, md.hist, md.vm):
        assert isinstance(face, tuple)
        with pytest.raises(TypeError):
            face[0] = None
    assert md.hist[0] is md.zone_forces[0].hist
