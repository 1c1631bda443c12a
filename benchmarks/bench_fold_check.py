"""What the fold check costs: the forging example (40 x 30, to 0.1 in of stroke), FE-only
and coupled, with ``fold_check="off"`` and with the default check, alternating in one
process; also the cost of one check per sample density of the meshfree zone.

    python benchmarks/bench_fold_check.py [--out benchmarks/results/fold_check.json]
        [--repeat 2] [--stroke 0.1]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import forging  # noqa: E402

from skfem_meshfree.explicit import RigidCircle  # noqa: E402
from skfem_meshfree.explicit.distortion import FoldCheck  # noqa: E402


def one_run(coupled, stroke, mode):
    m, bases, model, top = forging.build(40, coupled)
    velocity, time_at = forging.punch_motion(40.0)
    punch = RigidCircle([0.0, forging.H + forging.R], forging.R, velocity=velocity)
    model.add_contact(punch, top, friction=forging.FRICTION, name="punch", method="segment")
    t0 = time.perf_counter()
    r = model.run(time_at(stroke), progress=False, record_every=forging.RECORD_EVERY,
                  fold_check=mode)
    return time.perf_counter() - t0, r.steps


def check_cost(samples, repeat=50):
    m, bases, model, top = forging.build(40, True)
    fold = FoldCheck(model.zone_forces, "error", samples=samples)
    d = 1e-3 * np.random.default_rng(0).standard_normal((model.nnodes, 2))
    out = {}
    for z in fold.zones:
        t0 = time.perf_counter()
        for _ in range(repeat):
            z.measure(d)
        out[z.kind] = (time.perf_counter() - t0) / repeat
    t0 = time.perf_counter()
    for _ in range(repeat):
        model.internal_force(d)
    out["internal force"] = (time.perf_counter() - t0) / repeat
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results/fold_check.json")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--stroke", type=float, default=0.1)
    args = ap.parse_args()
    one_run(True, 0.01, "error")  # compile everything first
    res = {"stroke in": args.stroke, "runs": []}
    for _ in range(args.repeat):
        for coupled in (False, True):
            for mode in ("off", "error"):
                wall, steps = one_run(coupled, args.stroke, mode)
                res["runs"].append({"model": "coupled" if coupled else "fe", "check": mode,
                                    "wall s": wall, "steps": int(steps)})
                print(res["runs"][-1], flush=True)
    for model in ("fe", "coupled"):
        best = {mode: min(r["wall s"] for r in res["runs"] if r["model"] == model
                          and r["check"] == mode) for mode in ("off", "error")}
        res[f"{model}: wall with the check / without (fastest runs)"] = \
            best["error"] / best["off"]
    res["one check, s (meshfree samples per edge: zone kind -> s)"] = {
        s: check_cost(s) for s in (2, 3, 5, 11)}
    for k, v in res.items():
        if k != "runs":
            print(k, ":", v)
    Path(args.out).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
