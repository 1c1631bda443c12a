"""The fused force kernels (explicit/force.py): the scalar hot paths against the
generic kernel, the kernel against operator products."""
import numpy as np
import pytest
import skfem
from skfem.models.elasticity import linear_elasticity

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    J2Plasticity,
    LinearElastic,
    Model,
    NeoHookean,
    StVenantKirchhoff,
)
from skfem_meshfree.explicit.force import internal_force, internal_force_plane
from skfem_meshfree.explicit.materials import initial_history
from skfem_meshfree.operators import gradient_operators
from skfem_meshfree.tables import point_table

from ..helpers import make_mesh, with_zones
from .common import _taylor, bases_of, vec


def test_plane_kernel_equals_generic_kernel():
    """The scalar plane-strain hot path gives the generic 3 x 3 kernel's forces,
    history and von Mises stress (1e-12), for every law, with and without F-bar."""
    m = make_mesh("quad", 6, 0.2, 2)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    rng = np.random.default_rng(0)
    d = 0.01 * rng.standard_normal((m.nvertices, 2)) + 0.1 * np.c_[m.p[1], -0.5 * m.p[0]]
    for mat in [LinearElastic(1e3, 0.3), StVenantKirchhoff(1e3, 0.3), NeoHookean(1e3, 0.3),
                J2Plasticity(1e3, 0.3, 5.0, 10.0)]:
        for fbar in (False, True):
            t = point_table(b)
            out = []
            for kern in (internal_force, internal_force_plane):
                h = initial_history(t.npoints)
                vm = np.zeros(t.npoints)
                f = np.zeros((m.nvertices, 2))
                for k in range(3):  # a loading path, so that history matters
                    f[:] = 0
                    kern(d * (1 + 0.3 * k), t.ptr, t.nodes, t.grad, t.dx, t.nq, mat.kind,
                         mat.params(), h, vm, fbar, False, f)
                out.append((f, h, vm))
            assert np.abs(out[0][0] - out[1][0]).max() < 1e-12 * np.abs(out[0][0]).max()
            assert np.abs(out[0][1] - out[1][1]).max() < 1e-12
            assert np.abs(out[0][2] - out[1][2]).max() < 1e-12 * out[0][2].max()


def test_fused_force_equals_operator_products():
    """f_int of the fused kernel = sum_d B_d^T (P[:, d] dx) with the sparse
    operators, and at small strain = K u of asm(linear_elasticity)."""
    m = with_zones(make_mesh("quad", 6, 0.2, 4))
    bases = bases_of(m, "quad", "coupled")
    mat = LinearElastic(E=1.0, nu=0.3)
    model = Model(bases, material=mat, density=1.0)
    rng = np.random.default_rng(1)
    u = 1e-3 * rng.standard_normal((m.nvertices, 2))
    f = model.internal_force(u)
    # operator form, point by point
    fo = np.zeros_like(f)
    for t in model.tables:
        B = gradient_operators(t)
        H = np.stack([np.stack([B[d] @ u[:, c] for d in range(2)], axis=1)
                      for c in range(2)], axis=1)  # (npts, c, d)
        eps = 0.5 * (H + H.transpose(0, 2, 1))
        tr = eps[:, 0, 0] + eps[:, 1, 1]
        P = mat.lam * tr[:, None, None] * np.eye(2) + 2 * mat.mu * eps
        for c in range(2):
            fo[:, c] += sum(B[d].T @ (P[:, c, d] * t.dx) for d in range(2))
    assert np.abs(f - fo).max() < 1e-12 * np.abs(f).max()
    K = skfem.asm(linear_elasticity(mat.lam, mat.mu), bases)
    uf = np.zeros(model.N)
    uf[model.dofs.T] = u
    assert np.abs(K @ uf - model.to_vector(f)).max() < 1e-12 * np.abs(f).max()


def test_point_table_keeps_point_cells():
    """Each point of a meshfree table lies in the element it names."""
    m = with_zones(make_mesh("quad", 6, 0.3, 5))
    for integration in ("lbi", "gauss", "scni"):
        mf = MeshfreeBasis(m, vec("quad"), elements="mf", integration=integration,
                           intorder=3 if integration == "gauss" else None)
        t = point_table(mf)
        assert np.all(np.isin(t.cell, mf.tind))
        X = mf.mapping.invF(t.x.T[:, :, None], tind=t.cell)[:, :, 0]
        assert X.min() > -1e-9 and X.max() < 1 + 1e-9
        assert len(np.unique(t.group)) * t.nq == t.npoints


def _kernels_agree(m, bases, mats, steps=3, amp=0.1):
    """Generic 3 x 3 kernel against the 2D / 3D scalar one along a loading
    path: the largest difference of forces, history and von Mises stress, and
    of the cells' frequency proxies."""
    from skfem_meshfree.explicit.force import gamma_table, internal_force_solid
    dim = m.dim()
    fast = internal_force_plane if dim == 2 else internal_force_solid
    rng = np.random.default_rng(0)
    shear = np.c_[m.p[1], -0.5 * m.p[0]] if dim == 2 else \
        np.c_[m.p[1], -0.5 * m.p[0], 0.3 * m.p[2] - 0.2 * m.p[0]]
    d = 0.01 * rng.standard_normal((m.nvertices, dim)) + amp * shear
    worst, worst_proxy = 0.0, 0.0
    for b in bases:
        t = point_table(b)
        gam = gamma_table(t.ptr, t.grad)
        for mat in mats:
            for fbar in (False, True):
                out = []
                for kern in (internal_force, fast):
                    h = initial_history(t.npoints)
                    vm = np.zeros(t.npoints)
                    om = np.zeros(t.npoints // t.nq)
                    f = np.zeros((m.nvertices, dim))
                    for k in range(steps):  # a loading path, so that history matters
                        f[:] = 0
                        assert kern(d * (1 + 0.3 * k), t.ptr, t.nodes, t.grad, t.dx, t.nq,
                                    mat.kind, mat.params(), h, vm, fbar, False, f, gam,
                                    om) == -1
                    out.append((f, h, vm, om))
                (f0, h0, v0, o0), (f1, h1, v1, o1) = out
                err = max(np.abs(f0 - f1).max() / np.abs(f0).max(), np.abs(h0 - h1).max(),
                          np.abs(v0 - v1).max() / v0.max())
                worst = max(worst, err)
                worst_proxy = max(worst_proxy, np.abs(o0 - o1).max() / o0.max())
    return worst, worst_proxy


def test_solid_kernel_equals_generic_kernel():
    """The scalar 3D hot path (closed-form eigenvalues for J2, fused
    multiply-adds) gives the generic 3 x 3 kernel's forces, history and von
    Mises stress, for every law, with and without F-bar, FE and meshfree points
    (1e-12; measured 1e-14), and its frequency proxies (1e-8; measured 9e-10,
    Cardano's largest eigenvalue of a nearly isotropic cell mean)."""
    m = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 4)] * 3)
    e = vec("hex")
    bases = [skfem.Basis(m, e, intorder=3), MeshfreeBasis(m, e, support=2.0)]
    mats = [LinearElastic(1e3, 0.3), StVenantKirchhoff(1e3, 0.3), NeoHookean(1e3, 0.3),
            J2Plasticity(1e3, 0.3, 5.0, 10.0)]
    err, err_proxy = _kernels_agree(m, bases, mats)
    assert err < 1e-12 and err_proxy < 1e-8


def test_plane_kernel_proxies_equal_generic():
    """The plane-strain kernel's cell frequency proxies equal the generic
    kernel's (and its forces, as in test_plane_kernel_equals_generic_kernel)."""
    m = make_mesh("quad", 6, 0.2, 2)
    mats = [LinearElastic(1e3, 0.3), StVenantKirchhoff(1e3, 0.3), NeoHookean(1e3, 0.3),
            J2Plasticity(1e3, 0.3, 5.0, 10.0)]
    err, err_proxy = _kernels_agree(m, [skfem.Basis(m, vec("quad"), intorder=3)], mats)
    assert err < 1e-12 and err_proxy < 1e-12


@pytest.mark.parametrize("model", ["fe", "coupled"])
def test_taylor_bar_solid_kernel_equals_generic_over_steps(model, monkeypatch):
    """The Taylor bar's coarse level, 300 steps of impact (a fixed step, half the
    initial stable one: 14 us, into plastic flow): the run with the 3D scalar kernel
    and the run with the generic 3 x 3 kernel give the same displacements,
    internal forces and history (5e-10 relative; measured 2e-11, 9e-11, 8e-11)
    and von Mises stresses (5e-9 of the largest; measured 9e-10).  One call
    agrees to 1e-14; over the steps the rounding difference (Jacobi against
    closed-form eigenvalues) is amplified at points that just yield, where the
    plastic increment is (q - sigma_y) / (3 mu + H), a difference of nearly
    equal numbers."""
    from skfem_meshfree.explicit import zone_force
    from skfem_meshfree.explicit.force import ZoneKernels, zone_kernels
    out = []
    for generic in (False, True):
        if generic:  # every zone on the generic 3 x 3 kernel (one thread)
            monkeypatch.setattr(zone_force, "zone_kernels",
                                lambda mt, dim: ZoneKernels(internal_force, None, None))
        else:
            monkeypatch.setattr(zone_force, "zone_kernels", zone_kernels)
        tb, (m, bases, md) = _taylor(model)
        dt = 0.5 * md.stable_time_step()
        md.run(300 * dt, dt=dt, progress=False, reestimate_strain=None,
               reestimate_every=10 ** 9, record_every=10 ** 9)
        out.append((md.d.copy(), md.internal_force(), [h.copy() for h in md.hist],
                    [v.copy() for v in md.vm]))
    (d0, f0, h0, v0), (d1, f1, h1, v1) = out
    assert max(h[:, 6].max() for h in h0) > 0.3  # well into plastic flow
    assert np.abs(d0 - d1).max() < 5e-10 * np.abs(d0).max()
    assert np.abs(f0 - f1).max() < 5e-10 * np.abs(f0).max()
    for a, b, va, vb in zip(h0, h1, v0, v1):
        assert np.abs(a - b).max() < 5e-10 * np.abs(a).max()
        assert np.abs(va - vb).max() < 5e-9 * va.max()

