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
    if method in ("penalty", "segment"):
        md.add_contact(platen, top, friction=mu, penalty=0.2, name="platen", method=method)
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
                                           ("fe", "segment"), ("mf", "segment"),
                                           ("fe", "constraint"), ("mf", "constraint")])
def test_frictionless_upsetting_platen_pressure(model, method):
    """Frictionless plane-strain upsetting: platen pressure 2k = 1.1547 sigma_y
    within 1% (measured 1.0004-1.0006), penetration below 1% of h (the
    kinematic platen: none), quasi-static, for nodal springs, the
    facet-integrated pressure (``"segment"``: measured 1.0006 too) and the
    kinematic platen.  The per-sample records: all 9
    top nodes touch the platen at the end (the penalty platen: none at the
    start; the kinematic one holds them from the first step, as it starts on
    the face and moves down); the penalty platen's sampled penetration at the
    end is more than half the run's largest (it is pressed in), the kinematic
    one's is round-off."""
    p, _, r = upsetting(0.0, model, method=method)
    assert abs(p - 1) < 0.01
    assert r.contact_penetration["platen"] < (1e-12 if method == "constraint" else 0.01)
    nodes, pen = r.contact_nodes["platen"], r.contact_penetration_history["platen"]
    assert nodes.shape == pen.shape == r.time.shape
    assert nodes[0] == (9 if method == "constraint" else 0) and nodes[-1] == nodes.max() == 9
    assert pen[0] == 0.0
    if method != "constraint":  # the platen pressed in: about as deep as ever at the end
        assert 0.5 * r.contact_penetration["platen"] < pen[-1] <= r.contact_penetration["platen"]
    else:
        assert pen.max() < 1e-12
    assert r.energy["kinetic"][-1] < 1e-3 * r.energy["internal"][-1]
    assert r.energy["balance"][5:].max() < 1e-3


@pytest.mark.parametrize("method", ["penalty", "segment"])
def test_upsetting_with_friction_follows_the_slab_method(method):
    """With friction the upsetting force rises like the slab method's
    p/2k = h/(2 mu a) (exp(2 mu a / h) - 1), within 10%.  Measured (16 x 8
    quarter, 5% height strain): mu = 0.1: 1.113 against 1.119; mu = 0.2: 1.217
    against 1.257 (the FE block sticks near the axis, so it rises a little
    less); the same to 1e-3 with the facet-integrated tractions ("segment")."""
    p0, _, _ = upsetting(0.0, nx=16, ny=8, method=method)
    for mu in (0.1, 0.2):
        p, slab, r = upsetting(mu, nx=16, ny=8, method=method)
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


@pytest.mark.parametrize("method", ["penalty", "segment"])
def test_stick_then_slip_at_mu_n(method):
    """A block pressed on a plane (load N) and dragged at its top: while the
    friction force is below mu N the bottom nodes stick (they move only by the
    tangential penalty spring); then they slip, and the friction force is mu
    times the normal force within 2% (measured: to 1e-4), with nodal springs
    and with the tractions integrated over the facets ("segment")."""
    r, ct, Ft, Fn, slide, stick, mu = dragged_block(method)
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
@pytest.mark.parametrize("method", ["penalty", "segment"])
def test_hertz_cylinder_on_half_plane(method):
    """A rigid cylinder (R = 1) pressed into an elastic half-plane (plane
    strain, a 12 x 6 block graded to 0.01 at the contact, penalty 8): contact
    half-width b = sqrt(4 P R / (pi E*)) against the measured force P within
    5% at small load (E* = E / (1 - nu^2); b / R = 0.037), with nodal springs
    and with the pressure integrated over the facets ("segment")."""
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
    ct = md.add_contact(tool, top, penalty=8.0, name="cyl", method=method)
    r = md.run(T, progress=False, record_every=50)
    P = 2 * abs(r.contact_force["cyl"][-1][1])  # the full cylinder
    b_hertz = np.sqrt(4 * P * R / (np.pi * E / (1 - nu ** 2)))
    # the half-width from the pressure's second moment: for Hertz's
    # p ~ sqrt(b^2 - x^2), int x^2 p / int p = b^2 / 4
    x = m.p[:, top].T + r.u[b.nodal_dofs[:, top].T]
    if method == "penalty":
        g, _ = tool.gap(x)
        f = ct.k * np.maximum(-g, 0.0)
    else:  # the consistent nodal forces of the facets' pressure, at the end
        fc = np.zeros((md.nnodes, 2))
        ct.add_force(md, md.t, 0.0, fc)
        f = np.linalg.norm(fc[top], axis=1)
    b_meas = 2 * np.sqrt((x[:, 0] ** 2 * f).sum() / f.sum())
    assert abs(b_meas / b_hertz - 1) < 0.05
    if method == "penalty":  # the nodal springs' forces are the tool's force
        assert abs(f.sum() * 2 / P - 1) < 0.01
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
    (dict(facet_points=3), "facet_points is for method='segment'"),
    (dict(method="segment", facet_points=0), "facet_points=0 must be an integer"),
    (dict(method="segment", facet_points=2.5), "facet_points=2.5 must be an integer"),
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


def _bottom_face_model(gx):
    m = skfem.MeshQuad.init_tensor(np.asarray(gx, dtype=float), np.linspace(0, 0.5, 3))
    md = Model([skfem.Basis(m, Q1)], material=LinearElastic(100.0, 0.3), density=1.0)
    bot = np.nonzero(np.isclose(m.p[1], 0.0))[0]
    return m, md, bot[np.argsort(m.p[0, bot])]


@pytest.mark.parametrize("npts", [2, 4, 7])
def test_segment_forces_are_the_consistent_integral_of_the_pressure(npts):
    """method="segment" on a graded bottom face: for a tool that every Gauss
    point penetrates, each node's force is the exact integral of the penalty
    pressure p = k_p (-g) times its linear function over its facets
    (L (2 g_0 + g_1) / 6 per facet end; exact for a linear gap from two
    points on); a uniform penetration gives each node its row-sum stiffness
    ``ct.k`` (what the stable step counts) times the depth."""
    gx = [0.0, 0.1, 0.35, 0.45, 1.0]
    m, md, bot = _bottom_face_model(gx)
    mod = md.materials[0].lam + 2 * md.materials[0].mu
    for slope in (0.0, 0.02):  # a level plane 0.01 above the face, and a tilted one
        n = np.array([-slope, 1.0]) / np.hypot(slope, 1.0)
        tool = RigidPlane([0.0, 0.01], n)
        ct = md.add_contact(tool, bot, penalty=0.3, name=f"s{slope}", method="segment",
                            facet_points=npts)
        f = np.zeros((md.nnodes, 2))
        ct.add_force(md, 0.0, 0.0, f)
        g, _ = tool.gap(m.p[:, bot].T)
        h = ct.h[np.searchsorted(ct.nodes, bot)]  # along the face, like bot
        expect = np.zeros(len(bot))
        for k in range(len(bot) - 1):
            L = gx[k + 1] - gx[k]
            hf = 0.5 * (h[k] + h[k + 1])
            kp = 0.3 * mod / hf
            expect[k] += kp * L * (2 * -g[k] + -g[k + 1]) / 6
            expect[k + 1] += kp * L * (-g[k] + 2 * -g[k + 1]) / 6
        assert np.allclose(f[bot], expect[:, None] * n, rtol=1e-13, atol=0)
        if slope == 0.0:
            assert np.allclose(f[bot, 1], ct.k[np.searchsorted(ct.nodes, bot)] * 0.01,
                               rtol=1e-13)
        assert ct.touching == len(bot)
        # the gauge: the largest penetration over h, of the nodes (over their
        # h) and of the Gauss points (over their facet's mean h)
        xi = 0.5 * (np.polynomial.legendre.leggauss(npts)[0] + 1)
        gq = [((1 - xi) * g[k] + xi * g[k + 1]) / (0.5 * (h[k] + h[k + 1]))
              for k in range(len(bot) - 1)]
        assert ct.penetration == pytest.approx(max(np.max(-g / h), -np.min(gq)),
                                               rel=1e-12)


def test_segment_contact_edge_moves_through_a_facet():
    """A tool that rises into a facet between its nodes: the facet-integrated
    pressure ("segment") pushes the facet's two nodes, while nodal springs
    feel nothing until the tool reaches a node (the jump a coarse mesh's
    force makes each time a node comes into or out of contact)."""
    m, md, bot = _bottom_face_model([0.0, 0.1, 0.35, 0.45, 1.0])
    # a floor with a bump of radius 1 that rises 1e-3 into the face between
    # the two nodes (at x = 0.35 and 0.45 its gap is +2.5e-4)
    tool = RigidCircle([0.4, -1.0 + 1e-3], 1.0)
    g, _ = tool.gap(m.p[:, bot].T)
    assert np.all(g > 0)
    seg = md.add_contact(tool, bot, name="seg", method="segment")
    nod = md.add_contact(tool, bot, name="nodal")
    f_seg, f_nod = np.zeros((md.nnodes, 2)), np.zeros((md.nnodes, 2))
    seg.add_force(md, 0.0, 0.0, f_seg)
    nod.add_force(md, 0.0, 0.0, f_nod)
    assert np.all(f_nod == 0.0)
    assert f_seg[bot[2], 1] > 0 and f_seg[bot[3], 1] > 0
    assert np.all(f_seg[bot[[0, 1, 4]]] == 0.0)
    assert seg.touching == 2 and nod.touching == 0


def test_segment_contact_bad_input():
    """A node on no facet of the contact set, and a 3D mesh, are refused."""
    m, md, bot = _bottom_face_model([0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match=f"node {min(bot[0], bot[2])} is on no boundary facet"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), bot[[0, 2]], method="segment")
    m3 = skfem.MeshHex.init_tensor(*(np.linspace(0, 1, 2),) * 3)
    md3 = Model([skfem.Basis(m3, skfem.ElementVector(skfem.ElementHex1()))],
                material=LinearElastic(1.0, 0.3), density=1.0)
    with pytest.raises(ValueError, match="method='segment' is built for 2D"):
        md3.add_contact(RigidPlane([0, 0, 0], [0, 0, 1]), [0, 1, 2, 3], method="segment")


def test_segment_force_steps_less_as_a_punch_edge_slides_across_the_face():
    """The claim of method="segment": a flat punch pressed 0.01 into a face and
    slid so that its edge crosses the face's nodes.  With nodal springs the
    force jumps by a whole node's stiffness times the depth each time the edge
    passes a node; with the facet-integrated pressure it steps once per Gauss
    point, by that point's weight: the largest step is the largest
    Gauss-Legendre weight on [0, 1] times the nodal one (4 points: 0.326;
    7 points: 0.209).  Fully covered, both give the same force (the row
    sums)."""
    m, md, top = _bottom_face_model(np.linspace(0.0, 1.0, 5))
    depth = 0.01

    # the face's points see the punch's flat face (normal along y) once they
    # are inside it: the jump in y is the whole step of a point or a node
    def punch(edge):  # the punch covers x > edge, its face 0.01 below y = 0
        return RigidPolyline([[edge, -1.0], [edge, depth], [5.0, depth], [5.0, -1.0]][::-1])

    edges = np.linspace(1.02, -0.02, 521)
    jumps, full = {}, {}
    for method, npts in (("penalty", None), ("segment", 4), ("segment", 7)):
        F = []
        for k, e in enumerate(edges):
            ct = md.add_contact(punch(e), top, name=f"{method}{npts}{k}", method=method,
                                facet_points=npts)
            f = np.zeros((md.nnodes, 2))
            ct.add_force(md, 0.0, 0.0, f)
            F.append(-f[:, 1].sum())
            md.contacts.pop()
        F = np.array(F)
        jumps[method, npts], full[method, npts] = np.abs(np.diff(F)).max(), F[-1]
    nodal = jumps["penalty", None]
    assert nodal > 0
    for npts in (4, 7):
        w = 0.5 * np.polynomial.legendre.leggauss(npts)[1].max()
        assert jumps["segment", npts] == pytest.approx(w * nodal, rel=1e-9)
    assert full["segment", 4] == pytest.approx(full["penalty", None], rel=1e-12)


def test_segment_friction_follows_a_moving_tool():
    """The friction traction of method="segment" per Gauss point: a floor
    pressed 0.01 into the face that moves along it drags the face with
    k_p times its motion (stick) until the traction reaches mu p, then
    slips at mu p; a point that leaves contact forgets its traction, so
    on re-entry the drag starts from zero."""
    m, md, bot = _bottom_face_model(np.linspace(0.0, 1.0, 5))
    speed, mu = 6e-4, 0.2  # slips in the fourth step: mu p / (k_p speed) = 3.3
    floor = RigidPlane([0.0, 0.01], [0.0, 1.0], velocity=[speed, 0.0])
    ct = md.add_contact(floor, bot, friction=mu, name="floor", method="segment")
    kL = ct.k.sum()  # the row sums: k_p L over the face, a uniform face
    fx = []
    for k in range(6):
        f = np.zeros((md.nnodes, 2))
        ct.add_force(md, k * 1.0, 1.0, f)
        fx.append(f[:, 0].sum())
    fn = f[:, 1].sum()
    assert fn == pytest.approx(kL * 0.01, rel=1e-12)
    # stick: the drag grows by k_p L times the motion each step, along the floor
    assert fx[0] == 0.0
    assert fx[1] == pytest.approx(kL * speed, rel=1e-9)
    assert fx[2] == pytest.approx(2 * kL * speed, rel=1e-9)
    # then it slips: capped at mu times the normal force (mu p per point)
    assert 2 * kL * speed < mu * fn < 6 * kL * speed
    assert fx[-1] == pytest.approx(mu * fn, rel=1e-12)
    # lifted off, then pressed again where it is: no memory of the old drag
    floor.offset[1] -= 0.02
    ct.add_force(md, 6.0, 1.0, np.zeros((md.nnodes, 2)))
    assert ct.touching == 0
    floor.offset[1] += 0.02
    floor.velocity = None
    f = np.zeros((md.nnodes, 2))
    ct.add_force(md, 7.0, 1.0, f)
    assert f[:, 0].sum() == 0.0 and f[:, 1].sum() == pytest.approx(fn, rel=1e-12)


def test_segment_row_sums_bound_the_contact_stiffness():
    """The stable step counts ``ct.k``, each node's row sum of the facet
    contact stiffness: on a graded face against a circle it bounds the
    finite-difference stiffness -df/dd (largest eigenvalue of
    D^-1/2 K D^-1/2 at most 1, up to the term of the facets' current lengths,
    of relative size penetration / L: 2e-4 / 0.1 here), and on a uniform face
    the stable step equals the nodal springs' one."""
    m, md, bot = _bottom_face_model([0.0, 0.1, 0.35, 0.45, 1.0])
    tool = RigidCircle([0.4, -2.0 + 2e-4], 2.0)
    ct = md.add_contact(tool, bot, name="seg", method="segment")
    dofs = np.c_[ct.nodes, ct.nodes].ravel() * 2 + np.tile([0, 1], len(ct.nodes))

    def scaled_stiffness(ct, eps=1e-9):
        """-df/dd by forward differences, and the row sums D it is scaled by."""
        def forces():
            f = np.zeros((md.nnodes, 2))
            ct.add_force(md, 0.0, 0.0, f)
            return f.ravel()[dofs]
        f0 = forces()
        K = np.zeros((len(dofs), len(dofs)))
        for j, dof in enumerate(dofs):
            md.d.ravel()[dof] += eps
            K[:, j] = -(forces() - f0) / eps
            md.d.ravel()[dof] -= eps
        D = np.repeat(ct.k, 2)
        return K, D, np.linalg.eigvalsh(0.5 * (K + K.T) / np.sqrt(np.outer(D, D))).max()

    K, D, lam = scaled_stiffness(ct)
    assert 0.1 < lam <= 1.0 + 2e-3
    # every Gauss point in contact (a level floor 0.01 into the face, pen / L
    # up to 0.1): the bound is reached, up to the current-length terms, and
    # the eigenvalues of D^-1 K itself stay within it
    ct = md.add_contact(RigidPlane([0.0, 0.01], [0.0, 1.0]), bot, name="full",
                        method="segment")
    K, D, lam = scaled_stiffness(ct)
    assert 1.0 - 1e-6 <= lam <= 1.0 + 2e-3
    assert np.abs(np.linalg.eigvals(K / D[:, None])).max() <= 1.0 + 1e-6
    dts = []
    for method in ("penalty", "segment"):
        m, md, bot = _bottom_face_model(np.linspace(0.0, 1.0, 5))
        md.add_contact(RigidPlane([0, 0], [0, 1]), bot, penalty=50.0, method=method)
        dts.append(md.stable_time_step())
    assert dts[1] == pytest.approx(dts[0], rel=1e-9)


def test_contact_points_are_the_nodes_or_the_facets_gauss_points():
    m, md, bot = _bottom_face_model([0.0, 0.5, 1.0])
    nod = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, name="nodal")
    seg = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, name="seg", method="segment",
                         facet_points=2)
    d = np.zeros((md.nnodes, 2))
    d[:, 1] = 0.1
    assert np.allclose(nod.contact_points(d), m.p[:, nod.nodes].T + [0, 0.1])
    xs = seg.contact_points(d)
    xi = (1 - 1 / np.sqrt(3)) / 2
    assert np.allclose(np.sort(xs[:, 0]), [0.5 * xi, 0.5 - 0.5 * xi, 0.5 + 0.5 * xi,
                                           1 - 0.5 * xi])
    assert np.allclose(xs[:, 1], 0.1)
    assert seg.contact_points().shape == (4, 2)  # the model's displacements


def test_segment_contact_misses_a_corner_node_on_a_tilted_wall():
    """A known limit, asserted so a change is seen: Gauss points never sit at
    a facet's ends, so the end node of a contact set pressed into a tilted
    wall (only it penetrating) is held more weakly than by a nodal spring
    (4 points), and not at all by a single midpoint."""
    m, md, bot = _bottom_face_model(np.linspace(0.0, 1.0, 5))
    wall = RigidPlane([1.0, 0.02 * 0.25], [-np.sin(0.2), np.cos(0.2)])  # only x = 1 inside
    g, _ = wall.gap(m.p[:, bot].T)
    assert (g < 0).sum() == 1
    forces = {}
    for method, npts in (("penalty", None), ("segment", 4), ("segment", 1)):
        ct = md.add_contact(wall, bot, name=f"{method}{npts}", method=method,
                            facet_points=npts)
        f = np.zeros((md.nnodes, 2))
        ct.add_force(md, 0.0, 0.0, f)
        forces[npts] = np.linalg.norm(f.sum(axis=0))
    assert forces[None] > 0 and forces[4] < 0.5 * forces[None] and forces[1] == 0.0


def test_segment_springs_follow_the_stretched_facets():
    """method="segment" weights each facet by its current length, so its
    springs stiffen as the face stretches (a forging punch stretches the top
    face 4-5 fold): ``ct.k`` follows the row sums, ``stiffened()`` says a new
    stable-step estimate is due once a node's has grown by 5%, and the run
    loop takes one then (here the only trigger: no strain or step-count
    re-estimates)."""
    m, md, bot = _bottom_face_model(np.linspace(0.0, 1.0, 5))
    floor = RigidPlane([0.0, 1e-4], [0.0, 1.0])
    ct = md.add_contact(floor, bot, penalty=20.0, name="floor", method="segment")
    k0 = ct.k.copy()
    dt0 = md.stable_time_step()
    md.d[:, 0] = 0.5 * m.p[0]  # stretch the face uniformly by 1.5
    ct.add_force(md, 0.0, 0.0, np.zeros((md.nnodes, 2)))
    assert np.allclose(ct.k, 1.5 * k0, rtol=1e-12) and ct.stiffened()
    assert md.stable_time_step() < dt0  # the stiffer springs count
    assert not ct.stiffened()  # the estimate saw them
    # a run that stretches the face by 20%: re-estimates only for the springs
    m, md, bot = _bottom_face_model(np.linspace(0.0, 1.0, 5))
    ct = md.add_contact(floor, bot, penalty=20.0, name="floor", method="segment")
    right = md.bases[0].nodal_dofs[0, np.isclose(m.p[0], 1.0)]
    md.fix(right, displacement=lambda t: 0.2 * smooth_ramp(20.0)(t))
    md.fix(md.bases[0].nodal_dofs[0, np.isclose(m.p[0], 0.0)], displacement=0.0)
    r = md.run(20.0, progress=False, record_every=50, reestimate_every=10 ** 9,
               reestimate_strain=None)
    assert ct.k.sum() == pytest.approx(1.2 * k0.sum(), rel=1e-3)  # 20% longer
    # the first estimate, and one each time a spring has grown by 5% since
    # (20% in all: three more; more would mean the trigger fires too often)
    assert len(r.stable_dt) == 4
    assert r.dt[-2] <= md.stable_time_step()  # the last full step was stable
