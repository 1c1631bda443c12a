"""The forging step's cost: all-in against the force kernel alone.

Used by ``python benchmarks/bench_explicit.py --forging`` (which runs it in a
child process per code version, alternately, and writes
``benchmarks/results/explicit_forging.json``); run alone as ``python
benchmarks/explicit_forging.py N KIND STROKE`` it prints one JSON line.

The model is ``examples/forging.py``'s (J2 F-bar, Q1 2 x 2 Gauss, the rigid
circle with friction, ``method="segment"``), FE-only (``fe``) or coupled
(``coupled``: meshfree over x < 1.0, half the block), with the run's defaults
(automatic step, the step follower, the fold check, a sample every 20
steps).  It runs to 0.06 in of stroke (past the ramp: the material yields
under the punch), then is timed over ``STROKE`` in more: CPU seconds per step
all-in (``Model.run``), the force kernel alone at the state reached (every
zone, history written and restored, the proxies monitored; the minimum of
repetitions), their ratio, the steps per inch of stroke and the fraction of
points yielding.
"""
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

WARM_STROKE = 0.06


def kernel_seconds(model, reps=30):
    """CPU seconds of the zones' force kernels at the model's state (min of
    ``reps`` batches of 5 calls), the histories restored after."""
    d = np.ascontiguousarray(model.state.d)
    f = np.zeros_like(d)
    zones = model.zone_forces
    saved = [(zf.hist.copy(), zf.vm.copy()) for zf in zones]
    best = np.inf
    for _ in range(reps):
        t0 = time.process_time()
        for _ in range(5):
            f[:] = 0.0
            for zf in zones:
                zf.force(d, f, False, model.t, True)
        best = min(best, (time.process_time() - t0) / 5)
        for zf, (h, v) in zip(zones, saved):
            zf.hist[:] = h
            zf.vm[:] = v
    return best


def measure(n, kind, stroke):
    import forging as fg

    from skfem_meshfree.explicit import RigidCircle

    m, bases, model, top = fg.build(n, kind == "coupled")
    velocity, time_at = fg.punch_motion(40.0)
    punch = RigidCircle([0.0, fg.H + fg.R], fg.R, velocity=velocity)
    model.add_contact(punch, top, friction=fg.FRICTION, name="punch", method="segment")
    run = dict(progress=False, record_every=fg.RECORD_EVERY, dt_min=fg.DT_MIN)
    model.run(time_at(WARM_STROKE), **run)
    c0, w0 = time.process_time(), time.perf_counter()
    r = model.run(time_at(WARM_STROKE + stroke), **run)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    kern = kernel_seconds(model)
    npts = sum(zf.table.npoints for zf in model.zone_forces)
    plastic = float(np.mean(np.concatenate([zf.hist[:, 6] for zf in model.zone_forces]) > 0))
    per = cpu / r.steps
    return {"mesh": f"{n} x {3 * n // 4}", "model": kind, "points": npts, "steps": r.steps,
            "stroke in": stroke, "steps per in": r.steps / stroke,
            "estimates": len(r.stable_dt),
            "cpu s per step (all-in)": per, "wall s per step (all-in)": wall / r.steps,
            "cpu s per step (kernel)": kern,
            "us per point per step (all-in)": per / npts * 1e6,
            "us per point per step (kernel)": kern / npts * 1e6,
            "all-in / kernel": per / kern, "plastic fraction of points": plastic}


if __name__ == "__main__":
    print(json.dumps(measure(int(sys.argv[1]), sys.argv[2], float(sys.argv[3]))))
