"""Stability: spectra of the free elastic stiffness (examples/stability.py).

Measured (docs/stability.md): LBI has exactly the three rigid modes and its ten
lowest nonzero generalized eigenvalues are within 3% of the 9 x 9 Gauss
reference for every case (n = 1, c = 1.5, 2, 3; n = 2, c = 2.5, 3; 11 x 11 and
21 x 21 nodes), with no spurious mode.  SCNI also has three zero eigenvalues
but spurious low-energy modes: 35 (11 x 11) and 20 (21 x 21) at n = 1,
c = 1.5, lowest ratio 0.35; 2-6 at c = 2-3 or n = 2, none at 21 x 21 with
c = 3.  Scalar Laplacian, 21 x 21, c = 2: no eigenvalue below 0.9 pi^2 for
Gauss, LBI *and* SCNI here (a SCNI prototype elsewhere showed about 20; this one
does not reproduce that, see docs/integration.md).
"""
import numpy as np
import pytest
import scipy.linalg as sl
import skfem
from skfem.models.poisson import laplace

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.mass import consistent_mass

from .helpers import load_example

stab = load_example("stability")


def check_lbi(n, order, c, segment_points=2):
    r = stab.compare(n, order, c, "lbi", segment_points)
    assert r["zero_eigenvalues"] == 3
    assert 0.95 <= r["ratio_min"] and r["ratio_max"] <= 1.05
    assert r["spurious_modes"] == 0


@pytest.mark.parametrize("order, c", stab.CASES)
def test_lbi_is_stable_11(order, c):
    check_lbi(11, order, c)


@pytest.mark.parametrize("order, c", stab.CASES)
def test_lbi_with_midpoint_side_rule_is_stable_11(order, c):
    """segment_points=1: measured lowest ten within 3.3% of the reference."""
    check_lbi(11, order, c, segment_points=1)


@pytest.mark.slow
@pytest.mark.parametrize("order, c", stab.CASES)
def test_lbi_is_stable_21(order, c):
    check_lbi(21, order, c)


def test_scni_has_spurious_low_energy_modes_with_small_supports():
    small = stab.compare(11, 1, 1.5, "scni")
    large = stab.compare(11, 1, 3.0, "scni")
    assert small["zero_eigenvalues"] == 3 and large["zero_eigenvalues"] == 3
    assert small["spurious_modes"] >= 20 and small["ratio_min"] < 0.5
    assert large["spurious_modes"] <= 3 and large["ratio_min"] > 0.8


def test_laplacian_low_spectrum():
    g = np.linspace(0, 1, 21)
    m = skfem.MeshQuad1.init_tensor(g, g)
    for scheme, kw in [("gauss", {"intorder": 7}), ("lbi", {}), ("scni", {})]:
        b = MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=2.0,
                          integration=scheme, boundary="interface", **kw)
        lam = sl.eigh(skfem.asm(laplace, b).toarray(), consistent_mass(b).toarray(),
                      eigvals_only=True)
        assert abs(lam[0]) < 1e-8
        assert np.sum(lam[1:] < 0.9 * np.pi ** 2) == 0, scheme
        assert np.isclose(lam[1], np.pi ** 2, rtol=0.01), scheme
