"""The explicit-dynamics examples run and give what they claim (quick sizes)."""
import json
import runpy
import sys

import meshio
import numpy as np
import pytest

from .helpers import EXAMPLES, load_example


def run_command(monkeypatch, name, *args):
    """``python examples/<name>.py *args``, in this process (numba's kernels
    stay loaded between tests)."""
    monkeypatch.setattr(sys, "argv", [f"{name}.py", *args])
    runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name="__main__")


def test_wave_bar(tmp_path):
    """Coupled bar: peak and period within 1% of the exact triangle wave."""
    s = load_example("wave_bar").main(n=100, out=tmp_path)
    assert abs(s["peak / (2 sigma L / E)"] - 1) < 0.01
    assert abs(s["period / (4 L / c)"] - 1) < 0.01
    assert s["energy balance (after t = 0.5)"] < 3e-3
    assert (tmp_path / "wave_bar.png").exists()


def test_wave_bar_quick_command(tmp_path, monkeypatch):
    """python examples/wave_bar.py --quick --out DIR (50 elements, DIR created):
    peak and period within 1.5% and 1.2% of the exact wave (measured 0.9888,
    1.0088), the two bars within 2.5% of each other (measured 1.98%), the
    energy balance below 5e-3 (4.2e-3), a wall time for each bar, the summary
    and the figure."""
    out = tmp_path / "new" / "folder"
    run_command(monkeypatch, "wave_bar", "--quick", "--out", str(out))
    s = json.loads((out / "wave_bar.json").read_text())
    assert s["elements"] == 50
    assert abs(s["peak / (2 sigma L / E)"] - 1) < 0.015
    assert abs(s["period / (4 L / c)"] - 1) < 0.012
    assert s["max |coupled - FE| / peak"] < 0.025
    assert s["energy balance (after t = 0.5)"] < 5e-3
    assert len(s["wall s (coupled, FE)"]) == 2 and min(s["wall s (coupled, FE)"]) > 0
    assert (out / "wave_bar.png").stat().st_size > 0


def test_plate_impact_quick(tmp_path, monkeypatch):
    """python examples/plate_impact.py --quick --out DIR (20 x 5, 5 us): plastic
    flow at the wall, energy balanced, the stable step re-estimated as the
    block deforms, the summary, and an XDMF series ParaView can read."""
    out = tmp_path / "new"
    run_command(monkeypatch, "plate_impact", "--quick", "--out", str(out))
    s = json.loads((out / "plate_impact.json").read_text())
    assert s["elements"] == 100
    assert s["max effective plastic strain"] > 0.05
    assert s["max energy balance error"] < 5e-3
    assert s["final length mm"] < 20.0
    assert s["stable dt estimates"] > 1
    assert s["wall s"] > 0
    with meshio.xdmf.TimeSeriesReader(str(out / "plate_impact.xdmf")) as rd:
        rd.read_points_cells()
        assert rd.num_steps > 10
        _, pd, cd = rd.read_data(rd.num_steps - 1)
    assert pd["displacement"].shape[1] == 3
    assert max(c.max() for c in cd["plastic_strain"]) > 0.05
    assert (out / "plate_impact.png").stat().st_size > 0


def test_readme_explicit_example_runs(tmp_path, monkeypatch):
    """The README's explicit-dynamics code block, executed as written."""
    from .helpers import EXAMPLES
    text = (EXAMPLES.parent / "README.md").read_text()
    blocks = [b.split("```")[0] for b in text.split("```python\n")[1:]]
    code = [b for b in blocks if "skfem_meshfree.explicit" in b][0]
    monkeypatch.chdir(tmp_path)
    ns = {}
    exec(compile(code, "README.md", "exec"), ns)
    r = ns["r"]
    assert r.energy["balance"][10:].max() < 5e-3
    assert max(p.max() for p in r.plastic_strain) > 0.1
    assert (tmp_path / "impact.xdmf").exists()


def test_first_touch_of_the_punch_does_not_stop_the_run():
    """The coupled forging block at 20 x 15, sampled every step: at the punch's
    first touch the energies rise from zero out of balance for a few steps
    (balance 1, then 0.13); the energy check waits for them to settle, and the
    balance stays below 1e-4 over the first 0.03 in."""
    from skfem_meshfree.explicit import RigidCircle
    fg = load_example("forging")
    _, _, model, top = fg.build(20, True)
    velocity, time_at = fg.punch_motion(40.0)
    model.add_contact(RigidCircle([0.0, fg.H + fg.R], fg.R, velocity=velocity), top,
                      friction=fg.FRICTION, name="punch", method="segment")
    r = model.run(time_at(0.03), progress=False, record_every=1)
    assert r.contact_force["punch"][-1, 1] > 0 and r.energy["balance"].max() < 1e-4


@pytest.mark.slow  # 14 s warm; the default suite runs the forging set-up in the two tests above
def test_forging_quick(tmp_path, monkeypatch):
    """examples/forging.py --quick: 40 x 30 to 0.1 in, FE-only and coupled:
    quasi-static (KE/IE < 1% after the ramp), energy balanced (< 2%),
    penetration < 1% h, the two punch forces close, figures and JSON written.
    (The figures "to the full stroke" are checked with a full stroke of 0.07 in.)"""
    fg = load_example("forging")
    monkeypatch.setattr(fg, "FULL_STROKE", 0.07)
    summary, fe, co = fg.main(40, 0.1, out=tmp_path, progress=False)
    for run in (summary["fe"], summary["coupled"]):
        assert run["failure"] is None and abs(run["reached stroke in"] - 0.1) < 1e-6
        assert run["max energy balance error"] < 0.02
        past = run[f"max energy balance error past {fg.SETTLED} in"]
        assert 0 < past <= run["max energy balance error"] and past < 1e-4
        assert run["max penetration / h"] < 0.01
        assert run["max KE/IE after the ramp"] < 0.01
        assert run["max effective plastic strain"] > 0.05
        pen = run["max penetration / h sampled, to 0.07 in"]
        assert 0 < pen <= run["max penetration / h"]
        assert 0 < run["max KE/IE after the ramp, to 0.07 in"] <= run["max KE/IE after the ramp"]
    s_fe, f_fe = fe[1][0], fe[1][1]
    s_co, f_co = co[1][0], co[1][1]
    assert abs(f_co[-1] / np.interp(s_co[-1], s_fe, f_fe) - 1) < 0.05
    for key in ("coupled", "fe"):
        rows = summary[f"{key} contact table"]
        assert len(rows) >= 1 and 1.0 < rows[-1]["mean pressure / k"] < 6.0
        assert rows[-1]["nodes in contact"] >= 2 and 0 < rows[-1]["penetration / h"] < 0.01
        counts = np.array(summary[f"{key} nodes in contact"])
        # none at the start; the punch's contact grows with the stroke
        assert counts[0, 1] == 0 and counts[-1, 1] >= rows[-1]["nodes in contact"] - 1
        assert counts[-1, 1] > counts[len(counts) // 4, 1] >= 1
    for name in ("forging_meshes.png", "forging_plastic_strain.png", "forging_progress.png",
                 "forging_force.png", "forging.json", "forging_coupled.xdmf"):
        assert (tmp_path / name).exists()
    # the stored running means: the raw curve's, and what the mesh comparison reads
    key = f"coupled force-stroke, running mean over {fg.MEAN_WINDOW} in"
    s_m, f_m = np.array(summary[key]).T
    assert np.allclose(np.diff(s_m), fg.MEAN_STEP)
    assert np.array_equal(f_m, fg.running_mean(co[1], s_m, fg.MEAN_WINDOW))
    scaled = {k: [[a, 1.03 * b] for a, b in v] if "running mean" in k else v
              for k, v in summary.items()}
    diff = fg.compare_meshes(summary, scaled, s_min=0.05)
    assert diff == pytest.approx({"fe": 0.03 / 1.03, "coupled": 0.03 / 1.03})
    assert fg.compare_meshes(summary, summary, s_min=0.05) == {"fe": 0.0, "coupled": 0.0}


def test_taylor_bar_quick(tmp_path):
    """examples/taylor_bar.py, the coarse level for 20 us: FE-only and coupled
    agree (length 1%, face radius 2%), the energy balance with the wall's work
    booked stays below 1e-3, the stable step is re-estimated as the end
    flattens, and the XDMF series and the PNG are written."""
    tb = load_example("taylor_bar")
    # no warm-up run (it changes no figure, only what the wall times hold)
    out = tb.main((1,), ("fe", "coupled"), 20e-6, out=tmp_path, progress=False, warm=False)
    fe, co = out
    assert abs(co["final length mm"] / fe["final length mm"] - 1) < 0.01
    assert abs(co["face radius mm"] / fe["face radius mm"] - 1) < 0.02
    for s in out:
        assert s["final length mm"] < tb.L0 - 3.0  # 20 us: the bar is shortening
        assert s["energy balance (wall work booked)"] < 1e-3
        assert s["stable dt estimates"] > 2
        assert s["dt used min (us)"] <= 0.9 * s["stable dt min, max (us)"][1]
    assert (tmp_path / "taylor_bar.png").exists()
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "taylor_coupled_1.xdmf")) as rd:
        rd.read_points_cells()
        assert rd.num_steps > 10


@pytest.mark.slow
def test_taylor_bar_coarse_full():
    """The coarse level (3 x 24 hexahedra) over 80 us: final length in the
    reference band 21.4-21.6 mm for FE-only and coupled (measured 21.55,
    21.57 with the kinematic wall); face radius 7.22, 7.28 mm (7.32, 7.35 at
    level 3); max effective plastic strain 2.5-3.7 (2.83, 2.84); coupled and FE
    within 1% in length and 2% in radius; energy balance with the wall's work
    < 1e-3 (measured 2.8e-4, 3.1e-4); no penetration of the wall."""
    import tempfile
    tb = load_example("taylor_bar")
    with tempfile.TemporaryDirectory() as d:
        fe, co = tb.main((1,), ("fe", "coupled"), 80e-6, out=d, plot=False, progress=False)
    for s in (fe, co):
        assert 21.4 <= s["final length mm"] <= 21.6
        assert 2.5 <= s["max effective plastic strain"] <= 3.7
        assert s["energy balance (wall work booked)"] < 1e-3
        assert 7.0 < s["face radius mm"] < 7.4
        assert s["max wall penetration / h"] < 1e-12
    assert abs(co["final length mm"] / fe["final length mm"] - 1) < 0.01
    assert abs(co["face radius mm"] / fe["face radius mm"] - 1) < 0.02


def test_taylor_bar_ogrid_mesh():
    """The optional O-grid section of examples/taylor_bar.py: valid (untangled)
    hexahedra on the quarter cylinder, its volume within the straight-sided
    arc's shortfall (2.6%, 1.1%, 0.6% at the three levels), nodes on the
    symmetry planes and the arc."""
    import skfem

    from skfem_meshfree.checks import check_zone_mesh
    tb = load_example("taylor_bar")
    for nr, short in ((3, 0.026), (5, 0.012), (7, 0.007)):
        m = tb.quarter_bar(nr, 4, mesh="ogrid")
        check_zone_mesh(m, skfem.ElementHex1(), np.arange(m.nelements))
        vol = skfem.Functional(lambda w: 1.0 + 0 * w.x[0]).assemble(
            skfem.Basis(m, skfem.ElementHex1()))
        assert 1 - short < vol / (np.pi / 4 * tb.R0 ** 2 * tb.L0) < 1.0
        r = np.hypot(m.p[0], m.p[1])
        assert abs(r.max() - tb.R0) < 1e-6 and m.p[:2].min() == 0.0


def test_forging_run_reports_a_step_collapse(tmp_path):
    """examples/forging.py's failure report for a stable-step collapse
    (Model.run(dt_min=...)): FE-only on 20 x 15 with dt_min=0.8 stops once
    the step under the punch has fallen by 20% (about 0.2 in), naming the
    stroke, the critical element (in the top layers near the punch) and the
    step ratio; what it recorded up to there is kept."""
    fg = load_example("forging")
    out, data = fg.run(20, False, 0.3, 40.0, tmp_path, progress=False, dt_min=0.8)
    f = out["failure"]
    assert f["kind"] == "stable step collapse" and f["zone"] == 0
    assert 0.05 < f["stroke in"] < 0.3 and out["reached stroke in"] == f["stroke in"]
    assert f["stable step / first"] == pytest.approx(0.8, abs=1e-3)
    assert f["x"][1] > fg.H - 0.3 and f["x"][0] < 2 * fg.R
    s, force = data[0], data[1]
    assert s[-1] == pytest.approx(f["stroke in"]) and force[-1] > 0
    assert fg.steps_to(data, f["stroke in"]) <= out["steps"]


def test_step_loop_by_hand_is_the_run():
    """examples/step_loop.py: CentralDifference driven by hand for 100 steps
    (plasticity, a penalty contact) gives Model.run's state to the last bit."""
    diff, run_model, hand_model = load_example("step_loop").main(100)
    assert diff["steps"] == (100, 100)
    for k in ("displacement", "velocity", "history", "internal energy", "contact work"):
        assert diff[k] == 0.0, k
    assert diff["max effective plastic strain"] > 0.1
    assert diff["contact force on the tool"][1] > 0.0


@pytest.mark.slow
def test_forging_fe_folds_and_the_coupled_model_outlasts_it(tmp_path):
    """The forging example on 40 x 30 to 0.8 in (about 3 minutes): FE-only stops
    with a corner-Jacobian fold of a top-layer quad at the punch face
    (measured 0.745 in, element 119, reference corner (0.2, 1.5)); the coupled
    model, its contact surface made of particles, reaches 0.8 in with no fold
    at 11 samples per cell edge (its first fold, at 5 samples, 0.812 in),
    its punch force (running means) within 3% of FE-only's before FE's fold,
    its energy balance below 1e-3 past the first contact."""
    fg = load_example("forging")
    fe, fe_data = fg.run(40, False, 0.8, out=tmp_path, progress=False)
    f = fe["failure"]
    assert f["kind"] == "inverted element" and f["fold"] == "corner" and f["value"] <= 0
    assert 0.68 < f["stroke in"] < 0.78 and f["x"][1] == pytest.approx(fg.H)
    assert fe["first fold stroke in"] == pytest.approx(f["stroke in"], abs=1e-3)
    co, co_data = fg.run(40, True, 0.8, out=tmp_path, progress=False)
    assert co["failure"] is None and co["reached stroke in"] == pytest.approx(0.8)
    assert co["first fold stroke in"] is None
    model = co_data[5]  # dense: 11 samples per cell edge at the final state
    assert len(fg.folded_cells(co_data, model.nodal(model.d), samples=11)) == 0
    assert co["max energy balance error past 0.01 in"] < 1e-3
    s_fold = f["stroke in"]
    assert fg.compare(fe_data, co_data, 0.1, s_fold - 0.03, window=0.02) < 0.03
