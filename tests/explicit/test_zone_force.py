"""The internal force of one zone (explicit/zone_force.py)."""
import numpy as np
import pytest
import skfem

from skfem_meshfree.explicit import InvertedElementError, NeoHookean, StVenantKirchhoff
from skfem_meshfree.explicit.zone_force import ZoneForce, internal_force_into
from skfem_meshfree.tables import point_table

from .common import vec


def _zone(material, n=4):
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    b = skfem.Basis(m, vec("quad"), intorder=3)
    return m, ZoneForce(0, b, point_table(b), material, False, m.nvertices, 2)


def test_force_probe_and_history():
    """probe=True leaves history and von Mises stress untouched; a real force
    writes them; the force is the same either way for an elastic law."""
    m, zf = _zone(NeoHookean(1.0, 0.3))
    rng = np.random.default_rng(0)
    d = 0.02 * rng.standard_normal((m.nvertices, 2))
    f_probe, f = np.zeros_like(d), np.zeros_like(d)
    zf.force(d, f_probe, True, 0.0)
    assert np.all(zf.vm == 0.0)
    internal_force_into([zf], d, f, False, 0.0)
    assert zf.vm.max() > 0.0
    np.testing.assert_array_equal(f, f_probe)


def test_proxies_are_made_by_the_first_monitored_force(monkeypatch):
    monkeypatch.setenv("SKFEM_MESHFREE_FORCE_THREADS", "1")
    m, zf = _zone(StVenantKirchhoff(1.0, 0.3))
    d = np.zeros((m.nvertices, 2))
    f = np.zeros_like(d)
    zf.force(d, f, True, 0.0)
    assert zf.proxies is None and zf.plan is None  # one thread: the fused kernel
    zf.force(d, f, False, 0.0, monitor=True)  # (a probe force gives none)
    om = zf.proxies
    assert om.shape == (m.nelements,) and np.all(om > 0)
    first = om.copy()
    zf.force(0.1 * np.c_[m.p[0], m.p[1]], f, False, 0.0, monitor=True)
    assert zf.proxies is om and not np.array_equal(om, first)  # updated in place


def test_inverted_element_names_zone_cell_point():
    m, zf = _zone(StVenantKirchhoff(1.0, 0.3))
    d = np.zeros((m.nvertices, 2))
    node = np.argmin((m.p[0] - 0.5) ** 2 + (m.p[1] - 0.5) ** 2)
    d[node, 1] = -1.0  # the centre node pushed through its cells
    with pytest.raises(InvertedElementError, match="det F <= 0") as err:
        zf.force(d, np.zeros_like(d), True, 1.5)
    e = err.value
    assert e.time == 1.5 and e.zone == 0 and node in m.t[:, e.cell]
    assert zf.table.cell[e.point] == e.cell and np.allclose(e.x, zf.table.x[e.point])
