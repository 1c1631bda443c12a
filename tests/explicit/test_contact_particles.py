"""Contact on meshfree particles: the transformation method of
explicit/contact/base.py (positions at the nodal values :math:`\\hat u_c = A_c
d`, forces :math:`A_c^T f_c` on the coefficients) for the penalty, segment
and kinematic methods, on a coupled block whose meshfree zone keeps FE nodes
only on its interface and its fixed edges (``boundary=`` a node selection), so
that the surface a punch presses is made of particles."""
import numpy as np
import pytest
import skfem
from scipy.linalg import eigh
from scipy.sparse import identity
from skfem.models.elasticity import linear_elasticity

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import LinearElastic, Model, RigidCircle, RigidPlane, RigidSphere
from skfem_meshfree.explicit.contact.kinematic import coupled_correction, velocity_coupling
from skfem_meshfree.explicit.errors import SimulationError
from skfem_meshfree.mass import lumped_mass

from .contact_cases import Q1, pressed_down

MAT = LinearElastic(E=1.0, nu=0.3)


def fixed_edges(x):
    """The symmetry edge x = 0 and the support y = 0: FE-type nodes."""
    return np.isclose(x[0], 0.0) | np.isclose(x[1], 0.0)


def block(surface, nx=8, ny=4):
    """A 2 x 1 plane-strain block, FE for x > 1, meshfree (n = 1, c = 2, LBI)
    for x < 1 with FE nodes on the fixed edges only (``surface="particles"``),
    on its whole boundary (``"fe"``) or no meshfree zone (``"fe-only"``);
    x fixed on x = 0, y on y = 0.  Returns the mesh, the bases and the model."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 2, nx + 1), np.linspace(0, 1, ny + 1))
    m = m.with_subdomains({"mf": lambda x: x[0] < 1.0, "fe": lambda x: x[0] > 1.0})
    if surface == "fe-only":
        bases = [skfem.Basis(m, Q1, intorder=3)]
    else:
        bases = [skfem.Basis(m, Q1, intorder=3, elements="fe"),
                 MeshfreeBasis(m, Q1, elements="mf", support=2.0,
                               boundary=fixed_edges if surface == "particles" else "fe")]
    md = Model(bases, material=MAT, density=1.0)
    nd = bases[0].nodal_dofs
    md.fix(nd[0, np.isclose(m.p[0], 0.0)], displacement=0.0)  # FE-type: Model.fix works
    md.fix(nd[1, np.isclose(m.p[1], 0.0)], displacement=0.0)
    return m, bases, md


def punched(surface, method):
    """The block (16 x 8) pressed by a rigid circle R = 0.5 centred on the
    symmetry axis, 0.15 down over t = 20, friction 0.2 (penalty 2)."""
    m, bases, md = block(surface, 16, 8)
    top = np.flatnonzero(np.isclose(m.p[1], 1.0) & (m.p[0] < 1.0 + 1e-9))
    tool = RigidCircle([0.0, 1.5], 0.5, velocity=pressed_down(0.15, 20.0))
    kw = {} if method == "constraint" else {"penalty": 2.0}
    ct = md.add_contact(tool, top, friction=0.2, method=method, name="punch", **kw)
    return md, ct, md.run(20.0, progress=False, record_every=10)


@pytest.mark.parametrize("method", ["penalty", "segment", "constraint"])
def test_a_particle_surface_presses_like_the_fe_surface(method):
    """The punch on a particle surface against FE-only and against the same
    coupled model with FE nodes on the surface (boundary="fe").  Measured,
    mean force over t = 10-20 (penalty / segment / constraint): particles
    against FE-only -1.04% / -0.85% / -0.90% (boundary="fe" against FE-only
    -0.6% / -0.8% / -0.8%: the meshfree bulk), particles against
    boundary="fe" -0.41% / -0.04% / -0.11%.  Energy balance over t = 10-20
    9.8e-5 / 1.1e-5 / 1.3e-5 (FE-only 1.2e-4 / 5.2e-6 / 1.5e-5; the largest
    of every run, about 1e-3 with penalty springs, comes at t = 6.3, a
    node's first contact, in all three models alike).  Two particles in
    contact at the end."""
    md, ct, r = punched("particles", method)
    assert md.particle_mask[ct.nodes].sum() == 7 and ct.nodal_rows is not None
    x = md.mesh.p[:, ct.nodes].T + md.nodal(md.d)[ct.nodes]  # nodal positions
    if method == "constraint":
        assert r.contact_penetration["punch"] < 1e-12
    else:
        assert (md.particle_mask[ct.nodes] & (ct.tool.gap(x)[0] < 0)).sum() == 2
    assert r.contact_nodes["punch"][-1] >= 3  # the corner node and two particles
    late = np.linspace(10.0, 20.0, 41)
    force, balance = {}, {}
    for surface, res in (("fe-only", punched("fe-only", method)[2]),
                         ("fe", punched("fe", method)[2]), ("particles", r)):
        force[surface] = np.interp(late, res.time, res.contact_force["punch"][:, 1]).mean()
        balance[surface] = res.energy["balance"][res.time > 10].max()
    assert abs(force["particles"] / force["fe-only"] - 1) < 0.015
    assert abs(force["particles"] / force["fe"] - 1) < 0.006
    assert balance["particles"] < max(2 * balance["fe-only"], 3e-5)


@pytest.mark.parametrize("method", ["penalty", "segment"])
def test_the_stable_step_counts_the_springs_through_the_transform(method):
    """A platen on the block's top (particles and FE nodes, penalty 5):
    Lanczos with contact against the dense eigenvalues of K + A_c^T k A_c
    (per component) with the lumped mass, within 3% and not above; the
    contact lowers the step (measured, both methods: 0.99965 of the exact
    step with contact, 0.99951 without; the springs bring the step down to
    0.557 of the step without contact)."""
    m, bases, md = block("particles")
    dt_free = md.stable_time_step()
    top = np.flatnonzero(np.isclose(m.p[1], 1.0))
    ct = md.add_contact(RigidPlane([0.0, 1.0], [0.0, -1.0]), top, penalty=5.0, method=method)
    dt = md.stable_time_step()
    # the springs through the nodal rows, by hand: A_c^T (k * (A_c v))
    v = np.random.default_rng(0).standard_normal((md.nnodes, 2))
    Ac = md.A.toarray()[ct.nodes]
    assert np.allclose(ct.stiffness_times(md.d, v), Ac.T @ (ct.k[:, None] * (Ac @ v)),
                       rtol=1e-13, atol=1e-15)
    K = skfem.asm(linear_elasticity(MAT.lam, MAT.mu), bases).toarray()
    Kc = np.zeros_like(K)
    nd = bases[0].nodal_dofs
    fixed = np.zeros(md.N, dtype=bool)
    for c in range(2):
        Kc[np.ix_(nd[c], nd[c])] = Ac.T @ (ct.k[:, None] * Ac)
        fixed[nd[c]] = md.fixed[:, c]
    M = np.diag(lumped_mass(bases)[~fixed])
    exact = {name: 2 / np.sqrt(eigh(KK[~fixed][:, ~fixed], M, eigvals_only=True)[-1])
             for name, KK in (("free", K), ("contact", K + Kc))}
    assert dt < 0.6 * dt_free
    assert 0.97 < dt / exact["contact"] <= 1.0
    assert 0.97 < dt_free / exact["free"] <= 1.0


def _identity_rows(ct, nnodes):
    """Make a contact on FE-type nodes take the transform path: its nodal rows
    the identity rows of its nodes."""
    ct.nodal_rows = identity(nnodes, format="csr")[ct.nodes][:, ct.nodes].tocsr()
    ct.nodal_columns = ct.nodes.copy()


@pytest.mark.parametrize("method", ["penalty", "segment", "constraint"])
def test_fe_type_contact_nodes_keep_the_old_path(method):
    """Every contact node FE-type (FE-only, and boundary="fe"): no nodal rows
    are formed, so force / correct take the node-by-node code.  The same
    run with the transform path forced onto the same nodes (their nodal rows
    the identity rows) gives the same Result: bitwise for the penalty
    springs and the segments; for the kinematic correction, whose coupled
    solve reduces to the node-by-node formula on a diagonal W but in another
    order of operations, the same steps, displacements within 1e-13 of the
    largest and the force within 1e-10 (measured 2.9e-15 and 1.4e-14
    relative)."""
    out = []
    for forced in (False, True):
        m, bases, md = block("fe-only")
        top = np.flatnonzero(np.isclose(m.p[1], 1.0))
        tool = RigidCircle([0.0, 1.5], 0.5, velocity=pressed_down(0.1, 10.0))
        kw = {} if method == "constraint" else {"penalty": 2.0}
        ct = md.add_contact(tool, top, friction=0.3, method=method, **kw)
        assert ct.nodal_rows is None
        if forced:
            _identity_rows(ct, md.nnodes)
        out.append(md.run(10.0, progress=False, record_every=5))
    a, b = out
    assert a.contact_nodes["punch"][-1] >= 2 and np.abs(a.contact_force["punch"]).max() > 0
    if method == "constraint":
        assert a.steps == b.steps
        assert np.allclose(a.u, b.u, rtol=0, atol=1e-13 * np.abs(a.u).max())
        assert np.allclose(a.contact_force["punch"], b.contact_force["punch"], rtol=1e-10)
    else:
        assert np.array_equal(a.u, b.u) and np.array_equal(a.time, b.time)
        assert np.array_equal(a.contact_force["punch"], b.contact_force["punch"])
        assert all(np.array_equal(a.energy[k], b.energy[k]) for k in a.energy)
    _, _, md = block("fe")
    ct = md.add_contact(RigidPlane([0, 1], [0, -1]), np.flatnonzero(np.isclose(m.p[1], 1.0)),
                        method=method, **kw)
    assert ct.nodal_rows is None  # boundary="fe": FE-type surface


@pytest.mark.parametrize("method", ["penalty", "segment"])
def test_a_particle_in_contact_spreads_its_force_to_its_neighbours(method):
    """One particle of the surface raised (nodal value) into a punch: the
    gauge and the contact points see the nodal position; its nodal force
    acts on the coefficients as A_c^T f_c, on the particle and its
    neighbouring particles (FE functions vanish at other nodes), and their
    resultant is the force on the tool (the rows of A sum to 1)."""
    m, bases, md = block("particles")
    top = np.flatnonzero(np.isclose(m.p[1], 1.0))
    p = np.flatnonzero(np.isclose(m.p[0], 0.5) & np.isclose(m.p[1], 1.0))[0]
    assert md.particle_mask[p]
    delta = 0.02
    u = np.zeros((md.nnodes, 2))
    u[p, 1] = delta
    d = md.coefficients(u)
    assert np.abs(d - u).max() > 0.1 * delta  # coefficients are not nodal values
    punch = RigidCircle([0.5, 1.1 + delta / 2], 0.1)  # 0.1 above the surface, over p
    ct = md.add_contact(punch, top, method=method)
    f = np.zeros_like(d)
    ct.force(d, 0.0, 0.0, f)
    assert np.allclose(ct.contact_points(), ct.contact_points(u), atol=1e-14)
    i = np.searchsorted(ct.nodes, p)
    assert np.isclose(ct.penetration, 0.5 * delta / ct.h[i], rtol=1e-10)
    assert ct.touching == (1 if method == "penalty" else 3)
    A = md.A.toarray()
    assert np.allclose(f.sum(axis=0), -ct.force_on_tool, rtol=1e-12, atol=1e-16)
    if method == "penalty":  # the particle's spring alone, spread by its row of A
        assert np.isclose(ct.force_on_tool[1], ct.k[i] * 0.5 * delta, rtol=1e-12)
        assert np.allclose(f[:, 1], -ct.force_on_tool[1] * A[p], rtol=1e-12, atol=1e-16)
        assert not f[:, 0].any()
        # on this uniform surface the row is the cubic spline's 1/6, 2/3, 1/6
        assert np.allclose(np.sort(A[p][np.abs(A[p]) > 1e-12]), [1 / 6, 1 / 6, 2 / 3])
    else:  # the segments' nodal forces (the facets at p), spread by A_c^T
        fc = np.linalg.lstsq(ct.nodal_rows.T.toarray(), f[ct.nodal_columns], rcond=None)[0]
        assert np.allclose(f, A[ct.nodes].T @ fc, atol=1e-16)
        assert np.count_nonzero(np.abs(fc[:, 1]) > 1e-12 * np.abs(fc).max()) == 3
    assert np.count_nonzero(f[:, 1]) >= 3 and f[p, 1] < 0


@pytest.mark.parametrize("mu, stuck", [(0.0, False), (1.0, True), (0.02, False)])
def test_the_kinematic_correction_holds_particles_on_the_tool(mu, stuck):
    """A platen on the top of the block moving with it, the block's trial
    velocity into the platen and sideways: after :meth:`correct` the
    predicted nodal positions of the held nodes (particles among them) lie
    on the platen, none inside; frictionless the nodal forces are normal;
    with friction either the held nodes stick (no tangential slip) or they
    slip with the force at mu times the normal force."""
    m, bases, md = block("particles")
    top = np.flatnonzero(np.isclose(m.p[1], 1.0))
    ct = md.add_contact(RigidPlane([0.0, 1.0], [0.0, -1.0]), top, friction=mu,
                        method="constraint")
    dt = dt_mid = 0.05
    vn = np.c_[0.1 * np.ones(md.nnodes), 0.2 * m.p[1] * (1 + 0.5 * m.p[0])]
    v_half = md.coefficients(vn)
    v_half[md.fixed] = 0.0
    a, f = np.zeros_like(v_half), np.zeros_like(v_half)
    ct.force(md.d, 0.0, dt, f)
    ct.correct(md.d, 0.0, v_half, a, dt_mid, dt, f, md.mass.inverse(md.fixed))
    assert ct.touching == len(top) and md.particle_mask[top].sum() == 3
    v_new = md.nodal(v_half + dt_mid * a)[top]
    gap = ct.tool.gap(m.p[:, top].T + dt * v_new)[0]
    assert np.abs(gap).max() < 1e-14
    fc = np.linalg.lstsq(ct.nodal_rows.T.toarray(), f[ct.nodal_columns], rcond=None)[0]
    assert np.allclose(ct.nodal_rows.T @ fc, f[ct.nodal_columns], atol=1e-14)
    assert np.allclose(f.sum(axis=0), -ct.force_on_tool, rtol=1e-12)
    fn, ft = -fc[:, 1], np.abs(fc[:, 0])  # the platen pushes down
    assert np.all(fn > 0)
    free = ~md.fixed[top, 0]  # the corner node's x is fixed: no friction to give there
    if mu == 0:
        assert ft.max() < 1e-14 * fn.max()
    elif stuck:
        assert np.abs(v_new[free, 0]).max() < 1e-14 and np.all(ft <= mu * fn)
    else:
        assert np.allclose(ft[free], mu * fn[free], rtol=1e-10)


@pytest.fixture(scope="module")
def punch_rows():
    """The nodal rows A_c of the punched block's contact set (16 x 8, x < 1:
    the corner node, FE-type with x fixed, 7 particles, the interface node)
    and which DOFs of their columns are fixed."""
    m, bases, md = block("particles", 16, 8)
    top = np.flatnonzero(np.isclose(m.p[1], 1.0) & (m.p[0] < 1.0 + 1e-9))
    ct = md.add_contact(RigidPlane([0.0, 1.0], [0.0, -1.0]), top, method="constraint")
    assert md.particle_mask[top].sum() == 7 and md.fixed[top[0], 0]
    return ct.nodal_rows, md.fixed[ct.nodal_columns]


def _coupled_case(rng, rows, fixed):
    """A random correction on the rows A_c: W of random lumped masses (the
    columns' fixed DOFs kept), normals tilted up to 0.4 off -y (or all -y),
    gaps with at least one penetration, relative velocities from 1e-2 to 10
    times gap / dt, friction 0 to 1."""
    nc, ncols = rows.shape
    W = velocity_coupling(rows, rng.uniform(0.5, 2.0, (ncols, 1)) * ~fixed)
    th = rng.uniform(-0.4, 0.4, nc) * rng.choice([0.0, 1.0])
    n = np.c_[np.sin(th), -np.cos(th)]
    g = rng.uniform(-1.0, rng.choice([0.2, 1.0]), nc) * 10.0 ** rng.uniform(-3, 0)
    g[rng.integers(nc)] = -abs(g).max()
    dt = rng.uniform(0.5, 2.0)
    vrel = rng.standard_normal((nc, 2)) * abs(g).max() / dt * 10.0 ** rng.uniform(-2, 1)
    return W, g, n, vrel, rng.choice([0.0, 0.1, 0.3, 1.0]), dt * rng.uniform(0.5, 1.0), dt


def _all_stick(W, g, n, vrel, dt_mid, dt, held):
    """2D: the forces (nc, 2) that hold the nodes ``held`` on the tool
    without slip, by a square solve of their own: a free node's unknowns its
    force's components, its equations the velocity change -g/dt n - v_t; a
    node with a fixed component has no direction left to slip along, its
    unknown lambda (force lambda n), its equation n . dv = -g/dt."""
    nc, dim = n.shape
    full = np.all([np.diag(W[c]) > 0 for c in range(dim)], axis=0)
    cols, eqs, rhs = [], [], []  # unknowns: (node, force direction)
    for i in np.flatnonzero(held):
        if full[i]:
            cols += [(i, e) for e in np.eye(dim)]
            eqs += list(np.eye(dim)[:, None, :] * np.eye(nc)[i][None, :, None])
            rhs += list(-g[i] / dt * n[i] - (vrel[i] - (vrel[i] @ n[i]) * n[i]))
        else:
            cols.append((i, n[i]))
            eqs.append(np.eye(nc)[i][:, None] * n[i])
            rhs.append(-g[i] / dt)
    # dv (nc, dim) of a unit force b at node j: dt_mid W[c, :, j] b_c
    dv = np.array([dt_mid * (W[:, :, j] * b[:, None]).T for j, b in cols])
    M = np.einsum("eic,kic->ek", np.array(eqs), dv)
    z = np.linalg.solve(M, np.array(rhs))
    F = np.zeros((nc, dim))
    for (j, b), zk in zip(cols, z):
        F[j] += zk * b
    return F


def test_the_coupled_correction_meets_the_contact_conditions(punch_rows):
    """coupled_correction on 400 random cases (fixed seed) of the punched
    block's coupled nodes (_coupled_case): the held nodes end the step on
    the tool, no node inside it, no force pulls, the friction inside the
    cone; each held node free to slip either stuck (no tangential slip) or
    slipping at mu times its normal force against its slip; where the
    all-stick forces of the held set are inside the cone and push no other
    node in, those are the answer; the node with x fixed (on the symmetry
    line) gets no friction.  Measured: held gaps 6e-16 and penetration
    5e-16 of the largest gap, no force below 0, the cone kept to 2e-16 of
    the largest normal force; 407 penetrating nodes released, 18 held that the
    forces of all the penetrating ones would pull, 611 stuck and 700
    slipping nodes, 62 cases all stuck (the old active set left a node
    inside the tool in 32 of these cases, by up to the largest gap)."""
    rows, fixed = punch_rows
    rng = np.random.default_rng(7)
    seen = dict.fromkeys(("released", "held again", "stuck", "slipping", "all stuck"), 0)
    worst = dict.fromkeys(("gap", "penetration", "pull", "cone"), 0.0)
    for _ in range(400):
        W, g, n, vrel, mu, dt_mid, dt = _coupled_case(rng, rows, fixed)
        fc, held = coupled_correction(W, g, n, vrel, mu, dt_mid, dt)
        dv = dt_mid * np.einsum("cij,jc->ic", W, fc)
        w = g + dt * np.sum(n * dv, axis=1)  # the gaps at the end of the step
        lam = np.sum(fc * n, axis=1)
        ft = fc - lam[:, None] * n
        gs, fs = np.abs(g).max(), np.abs(lam).max()
        worst["gap"] = max(worst["gap"], np.abs(w[held]).max() / gs)
        worst["penetration"] = max(worst["penetration"], -w.min() / gs)
        worst["pull"] = max(worst["pull"], -lam.min() / fs)
        worst["cone"] = max(worst["cone"], (np.linalg.norm(ft, axis=1) - mu * lam).max() / fs)
        assert not fc[~held].any()
        seen["released"] += np.sum(~held & (g < 0))
        # held, though holding all the nodes with g < 0 would make it pull
        on = g < 0
        D = np.einsum("ic,cij,jc->ij", n[on], W[:, on][:, :, on], n[on])
        seen["held again"] += np.sum(held[on] & (np.linalg.solve(D, -g[on]) < 0))
        if mu == 0:
            continue
        u = vrel + dv
        ut = u - np.sum(u * n, axis=1)[:, None] * n  # the tangential slip
        assert np.abs(ft[0]).max() < 1e-14 * fs  # x fixed: no direction to slip along
        for i in np.flatnonzero(held)[1:] if held[0] else np.flatnonzero(held):
            if np.linalg.norm(ut[i]) < 1e-10 * np.abs(vrel).max():
                seen["stuck"] += 1
            else:
                seen["slipping"] += 1
                assert np.linalg.norm(ft[i]) == pytest.approx(mu * lam[i], rel=1e-10)
                assert ft[i] @ ut[i] < 0
        Fs = _all_stick(W, g, n, vrel, dt_mid, dt, held)
        ls = np.sum(Fs * n, axis=1)
        ws = g + dt * np.sum(n * dt_mid * np.einsum("cij,jc->ic", W, Fs), axis=1)
        if (np.all(np.linalg.norm(Fs - ls[:, None] * n, axis=1) <= mu * ls)
                and ws.min() > -1e-12 * gs):
            seen["all stuck"] += 1
            assert np.allclose(fc, Fs, rtol=0, atol=1e-12 * fs)
    assert worst["gap"] < 1e-12 and worst["penetration"] < 1e-12
    assert worst["pull"] <= 1e-12 and worst["cone"] < 1e-12
    assert min(seen.values()) >= 10, seen


def _fe_contact_pair(dim, mu):
    """Two kinematic contacts on the same FE-type top nodes of an FE-only
    block (2D: the block's; 3D: 2 x 2 x 1 hexahedra on the unit cube, x
    fixed on x = 0, y on y = 0, so that top nodes on x = 0 keep y and z
    free), under a round tool centred on the symmetry axis: the node-by-node
    path and the coupled one (identity nodal rows)."""
    if dim == 2:
        m, bases, md = block("fe-only")
        tool = lambda: RigidCircle([0.0, 3.0], 2.0)  # noqa: E731
    else:
        m = skfem.MeshHex.init_tensor(*(np.linspace(0, 1, 3),) * 3)
        b = skfem.Basis(m, skfem.ElementVector(skfem.ElementHex1()), intorder=2)
        md = Model([b], material=MAT, density=1.0)
        md.fix(b.nodal_dofs[0, np.isclose(m.p[0], 0.0)], displacement=0.0)
        md.fix(b.nodal_dofs[1, np.isclose(m.p[1], 0.0)], displacement=0.0)
        tool = lambda: RigidSphere([0.0, 0.0, 3.0], 2.0)  # noqa: E731
    top = np.flatnonzero(np.isclose(m.p[dim - 1], 1.0))
    pair = [md.add_contact(tool(), top, friction=mu, method="constraint", name=f"c{k}")
            for k in range(2)]
    _identity_rows(pair[1], md.nnodes)
    return md, top, pair


@pytest.mark.parametrize("dim", [2, 3])
def test_the_coupled_correction_on_fe_type_nodes_is_the_node_by_node_one(dim):
    """A diagonal W (FE-type nodes on identity nodal rows): coupled_correction
    gives the node-by-node formula's forces and accelerations to round-off
    (1e-12 of the largest), 30 random trial velocities and lumped masses
    each for friction 0.05, 0.3 and 2 (slip and stick), the nodes pressed
    up into a large round tool; in 3D the nodes on the symmetry plane x = 0
    (x fixed) get friction along their free tangent, as node by node."""
    rng = np.random.default_rng(3)
    kinds = set()
    for mu in (0.05, 0.3, 2.0):
        md, top, pair = _fe_contact_pair(dim, mu)
        on_plane = np.isclose(md.mesh.p[0, top], 0.0) & ~md.fixed[top, 1]
        for _ in range(30):
            v = rng.standard_normal((md.nnodes, dim)) * 0.02
            v[:, dim - 1] += rng.uniform(0.05, 0.1)
            v[md.fixed] = 0.0
            inv_mass = rng.uniform(0.5, 2.0, (md.nnodes, 1)) * ~md.fixed
            out = []
            for ct in pair:
                f, a = np.zeros_like(v), np.zeros_like(v)
                ct.force(md.d, 0.0, 1.0, f)
                ct.correct(md.d, 0.0, v, a, 0.5, 1.0, f, inv_mass)
                out.append((f, a, ct.touching))
            (f0, a0, t0), (f1, a1, t1) = out
            assert t0 == t1 and t0 > 0
            assert np.allclose(f1, f0, rtol=0, atol=1e-12 * np.abs(f0).max())
            assert np.allclose(a1, a0, rtol=0, atol=1e-12 * np.abs(a0).max())
            if dim == 3:  # friction at the nodes on x = 0: slip or stick
                n = pair[0].tool.gap(md.mesh.p[:, top].T + v[top])[1]
                lam = np.sum(f0[top] * n, axis=1)
                ratio = np.linalg.norm(f0[top] - lam[:, None] * n, axis=1) / (mu * lam)
                for r in ratio[on_plane & (lam > 0)]:
                    kinds.add("slip" if r > 1 - 1e-9 else "stick" if r > 0 else "none")
    if dim == 3:
        assert {"slip", "stick"} <= kinds, kinds


@pytest.mark.parametrize("mu, stuck", [(1.0, True), (0.01, False)])
def test_a_node_with_a_fixed_component_gets_friction_on_its_free_ones(punch_rows, mu, stuck):
    """The punched block's contact set taken as a 3D one (a third component,
    z, free; the corner node's x fixed: a node on a symmetry plane), pressed
    0.001 into a flat tool (normal -y) and sliding along z: the corner node
    gets friction along z like the particles, sticking (no slip along z at
    the end of the step) or slipping at mu times its normal force; it stays
    on the tool and its fixed x takes no force."""
    rows, fixed = punch_rows
    im = np.c_[np.where(fixed[:, 0], 0.0, 1.0), np.ones((len(fixed), 2))]
    W = velocity_coupling(rows, im)
    nc = rows.shape[0]
    n = np.tile([0.0, -1.0, 0.0], (nc, 1))
    g = np.full(nc, -1e-3)
    vrel = np.zeros((nc, 3))
    vrel[:, 2] = np.linspace(1e-4, 2e-4, nc)
    fc, held = coupled_correction(W, g, n, vrel, mu, 0.5, 1.0)
    assert held.all()
    u = vrel + 0.5 * np.einsum("cij,jc->ic", W, fc)
    lam = -fc[:, 1]
    assert np.allclose(g + 1.0 * np.sum(n * (u - vrel), axis=1), 0.0, atol=1e-15)
    assert fc[0, 0] == 0.0 and u[0, 0] == 0.0
    if stuck:
        assert np.abs(u[:, [0, 2]]).max() < 1e-15
        assert np.all(np.linalg.norm(fc[:, [0, 2]], axis=1) < mu * lam)
        assert fc[0, 2] < -0.05 * mu * lam[0]  # not zero: the old coupled path gave none
    else:
        assert np.allclose(np.linalg.norm(fc[:, [0, 2]], axis=1), mu * lam, rtol=1e-12)
        assert fc[0, 2] == pytest.approx(-mu * lam[0], rel=1e-12)
        assert np.all(u[:, 2] > 0)


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_a_coupled_correction_without_a_solution_raises(mu):
    """Two nodes that move as one (W of rank 1) pressed into tools from
    opposite sides: no forces put both on their tools, and the correction
    says so (SimulationError) instead of returning the last attempt."""
    W = np.ones((2, 2, 2))
    n = np.array([[0.0, 1.0], [0.0, -1.0]])
    with pytest.raises(SimulationError, match="kinematic contact"):
        coupled_correction(W, np.array([-0.1, -0.2]), n, np.zeros((2, 2)), mu, 1.0, 1.0)
