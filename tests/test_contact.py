"""Rigid tools and frictional penalty contact (issue 11): upsetting, stick and
slip, friction against the slab method, Hertz, bad input."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    J2Plasticity,
    LinearElastic,
    Model,
    NeoHookean,
    RigidCircle,
    RigidCylinder,
    RigidPlane,
    RigidPolyline,
    RigidSphere,
    smooth_ramp,
)

from .helpers import load_example

Q1 = skfem.ElementVector(skfem.ElementQuad1())
K2 = 2 / np.sqrt(3)  # plane-strain flow stress 2k over sigma_y


def pressed_down(stroke, T):
    """Velocity of a platen moving down by ``stroke`` over T, smoothly."""
    def v(t):
        return np.array([0.0, -stroke / T * (1 - np.cos(2 * np.pi * min(t, T) / T))])
    return v


def upsetting(mu, model="fe", nx=8, ny=4, W=2.0, H=1.0, strain=0.05, T=20.0,
              method="penalty"):
    """Quarter of a W x H plane-strain block between rigid platens (symmetry
    at x = 0 and y = 0), platen friction mu; returns the mean platen pressure
    over 2k, the slab-method value and the result."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, W / 2, nx + 1), np.linspace(0, H / 2, ny + 1))
    b = (skfem.Basis(m, Q1, intorder=3) if model == "fe"
         else MeshfreeBasis(m, Q1, support=2.0))
    md = Model([b], material=J2Plasticity(E=1e3, nu=0.3, yield_stress=1.0), density=1.0)
    md.fix(b.get_dofs(lambda x: x[0] == 0.0).nodal["u^1"], displacement=0.0)
    md.fix(b.get_dofs(lambda x: x[1] == 0.0).nodal["u^2"], displacement=0.0)
    top = np.nonzero(np.isclose(m.p[1], H / 2))[0]
    stroke = strain * H / 2
    platen = RigidPlane([0.0, H / 2], [0.0, -1.0], velocity=pressed_down(stroke, T))
    # penalty 0.2: E / sigma_y = 1000 here (metals: 1e4) would let 0.1 penetrate ~1% h
    if method == "penalty":
        md.add_contact(platen, top, friction=mu, penalty=0.2, name="platen")
    else:
        md.add_contact(platen, top, friction=mu, method=method, name="platen")
    r = md.run(T, progress=False, record_every=20)
    force = abs(r.contact_force["platen"][-1][1])
    corner = np.nonzero(np.isclose(m.p[1], H / 2) & np.isclose(m.p[0], W / 2))[0][0]
    a = W / 2 + r.u[b.nodal_dofs[0, corner]]  # current contact half-width
    h = H - 2 * stroke
    slab = h / (2 * mu * a) * (np.exp(2 * mu * a / h) - 1) if mu > 0 else 1.0
    return force / a / K2, slab, r


@pytest.mark.parametrize("model, method", [("fe", "penalty"), ("mf", "penalty"),
                                           ("fe", "constraint"), ("mf", "constraint")])
def test_frictionless_upsetting_platen_pressure(model, method):
    """Frictionless plane-strain upsetting: platen pressure 2k = 1.1547 sigma_y
    within 1% (measured 1.0004-1.0006), penetration below 1% of h (the
    kinematic platen: none), quasi-static.  The per-sample records: all 9
    top nodes touch the platen at the end (the penalty platen: none at the
    start; the kinematic one holds them from the first step, as it starts on
    the face and moves down); the penalty platen's sampled penetration at the
    end is more than half the run's largest (it is pressed in), the kinematic
    one's is round-off."""
    p, _, r = upsetting(0.0, model, method=method)
    assert abs(p - 1) < 0.01
    assert r.contact_penetration["platen"] < (0.01 if method == "penalty" else 1e-12)
    nodes, pen = r.contact_nodes["platen"], r.contact_penetration_history["platen"]
    assert nodes.shape == pen.shape == r.time.shape
    assert nodes[0] == (0 if method == "penalty" else 9) and nodes[-1] == nodes.max() == 9
    assert pen[0] == 0.0
    if method == "penalty":  # the platen pressed in: about as deep as ever at the end
        assert 0.5 * r.contact_penetration["platen"] < pen[-1] <= r.contact_penetration["platen"]
    else:
        assert pen.max() < 1e-12
    assert r.energy["kinetic"][-1] < 1e-3 * r.energy["internal"][-1]
    assert r.energy["balance"][5:].max() < 1e-3


def test_upsetting_with_friction_follows_the_slab_method():
    """With friction the upsetting force rises like the slab method's
    p/2k = h/(2 mu a) (exp(2 mu a / h) - 1), within 10%.  Measured (16 x 8
    quarter, 5% height strain): mu = 0.1: 1.113 against 1.119; mu = 0.2: 1.217
    against 1.257 (the FE block sticks near the axis, so it rises a little less)."""
    p0, _, _ = upsetting(0.0, nx=16, ny=8)
    for mu in (0.1, 0.2):
        p, slab, r = upsetting(mu, nx=16, ny=8)
        assert abs(p / slab - 1) < 0.1
        assert p > p0 * (1 + 0.5 * (slab - 1))  # a real rise, at least half the slab's
        assert r.energy["balance"][5:].max() < 1e-3


def dragged_block(method="penalty"):
    """A 1 x 0.5 block pressed on a floor (load N = 0.01, ramped over t = 10)
    and dragged at its top by 0.05 from t = 20 to 60, friction mu = 0.3.
    Asserts it is pressed with N and sticks for a while; returns the result,
    the contact, the tangential and normal force on the floor, the mean slide
    of the bottom nodes, the stick samples and mu."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 0.5, 3))
    b = skfem.Basis(m, Q1, intorder=3)
    md = Model([b], material=NeoHookean(E=100.0, nu=0.3), density=1.0)
    bot = np.nonzero(np.isclose(m.p[1], 0))[0]
    top = np.nonzero(np.isclose(m.p[1], 0.5))[0]
    mu, N = 0.3, 0.01
    ct = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, friction=mu, name="floor",
                        method=method)
    f = np.zeros(md.N)
    w = np.full(len(top), 1.0 / (len(top) - 1))
    w[[0, -1]] *= 0.5
    f[b.nodal_dofs[1, top]] = -N * w
    md.add_force(f, amplitude=smooth_ramp(10.0))
    T1, T2 = 20.0, 60.0
    md.fix(b.nodal_dofs[0, top], displacement=lambda t: 0.05 * smooth_ramp(T2 - T1)(t - T1))
    r = md.run(T2, progress=False, record_every=5, record={"bot": b.nodal_dofs[0, bot]})
    Ft, Fn = r.contact_force["floor"][:, 0], r.contact_force["floor"][:, 1]
    slide = r.displacement["bot"].mean(axis=1)
    loaded = (r.time > 15) & (r.time < 20)
    assert np.abs(Fn[loaded] / N + 1).max() < 0.02  # pressed with N
    first_slip = r.time[(r.time > T1) & (np.abs(Ft) >= 0.98 * mu * np.abs(Fn))][0]
    stick = ((r.time > T1) & (r.time < first_slip) & (np.abs(Ft) > 1e-3 * mu * N)
             & (np.abs(Ft) < 0.9 * mu * np.abs(Fn)))
    assert stick.sum() >= 2
    return r, ct, Ft, Fn, slide, stick, mu


def test_stick_then_slip_at_mu_n():
    """A block pressed on a plane (load N) and dragged at its top: while the
    friction force is below mu N the bottom nodes stick (they move only by the
    tangential penalty spring); then they slip, and the friction force is mu
    times the normal force within 2% (measured: to 1e-4)."""
    r, ct, Ft, Fn, slide, stick, mu = dragged_block()
    spring = np.abs(Ft[stick]) / ct.k.sum()  # the stretch of the tangential springs
    assert np.all(np.abs(slide[stick]) < 1.5 * spring)
    slip = (r.time > 25) & (r.time < 31)
    assert np.all(np.abs(np.abs(Ft[slip]) / (mu * np.abs(Fn[slip])) - 1) < 0.02)
    assert slide[slip].max() > 10 * spring.max()  # it slides
    assert r.contact_penetration["floor"] < 0.01


def test_constrained_upsetting_with_friction_follows_the_slab_method():
    """The kinematic platen (method="constraint") with friction: the same
    rise as the penalty springs' against the slab method, within 10%."""
    p0, _, _ = upsetting(0.0, nx=16, ny=8, method="constraint")
    p, slab, r = upsetting(0.2, nx=16, ny=8, method="constraint")
    assert abs(p / slab - 1) < 0.1
    assert p > p0 * (1 + 0.5 * (slab - 1))
    assert r.energy["balance"][5:].max() < 1e-3
    assert r.contact_penetration["platen"] < 1e-12


def test_stick_then_slip_with_the_kinematic_floor():
    """method="constraint": while the friction force is below mu N the nodes
    away from the block's edges do not move at all (exact stick; the edge
    nodes slip first, from the leading edge, as the shear concentrates
    there), then the block slips at mu times the normal force within 2%; no
    penetration."""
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
    """An elastic block flying at v0 onto a kinematic wall (method="constraint"):
    no penetration; the stable step is the block's own (no springs); the
    wall's work is the kinetic energy of the node row it stops at once
    (booked); the impulse of its force is the block's change of momentum, and
    the block bounces off.  The energy balance error is the central
    difference's own at an elastic shock: it falls as dt^2 (measured 1.1e-2,
    4.5e-4 at safety 0.9, 0.2)."""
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


@pytest.mark.slow
def test_hertz_cylinder_on_half_plane():
    """A rigid cylinder (R = 1) pressed into an elastic half-plane (plane
    strain, a 12 x 6 block graded to 0.01 at the contact, penalty 8): contact
    half-width b = sqrt(4 P R / (pi E*)) against the measured force P within
    5% at small load (E* = E / (1 - nu^2); b / R = 0.037)."""
    E, nu, R = 1.0, 0.3, 1.0
    gx = np.concatenate([np.linspace(0, 0.3, 31), 0.3 + np.geomspace(0.012, 11.7, 25)])
    gy = np.concatenate([5.7 - np.geomspace(5.7, 0.012, 25), np.linspace(5.7, 6.0, 31)])
    gy = np.unique(np.concatenate([[0.0], gy]))
    m = skfem.MeshQuad.init_tensor(gx, gy)
    b = skfem.Basis(m, Q1, intorder=3)
    md = Model([b], material=LinearElastic(E=E, nu=nu), density=1.0)
    md.fix(b.get_dofs(lambda x: x[0] == 0.0).nodal["u^1"], displacement=0.0)
    md.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
    top = np.nonzero(np.isclose(m.p[1], 6.0) & (m.p[0] < 0.6))[0]
    depth, T = 0.004, 60.0
    tool = RigidCircle([0.0, 6.0 + R], R, velocity=pressed_down(depth, T))
    # an elastic indentation needs a stiffer penalty than forming: with the
    # default 0.1 the springs take 19% of the depth and flatten the pressure
    ct = md.add_contact(tool, top, penalty=8.0, name="cyl")
    r = md.run(T, progress=False, record_every=50)
    P = 2 * abs(r.contact_force["cyl"][-1][1])  # the full cylinder
    b_hertz = np.sqrt(4 * P * R / (np.pi * E / (1 - nu ** 2)))
    # the half-width from the pressure's second moment: for Hertz's
    # p ~ sqrt(b^2 - x^2), int x^2 p / int p = b^2 / 4
    x = m.p[:, top].T + r.u[b.nodal_dofs[:, top].T]
    g, _ = tool.gap(x)
    f = ct.k * np.maximum(-g, 0.0)
    b_meas = 2 * np.sqrt((x[:, 0] ** 2 * f).sum() / f.sum())
    assert abs(b_meas / b_hertz - 1) < 0.05
    assert abs(f.sum() * 2 / P - 1) < 0.01  # the nodal forces are the tool's force
    assert r.energy["kinetic"][-1] < 0.01 * r.energy["internal"][-1]


def test_contact_on_particles_is_refused():
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 7), np.linspace(0, 1, 7))
    mf = MeshfreeBasis(m, Q1, support=2.0)
    md = Model([mf], material=LinearElastic(1.0, 0.3), density=1.0)
    with pytest.raises(ValueError, match="particle of a meshfree zone"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), mf.particles[:3])
    fe = skfem.Basis(m, Q1)
    md_fe = Model([fe], material=LinearElastic(1.0, 0.3), density=1.0)
    inner = np.setdiff1d(np.arange(m.nvertices), m.boundary_nodes())[:1]
    with pytest.raises(ValueError, match="not on the boundary"):
        md_fe.add_contact(RigidPlane([0, 0], [0, 1]), inner)
    md.add_contact(RigidPlane([0, 0], [0, 1]), mf.fe_nodes)  # boundary nodes: FE-type
    with pytest.raises(ValueError, match="exists already"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), mf.fe_nodes)


@pytest.mark.parametrize("bad, match", [
    (dict(friction=-0.1), "friction"), (dict(penalty=0.0), "penalty"),
    (dict(method="lagrange"), "method='lagrange'; use 'penalty'"),
    (dict(method="constraint", penalty=1.0), "has no penalty"),
])
def test_contact_bad_parameters(bad, match):
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 1, 3))
    md = Model([skfem.Basis(m, Q1)], material=LinearElastic(1.0, 0.3), density=1.0)
    with pytest.raises(ValueError, match=match):
        md.add_contact(RigidPlane([0, 0], [0, 1]), [0, 1], **bad)


def test_kinematic_contact_needs_the_lumped_mass():
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 1, 3))
    md = Model([skfem.Basis(m, Q1)], material=LinearElastic(1.0, 0.3), density=1.0,
               mass="consistent")
    with pytest.raises(ValueError, match="needs the lumped mass"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), [0, 1], method="constraint")


def test_tools_gap_and_motion():
    """Signed distances and normals of every tool, and their motion."""
    x = np.array([[0.0, 2.0], [3.0, 0.5]])
    g, n = RigidPlane([0, 1], [0, 1]).gap(x)
    assert np.allclose(g, [1.0, -0.5]) and np.allclose(n, [[0, 1], [0, 1]])
    c = RigidCircle([0, 0], 1.0, velocity=[1.0, 0.0])
    g, n = c.gap(np.array([[2.0, 0.0]]))
    assert np.isclose(g[0], 1.0) and np.allclose(n, [[1, 0]])
    c.advance(0.5)
    assert np.allclose(c.position(), [0.5, 0.0])
    g, _ = RigidSphere([0, 0, 0], 1.0).gap(np.array([[0.0, 0.0, 0.5]]))
    assert np.isclose(g[0], -0.5)
    g, n = RigidCylinder([0, 0, 0], [0, 0, 1], 1.0).gap(np.array([[0.0, 3.0, 7.0]]))
    assert np.isclose(g[0], 2.0) and np.allclose(n, [[0, 1, 0]])
    # a flat punch with rounded corners, the tool above the line
    p = RigidPolyline([[-1.0, 1.0], [-1.0, 0.0], [1.0, 0.0], [1.0, 1.0]], fillet=0.2)
    g, n = p.gap(np.array([[0.0, -0.1], [-1.0 - 0.1 / np.sqrt(2), -0.1 / np.sqrt(2)]]))
    assert np.isclose(g[0], 0.1) and np.allclose(n[0], [0, -1])
    # next to the corner the distance is to the fillet arc of radius 0.2 about (-0.8, 0.2)
    d = np.hypot(-1.0 - 0.1 / np.sqrt(2) + 0.8, -0.1 / np.sqrt(2) - 0.2) - 0.2
    assert np.isclose(g[1], d)
    with pytest.raises(ValueError):
        RigidCircle([0, 0, 0], 1.0)
    with pytest.raises(ValueError):
        RigidPlane([0, 0], [0, 0])


def test_kinematic_circle_punch_matches_the_penalty_one():
    """The forging set-up (examples/forging.py) on a 20 x 15 mesh, coupled,
    punch to 0.2 in: the kinematic punch (method="constraint") gives the
    penalty punch's force within 1% (measured 0.2%) with no penetration (a
    circle: the node moved along the normal at its predicted point lands on
    it), and an energy balance below 1e-3 (measured 1.8e-4; penalty 2.1e-5)."""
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
