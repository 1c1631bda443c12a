"""The compiled parts of the step (explicit/step_kernels.py and the contact
kernels): the same bits as the numpy operations they replace."""
import numpy as np
import pytest
import scipy.sparse as sp
import skfem

from skfem_meshfree.explicit import J2Plasticity, Model, RigidCircle, RigidPlane
from skfem_meshfree.explicit import integrator as integrator_module
from skfem_meshfree.explicit.contact.base import _rows_times, _spread_rows, stick_slip
from skfem_meshfree.explicit.contact.kinematic import nodal_correction
from skfem_meshfree.explicit.contact.tools import _radial_gap, _round_gap

from .common import vec


def _block(method, coupled=False):
    """A J2 block pressed by a rigid circle with friction (``method``), its
    base fixed: loads, prescribed DOFs and contact in every step."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 0.5, 5))
    e = vec("quad")
    if coupled:
        from skfem_meshfree import MeshfreeBasis
        m = m.with_subdomains({"mf": lambda x: x[0] < 0.5, "fe": lambda x: x[0] >= 0.5})
        bases = [skfem.Basis(m, e, elements="fe", intorder=3),
                 MeshfreeBasis(m, e, elements="mf", order=1, support=2.0,
                               boundary=lambda x: np.isclose(x[1], 0.0))]
    else:
        bases = [skfem.Basis(m, e, intorder=3)]
    md = Model(bases, material=J2Plasticity(E=1e3, nu=0.3, yield_stress=2.0), density=1.0)
    nd = bases[0].nodal_dofs
    md.fix(nd[1, np.isclose(m.p[1], 0.0)], displacement=0.0)
    md.fix(nd[0, np.isclose(m.p[1], 0.0)], velocity=lambda t: 0.01 * t)
    f = np.zeros(md.N)
    f[nd[0, np.isclose(m.p[0], 1.0)]] = 1e-3
    md.add_force(f)
    top = np.nonzero(np.isclose(m.p[1], 0.5))[0]
    md.add_contact(RigidCircle([0.3, 0.5 + 0.4], 0.4, velocity=[0.0, -0.2]), top,
                   friction=0.3, name="punch", method=method)
    return md


def _run(method, compiled, coupled=False):
    md = _block(method, coupled)
    orig = integrator_module.CentralDifference.__init__

    def init(self, *a, **k):
        orig(self, *a, **k)
        self.compiled = self.compiled and compiled
    integrator_module.CentralDifference.__init__ = init
    try:
        r = md.run(0.2, progress=False, record_every=5, energy_tolerance=None)
    finally:
        integrator_module.CentralDifference.__init__ = orig
    return md, r


@pytest.mark.parametrize("method, coupled", [("segment", False), ("penalty", False),
                                             ("constraint", False), ("penalty", True)])
def test_compiled_finish_is_the_numpy_step_bitwise(method, coupled):
    """The lumped-mass step in compiled calls leaves the same state, reactions
    and work as the numpy operations (the energies to round-off: the
    reactions' work is summed in another order)."""
    a_md, a = _run(method, False, coupled)
    b_md, b = _run(method, True, coupled)
    assert a.steps == b.steps > 50
    assert np.abs(a_md.state.d).max() > 1e-3  # it moved
    assert b_md.contacts[0].touching > 0
    for name in ("d", "v", "v_half", "a", "f_int", "f_contact", "reactions"):
        assert np.array_equal(getattr(a_md.state, name), getattr(b_md.state, name)), name
    for key in ("internal", "external", "contact"):
        assert np.allclose(a.energy[key], b.energy[key], rtol=1e-12, atol=0.0), key


def test_compiled_finish_is_the_default_with_the_lumped_mass():
    md = _block("segment")
    cd = integrator_module.CentralDifference(md.zone_forces, md.mass, md.fixed, md.prescribed,
                                             md.loads, md.contacts, md.energy)
    assert cd.compiled


def test_round_gap_is_the_numpy_gap():
    rng = np.random.default_rng(3)
    for dim in (2, 3):
        x, c = rng.normal(size=(200, dim)), rng.normal(size=dim)
        x[0] = c  # a point at the centre: unit direction 0 / 1
        g0, n0 = _radial_gap(x - c, 0.7)
        g1, n1 = _round_gap(x, c, 0.7)
        assert np.array_equal(g0, g1) and np.array_equal(n0, n1)


def test_row_kernels_are_scipy_products():
    rng = np.random.default_rng(4)
    A = sp.random(30, 90, density=0.1, random_state=4, format="csr")
    cols = np.sort(rng.choice(400, 90, replace=False))
    d = rng.normal(size=(400, 2))
    assert np.array_equal(A @ d[cols], _rows_times(A.indptr, A.indices, A.data, d, cols))
    At = A.T.tocsr()
    fc = rng.normal(size=(30, 2))
    f0 = rng.normal(size=(400, 2))
    f1 = f0.copy()
    f0[cols] += At @ fc
    _spread_rows(At.indptr, At.indices, At.data, fc, cols, f1)
    assert np.array_equal(f0, f1)


def _numpy_correction(g, n, v_trial, vt, inv_mass, nodes, mu, dt_mid, dt, f, a):
    """The node-by-node kinematic correction in numpy (reference)."""
    on = g < 0
    fc = np.zeros_like(v_trial)
    im = inv_mass[nodes[on]]
    no = n[on]
    nf2 = np.sum(no * no * im, axis=1)
    ok = nf2 > 0
    lam = np.where(ok, -g[on] / (dt_mid * dt * np.where(ok, nf2, 1.0)), 0.0)
    fn = lam[:, None] * no
    if mu > 0:
        vrel = v_trial[on] + dt_mid * fn * im - vt
        vtan = vrel - np.sum(vrel * no, axis=1)[:, None] * no
        with np.errstate(divide="ignore", invalid="ignore"):
            ft = -np.where(im > 0, vtan / (dt_mid * im), 0.0)
        fn = fn + stick_slip(ft, no, mu * lam)
    fc[on] = fn
    f[nodes] += fc
    a[nodes] += fc * inv_mass[nodes]
    return fc


@pytest.mark.parametrize("dim, mu", [(2, 0.0), (2, 0.3), (3, 0.2), (3, 5.0)])
def test_nodal_correction_is_the_numpy_formula(dim, mu):
    rng = np.random.default_rng(dim + int(10 * mu))
    nn, nc = 50, 20
    nodes = np.sort(rng.choice(nn, nc, replace=False))
    g = rng.normal(size=nc)
    n = rng.normal(size=(nc, dim))
    n /= np.linalg.norm(n, axis=1)[:, None]
    inv_mass = rng.uniform(0.5, 2.0, size=(nn, dim))
    inv_mass[nodes[:3], 0] = 0.0  # fixed components
    v_trial, vt = rng.normal(size=(nc, dim)), rng.normal(size=dim)
    f0, a0 = rng.normal(size=(nn, dim)), rng.normal(size=(nn, dim))
    f1, a1 = f0.copy(), a0.copy()
    fc0 = _numpy_correction(g, n, v_trial, vt, inv_mass, nodes, mu, 1e-3, 1.1e-3, f0, a0)
    fc1 = nodal_correction(g, n, v_trial, vt, inv_mass, nodes, mu, 1e-3, 1.1e-3, f1, a1)
    assert (g < 0).sum() > 3
    assert np.allclose(fc0, fc1, rtol=1e-14, atol=0.0)
    assert np.allclose(f0, f1, rtol=1e-14, atol=1e-300)
    assert np.allclose(a0, a1, rtol=1e-14, atol=1e-300)


def test_plane_contact_unchanged_by_the_compiled_gap():
    """A plane tool keeps its numpy gap; a circle's compiled gap agrees with it
    where the two coincide locally (the lowest point of a large circle)."""
    x = np.array([[0.0, -1e-3], [0.0, 2e-3]])
    gp, _ = RigidPlane([0.0, 0.0], [0.0, 1.0]).gap(x)
    gc, _ = RigidCircle([0.0, -1e6], 1e6).gap(x)
    assert np.allclose(gp, gc, atol=1e-9)
