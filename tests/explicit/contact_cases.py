"""Shared set-ups of the contact tests: upsetting between platens, a dragged
block, a block's bottom face."""
import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    J2Plasticity,
    LinearElastic,
    Model,
    NeoHookean,
    RigidCircle,
    RigidPlane,
    smooth_ramp,
)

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


def check_frictionless_upsetting(model, method):
    """Frictionless plane-strain upsetting: platen pressure 2k = 1.1547 sigma_y
    within 1%, penetration below 1% of h (the kinematic platen: none),
    quasi-static.  The per-sample records: all 9 top nodes touch the platen
    at the end (the penalty platen: none at the start; the kinematic one
    holds them from the first step, as it starts on the face and moves
    down); the penalty platen's sampled penetration at the end is more than
    half the run's largest (it is pressed in), the kinematic one's is
    round-off."""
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


def check_slab_method(method):
    """With friction the upsetting force rises like the slab method's
    p/2k = h/(2 mu a) (exp(2 mu a / h) - 1), within 10% (16 x 8 quarter, 5%
    height strain, mu = 0.1 and 0.2)."""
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


def check_stick_then_slip(method):
    """A block pressed on a plane (load N) and dragged at its top: while the
    friction force is below mu N the bottom nodes stick (they move only by the
    tangential penalty spring); then they slip, and the friction force is mu
    times the normal force within 2%."""
    r, ct, Ft, Fn, slide, stick, mu = dragged_block(method)
    spring = np.abs(Ft[stick]) / ct.k.sum()  # the stretch of the tangential springs
    assert np.all(np.abs(slide[stick]) < 1.5 * spring)
    slip = (r.time > 25) & (r.time < 31)
    assert np.all(np.abs(np.abs(Ft[slip]) / (mu * np.abs(Fn[slip])) - 1) < 0.02)
    assert slide[slip].max() > 10 * spring.max()  # it slides
    assert r.contact_penetration["floor"] < 0.01


def hertz(method):
    """A rigid cylinder (R = 1) pressed into an elastic half-plane (plane
    strain, a 12 x 6 block graded to 0.01 at the contact, penalty 8); returns
    the mesh, basis, model, contact, top nodes, result, force P and R."""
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
    return m, b, md, ct, top, r, P, E, nu, R


def check_hertz(x, f, P, E, nu, R):
    """Contact half-width b = sqrt(4 P R / (pi E*)) against the measured force
    P within 5% (E* = E / (1 - nu^2)), b from the pressure's second moment:
    for Hertz's p ~ sqrt(b^2 - x^2), int x^2 p / int p = b^2 / 4."""
    b_hertz = np.sqrt(4 * P * R / (np.pi * E / (1 - nu ** 2)))
    b_meas = 2 * np.sqrt((x[:, 0] ** 2 * f).sum() / f.sum())
    assert abs(b_meas / b_hertz - 1) < 0.05


def bottom_face_model(gx):
    """A block on the x-grid gx, 0.5 high; the mesh, model and its bottom
    nodes sorted by x."""
    m = skfem.MeshQuad.init_tensor(np.asarray(gx, dtype=float), np.linspace(0, 0.5, 3))
    md = Model([skfem.Basis(m, Q1)], material=LinearElastic(100.0, 0.3), density=1.0)
    bot = np.nonzero(np.isclose(m.p[1], 0.0))[0]
    return m, md, bot[np.argsort(m.p[0, bot])]
