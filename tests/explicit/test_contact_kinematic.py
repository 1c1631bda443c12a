"""Kinematic contact, ``method="constraint"`` (explicit/contact/kinematic.py):
upsetting, stick and slip, an impacting block, the forging punch."""
import numpy as np
import pytest
import skfem

from skfem_meshfree.explicit import LinearElastic, Model, RigidCircle, RigidPlane

from ..helpers import load_example
from .contact_cases import Q1, check_frictionless_upsetting, dragged_block, upsetting


@pytest.mark.parametrize("model", ["fe", "mf"])
def test_frictionless_upsetting_platen_pressure(model):
    check_frictionless_upsetting(model, "constraint")


@pytest.mark.slow
def test_constrained_upsetting_with_friction_follows_the_slab_method():
    """The kinematic platen with friction: the same rise as the penalty
    springs' against the slab method, within 10%."""
    p0, _, _ = upsetting(0.0, nx=16, ny=8, method="constraint")
    p, slab, r = upsetting(0.2, nx=16, ny=8, method="constraint")
    assert abs(p / slab - 1) < 0.1
    assert p > p0 * (1 + 0.5 * (slab - 1))
    assert r.energy["balance"][5:].max() < 1e-3
    assert r.contact_penetration["platen"] < 1e-12


def test_stick_then_slip_with_the_kinematic_floor():
    """While the friction force is below mu N the nodes away from the block's
    edges do not move at all (exact stick; the edge nodes slip first, from
    the leading edge, as the shear concentrates there), then the block slips
    at mu times the normal force within 2%; no penetration."""
    r, ct, Ft, Fn, slide, stick, mu = dragged_block("constraint")
    assert np.abs(r.displacement["bot"][stick][:, 1:3]).max() < 1e-12  # x = 0.25, 0.5
    slip = (r.time > 25) & (r.time < 31)
    # without springs the dragged block chatters harder than on the penalty
    # floor (F_n from 0.09 to 1.9 N, against +-20%): a few samples stick for a
    # moment (measured: 58 of 63 slip at exactly mu |F_n|)
    ratio = np.abs(Ft[slip]) / (mu * np.abs(Fn[slip]))
    assert np.mean(np.abs(ratio - 1) < 1e-6) > 0.9
    assert abs(np.sum(np.abs(Ft[slip])) / np.sum(mu * np.abs(Fn[slip])) - 1) < 0.02
    assert slide[slip].max() > 1e-3  # it slides
    assert r.contact_penetration["floor"] < 1e-12


def test_kinematic_wall_stops_an_impacting_block():
    """An elastic block flying at v0 onto a kinematic wall: no penetration;
    the stable step is the block's own (no springs); the wall's work is the
    kinetic energy of the node row it stops at once (booked); the impulse of
    its force is the block's change of momentum, and the block bounces off.
    The energy balance error is the central difference's own at an elastic
    shock: it falls as dt^2 (measured 1.1e-2, 4.5e-4 at safety 0.9, 0.2)."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 2, 17))
    b = skfem.Basis(m, Q1, intorder=2)
    bot = np.nonzero(np.isclose(m.p[1], 0))[0]
    c = np.sqrt(100.0 * 0.7 / (1.3 * 0.4))  # P-wave speed
    T = 3 * 2.0 / c  # the wave runs to the top and back, and the block leaves
    bal = []
    for safety in (0.9, 0.2):
        md = Model([b], material=LinearElastic(E=100.0, nu=0.3), density=1.0)
        dt0 = md.stable_time_step()
        md.add_contact(RigidPlane([0, 0], [0, 1]), bot, method="constraint", name="wall")
        assert md.stable_time_step() == pytest.approx(dt0, rel=1e-9)
        v = np.zeros(md.N)
        v[b.nodal_dofs[1]] = -1.0
        md.set_initial_velocity(v)
        r = md.run(T, progress=False, record_every=1, safety=safety)
        assert r.contact_penetration["wall"] < 1e-12
        bal.append(r.energy["balance"][1:].max())
        row = 0.5 * md.lumped[bot].sum()  # the kinetic energy of the bottom row
        assert r.energy["contact"][1] == pytest.approx(-row, rel=1e-12)
        # the impulse of the wall's force on the block (the negative of the
        # force on the tool, sampled every step) is the change of momentum
        F = -r.contact_force["wall"][:, 1]
        impulse = np.sum(0.5 * (F[1:] + F[:-1]) * np.diff(r.time))
        mass = md.lumped.sum()
        p_end = np.sum(md.lumped * r.v[b.nodal_dofs[1]])
        assert abs((p_end + mass) - impulse) < 1e-8 * mass
        assert p_end / mass > 0.5  # it bounced off
    assert bal[1] < 1e-3
    assert bal[0] / bal[1] > 0.5 * (0.9 / 0.2) ** 2


def test_kinematic_contact_needs_the_lumped_mass():
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 1, 3))
    md = Model([skfem.Basis(m, Q1)], material=LinearElastic(1.0, 0.3), density=1.0,
               mass="consistent")
    with pytest.raises(ValueError, match="needs the lumped mass"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), [0, 1], method="constraint")


def test_correct_puts_a_node_on_the_tool():
    """One correction: a node that would end the step 0.01 inside a floor
    gets the force that puts it on the floor, in f and in a (a = f / m)."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 1, 3))
    md = Model([skfem.Basis(m, Q1)], material=LinearElastic(1.0, 0.3), density=1.0)
    bot = np.nonzero(np.isclose(m.p[1], 0))[0]
    ct = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, method="constraint", name="w")
    assert ct.kinematic and ct.method == "constraint" and not ct.needs_reestimate()
    nn = md.nnodes
    d, f, a = np.zeros((nn, 2)), np.zeros((nn, 2)), np.zeros((nn, 2))
    ct.force(d, 0.0, 1.0, f)
    assert np.all(f == 0.0) and np.all(ct.force_on_tool == 0.0)
    v = np.zeros((nn, 2))
    v[:, 1] = -0.01
    inv_mass = np.full((nn, 2), 2.0)
    ct.correct(d, 0.0, v, a, 1.0, 1.0, f, inv_mass)
    assert np.allclose(f[bot, 1], 0.01 / 2.0) and np.allclose(a[bot, 1], 0.01)
    assert ct.touching == len(bot)
    assert ct.force_on_tool[1] == pytest.approx(-len(bot) * 0.005)
    assert np.all(ct.stiffness_times(d, v) == 0.0)


@pytest.mark.slow
def test_kinematic_circle_punch_matches_the_penalty_one():
    """The forging set-up (examples/forging.py) on a 20 x 15 mesh, coupled,
    punch to 0.2 in: the kinematic punch gives the penalty punch's force
    within 1% (measured 0.2%) with no penetration (a circle: the node moved
    along the normal at its predicted point lands on it), and an energy
    balance below 1e-3 (measured 1.8e-4; penalty 2.1e-5)."""
    fg = load_example("forging")
    forces = {}
    for method in ("penalty", "constraint"):
        m, bases, model, top = fg.build(20, True)
        velocity, time_at = fg.punch_motion(40.0)
        punch = RigidCircle([0.0, fg.H + fg.R], fg.R, velocity=velocity)
        kw = {} if method == "penalty" else {"method": "constraint"}
        model.add_contact(punch, top, friction=fg.FRICTION, name="punch", **kw)
        r = model.run(time_at(0.2), progress=False, record_every=20)
        s = fg.H + fg.R - r.tool_position["punch"][:, 1]
        F = 2 * np.abs(r.contact_force["punch"][:, 1])
        forces[method] = np.interp([0.1, 0.15, 0.2], s, F)
        assert r.energy["balance"][5:].max() < 1e-3
    assert r.contact_penetration["punch"] < 1e-12
    assert np.abs(forces["constraint"] / forces["penalty"] - 1).max() < 0.01
