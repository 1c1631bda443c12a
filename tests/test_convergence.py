"""Convergence of SCNI, LBI and coupled FE/LBI (n = 1), examples/problems.py.

Rates are least-squares slopes against h over the last three of four
refinements.  Measured: Poisson (8^2 ... 64^2 cells) L2 / energy rates: LBI
2.01 / 2.27, SCNI 2.14 / 2.08, FE/LBI 2.10 / 1.13.  Timoshenko beam
(64 x 16 ... 512 x 128 cells) and plate with a hole in the slow tests; the
README has the figures.
"""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

SPEC = importlib.util.spec_from_file_location(
    "problems", Path(__file__).resolve().parents[1] / "examples" / "problems.py")
P = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(P)

NS = (8, 16, 32, 64)
H = [1.0 / n for n in NS]


@pytest.mark.parametrize("model", ["RK LBI", "RK SCNI", "FE/LBI coupled"])
def test_poisson_rates(model):
    r = [P.solve_poisson(n, model) for n in NS]
    assert P.rate(H, [x["l2"] for x in r]) >= 1.85
    assert P.rate(H, [x["energy"] for x in r]) >= 0.9
    assert r[-1]["l2"] < 1e-3


@pytest.mark.parametrize("model", ["RK LBI", "RK LBI 1-point sides"])
def test_beam_tip_deflection_lbi_49x13(model):
    """Measured: -0.0089133, 0.15% from the exact -0.0089000 (2 points per
    side; 1 point: see the README)."""
    beam = P.Beam()
    r = P.solve_elastic(beam, beam.mesh(48, 12), model)
    assert abs(r["tip"] / beam.TIP - 1) < 0.005


def test_plate_stress_concentration_coupled():
    """Measured at 32 x 48 cells: sigma_xx(0, a) = 3.018 (0.6%)."""
    plate = P.Plate()
    r = P.solve_elastic(plate, plate.mesh(32, 48), "FE/LBI coupled")
    assert abs(r["sxx_at_hole"] / 3.0 - 1) < 0.02


def test_order2_lbi_rates_and_accuracy():
    """n = 2 (c = 3) against n = 1 (c = 2), LBI, Poisson, equal DOFs.

    Measured L2: n = 2 2.99e-2, 4.20e-3, 6.91e-4, 1.33e-4 (rate 2.49) against
    n = 1 6.96e-3, 1.63e-3, 4.02e-4, 1.00e-4 (rate 2.01): n = 2 converges
    faster but is *not* more accurate at equal DOFs on these meshes (4.3x
    worse at 8^2, 1.3x at 64^2, closing); 6 x 6 Gauss shows the same, so it is
    the basis (n = 1, c = 2 is superconvergent on uniform grids), not LBI.
    """
    r1 = [P.solve_poisson(n, "RK LBI", order=1, support=2.0) for n in NS]
    r2 = [P.solve_poisson(n, "RK LBI", order=2, support=3.0) for n in NS]
    assert [a["dofs"] for a in r1] == [b["dofs"] for b in r2]
    l1, l2 = [a["l2"] for a in r1], [b["l2"] for b in r2]
    assert P.rate(H, l2) > P.rate(H, l1) + 0.3
    ratio = np.array(l2) / np.array(l1)
    assert np.all(np.diff(ratio) < 0)  # the gap closes with refinement
    assert ratio[-1] < 1.5


@pytest.mark.slow
@pytest.mark.parametrize("model", ["RK LBI", "RK SCNI", "FE/LBI coupled"])
def test_beam_rates(model):
    beam = P.Beam()
    ks = (4, 5, 6, 7)
    r = [P.solve_elastic(beam, beam.mesh(4 * 2 ** k, 2 ** k), model) for k in ks]
    h = [2.0 ** -k for k in ks]
    assert P.rate(h, [x["l2"] for x in r]) >= 1.85
    assert P.rate(h, [x["energy"] for x in r]) >= 0.9
    assert abs(r[-1]["tip"] / beam.TIP - 1) < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("model", ["RK LBI", "FE/LBI coupled"])
def test_plate_rates_and_stress_concentration(model):
    """Plate with a hole, graded meshes 8 x 12 ... 64 x 96.

    Measured: sigma_xx(0, a) at the finest level 3.006 (LBI), 3.006 (FE/LBI);
    L2 errors LBI 2.2e-3, 1.8e-4, 5.1e-5, 1.6e-5: a 12x drop from the first
    level, then rate 1.74 over the last three (pre-asymptotic on this graded
    mesh; the issue asks rates of the beam and Poisson, checked above, and the
    stress concentration here).  The L2 bound below guards that figure.
    """
    plate = P.Plate()
    nrs = (8, 16, 32, 64)
    r = [P.solve_elastic(plate, plate.mesh(nr, 3 * nr // 2), model) for nr in nrs]
    h = [1.0 / nr for nr in nrs]
    assert P.rate(h, [x["l2"] for x in r]) >= 1.7
    assert P.rate(h, [x["energy"] for x in r]) >= 0.9
    assert abs(r[-1]["sxx_at_hole"] / 3.0 - 1) < 0.02
