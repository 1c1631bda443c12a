"""Facet-integrated penalty contact, ``method="segment"``
(explicit/contact/segment.py)."""
import numpy as np
import pytest
import skfem

from skfem_meshfree.explicit import (
    LinearElastic,
    Model,
    RigidCircle,
    RigidPlane,
    RigidPolyline,
    smooth_ramp,
)

from .contact_cases import (
    bottom_face_model,
    check_frictionless_upsetting,
    check_hertz,
    check_slab_method,
    check_stick_then_slip,
    hertz,
)


@pytest.mark.parametrize("model", ["fe", "mf"])
def test_frictionless_upsetting_platen_pressure(model):
    """The facet-integrated pressure: 2k within 1% (measured 1.0006)."""
    check_frictionless_upsetting(model, "segment")


def test_upsetting_with_friction_follows_the_slab_method():
    """The same rise as the nodal springs' to 1e-3."""
    check_slab_method("segment")


def test_stick_then_slip_at_mu_n():
    check_stick_then_slip("segment")


@pytest.mark.slow
def test_hertz_cylinder_on_half_plane():
    """Hertz with the consistent nodal forces of the facets' pressure."""
    m, b, md, ct, top, r, P, E, nu, R = hertz("segment")
    x = m.p[:, top].T + r.u[b.nodal_dofs[:, top].T]
    fc = np.zeros((md.nnodes, 2))
    ct.force(md.d, md.t, 0.0, fc)
    f = np.linalg.norm(fc[top], axis=1)
    check_hertz(x, f, P, E, nu, R)
    assert r.energy["kinetic"][-1] < 0.01 * r.energy["internal"][-1]


@pytest.mark.parametrize("npts", [2, 4, 7])
def test_segment_forces_are_the_consistent_integral_of_the_pressure(npts):
    """On a graded bottom face: for a tool that every Gauss point penetrates,
    each node's force is the exact integral of the penalty pressure
    p = k_p (-g) times its linear function over its facets (L (2 g_0 + g_1)
    / 6 per facet end; exact for a linear gap from two points on); a uniform
    penetration gives each node its row-sum stiffness ``ct.k`` (what the
    stable step counts) times the depth."""
    gx = [0.0, 0.1, 0.35, 0.45, 1.0]
    m, md, bot = bottom_face_model(gx)
    mod = md.materials[0].lam + 2 * md.materials[0].mu
    for slope in (0.0, 0.02):  # a level plane 0.01 above the face, and a tilted one
        n = np.array([-slope, 1.0]) / np.hypot(slope, 1.0)
        tool = RigidPlane([0.0, 0.01], n)
        ct = md.add_contact(tool, bot, penalty=0.3, name=f"s{slope}", method="segment",
                            facet_points=npts)
        f = np.zeros((md.nnodes, 2))
        ct.force(md.d, 0.0, 0.0, f)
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
    pressure pushes the facet's two nodes, while nodal springs feel nothing
    until the tool reaches a node."""
    m, md, bot = bottom_face_model([0.0, 0.1, 0.35, 0.45, 1.0])
    # a floor with a bump of radius 1 that rises 1e-3 into the face between
    # the two nodes (at x = 0.35 and 0.45 its gap is +2.5e-4)
    tool = RigidCircle([0.4, -1.0 + 1e-3], 1.0)
    g, _ = tool.gap(m.p[:, bot].T)
    assert np.all(g > 0)
    seg = md.add_contact(tool, bot, name="seg", method="segment")
    nod = md.add_contact(tool, bot, name="nodal")
    f_seg, f_nod = np.zeros((md.nnodes, 2)), np.zeros((md.nnodes, 2))
    seg.force(md.d, 0.0, 0.0, f_seg)
    nod.force(md.d, 0.0, 0.0, f_nod)
    assert np.all(f_nod == 0.0)
    assert f_seg[bot[2], 1] > 0 and f_seg[bot[3], 1] > 0
    assert np.all(f_seg[bot[[0, 1, 4]]] == 0.0)
    assert seg.touching == 2 and nod.touching == 0


def test_segment_contact_bad_input():
    """A node on no facet of the contact set, and a 3D mesh, are refused."""
    m, md, bot = bottom_face_model([0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match=f"node {min(bot[0], bot[2])} is on no boundary facet"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), bot[[0, 2]], method="segment")
    m3 = skfem.MeshHex.init_tensor(*(np.linspace(0, 1, 2),) * 3)
    md3 = Model([skfem.Basis(m3, skfem.ElementVector(skfem.ElementHex1()))],
                material=LinearElastic(1.0, 0.3), density=1.0)
    with pytest.raises(ValueError, match="method='segment' is built for 2D"):
        md3.add_contact(RigidPlane([0, 0, 0], [0, 0, 1]), [0, 1, 2, 3], method="segment")


def test_segment_force_steps_less_as_a_punch_edge_slides_across_the_face():
    """A flat punch pressed 0.01 into a face and slid so that its edge
    crosses the face's nodes.  With nodal springs the force jumps by a whole
    node's stiffness times the depth each time the edge passes a node; with
    the facet-integrated pressure it steps once per Gauss point, by that
    point's weight: the largest step is the largest Gauss-Legendre weight on
    [0, 1] times the nodal one (4 points: 0.326; 7 points: 0.209).  Fully
    covered, both give the same force (the row sums)."""
    m, md, top = bottom_face_model(np.linspace(0.0, 1.0, 5))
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
            ct.force(md.d, 0.0, 0.0, f)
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
    """The friction traction per Gauss point: a floor pressed 0.01 into the
    face that moves along it drags the face with k_p times its motion
    (stick) until the traction reaches mu p, then slips at mu p; a point
    that leaves contact forgets its traction, so on re-entry the drag starts
    from zero."""
    m, md, bot = bottom_face_model(np.linspace(0.0, 1.0, 5))
    speed, mu = 6e-4, 0.2  # slips in the fourth step: mu p / (k_p speed) = 3.3
    floor = RigidPlane([0.0, 0.01], [0.0, 1.0], velocity=[speed, 0.0])
    ct = md.add_contact(floor, bot, friction=mu, name="floor", method="segment")
    kL = ct.k.sum()  # the row sums: k_p L over the face, a uniform face
    fx = []
    for k in range(6):
        f = np.zeros((md.nnodes, 2))
        ct.force(md.d, k * 1.0, 1.0, f)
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
    ct.force(md.d, 6.0, 1.0, np.zeros((md.nnodes, 2)))
    assert ct.touching == 0
    floor.offset[1] += 0.02
    floor.velocity = None
    f = np.zeros((md.nnodes, 2))
    ct.force(md.d, 7.0, 1.0, f)
    assert f[:, 0].sum() == 0.0 and f[:, 1].sum() == pytest.approx(fn, rel=1e-12)
    assert np.all(ct.facet_tractions == 0.0)


def test_segment_row_sums_bound_the_contact_stiffness():
    """The stable step counts ``ct.k``, each node's row sum of the facet
    contact stiffness: on a graded face against a circle it bounds the
    finite-difference stiffness -df/dd (largest eigenvalue of
    D^-1/2 K D^-1/2 at most 1, up to the term of the facets' current lengths,
    of relative size penetration / L: 2e-4 / 0.1 here), and on a uniform face
    the stable step equals the nodal springs' one."""
    m, md, bot = bottom_face_model([0.0, 0.1, 0.35, 0.45, 1.0])
    tool = RigidCircle([0.4, -2.0 + 2e-4], 2.0)
    ct = md.add_contact(tool, bot, name="seg", method="segment")
    dofs = np.c_[ct.nodes, ct.nodes].ravel() * 2 + np.tile([0, 1], len(ct.nodes))

    def scaled_stiffness(ct, eps=1e-9):
        """-df/dd by forward differences, and the row sums D it is scaled by."""
        def forces():
            f = np.zeros((md.nnodes, 2))
            ct.force(md.d, 0.0, 0.0, f)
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
        m, md, bot = bottom_face_model(np.linspace(0.0, 1.0, 5))
        md.add_contact(RigidPlane([0, 0], [0, 1]), bot, penalty=50.0, method=method)
        dts.append(md.stable_time_step())
    assert dts[1] == pytest.approx(dts[0], rel=1e-9)


def test_contact_points_are_the_facets_gauss_points():
    m, md, bot = bottom_face_model([0.0, 0.5, 1.0])
    seg = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, name="seg", method="segment",
                         facet_points=2)
    d = np.zeros((md.nnodes, 2))
    d[:, 1] = 0.1
    xs = seg.contact_points(d)
    xi = (1 - 1 / np.sqrt(3)) / 2
    assert np.allclose(np.sort(xs[:, 0]), [0.5 * xi, 0.5 - 0.5 * xi, 0.5 + 0.5 * xi,
                                           1 - 0.5 * xi])
    assert np.allclose(xs[:, 1], 0.1)
    # default: the displacements of the last force() call (the reference before)
    assert np.array_equal(seg.contact_points(), seg.contact_points(np.zeros_like(d)))
    seg.force(d, 0.0, 0.0, np.zeros_like(d))
    assert np.array_equal(seg.contact_points(), xs)


def test_segment_contact_misses_a_corner_node_on_a_tilted_wall():
    """A known limit, asserted so a change is seen: Gauss points never sit at
    a facet's ends, so the end node of a contact set pressed into a tilted
    wall (only it penetrating) is held more weakly than by a nodal spring
    (4 points), and not at all by a single midpoint."""
    m, md, bot = bottom_face_model(np.linspace(0.0, 1.0, 5))
    wall = RigidPlane([1.0, 0.02 * 0.25], [-np.sin(0.2), np.cos(0.2)])  # only x = 1 inside
    g, _ = wall.gap(m.p[:, bot].T)
    assert (g < 0).sum() == 1
    forces = {}
    for method, npts in (("penalty", None), ("segment", 4), ("segment", 1)):
        ct = md.add_contact(wall, bot, name=f"{method}{npts}", method=method,
                            facet_points=npts)
        f = np.zeros((md.nnodes, 2))
        ct.force(md.d, 0.0, 0.0, f)
        forces[npts] = np.linalg.norm(f.sum(axis=0))
    assert forces[None] > 0 and forces[4] < 0.5 * forces[None] and forces[1] == 0.0


def test_segment_springs_follow_the_stretched_facets():
    """The facets weigh by their current lengths, so the springs stiffen as
    the face stretches (a forging punch stretches the top face 4-5 fold):
    ``ct.k`` follows the row sums, ``needs_reestimate()`` says a new
    stable-step estimate is due once a node's has grown by 5%, and the run
    loop takes one then (here the only trigger: no strain or step-count
    re-estimates)."""
    m, md, bot = bottom_face_model(np.linspace(0.0, 1.0, 5))
    floor = RigidPlane([0.0, 1e-4], [0.0, 1.0])
    ct = md.add_contact(floor, bot, penalty=20.0, name="floor", method="segment")
    k0 = ct.k.copy()
    dt0 = md.stable_time_step()
    md.d[:, 0] = 0.5 * m.p[0]  # stretch the face uniformly by 1.5
    ct.force(md.d, 0.0, 0.0, np.zeros((md.nnodes, 2)))
    assert np.allclose(ct.k, 1.5 * k0, rtol=1e-12) and ct.needs_reestimate()
    assert ct.stiffened()  # the old name
    assert md.stable_time_step() < dt0  # the stiffer springs count
    assert not ct.needs_reestimate()  # the estimate saw them
    # a run that stretches the face by 20%: re-estimates only for the springs
    m, md, bot = bottom_face_model(np.linspace(0.0, 1.0, 5))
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


def test_stiffness_times_is_pure_and_estimated_records_the_springs():
    """stiffness_times(d, v) changes no state; estimated(d) takes the springs
    at d as the ones the stable step saw."""
    m, md, bot = bottom_face_model(np.linspace(0.0, 1.0, 5))
    ct = md.add_contact(RigidPlane([0.0, 1e-4], [0.0, 1.0]), bot, name="f", method="segment")
    k0 = ct.k.copy()
    d = np.zeros((md.nnodes, 2))
    d[:, 0] = 0.5 * m.p[0]
    v = np.ones((md.nnodes, 2))
    out = ct.stiffness_times(d, v)
    assert np.allclose(out[ct.nodes, 0], 1.5 * k0, rtol=1e-12)
    assert np.all(out[np.setdiff1d(np.arange(md.nnodes), ct.nodes)] == 0.0)
    assert np.array_equal(ct.k, k0) and np.array_equal(ct.k_estimated, k0)
    ct.estimated(d)
    assert np.array_equal(ct.k, out[ct.nodes, 0]) and np.array_equal(ct.k_estimated, ct.k)
    assert not ct.needs_reestimate()
