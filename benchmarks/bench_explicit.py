"""Explicit step cost: FE-only, coupled, and what a scikit-fem user writes today.

Run ``python benchmarks/bench_explicit.py`` (``--steps`` per timing); prints the
figures and writes ``benchmarks/results/explicit.json``.  One process, one core
for the kernels (the force in one thread but in item 6), one mesh for every
model: 80 x 60 quads of the forging block (2.0 x 1.5 in), plane strain, J2
(Hencky, perfect plasticity, F-bar), lumped mass, the top pressed down at
10 in/s so that the material yields under it.

1. FE-only (Q1, 2 x 2 Gauss): time per integration point per step, all-in
   (``Model.run``), the fused force kernel alone, and the Python overhead.
2. Coupled, 20% of the cells meshfree (n = 1, c = 2, LBI): per step and / FE.
3. Bytes the kernel moves per step against the machine's copy bandwidth.
4. The scikit-fem way: ``asm(LinearForm)`` with F interpolated at the points and
   the same J2 law in vectorized numpy, every step.
5. The stable-step estimate (Lanczos): products with K, and its cost in steps.
6. Threads: the all-in step with the force in one thread and in one per core
   (``SKFEM_MESHFREE_FORCE_THREADS``), alternately, min of 3 each.

``--quick``: only the all-in step of items 1 and 2 (CPU time), min of ``--reps``,
each in a child process; with ``--baseline DIR`` (a checkout of the code
before) alternately for it and this tree, with the after / before ratio.

``--taylor``: the 3D section instead, the Taylor bar of
``examples/taylor_bar.py`` at its ``LEVELS``, FE-only, coupled and pure
meshfree, over the impact (``--window``, 10 to 20 us; the difference of two
runs cancels a run's fixed cost): microseconds per point per step all-in and
of the force kernel alone, the estimates made, the coupled / FE and meshfree /
FE ratios; with ``--baseline DIR`` before and after alternately in child
processes.  Writes ``benchmarks/results/explicit_3d.json``.

``--forging``: the forging example's step (``benchmarks/explicit_forging.py``):
40 x 30 and 80 x 60, FE-only and coupled, with the run's defaults and the
segment contact: CPU us per point per step all-in and of the force kernel
alone, all-in / kernel, steps per inch of stroke, coupled / FE per inch; with
``--baseline DIR`` before and after alternately in child processes, min of
``--reps``.  Writes ``benchmarks/results/explicit_forging.json``.
"""
import argparse
import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import skfem
from skfem.helpers import ddot

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import J2Plasticity, Model
from skfem_meshfree.explicit.force import internal_force_plane

HERE = Path(__file__).parent
MAT = dict(E=6.825e7, nu=0.3, yield_stress=6000.0)


def make(kind, nx=80, ny=60):
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 2.0, nx + 1), np.linspace(0, 1.5, ny + 1))
    e = skfem.ElementVector(skfem.ElementQuad1())
    if kind == "fe":
        bases = [skfem.Basis(m, e, intorder=3)]
    else:
        m = m.with_subdomains({"mf": lambda x: x[0] < 0.4, "fe": lambda x: x[0] >= 0.4})
        bases = [skfem.Basis(m, e, elements="fe", intorder=3),
                 MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)]
    model = Model(bases, material=J2Plasticity(**MAT), density=1e-2)
    b = bases[0]
    model.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
    top = b.get_dofs(lambda x: (x[1] == 1.5) & (x[0] < 0.5)).nodal["u^2"]
    model.fix(top, velocity=-10.0)
    return m, bases, model


def all_in(model, steps, clock=time.perf_counter):
    """Seconds per step of ``Model.run`` (the difference of a run of ``steps``
    and one of ``2 steps`` cancels the fixed cost of a run), and the steps."""
    model.run(200 * 2e-7, progress=False, reestimate_every=10 ** 9, energy_tolerance=None)
    dt = 0.9 * model.stable_time_step()
    walls = []
    for n in (steps, 2 * steps):
        t0 = clock()
        r = model.run(model.t + n * dt, dt=dt, progress=False, reestimate_every=10 ** 9,
                      reestimate_strain=np.inf, record_every=10 ** 9, energy_tolerance=None)
        walls.append(clock() - t0)
    return (walls[1] - walls[0]) / steps * r.steps / 2 / (r.steps // 2), r.steps // 2


@contextlib.contextmanager
def force_threads_env(n):
    """``SKFEM_MESHFREE_FORCE_THREADS=n`` inside the block, as it was after."""
    env = os.environ.get("SKFEM_MESHFREE_FORCE_THREADS")
    os.environ["SKFEM_MESHFREE_FORCE_THREADS"] = str(n)
    try:
        yield
    finally:
        if env is None:
            os.environ.pop("SKFEM_MESHFREE_FORCE_THREADS", None)
        else:
            os.environ["SKFEM_MESHFREE_FORCE_THREADS"] = env


def thread_speedup(kind, steps, reps=3):
    """All-in seconds per step with the force in one thread and in one per
    core (``SKFEM_MESHFREE_FORCE_THREADS``), alternately, ``reps`` times
    each: the minima and their ratio (the states are the same to the last
    bit)."""
    n = max(2, os.cpu_count() or 1)
    best = {1: np.inf, n: np.inf}
    for _ in range(reps):
        for k in (1, n):
            with force_threads_env(k):
                best[k] = min(best[k], all_in(make(kind)[2], steps)[0])
    return {"threads": n, "s per step, 1 thread": best[1], f"s per step, {n} threads": best[n],
            "speed-up": best[1] / best[n]}


def thread_floor(n=2):
    """What a second thread gives on this machine at all: a numba loop (no
    memory traffic, no GIL) split over ``n`` threads against one, for chunks
    of about 1.5, 15 and 150 ms per thread."""
    from concurrent.futures import ThreadPoolExecutor

    import numba

    @numba.njit(nogil=True)
    def busy(k):
        s = 0.0
        for i in range(k):
            s += np.sin(i * 1e-3)
        return s

    busy(10)
    out = {}
    with ThreadPoolExecutor(n) as pool:
        for k in (10 ** 5, 10 ** 6, 10 ** 7):
            t = time.perf_counter()
            busy(n * k)
            one = time.perf_counter() - t
            t = time.perf_counter()
            [f.result() for f in [pool.submit(busy, k) for _ in range(n)]]
            out[f"{one / n * 1e3:.1f} ms per thread"] = one / (time.perf_counter() - t)
    return out


def step_cost(kind, steps):
    m, bases, model = make(kind)
    per, nsteps = all_in(model, steps)
    npts = sum(t.npoints for t in model.tables)
    # the kernel alone, same state
    f = np.zeros((model.nnodes, 2))
    reps = 50
    t0 = time.perf_counter()
    for _ in range(reps):
        f[:] = 0.0
        for z, tb in enumerate(model.tables):
            internal_force_plane(model.d, tb.ptr, tb.nodes, tb.grad, tb.dx, tb.nq,
                                 model.materials[z].kind, model.params[z],
                                 model.hist[z].copy(), model.vm[z], True, True, f)
    kern = (time.perf_counter() - t0) / reps
    nbytes = sum(t.ptr.nbytes + t.nodes.nbytes + t.grad.nbytes + t.dx.nbytes
                 + 2 * h.nbytes + v.nbytes for t, h, v in zip(model.tables, model.hist,
                                                               model.vm))
    nbytes += 2 * model.d.nbytes  # d read, f written
    plastic = float(np.mean(np.concatenate([h[:, 6] for h in model.hist]) > 0))
    return {"points": npts, "steps": nsteps, "s per step": per,
            "us per point per step (all-in)": per / npts * 1e6,
            "us per point per step (kernel)": kern / npts * 1e6,
            "python overhead per step (us)": (per - kern) * 1e6,
            "kernel bytes per step": nbytes, "plastic fraction of points": plastic,
            "stable estimate": model_lanczos_cost(model, per)}


def model_lanczos_cost(model, step_s):
    model.stable_step.forget()
    t0 = time.perf_counter()
    model.stable_time_step()
    cold = time.perf_counter() - t0
    it_cold = model.stable_step.info["iterations"]
    t0 = time.perf_counter()
    model.stable_time_step()
    warm = time.perf_counter() - t0
    return {"products with K (cold, warm)": [it_cold, model.stable_step.info["iterations"]],
            "cost in steps (cold, warm)": [cold / step_s, warm / step_s]}


def bandwidth():
    a = np.ones(2 ** 25)  # 256 MB
    b = np.empty_like(a)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t0)
    return 2 * a.nbytes / best  # read + write


def numpy_j2_plane(F, Cp, ep, mu, K, sy):
    """The same Hencky J2 return map, vectorized numpy, plane strain.
    F: (2, 2, ...) in-plane; Cp: (4, ...) = Cp^-1 xx, yy, zz, xy; ep."""
    a, b, c, d = F[0, 0], F[0, 1], F[1, 0], F[1, 1]
    J = a * d - b * c
    cxx, cyy, czz, cxy = Cp
    w00, w01 = cxx * a + cxy * b, cxx * c + cxy * d
    w10, w11 = cxy * a + cyy * b, cxy * c + cyy * d
    b00, b01, b11 = a * w00 + b * w10, a * w01 + b * w11, c * w01 + d * w11
    mm, hd = 0.5 * (b00 + b11), 0.5 * (b00 - b11)
    r = np.sqrt(hd ** 2 + b01 ** 2)
    safe = np.where(r > 0, r, 1.0)
    c2, s2 = np.where(r > 0, hd / safe, 1.0), np.where(r > 0, b01 / safe, 0.0)
    e = 0.5 * np.log(np.array([mm + r, mm - r, czz]))
    tr = e.sum(axis=0)
    t = 2 * mu * (e - tr / 3)
    q = np.sqrt(1.5 * (t ** 2).sum(axis=0))
    f = q - sy
    yld = f > 0
    dg = np.where(yld, f / (3 * mu), 0.0)
    fac = np.where(yld, 1 - 3 * mu * dg / np.where(q > 0, q, 1.0), 1.0)
    t = t * fac
    x = np.exp(2 * (t / (2 * mu) + tr / 3))
    hm, hdd = 0.5 * (x[0] + x[1]), 0.5 * (x[0] - x[1])
    n00, n01, n11 = hm + hdd * c2, hdd * s2, hm - hdd * c2
    i00, i01, i10, i11 = d / J, -b / J, -c / J, a / J
    u00, u01 = i00 * n00 + i01 * n01, i00 * n01 + i01 * n11
    u10, u11 = i10 * n00 + i11 * n01, i10 * n01 + i11 * n11
    Cnew = np.array([u00 * i00 + u01 * i01, u10 * i10 + u11 * i11, x[2],
                     u00 * i10 + u01 * i11])
    Cp = np.where(yld, Cnew, Cp)
    p = K * tr
    tm, tdd = p + 0.5 * (t[0] + t[1]), 0.5 * (t[0] - t[1])
    k00, k01, k11 = tm + tdd * c2, tdd * s2, tm - tdd * c2
    P = np.array([[(k00 * d - k01 * b) / J, (-k00 * c + k01 * a) / J],
                  [(k01 * d - k11 * b) / J, (-k01 * c + k11 * a) / J]])
    return P, Cp, ep + dg


def skfem_way(steps):
    """Internal force by asm(LinearForm) with interpolated F, every step."""
    m, bases, model = make("fe")
    b = bases[0]
    mt = model.materials[0]
    u = np.zeros(b.N)
    nel, nq = b.dx.shape
    Cp = np.zeros((4, nel, nq))
    Cp[:3] = 1.0
    ep = np.zeros((nel, nq))
    rng = np.random.default_rng(0)
    u[b.nodal_dofs[1]] = -1e-4 * m.p[1] + 1e-6 * rng.standard_normal(m.nvertices)

    @skfem.LinearForm
    def fint(v, w):
        return ddot(w["P"], v.grad)

    t0 = time.perf_counter()
    for _ in range(steps):
        H = b.interpolate(u).grad  # (2, 2, nel, nq)
        F = H + np.eye(2)[:, :, None, None]
        P, Cp_new, ep_new = numpy_j2_plane(F, Cp, ep, mt.mu, mt.bulk, mt.yield_stress)
        f = skfem.asm(fint, b, P=P)
        u -= 1e-12 * f  # a stand-in update, so that each step is a new state
    return (time.perf_counter() - t0) / steps


def main(steps=300, baseline_steps=20):
    bw = bandwidth()
    with force_threads_env(1):  # the one-core figures
        fe = step_cost("fe", steps)
        co = step_cost("coupled", steps)
    sk = skfem_way(baseline_steps)
    threads = {"fe": thread_speedup("fe", steps), "coupled": thread_speedup("coupled", steps),
               "machine: a numba loop's speed-up in 2 threads": thread_floor()}
    out = {
        "machine copy bandwidth GB/s": bw / 1e9,
        "fe": fe, "coupled (20% meshfree)": co,
        "coupled / fe per step": co["s per step"] / fe["s per step"],
        "fe kernel bytes / bandwidth (us, the floor)": fe["kernel bytes per step"] / bw * 1e6,
        "skfem asm(LinearForm) s per step": sk,
        "skfem way / ours per step": sk / fe["s per step"],
        "threads (all-in, min of 3 alternating)": threads,
    }
    print(json.dumps(out, indent=1, default=float))
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "explicit.json").write_text(json.dumps(out, indent=1, default=float))
    return out


# -- 3D: the Taylor bar ----------------------------------------------------------

def taylor_one(level, model, t1, t2, reps=5):
    """One configuration, in this process, with whatever skfem_meshfree it imports:
    the steps from ``t1`` to ``t2`` (s) of the impact (the difference of a run to
    t1 and one to t2: the fixed cost of a run cancels), then the kernel alone at
    the final state."""
    import importlib.util

    import skfem_meshfree
    root = Path(skfem_meshfree.__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("taylor_bar", root / "examples" /
                                                  "taylor_bar.py")
    tb = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tb)

    def window(t):
        m, bases, md = tb.build(level, model)
        md.stable_time_step()
        t0 = time.perf_counter()
        r = md.run(t, progress=False, record_every=10)
        return time.perf_counter() - t0, r, md
    window(0.5e-6)  # compile (or load) every kernel the run uses
    wa, ra, _ = window(t1)
    wb, rb, md = window(t2)
    npts = sum(t.npoints for t in md.tables)
    nsteps = rb.steps - ra.steps
    wall = wb - wa
    # the kernel alone at the final state, as the run calls it (history written)
    force = _run_force(md)
    f = np.zeros((md.nnodes, md.dim))
    keep = [h.copy() for h in md.hist]
    best = np.inf
    for _ in range(reps):
        f[:] = 0.0
        t1 = time.perf_counter()
        force(f)
        best = min(best, time.perf_counter() - t1)
        for h, k in zip(md.hist, keep):
            h[:] = k
    return {"level": level, "model": model, "points": npts, "steps": int(nsteps),
            "window (us)": [float(ra.time[-1] * 1e6), float(rb.time[-1] * 1e6)],
            "stable dt estimates": len(rb.stable_dt) - len(ra.stable_dt), "wall s": wall,
            "us per point per step (all-in)": wall / nsteps / npts * 1e6,
            "us per point per step (kernel)": best / npts * 1e6,
            "kernel share of the run": best * nsteps / wall,
            "max effective plastic strain": float(max(h[:, 6].max() for h in md.hist)),
            "code": str(root)}


def _run_force(md):
    """``force(f)``: the internal force at ``md``'s state into f as the run computes it
    (history written, proxies monitored); a ``--baseline`` from before zone_force.py
    by its private method."""
    if not hasattr(md, "zone_forces"):
        return lambda f: md._fint(md.d, f, False, monitor=True)
    from skfem_meshfree.explicit.zone_force import internal_force_into
    return lambda f: internal_force_into(md.zone_forces, md.d, f, False, md.t, monitor=True)


def quick_one(kind, steps):
    """All-in CPU seconds per step of ``kind`` ("fe", "coupled"), one force thread."""
    os.environ["SKFEM_MESHFREE_FORCE_THREADS"] = "1"
    return {"kind": kind, "s per step": all_in(make(kind)[2], steps, time.process_time)[0]}


def quick_main(steps=100, baseline=None, reps=3):
    """``--quick``: min of ``reps`` of :func:`quick_one` in child processes, for the
    baseline and this tree alternately; the after / before ratio per step."""
    codes = dict([("before", Path(baseline))] if baseline else [], after=HERE.parent)
    best = {}
    for _, kind, (label, code) in [(r, k, c) for r in range(reps) for k in ("fe", "coupled")
                                   for c in codes.items()]:
        row = _child(code, "--quick-one", kind, steps)
        best[label, kind] = min(best.get((label, kind), np.inf), row["s per step"])
        print(json.dumps({"code": label, **row}), flush=True)
    summary = {f"{label} {kind} s per step": v for (label, kind), v in best.items()}
    for kind in ("fe", "coupled") if baseline is not None else ():
        summary[f"{kind} after / before"] = best["after", kind] / best["before", kind]
    print(json.dumps(summary, indent=1))
    return summary


def _child(code, *args):
    """This script with ``args`` in a child importing the package from ``code``: its
    last line, JSON."""
    out = subprocess.run([sys.executable, __file__, *map(str, args)], capture_output=True,
                         env=dict(os.environ, PYTHONPATH=str(code)), text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def taylor_main(levels=(1, 2, 3), models=("fe", "coupled", "mf"), window=(10e-6, 20e-6),
                baseline=None):
    codes = dict([("before", Path(baseline))] if baseline else [], after=HERE.parent)
    rows = []
    for level in levels:
        for model in models:
            for label, code in codes.items():  # before and after alternately
                row = _child(code, "--taylor-one", level, model, *window)
                row["code"] = label
                rows.append(row)
                print(json.dumps(row), flush=True)
    key = "us per point per step (all-in)"
    kkey = "us per point per step (kernel)"

    def get(label, level, model):
        return next((r for r in rows if (r["code"], r["level"], r["model"]) ==
                     (label, level, model)), None)
    summary = []
    for level in levels:
        for label in codes:
            fe = get(label, level, "fe")
            for model in models:
                r = get(label, level, model)
                line = {"code": label, "level": level, "model": model, "points": r["points"],
                        "all-in": r[key], "kernel": r[kkey],
                        "estimates": r["stable dt estimates"], "steps": r["steps"]}
                if fe is not None:
                    line["per step / fe (all-in)"] = (r[key] * r["points"]) / (
                        fe[key] * fe["points"])
                if label == "after" and "before" in codes:
                    b = get("before", level, model)
                    line["before / after (all-in)"] = b[key] / r[key]
                    line["before / after (kernel)"] = b[kkey] / r[kkey]
                summary.append(line)
    nan = float("nan")
    print("\ncode   level model    points  all-in us/pt/step  kernel  estimates  "
          "vs fe  before/after (all-in, kernel)")
    for ln in summary:
        print(f"{ln['code']:6s} {ln['level']:5d} {ln['model']:8s} {ln['points']:6d}  "
              f"{ln['all-in']:17.3f}  {ln['kernel']:6.3f}  {ln['estimates']:9d}  "
              + "  ".join(f"{ln.get(k, nan):5.2f}" for k in (
                  "per step / fe (all-in)", "before / after (all-in)",
                  "before / after (kernel)")))
    out = {"window (us)": [window[0] * 1e6, window[1] * 1e6], "runs": rows,
           "summary": summary}
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "explicit_3d.json").write_text(json.dumps(out, indent=1, default=float))
    return out


#: The stroke timed per mesh (in), after the warm-up of explicit_forging.py.
FORGING_STROKES = {40: 0.04, 80: 0.015}


def forging_main(meshes=(40, 80), baseline=None, reps=2):
    """``--forging``: :mod:`explicit_forging` per mesh and model, before and
    after alternately in children; the minima of ``reps`` and the ratios."""
    codes = dict([("before", Path(baseline))] if baseline else [], after=HERE.parent)
    script = HERE / "explicit_forging.py"
    best = {}
    for _ in range(reps):
        for n in meshes:
            for kind in ("fe", "coupled"):
                for label, code in codes.items():
                    out = subprocess.run(
                        [sys.executable, str(script), str(n), kind, str(FORGING_STROKES[n])],
                        capture_output=True, text=True, check=True,
                        env=dict(os.environ, PYTHONPATH=str(code),
                                 SKFEM_MESHFREE_FORCE_THREADS="1"))
                    row = json.loads(out.stdout.strip().splitlines()[-1])
                    print(json.dumps({"code": label, **row}), flush=True)
                    key = (label, n, kind)
                    if key not in best or row["cpu s per step (all-in)"] < \
                            best[key]["cpu s per step (all-in)"]:
                        best[key] = row
    summary = []
    for (label, n, kind), row in sorted(best.items()):
        fe = best[label, n, "fe"]
        line = {"code": label, **row,
                "coupled / fe per in (all-in)": (
                    row["cpu s per step (all-in)"] * row["steps per in"]) / (
                    fe["cpu s per step (all-in)"] * fe["steps per in"])}
        if label == "after" and "before" in codes:
            b = best["before", n, kind]
            line["before / after (all-in)"] = b["cpu s per step (all-in)"] / \
                row["cpu s per step (all-in)"]
            line["before / after (kernel)"] = b["cpu s per step (kernel)"] / \
                row["cpu s per step (kernel)"]
        summary.append(line)
    print("\ncode   mesh     model    all-in  kernel us/pt/step  all-in/kernel  steps/in  "
          "coupled/fe per in")
    for ln in summary:
        print(f"{ln['code']:6s} {ln['mesh']:8s} {ln['model']:8s} "
              f"{ln['us per point per step (all-in)']:6.3f}  "
              f"{ln['us per point per step (kernel)']:6.3f}             "
              f"{ln['all-in / kernel']:5.2f}  {ln['steps per in']:8.0f}  "
              f"{ln['coupled / fe per in (all-in)']:5.2f}")
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "explicit_forging.json").write_text(
        json.dumps({"summary": summary}, indent=1, default=float))
    return summary


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in ("--quick-one", "--taylor-one"):
        a = sys.argv[2:]
        row = quick_one(a[0], int(a[1])) if sys.argv[1] == "--quick-one" else \
            taylor_one(int(a[0]), a[1], float(a[2]), float(a[3]))
        print(json.dumps(row, default=float))
        sys.exit(0)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--taylor", action="store_true", help="the 3D section (Taylor bar)")
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--models", nargs="+", default=["fe", "coupled", "mf"])
    ap.add_argument("--window", type=float, nargs=2, default=[10.0, 20.0],
                    help="the time window of the Taylor bar runs, us")
    ap.add_argument("--baseline", default=None,
                    help="a checkout of the code before, measured alternately")
    ap.add_argument("--quick", action="store_true",
                    help="only the all-in step of FE-only and coupled (min of --reps), "
                         "before / after with --baseline")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--forging", action="store_true",
                    help="the forging example's step, 40 x 30 and 80 x 60")
    ap.add_argument("--meshes", type=int, nargs="+", default=[40, 80])
    args = ap.parse_args()
    if args.forging:
        forging_main(tuple(args.meshes), args.baseline, args.reps)
    elif args.quick:
        quick_main(args.steps, args.baseline, args.reps)
    elif args.taylor:
        taylor_main(tuple(args.levels), tuple(args.models),
                    (args.window[0] * 1e-6, args.window[1] * 1e-6), args.baseline)
    else:
        main(args.steps)
