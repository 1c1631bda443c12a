"""DOF maps, the nodal transform and prescribed motion (explicit/kinematics.py)."""
import numpy as np
import pytest

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit.kinematics import (
    DofMap,
    NodalMap,
    Prescribed,
    dof_array,
    prescribe_half,
    smooth_ramp,
)

from ..helpers import make_mesh
from .common import vec


def test_dof_map_round_trip():
    m = make_mesh("quad", 3)
    mf = MeshfreeBasis(m, vec("quad"), support=2.0)
    dm = DofMap(np.asarray(mf.nodal_dofs), mf.N)
    x = np.arange(mf.N, dtype=float)
    np.testing.assert_array_equal(dm.from_nodes(dm.to_nodes(x, "x")), x)
    node, comp = dm.node_comp(np.array([mf.nodal_dofs[1, 2]]))
    assert (node[0], comp[0]) == (2, 1)
    with pytest.raises(ValueError, match="length N"):
        dm.to_nodes(x[:-1], "x")
    with pytest.raises(ValueError, match="DOF indices"):
        dof_array([mf.N], mf.N)


def test_nodal_map_inverts():
    """coefficients(nodal(d)) = d, identity off the particles."""
    m = make_mesh("quad", 5, 0.2)
    mf = MeshfreeBasis(m, vec("quad"), support=2.0)
    nm = NodalMap([mf], m.nvertices)
    assert len(nm.particles) and not nm.is_particle.flags.writeable
    d = np.random.default_rng(0).standard_normal((m.nvertices, 2))
    assert np.abs(nm.coefficients(nm.nodal(d)) - d).max() < 1e-12
    off = ~nm.is_particle
    np.testing.assert_array_equal(nm.nodal(d)[off], d[off])


def test_prescribed_half_step_and_ramp():
    d = np.zeros((3, 2))
    pd = Prescribed(np.array([0]), np.array([1]), "displacement", lambda t: 2.0 * t)
    pv = Prescribed(np.array([2]), np.array([0]), "velocity", 3.0)
    v = np.zeros((3, 2))
    prescribe_half([pd, pv], v, d, 1.0, 0.5)
    assert v[0, 1] == pytest.approx(2.0 * 1.5 / 0.5) and v[2, 0] == 3.0
    r = smooth_ramp(2.0, 5.0)
    assert r(0.0) == 0.0 and r(2.0) == pytest.approx(5.0) and r(9.0) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="duration"):
        smooth_ramp(0.0)
