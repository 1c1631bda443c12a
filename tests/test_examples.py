"""The examples run and give what they claim."""
import json

import numpy as np

from .helpers import EXAMPLES
from .helpers import load_example as load


def test_quickstart(tmp_path):
    qs = load("quickstart")
    coupled, fem = qs.main(["--out", str(tmp_path), "--nr", "8", "--nt", "12"])
    assert (tmp_path / "quickstart.vtu").stat().st_size > 0
    assert (tmp_path / "quickstart.png").stat().st_size > 0
    # measured at this size: L2 3.8e-3, energy 3.9e-2, sxx(0, a) 3.03
    assert coupled["l2_error"] < 5e-3
    assert coupled["energy_error"] < 5e-2
    assert abs(coupled["sxx_at_hole"] - 3.0) < 0.1
    # the coupled model is no worse than Q1 FE on the same mesh
    assert coupled["energy_error"] <= fem["energy_error"]
    assert coupled["l2_error"] <= fem["l2_error"]


def test_quickstart_exact_solution_is_consistent():
    """The Kirsch field: traction-free hole, far field sigma_xx = 1."""
    qs = load("quickstart")
    t = np.linspace(0, np.pi / 2, 7)
    x = np.array([np.cos(t), np.sin(t)])
    sxx, syy, sxy = qs.exact_stress(x)
    srr = sxx * np.cos(t) ** 2 + syy * np.sin(t) ** 2 + 2 * sxy * np.sin(t) * np.cos(t)
    assert np.abs(srr).max() < 1e-12
    assert np.isclose(qs.exact_stress(np.array([[0.0], [1.0]]))[0][0], 3.0)
    far = qs.exact_stress(np.array([[1e4], [0.0]]))
    assert np.isclose(far[0][0], 1.0, atol=1e-6)


def test_readme_example_runs():
    """The README's code block, executed as written."""
    text = (EXAMPLES.parent / "README.md").read_text()
    code = text.split("```python\n")[1].split("```")[0]
    ns = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["K"].shape == (441, 441)
    assert np.isfinite(ns["u"]).all() and ns["u"].max() > 0.05


def test_patch_test_example(tmp_path):
    pt = load("patch_test")
    rows = pt.main(["--out", str(tmp_path)])
    err = {(r["scheme"], r["boundary"]): r["max_error"] for r in rows}
    assert err["lbi", "fe"] < 1e-9 and err["scni", "fe"] < 1e-9
    assert 1e-7 < err["gauss", "fe"] < 1e-3
    assert all(err[s, "interface"] > 1e-5 for s in ("gauss", "scni", "lbi"))
    assert (tmp_path / "patch_test.png").stat().st_size > 0


def test_examples_write_into_the_current_folder_by_default(tmp_path, monkeypatch):
    """Without --out an example writes into the current folder."""
    monkeypatch.chdir(tmp_path)
    coupled, _ = load("quickstart").main(["--nr", "4", "--nt", "4"])
    assert coupled["ndofs"] == 2 * 5 * 5
    assert (tmp_path / "quickstart.vtu").stat().st_size > 0
    assert (tmp_path / "quickstart.png").stat().st_size > 0


def test_stability_quick(tmp_path):
    """examples/stability.py --quick (11 x 11 nodes, n = 1, c = 1.5) into a new
    folder: LBI has the three rigid modes alone and its ten lowest eigenvalues
    within 3% of the reference; SCNI the three rigid modes and 35 spurious
    low-energy modes, the lowest at 0.345 of the reference; the table has no
    heading (the docs include it in a page)."""
    out = tmp_path / "new" / "folder"
    rows = load("stability").main(["--quick", "--out", str(out)])
    stored = json.loads((out / "stability.json").read_text())
    assert stored == rows and len(rows) == 2
    lbi, scni = (next(r for r in rows if r["scheme"] == s) for s in ("lbi", "scni"))
    for r in rows:
        assert (r["n"], r["order"], r["support"], r["zero_eigenvalues"]) == (11, 1, 1.5, 3)
    assert lbi["spurious_modes"] == 0 and 0.97 <= lbi["ratio_min"] <= lbi["ratio_max"] <= 1.0
    assert scni["spurious_modes"] == 35 and abs(scni["ratio_min"] - 0.345) < 0.005
    md = (out / "stability.md").read_text().splitlines()
    assert md[0].startswith("| nodes |") and not any(line.startswith("#") for line in md)
    assert len(md) == 2 + len(rows) and "| 11x11 | 1 | 1.5 | scni | 3 |" in md[3]
    assert (out / "scni_spurious_mode.png").stat().st_size > 0
