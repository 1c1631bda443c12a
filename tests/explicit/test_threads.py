"""The threaded internal force (explicit/zone_force.py): bitwise the one-thread force."""
import numpy as np
import pytest
import skfem

from skfem_meshfree.explicit import (
    InvertedElementError,
    J2Plasticity,
    Model,
    StVenantKirchhoff,
)

from ..helpers import make_mesh
from .common import bases_of, vec


def _threaded_run(monkeypatch, threads, dim, model, t_end):
    """A J2 block (F-bar) with an initial shearing velocity, run with
    ``threads`` threads and the threaded force from any size on."""
    import skfem_meshfree.explicit.zone_force as M
    monkeypatch.setattr(M, "THREADED_FORCE_POINTS", 0)
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", str(threads))
    m = make_mesh("quad", 8, 0.2, 2) if dim == 2 else \
        skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 5)] * 3)
    bases = bases_of(m, "quad" if dim == 2 else "hex", model)
    md = Model(bases, material=J2Plasticity(1e3, 0.3, 5.0, 10.0), density=1.0)
    nd = bases[0].nodal_dofs
    md.fix(nd[:, np.isclose(bases[0].mesh.p[1], 0.0)].ravel(), displacement=0.0)
    v = np.zeros(md.N)
    v[nd[0]] = 0.5 * bases[0].mesh.p[1]
    md.set_initial_velocity(v)
    r = md.run(t_end, progress=False)
    plans = [zf.plan for zf in md.zone_forces]
    return md, r, plans


@pytest.mark.parametrize("dim, model", [(2, "fe"), (2, "coupled"), (3, "fe"), (3, "mf")])
def test_threaded_force_is_the_one_thread_force_bitwise(monkeypatch, dim, model):
    """The internal force in threads (stresses by ranges of cells, the scatter
    by ranges of nodes over the transposed table) gives the one-thread state
    to the last bit, with 2 and 3 threads: displacements, plastic history,
    von Mises stress and the energies of a plastic run."""
    runs = [_threaded_run(monkeypatch, n, dim, model, 0.3) for n in (1, 2, 3)]
    (md1, r1, p1) = runs[0]
    assert all(p is None for p in p1)  # one thread: the fused kernels
    for md, r, plans in runs[1:]:
        assert all(p is not None for p in plans)
        assert r.steps == r1.steps > 10
        np.testing.assert_array_equal(md.d, md1.d)
        for a, b in zip(md.hist, md1.hist):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(md.vm, md1.vm):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(r.energy["internal"], r1.energy["internal"])
    assert max(h.max() for h in md1.hist) > 0  # it did yield


def test_threaded_force_finds_the_same_inverted_point(monkeypatch):
    """An inverted element found in threads is the one found in one thread
    (the first in order), at the same time."""
    import skfem_meshfree.explicit.zone_force as M
    monkeypatch.setattr(M, "THREADED_FORCE_POINTS", 0)
    found = []
    for threads in (1, 2):
        monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", str(threads))
        m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
        b = skfem.Basis(m, vec("quad"), intorder=3)
        md = Model([b], material=StVenantKirchhoff(E=1.0, nu=0.3), density=1.0)
        md.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
        node = np.argmin((m.p[0] - 0.5) ** 2 + (m.p[1] - 1.0) ** 2)
        md.fix(b.nodal_dofs[1, [node]], velocity=-0.2)
        with pytest.raises(InvertedElementError) as err:
            md.run(10.0, progress=False)
        found.append((err.value.time, err.value.cell, err.value.point))
    assert found[0] == found[1]


def test_threaded_force_from_user_threads_and_a_forked_child(monkeypatch):
    """Forces asked for from two user threads at once are each right (the
    zone's buffer is taken in turn), and a forked child, which has none of
    the parent's threads, makes its own pool instead of waiting forever."""
    import multiprocessing
    import threading

    import skfem_meshfree.explicit.zone_force as M
    monkeypatch.setattr(M, "THREADED_FORCE_POINTS", 0)
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", "2")
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 13), np.linspace(0, 1, 13))

    def model():
        return Model([skfem.Basis(m, vec("quad"), intorder=3)],
                     material=StVenantKirchhoff(E=1.0, nu=0.3), density=1.0)
    rng = np.random.default_rng(1)
    ds = [0.01 * rng.standard_normal((m.nvertices, 2)) for _ in range(4)]
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", "1")
    md = model()
    ref = [md.internal_force(md.coefficients(d)) for d in ds]  # the plan is made here...
    assert md.zone_forces[0].plan is None
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", "2")  # ...and here, threaded
    md = model()
    assert md.zone_forces[0].plan is not None
    wrong = []

    def work(k):
        for _ in range(30):
            i = (k + _) % 4
            if not np.array_equal(md.internal_force(md.coefficients(ds[i])), ref[i]):
                wrong.append(i)
    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wrong == []
    ctx = multiprocessing.get_context("fork")
    p = ctx.Process(target=md.internal_force, args=(md.coefficients(ds[0]),))
    p.start()
    p.join(60)
    alive = p.is_alive()
    if alive:
        p.kill()
    assert not alive and p.exitcode == 0


@pytest.mark.parametrize("env, expect", [(None, 1), ("1", 1), ("3", 3), ("0", None),
                                         ("two", None)])
def test_force_threads_setting(monkeypatch, env, expect):
    """The force runs in one thread unless SKFEM_MESHFREE_FORCE_THREADS asks
    for more; a bad value is refused, naming the variable."""
    from skfem_meshfree.explicit.model import force_threads
    if env is None:
        monkeypatch.delenv("SKFEM_MESHFREE_FORCE_THREADS", raising=False)
    else:
        monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", env)
    if expect is None:
        with pytest.raises(ValueError, match="SKFEM_MESHFREE_FORCE_THREADS"):
            force_threads()
    else:
        assert force_threads() == expect

