"""Cost of the smoothed schemes: basis construction of LBI and SCNI.

``python benchmarks/bench_integration.py [--n 200]`` prints, for n x n quads,
vector field, n = 1, c = 2, the time to build a MeshfreeBasis with LBI (4
points per cell, METHOD.md's 2 points per sub-cell side), with LBI and the
midpoint rule on the sides (``segment_points=1``), with Gauss on the same 4
points per cell (2 x 2), with SCNI (one point per node; 2 and 1 points per
side) and with
Gauss on one point per cell (about as many points), and scikit-fem's
``Basis`` (Q1, its default 3 x 3 points), all in one process after JIT
warm-up; best of 3.  Writes ``benchmarks/results/integration.json``.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis

HERE = Path(__file__).parent


def best_of(fn, reps=3):
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description="integration cost benchmark")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--out", default=str(HERE / "results" / "integration.json"))
    args = ap.parse_args(argv)
    g = np.linspace(0, 1, args.n + 1)
    m = skfem.MeshQuad1.init_tensor(g, g)
    e = skfem.ElementVector(skfem.ElementQuad1())
    small = skfem.MeshQuad1.init_tensor(g[:6], g[:6])
    cases = {
        "lbi": dict(integration="lbi"),
        "lbi, 1 point per side": dict(integration="lbi", segment_points=1),
        "gauss 2x2 (same points as lbi)": dict(integration="gauss", intorder=3),
        "scni": dict(integration="scni"),
        "scni, 1 point per side": dict(integration="scni", segment_points=1),
        "gauss 1 point per cell (~ scni's points)": dict(integration="gauss", intorder=1),
    }
    for kw in cases.values():  # JIT warm-up
        MeshfreeBasis(small, e, **kw)
    res = {"n": args.n, "fe_basis_s": best_of(lambda: skfem.Basis(m, e))}
    for name, kw in cases.items():
        res[name] = best_of(lambda kw=kw: MeshfreeBasis(m, e, order=1, support=2.0, **kw))
    res["lbi / gauss same points"] = res["lbi"] / res["gauss 2x2 (same points as lbi)"]
    res["lbi 1-pt sides / gauss same points"] = (res["lbi, 1 point per side"]
                                                 / res["gauss 2x2 (same points as lbi)"])
    res["scni / gauss ~same points"] = (res["scni"]
                                        / res["gauss 1 point per cell (~ scni's points)"])
    res["scni 1-pt sides / gauss ~same points"] = (
        res["scni, 1 point per side"] / res["gauss 1 point per cell (~ scni's points)"])
    res["lbi / fe basis"] = res["lbi"] / res["fe_basis_s"]
    res["scni / fe basis"] = res["scni"] / res["fe_basis_s"]
    for k, v in res.items():
        print(f"{k:>45}: {v:.3g}" + (" s" if "/" not in k and k != "n" else ""))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2))
    return res


if __name__ == "__main__":
    main()
