"""The dynamics speed-against-error study (benchmarks/dynamics_speed_vs_error.py)."""
import importlib.util
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _study():
    spec = importlib.util.spec_from_file_location(
        "dynamics_speed_vs_error", ROOT / "benchmarks" / "dynamics_speed_vs_error.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fit_recovers_a_common_limit_and_rate():
    mod = _study()
    h = np.tile([1 / 3, 1 / 5, 1 / 7], 3)
    model = ["fe"] * 3 + ["coupled"] * 3 + ["mf"] * 3
    C = np.repeat([0.5, -0.2, 0.8], 3)
    v = 21.47 + C * h ** 1.7
    vinf, p, Cs, rms = mod.fit_limit(h, v, model)
    assert abs(vinf - 21.47) < 1e-8 and abs(p - 1.7) < 1e-6 and rms < 1e-9
    assert abs(Cs["mf"] - 0.8) < 1e-6


def test_recorded_studies_give_the_table(tmp_path):
    """From the recorded JSON files: errors fall with refinement (Taylor final
    length, every model) and the forging errors are a few percent."""
    mod = _study()
    for name in ("taylor_bar.json", "forging.json", "forging_80.json"):
        (tmp_path / name).write_text((ROOT / "docs" / name).read_text())
    trows, fits, frows = mod.main(tmp_path, plot=False)
    for m in ("fe", "coupled", "mf"):
        err = [r["final length mm error"] for r in sorted(
            (r for r in trows if r["model"] == m), key=lambda r: r["level"])]
        assert err[0] > err[1] > err[2]
    assert 1.5 < fits["final length mm"]["rate"] < 3.0
    forces = [r["force error"] for r in frows if "force error" in r]
    assert len(forces) == 2 and all(0.005 < e < 0.1 for e in forces)
    assert (tmp_path / "dynamics_speed_vs_error.md").read_text().startswith("## Taylor bar")
