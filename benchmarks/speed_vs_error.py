"""Accuracy against cost: energy-norm error vs wall time and vs DOFs.

``python benchmarks/speed_vs_error.py`` runs, on the Timoshenko beam and the
plate with a hole (``examples/problems.py``), four refinements of every model:
scikit-fem FE Q1 and Q2, RK (n = 1, c = 2) with 2 x 2 and 4 x 4 Gauss, SCNI,
LBI, and coupled FE/LBI (meshfree next to the clamp, resp. around the hole).
Wall time is basis construction + assembly + solve (the same sparse direct
solver for all), measured after a warm-up run of every model on the coarsest
mesh, in one process.  Writes ``docs/speed_vs_error.png``,
``docs/speed_vs_error.md`` (the tables of each problem under its name in
bold, no heading: the docs include it in a page's section) and
``benchmarks/results/speed_vs_error.json``; ``--from-json`` writes the figure
and the tables again from that JSON, without running anything.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "examples"))  # the examples are scripts, not a package
import problems as P  # noqa: E402

LEVELS = {"beam": [(16, 4), (32, 8), (64, 16), (128, 32)],
          "plate": [(8, 12), (16, 24), (32, 48), (64, 96)]}
TITLES = {"beam": "Timoshenko beam", "plate": "Plate with a hole"}
TARGETS = (3e-2, 1e-2, 3e-3)


def run(levels=LEVELS):
    probs = {"beam": P.Beam(), "plate": P.Plate()}
    out = {}
    for name, prob in probs.items():
        # warm-up: JIT and caches on the coarsest mesh
        for model in P.MODELS:
            P.solve_elastic(prob, prob.mesh(*levels[name][0]), model)
        rows = []
        for model in P.MODELS:
            for lv in levels[name]:
                r = P.solve_elastic(prob, prob.mesh(*lv), model)
                r["level"] = list(lv)
                rows.append(r)
                print(f"{name:>5} {model:<15} {str(lv):>10} dofs {r['dofs']:>7} "
                      f"energy {r['energy']:.3e} L2 {r['l2']:.3e} "
                      f"time {r['time_total']:.3f} s", flush=True)
        out[name] = rows
    return out


def cheapest(rows, target):
    """Per model, the interpolated (log-log) time to reach an energy error."""
    best = {}
    for model in P.MODELS:
        rs = [r for r in rows if r["model"] == model]
        e = np.array([r["energy"] for r in rs])
        t = np.array([r["time_total"] for r in rs])
        if e.min() > target:
            continue
        i = int(np.argmax(e <= target))
        if i == 0:
            best[model] = float(t[0])
            continue
        s = (np.log(target) - np.log(e[i - 1])) / (np.log(e[i]) - np.log(e[i - 1]))
        best[model] = float(np.exp(np.log(t[i - 1]) + s * (np.log(t[i]) - np.log(t[i - 1]))))
    return best


def markdown(res):
    lines = []
    for name, rows in res.items():
        lines += [f"**{TITLES.get(name, name)}**", "",
                  "| model | cells | DOFs | energy error | L2 error | time (s) |",
                  "|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['model']} | {r['level'][0]}x{r['level'][1]} | {r['dofs']} | "
                         f"{r['energy']:.2e} | {r['l2']:.2e} | {r['time_total']:.3f} |")
        lines += ["", "Time to reach an energy error (log-log interpolation; '-' not "
                  "reached on these meshes):", "",
                  "| model | " + " | ".join(f"{t:g}" for t in TARGETS) + " |",
                  "|---|" + "---|" * len(TARGETS)]
        per = [cheapest(rows, t) for t in TARGETS]
        for model in P.MODELS:
            cells = [f"{p[model]:.3f}" if model in p else "-" for p in per]
            lines.append(f"| {model} | " + " | ".join(cells) + " |")
        lines.append("")
        for t, p in zip(TARGETS, per):
            if p:
                m = min(p, key=p.get)
                lines.append(f"- energy error {t:g}: cheapest is **{m}** ({p[m]:.3f} s)")
        lines.append("")
    return "\n".join(lines)


def plot(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    for row, (name, rows) in zip(axes, res.items()):
        for model in P.MODELS:
            rs = [r for r in rows if r["model"] == model]
            kw = dict(marker="o", ms=4, label=model)
            row[0].loglog([r["time_total"] for r in rs], [r["energy"] for r in rs], **kw)
            row[1].loglog([r["dofs"] for r in rs], [r["energy"] for r in rs], **kw)
        row[0].set_xlabel("wall time: basis + assembly + solve (s)")
        row[1].set_xlabel("DOFs")
        for a in row:
            a.set_ylabel("relative energy-norm error")
            a.set_title(name)
            a.grid(True, which="both", lw=0.3)
        row[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="speed against error")
    ap.add_argument("--docs", default=str(ROOT / "docs"))
    ap.add_argument("--json", default=str(HERE / "results" / "speed_vs_error.json"))
    ap.add_argument("--from-json", action="store_true",
                    help="write the figure and tables from --json, running nothing")
    args = ap.parse_args(argv)
    if args.from_json:
        res = json.loads(Path(args.json).read_text())
    else:
        res = run()
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=1))
    Path(args.docs).mkdir(parents=True, exist_ok=True)
    md = markdown(res)
    Path(args.docs, "speed_vs_error.md").write_text(md)
    plot(res, Path(args.docs, "speed_vs_error.png"))
    print(md)
    return res


if __name__ == "__main__":
    main()
