"""Speed against error for the explicit dynamics: the Taylor bar and the forging force.

Run ``python benchmarks/dynamics_speed_vs_error.py`` (after the studies:
``python examples/taylor_bar.py --out docs`` writes ``docs/taylor_bar.json``,
``python examples/forging.py --out docs`` and ``--n 80`` the forging JSON
files).  Reads the recorded runs, writes ``docs/dynamics_speed_vs_error.png``
and ``docs/dynamics_speed_vs_error.md`` and prints the table.

- **Taylor bar** (levels 1-3 of FE, coupled and pure meshfree): the final
  length and face radius against their limits extrapolated over the levels,
  one least-squares fit of :math:`v_m(h) = v_\\infty + C_m h^p` to all nine
  runs (one limit and one rate for the three models, a constant per model;
  h = 1 / elements over the radius), against each run's wall time.
- **Forging** (FE-only and coupled, 40 x 30 against 80 x 60): the largest
  difference of the punch force's running mean (0.02 in) from the same
  model's 80 x 60 curve over 0.1 in to the first model's fold, over the
  80 x 60 force there, against the run's wall time per inch of stroke.

The wall times are those recorded with the runs (the machine and date are in
the studies' JSON files); the errors do not depend on the machine.
"""
import argparse
import json
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("fe", "coupled", "mf")


def fit_limit(h, v, model):
    """The common limit and rate of :math:`v = v_\\infty + C_m h^p` over runs
    at sizes h of the models ``model`` (arrays); returns (v_inf, p, C by
    model, rms residual)."""
    names = sorted(set(model))
    idx = np.array([names.index(m) for m in model])

    def resid(x):
        return x[0] + x[2 + idx] * h ** x[1] - v
    x0 = np.r_[v.min(), 2.0, np.zeros(len(names))]
    sol = least_squares(resid, x0, bounds=(np.r_[-np.inf, 0.3, [-np.inf] * len(names)],
                                           np.r_[np.inf, 4.0, [np.inf] * len(names)]),
                        xtol=1e-14, ftol=1e-14, gtol=1e-14)
    r = resid(sol.x)
    return sol.x[0], sol.x[1], dict(zip(names, sol.x[2:])), float(np.sqrt(np.mean(r ** 2)))


def taylor(path):
    runs = json.loads(Path(path).read_text())
    runs = [r for r in runs if r["model"] in MODELS]
    h = np.array([1.0 / r["mesh (radius x length)"][0] for r in runs])
    model = [r["model"] for r in runs]
    rows, fits = [], {}
    for key in ("final length mm", "face radius mm"):
        v = np.array([r[key] for r in runs])
        fits[key] = fit_limit(h, v, model)
    for r in runs:
        row = {"study": "taylor", "model": r["model"], "level": r["level"],
               "points": r["points"], "wall s": r["wall s"]}
        for key in fits:
            row[f"{key} error"] = abs(r[key] - fits[key][0]) / fits[key][0]
        rows.append(row)
    return rows, {k: {"limit": f[0], "rate": f[1], "rms residual": f[3]}
                  for k, f in fits.items()}


def forging(coarse, fine):
    a, b = json.loads(Path(coarse).read_text()), json.loads(Path(fine).read_text())
    end = min(a["fe"]["reached stroke in"], a["coupled"]["reached stroke in"],
              b["fe"]["reached stroke in"], b["coupled"]["reached stroke in"])
    rows = []
    for model in ("fe", "coupled"):
        key = f"{model} force-stroke, running mean over 0.02 in"
        ca, cb = np.array(a[key]), np.array(b[key])
        s = np.linspace(0.1, end, 200)
        fa, fb = np.interp(s, ca[:, 0], ca[:, 1]), np.interp(s, cb[:, 0], cb[:, 1])
        for data, mesh in ((a, a[model]["mesh"]), (b, b[model]["mesh"])):
            run = data[model]
            row = {"study": "forging", "model": model, "mesh": mesh,
                   "wall s per in": run["wall s"] / run["reached stroke in"],
                   "stroke compared in": [0.1, end]}
            if data is a:
                row["force error"] = float(np.max(np.abs(fa - fb)) / np.max(np.abs(fb)))
            rows.append(row)
    return rows


def table(trows, fits, frows):
    lines = ["## Taylor bar: error against the extrapolated limit", "",
             "| model | level | points | wall s | final length error | face radius error |",
             "|---|---|---|---|---|---|"]
    for r in sorted(trows, key=lambda r: (r["level"], MODELS.index(r["model"]))):
        lines.append(f"| {r['model']} | {r['level']} | {r['points']} | {r['wall s']:.1f} | "
                     f"{r['final length mm error']:.2e} | {r['face radius mm error']:.2e} |")
    lines += ["", "Limits (one fit over the nine runs): " + "; ".join(
        f"{k} {f['limit']:.4f} (rate {f['rate']:.2f}, rms residual {f['rms residual']:.1e})"
        for k, f in fits.items()), "",
        "## Forging: the punch force against the 80 x 60 mesh", "",
        "| model | mesh | wall s per in of stroke | force error |", "|---|---|---|---|"]
    for r in frows:
        err = f"{r['force error']:.2%}" if "force error" in r else "(reference)"
        lines.append(f"| {r['model']} | {r['mesh']} | {r['wall s per in']:.0f} | {err} |")
    s0, s1 = frows[0]["stroke compared in"]
    lines += ["", f"Force error: the largest difference of the running means over "
              f"{s0:.2f}-{s1:.3f} in, over the largest 80 x 60 force there.", ""]
    return "\n".join(lines)


def figure(trows, frows, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    marks = {"fe": "o-", "coupled": "s-", "mf": "^-"}
    for ax, key, title in ((axes[0], "final length mm error", "Taylor bar: final length"),
                           (axes[1], "face radius mm error", "Taylor bar: face radius")):
        for m in MODELS:
            rs = sorted([r for r in trows if r["model"] == m], key=lambda r: r["level"])
            ax.loglog([r["wall s"] for r in rs], [r[key] for r in rs], marks[m], label=m)
        ax.set(xlabel="wall time (s)", ylabel="relative error", title=title)
        ax.legend()
    ax = axes[2]
    for m in ("fe", "coupled"):
        rs = [r for r in frows if r["model"] == m and "force error" in r]
        ax.loglog([r["wall s per in"] for r in rs], [r["force error"] for r in rs], marks[m],
                  label=f"{m} ({rs[0]['mesh']})")
    ax.set(xlabel="wall time per inch of stroke (s)", ylabel="relative force error",
           title="Forging: force against 80 x 60")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(docs=ROOT / "docs", plot=True):
    docs = Path(docs)
    trows, fits = taylor(docs / "taylor_bar.json")
    frows = forging(docs / "forging.json", docs / "forging_80.json")
    text = table(trows, fits, frows)
    print(text)
    (docs / "dynamics_speed_vs_error.md").write_text(text)
    if plot:
        figure(trows, frows, docs / "dynamics_speed_vs_error.png")
    return trows, fits, frows


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--docs", default=str(ROOT / "docs"), help="where the studies' JSON are")
    main(ap.parse_args().docs)
