"""The one switch over the laws (materials/dispatch.py) and zone_kernels.

check_law refuses what no kernel runs; the numba switches refuse an unknown
law id instead of running another law; zone_kernels gives the cached switch
kernels for the built-in laws and kernels compiled for a user law, which on a
point table agree with the built-in law they clone (1D, 2D, 3D; threaded
stresses + scatter too).
"""
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    J2Plasticity,
    LinearElastic,
    Material,
    NeoHookean,
    StVenantKirchhoff,
)
from skfem_meshfree.explicit.force import (
    gamma_table,
    internal_force,
    internal_force_plane,
    internal_force_solid,
    node_table,
    plane_stresses,
    scatter_forces_nodes,
    scatter_solid_nodes,
    solid_stresses,
    zone_kernels,
)
from skfem_meshfree.explicit.materials import (
    LAWS,
    NSCRATCH,
    check_law,
    initial_history,
    point_stress,
    stress_at,
)
from skfem_meshfree.tables import point_table

from .test_user_law import NeoHookeClone

BUILTIN = [LinearElastic(1e3, 0.3), StVenantKirchhoff(1e3, 0.3), NeoHookean(1e3, 0.3),
           J2Plasticity(1e3, 0.3, 5.0, 10.0)]


def test_each_law_listed_once_with_its_id():
    assert sorted(LAWS) == [0, 1, 2, 3]
    for law_id, cls in LAWS.items():
        assert cls.law_id == law_id and cls.kind == law_id  # kind: alias
    assert len(set(LAWS.values())) == len(LAWS)


@pytest.mark.parametrize("mat", BUILTIN)
def test_builtin_laws_get_the_cached_switch_kernels(mat):
    assert zone_kernels(mat, 1) == (internal_force, None, None)
    assert zone_kernels(mat, 2) == (internal_force_plane, plane_stresses, scatter_forces_nodes)
    assert zone_kernels(mat, 3) == (internal_force_solid, solid_stresses, scatter_solid_nodes)


class NoLaw(Material):
    """A subclass that declares no law."""


class NotJitted(Material):
    @staticmethod
    def stress(prm, F, hist, probe, P):
        return 0.0


@pytest.mark.parametrize("bad, match", [
    (Material(1.0, 0.3), "Material declares no material law"),
    (NoLaw(1.0, 0.3), "NoLaw declares no material law"),
    (NotJitted(1.0, 0.3), "NotJitted.stress must be a numba.njit function"),
    ("steel", "is not a Material"),
])
def test_check_law_refuses(bad, match):
    with pytest.raises(TypeError, match=match):
        check_law(bad)
    with pytest.raises(TypeError, match=match):
        zone_kernels(bad, 2)


def test_model_refuses_the_base_class():
    """Model construction refuses a material no kernel runs (H-run calls
    check_law in Model.__init__; before, the base class ran J2 / neo-Hooke)."""
    from skfem_meshfree.explicit import Model
    m = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, 3)] * 2)
    b = skfem.Basis(m, skfem.ElementVector(skfem.ElementQuad1()))
    with pytest.raises((TypeError, ValueError)):
        md = Model([b], material=Material(1.0, 0.3), density=1.0)
        md.internal_force(np.full((m.nvertices, 2), 0.01), probe=True)


def test_switches_refuse_an_unknown_law_id():
    """No switch ends in another law: an unknown id raises."""
    F = np.eye(3) * 1.1
    with pytest.raises(ValueError, match="unknown material law id"):
        point_stress(-1, BUILTIN[3].params(), F, initial_history(1)[0], False,
                     np.empty((3, 3)), np.empty((NSCRATCH, 3, 3)))
    m = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, 3)] * 2)
    t = point_table(skfem.Basis(m, skfem.ElementVector(skfem.ElementQuad1())))
    d = np.zeros((m.nvertices, 2))
    for kern in (internal_force, internal_force_plane):
        with pytest.raises(ValueError, match="unknown material law id"):
            kern(d, t.ptr, t.nodes, t.grad, t.dx, t.nq, 7, BUILTIN[0].params(),
                 initial_history(t.npoints), np.zeros(t.npoints), False, True,
                 np.zeros((m.nvertices, 2)))


def test_stress_at_runs_a_user_law():
    F = np.array([[1.2, 0.1, 0.0], [0.05, 0.9, 0.02], [0.0, 0.03, 1.05]])
    a = stress_at(NeoHookean(1e3, 0.3), F)[0]
    b = stress_at(NeoHookeClone(1e3, 0.3), F)[0]
    assert np.abs(a - b).max() < 1e-12 * np.abs(a).max()


def _run(kernels, mat, t, d, fbar, nnodes, dim, threaded, steps=3):
    h, vm = initial_history(t.npoints), np.zeros(t.npoints)
    gam, om = gamma_table(t.ptr, t.grad), np.zeros(t.npoints // t.nq)
    f = np.zeros((nnodes, dim))
    for k in range(steps):  # a loading path
        f[:] = 0
        args = (d * (1 + 0.3 * k), t.ptr, t.nodes, t.grad, t.dx, t.nq, mat.law_id,
                mat.params(), h, vm, fbar, False)
        if threaded:
            Pw = np.empty((t.npoints, dim * dim))
            ncell = t.npoints // t.nq
            half = ncell // 2
            for lo, hi in ((0, half), (half, ncell)):
                assert kernels.stresses(*args, lo, hi, Pw, gam, om) < 0
            tptr, tent, tpt = node_table(t.ptr, t.nodes, nnodes)
            kernels.scatter(Pw, tptr, tent, tpt, t.grad, f, 0, nnodes)
        else:
            assert kernels.fused(*args, f, gam, om) < 0
    return f, vm, om


def _table(dim):
    if dim == 1:
        m, e = skfem.MeshLine.init_tensor(np.linspace(0, 1, 7)), skfem.ElementLineP1()
    elif dim == 2:
        m, e = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, 5)] * 2), skfem.ElementQuad1()
    else:
        m, e = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 3)] * 3), skfem.ElementHex1()
    e = skfem.ElementVector(e)
    rng = np.random.default_rng(1)
    d = 0.02 * rng.standard_normal((m.nvertices, dim)) + 0.1 * m.p.T[:, ::-1]
    return m, [point_table(skfem.Basis(m, e, intorder=3)),
               point_table(MeshfreeBasis(m, e, support=2.0))], d


@pytest.mark.parametrize("dim", [pytest.param(1, marks=pytest.mark.slow), 2,
                                 pytest.param(3, marks=pytest.mark.slow)])
def test_user_law_kernels_agree_with_the_builtin_law(dim):
    """NeoHookeClone's kernels (generic 3 x 3 update, compiled for it) give the
    built-in NeoHookean's forces, von Mises stresses and cell proxies (1e-12),
    FE and meshfree points, with and without F-bar, fused and threaded."""
    m, tables, d = _table(dim)
    ref, new = NeoHookean(1e3, 0.3), NeoHookeClone(1e3, 0.3)
    kr, kn = zone_kernels(ref, dim), zone_kernels(new, dim)
    for t in tables:
        for fbar in (False, True):
            for threaded in ((False, True) if dim > 1 else (False,)):
                a = _run(kr, ref, t, d, fbar, m.nvertices, dim, threaded)
                b = _run(kn, new, t, d, fbar, m.nvertices, dim, threaded)
                for x, y in zip(a, b):
                    assert np.abs(x - y).max() <= 1e-12 * np.abs(x).max()
