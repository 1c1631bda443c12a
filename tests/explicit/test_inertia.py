"""The explicit mass (explicit/inertia.py): lumped and consistent against
skfem_meshfree.mass, mass scaling."""
import numpy as np
import pytest
import skfem

from skfem_meshfree.explicit import (
    LinearElastic,
    Model,
)
from skfem_meshfree.mass import consistent_mass, lumped_mass

from ..helpers import make_mesh
from .common import bases_of, vec


@pytest.mark.parametrize("model", ["fe", "mf", "coupled"])
def test_mass_matches_package_mass(model):
    """Lumped (eq. 19) and consistent (eq. 12) mass from the point tables equal
    skfem_meshfree.mass (1e-13)."""
    m = make_mesh("quad", 6, 0.2, 3)
    bases = bases_of(m, "quad", model)
    ml = Model(bases, material=LinearElastic(1.0, 0.3), density=2.5)
    assert np.abs(ml.to_vector(np.c_[ml.lumped, ml.lumped]) -
                  lumped_mass(bases, rho=2.5)).max() < 1e-13
    mc = Model(bases, material=LinearElastic(1.0, 0.3), density=2.5, mass="consistent")
    Ms = consistent_mass([skfem.Basis(b.mesh, vec("quad").elem, elements=b.tind, intorder=3)
                          if not hasattr(b, "particles") else b.with_element(vec("quad").elem)
                          for b in bases], rho=2.5)
    assert abs(mc.Mc - Ms).max() < 1e-13


def test_mass_scaling_reported():
    """mass_scale multiplies the density: the stable step grows by its square
    root and the added mass is reported."""
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    m1 = Model([b], material=LinearElastic(1.0, 0.3), density=2.0)
    m4 = Model([b], material=LinearElastic(1.0, 0.3), density=2.0, mass_scale=4.0)
    assert m4.stable_time_step() == pytest.approx(2 * m1.stable_time_step(), rel=1e-3)
    assert m4.added_mass == pytest.approx(3 * 2.0 * 1.0, rel=1e-12)  # area 1, density 2
    r = m4.run(5 * m4.stable_time_step(), progress=False)
    assert r.added_mass == m4.added_mass



def test_consistent_solve_follows_the_fixed_dofs():
    """The consistent mass keeps a factorization per set of fixed DOFs: DOFs fixed
    after a first solve get zero acceleration, and the free ones the solve of the
    reduced system."""
    m = make_mesh("quad", 4)
    b = skfem.Basis(m, vec("quad"), intorder=3)
    mc = Model([b], material=LinearElastic(1.0, 0.3), density=1.0, mass="consistent")
    r = np.random.default_rng(0).standard_normal((m.nvertices, 2))
    fixed = np.zeros((m.nvertices, 2), dtype=bool)
    a0 = mc.mass.solve(r, fixed)
    fixed[m.boundary_nodes(), 0] = True
    a1 = mc.mass.solve(r, fixed)
    assert np.all(a1[fixed] == 0.0) and np.abs(a0[fixed]).max() > 0
    free = ~fixed[:, 0]
    M = mc.Mc.tocsr()[free][:, free].toarray()
    assert np.abs(M @ a1[free, 0] - r[free, 0]).max() < 1e-10
