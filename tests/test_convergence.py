"""Convergence of SCNI, LBI and coupled FE/LBI (n = 1), examples/problems.py.

Rates are least-squares slopes against h over the last three of four
refinements.  Measured: Poisson (8^2 ... 64^2 cells) L2 / energy rates: LBI
2.01 / 2.27, SCNI 2.14 / 2.08, FE/LBI 2.10 / 1.13 (with 1 point per sub-cell
side, ``segment_points=1``: 2.04 / 2.33, 2.19 / 2.08, 2.13 / 1.13).  Timoshenko beam
(64 x 16 ... 512 x 128 cells) and plate with a hole in the slow tests; the
figures are in docs/integration.md.
"""
import numpy as np
import pytest

from .helpers import load_example

P = load_example("problems")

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
    """Measured: -0.0089133, 0.15% from the exact -0.0089000 (1 point per
    sub-cell side: -0.0089137)."""
    beam = P.Beam()
    r = P.solve_elastic(beam, beam.mesh(48, 12), model)
    assert abs(r["tip"] / beam.TIP - 1) < 0.005


def test_plate_stress_concentration_coupled():
    """Measured at 32 x 48 cells: sigma_xx(0, a) = 3.018 (0.6%)."""
    plate = P.Plate()
    r = P.solve_elastic(plate, plate.mesh(32, 48), "FE/LBI coupled")
    assert abs(r["sxx_at_hole"] / 3.0 - 1) < 0.02


def test_order2_lbi_rates_and_accuracy():
    """n = 2 (c = 3) against n = 1 (c = 2), LBI, sin(pi x) sin(pi y), values on
    the FE boundary nodes by condense, equal DOFs.

    Measured L2: n = 2 2.99e-2, 4.20e-3, 6.91e-4, 1.33e-4 (rate 2.49) against
    n = 1 6.96e-3, 1.63e-3, 4.02e-4, 1.00e-4 (rate 2.01): n = 2 is *not* more
    accurate here (4.3x to 1.3x worse, closing), for two reasons that the next
    test removes: with n = 2 the
    particle functions do not vanish on the boundary, so values on the FE
    nodes alone are not a consistent boundary condition (test_facet.py), and
    n = 1, c = 2 is superconvergent on this symmetric solution (energy rate
    2.27 instead of 1).
    """
    r1 = [P.solve_poisson(n, "RK LBI", order=1, support=2.0) for n in NS]
    r2 = [P.solve_poisson(n, "RK LBI", order=2, support=3.0) for n in NS]
    assert [a["dofs"] for a in r1] == [b["dofs"] for b in r2]
    l1, l2 = [a["l2"] for a in r1], [b["l2"] for b in r2]
    assert P.rate(H, l2) > P.rate(H, l1) + 0.3
    ratio = np.array(l2) / np.array(l1)
    assert np.all(ratio > 1.0)  # n = 2 is worse here, at every level
    assert np.all(np.diff(ratio) < 0)  # but the gap closes with refinement


@pytest.mark.slow
def test_order2_lbi_beats_order1_with_nitsche():
    """u = exp(x) sin(2y) + x y^2, boundary values by Nitsche on every facet
    (MeshfreeFacetBasis), LBI, 8^2 ... 64^2 cells, equal DOFs; relative errors.

    Measured: n = 1, c = 2: L2 1.95e-3, 3.58e-4, 6.57e-5, 1.23e-5 (rate 2.43),
    energy 3.19e-2, 1.13e-2, 4.00e-3, 1.41e-3 (1.50).  n = 2, c = 3.2: L2
    8.77e-4, 1.40e-4, 2.95e-5, 6.74e-6 (2.19), energy 1.08e-2, 3.04e-3,
    9.95e-4, 3.45e-4 (1.57): better at every level, 4x in energy.  The same
    n = 2 with values on the FE nodes (condense): energy 1.25e-1 ... 1.77e-2,
    rate 0.98.  (c = 3.2, not 3: see test_facet.py.)
    """
    r1 = [P.solve_poisson_smooth(n, "RK LBI", order=1, support=2.0) for n in NS]
    r2 = [P.solve_poisson_smooth(n, "RK LBI", order=2, support=3.2) for n in NS]
    assert [a["dofs"] for a in r1] == [b["dofs"] for b in r2]
    for norm in ("l2", "energy"):
        e1 = np.array([a[norm] for a in r1])
        e2 = np.array([b[norm] for b in r2])
        assert np.all(e2 < 0.6 * e1), norm
    e1 = [a["energy"] for a in r1]
    e2 = [b["energy"] for b in r2]
    assert e2[-1] < 0.3 * e1[-1]
    assert P.rate(H, e2) >= 1.5
    assert P.rate(H, [b["l2"] for b in r2]) >= 2.1
    rc = [P.solve_poisson_smooth(n, "RK LBI", order=2, support=3.2, bc="condense")
          for n in NS]
    assert P.rate(H, [r["energy"] for r in rc]) < 1.1
    assert rc[-1]["energy"] > 10 * e2[-1]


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
