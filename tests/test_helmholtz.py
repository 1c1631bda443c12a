"""The paper's Helmholtz example (figures 2 and 3) as measured assertions.

Errors are maximum nodal errors divided by max|u| (8-point Gauss per cell,
the figure scheme).  Measured, 12 particles: k = 1: 0.0012 / 0.0160 (order 1,
consistent / lumped), 0.0002 / 0.0007 (order 2); k = 3: 0.036 / 0.255
(order 1), 0.0046 / 0.038 (order 2).  In absolute terms these are the
independent check's 0.002, 0.027, 0.038, 0.27 and 0.04 (of the method notes).

Margins: each bound sits at least 20% away from the measured value (k = 1
lumped, 0.016 against 2%, is the tightest), so a real change of the method
trips them and round-off does not.
"""
import numpy as np
import pytest
import skfem

from skfem_meshfree import InconsistentMomentError, MeshfreeBasis

from .helpers import load_example

hh = load_example("helmholtz_1d")


@pytest.fixture(scope="module")
def runs():
    return {(r["k"], r["order"], r["mass"]): r for r in hh.paper_runs()}


def test_k1_all_runs_within_two_percent(runs):
    for order in (1, 2):
        for mass in ("consistent", "lumped"):
            assert runs[1.0, order, mass]["max_nodal_error"] < 0.02


def test_k3_order1_lumped_loses_accuracy(runs):
    c = runs[3.0, 1, "consistent"]["max_nodal_error"]
    lmp = runs[3.0, 1, "lumped"]["max_nodal_error"]
    assert c < 0.05
    assert lmp >= 3.0 * c


def test_k3_order2_wins_lumped_accuracy_back(runs):
    assert (2.0 * runs[3.0, 2, "lumped"]["max_nodal_error"]
            <= runs[3.0, 1, "lumped"]["max_nodal_error"])


def test_matches_the_independent_check(runs):
    """The independent check's 8-point Gauss figures (absolute max nodal error)."""
    ref = {(1.0, 1, "consistent"): 0.002, (1.0, 1, "lumped"): 0.027,
           (3.0, 1, "consistent"): 0.035, (3.0, 1, "lumped"): 0.28,
           (3.0, 2, "lumped"): 0.04}
    for key, val in ref.items():
        assert abs(runs[key]["max_nodal_error_abs"] - val) < 0.15 * val, key


@pytest.mark.parametrize("n", [100, 200])
def test_many_particles_converge_below_half_a_percent(n):
    for r in hh.paper_runs(n_particles=n):
        assert r["max_nodal_error"] < 0.005, r


def test_order2_uses_the_transformation_because_the_library_refuses(runs):
    assert runs[3.0, 2, "lumped"]["bc"] == "transformation"
    assert runs[3.0, 1, "lumped"]["bc"] == "eq. 17"
    m = skfem.MeshLine1.init_tensor(np.linspace(0, 2.5, 12))
    with pytest.raises(InconsistentMomentError, match="support >="):
        MeshfreeBasis(m, skfem.ElementLineP1(), order=2, support=2.5, boundary="fe")


def test_example_writes_its_figures(tmp_path):
    res = hh.main(["--out", str(tmp_path), "--no-convergence"])
    for f in ("helmholtz_k1.png", "helmholtz_k3.png", "helmholtz_1d.json"):
        assert (tmp_path / f).stat().st_size > 0
    assert len(res["runs"]) == 8


@pytest.mark.slow
def test_convergence_study(tmp_path):
    conv = hh.convergence()
    for c in conv:
        assert c["max_nodal_error"][-1] < 0.005
        assert c["rate"] > 1.8
