"""Scale: basis build, assembly and solves from 1e4 to 1e6 nodes, time and memory.

2D Poisson on the unit square, -lap u = 2 pi^2 sin(pi x) sin(pi y), u = 0 on the
boundary (exact u = sin(pi x) sin(pi y)), MeshQuad grids, n = 1, c = 2, LBI;
three models on the same grid, each in a fresh process so that memory
figures are its own: scikit-fem's Q1 (``fe``), the strip x < 0.1 meshfree and
the rest Q1 (``mf10``), all meshfree (``mf``).  Per row: basis time, peak
resident memory during the basis build above what the process held before it,
resident memory after it (what the bases keep), assembly time, direct solve
(scipy's SuperLU) and AMG-CG (:func:`skfem_meshfree.solver`) with its
iterations, and the largest nodal error.  3D rows: pure meshfree hexahedral
bases on n^3 nodes against scikit-fem's Q1 hexahedral basis.

    python benchmarks/bench_scale.py                       # 4e4 and 1.6e5 nodes, 30^3
    python benchmarks/bench_scale.py --sizes 1e4 4e4 1.6e5 1e6 --hex 30 60
    python benchmarks/bench_scale.py --threads 1           # the single-core figures
    python benchmarks/bench_scale.py --code /tmp/old       # "before": an older checkout
    python benchmarks/bench_scale.py --sizes 1e6 --repeat 3 --no-direct --compare /tmp/old
                                        # before and after, each row's runs side by side
    python benchmarks/bench_scale.py --sizes 1e6 --models fe mf10 --repeat 3 --no-direct
                                                           # min of 3, interleaved

Prints a table and fitted exponents (time ~ N^p over the sizes), and writes
``benchmarks/results/scale.json``.  The 1e6 row takes about 2 minutes per model
here (2 cores) without the direct solves, which ``--direct-max`` leaves out
above 2e5 unknowns for meshfree models by default (SuperLU took 284 s there).
"""
import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def rss_mb():
    """Resident memory of this process, MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


class PeakMemory(threading.Thread):
    """Samples the resident memory every 2 ms until stopped."""

    def __init__(self):
        super().__init__(daemon=True)
        self.peak, self.running = rss_mb(), True

    def run(self):
        while self.running:
            self.peak = max(self.peak, rss_mb())
            time.sleep(0.002)

    def stop(self):
        self.running = False
        self.join()
        return max(self.peak, rss_mb())


def _bases_2d(model, n):
    import skfem

    from skfem_meshfree import MeshfreeBasis
    x = np.linspace(0.0, 1.0, n + 1)
    m = skfem.MeshQuad.init_tensor(x, x)
    e = skfem.ElementQuad1()
    if model == "fe":
        return m, [skfem.Basis(m, e)], None
    if model == "mf":
        mf = MeshfreeBasis(m, e, order=1, support=2.0)
        return m, [mf], mf
    zone = m.p[0, m.t].mean(axis=0) < 0.1
    mf = MeshfreeBasis(m, e, elements=np.nonzero(zone)[0], order=1, support=2.0)
    return m, [skfem.Basis(m, e, elements=np.nonzero(~zone)[0]), mf], mf


def row_2d(model, nodes, direct_max, warm):
    """One 2D row (run in its own process)."""
    import scipy.sparse as sp
    import skfem
    from skfem import BilinearForm, LinearForm
    from skfem.helpers import dot, grad

    try:
        from skfem_meshfree import solver
    except ImportError:  # a checkout from before skfem_meshfree.solver (--code)
        solver = _plain_amg

    n = int(round(np.sqrt(nodes))) - 1
    if warm:  # compile the numba kernels and import pyamg outside the timing
        # 32 x 32 cells: the mf10 strip (3 cells wide) has particles, so the RK
        # kernels run here (on 8 x 8 it had none, and the timed build loaded them)
        _, wb, _ = _bases_2d(model, 32)
        Kw = skfem.asm(BilinearForm(lambda u, v, w: dot(grad(u), grad(v))), wb)
        skfem.asm(LinearForm(lambda v, w: w.x[0] * v), wb)
        solver("amg", tol=1e-10)(Kw + sp.identity(Kw.shape[0]), np.ones(Kw.shape[0]))
    base = rss_mb()
    peak = PeakMemory()
    peak.start()
    t0 = time.perf_counter()
    m, bases, mf = _bases_2d(model, n)
    t_basis = time.perf_counter() - t0
    peak_mb = peak.stop() - base
    resident_mb = rss_mb() - base

    @BilinearForm
    def lap(u, v, w):
        return dot(grad(u), grad(v))

    @LinearForm
    def load(v, w):
        return 2 * np.pi ** 2 * np.sin(np.pi * w.x[0]) * np.sin(np.pi * w.x[1]) * v

    t0 = time.perf_counter()
    K = skfem.asm(lap, bases) if len(bases) > 1 else skfem.asm(lap, bases[0])
    f = skfem.asm(load, bases) if len(bases) > 1 else skfem.asm(load, bases[0])
    t_asm = time.perf_counter() - t0
    D = m.boundary_nodes()
    A, b, x, I = skfem.condense(K, f, D=D)
    import skfem_meshfree
    out = dict(model=model, package=str(Path(skfem_meshfree.__file__).parent),
               nodes=int(m.nvertices), dofs=int(K.shape[0]), basis_s=t_basis,
               asm_s=t_asm, peak_mb=peak_mb, resident_mb=resident_mb,
               nnz_per_row=K.nnz / K.shape[0])
    exact = np.sin(np.pi * m.p[0]) * np.sin(np.pi * m.p[1])

    def err(u):
        uh = mf.nodal_values(u) if mf is not None else u
        return float(np.abs(uh - exact).max())

    if A.shape[0] <= direct_max or (model == "fe" and direct_max >= 0):
        t0 = time.perf_counter()
        u = skfem.solve(A, b, x, I)
        out.update(direct_s=time.perf_counter() - t0, direct_error=err(u))
    s = solver("amg", tol=1e-10)
    t0 = time.perf_counter()
    u = skfem.solve(A, b, x, I, solver=s)
    out.update(amg_s=time.perf_counter() - t0, amg_iterations=s.iterations, error=err(u))
    return out


def _plain_amg(kind, tol):
    """The same AMG-CG as skfem_meshfree.solver('amg'), for older checkouts."""
    import pyamg

    def solve(A, b, **kw):
        res = []
        ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric")
        x = ml.solve(b, tol=tol, maxiter=1000, accel="cg", residuals=res)
        solve.iterations = len(res) - 1
        return x
    return solve


def row_hex(model, n, warm):
    """One 3D row: the basis on (n+1)^3 nodes (run in its own process)."""
    import skfem

    from skfem_meshfree import MeshfreeBasis
    x = np.linspace(0.0, 1.0, n)
    if warm:
        m0 = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 4)] * 3)
        (skfem.Basis if model == "fe" else MeshfreeBasis)(m0, skfem.ElementHex1())
    m = skfem.MeshHex.init_tensor(x, x, x)
    base = rss_mb()
    peak = PeakMemory()
    peak.start()
    t0 = time.perf_counter()
    if model == "fe":
        b = skfem.Basis(m, skfem.ElementHex1())
    else:
        b = MeshfreeBasis(m, skfem.ElementHex1(), order=1, support=2.0)
    t_basis = time.perf_counter() - t0
    peak_mb = peak.stop() - base
    import skfem_meshfree
    out = dict(model=model, package=str(Path(skfem_meshfree.__file__).parent),
               nodes=int(m.nvertices), basis_s=t_basis, peak_mb=peak_mb,
               resident_mb=rss_mb() - base, nbfun=int(b.Nbfun))
    del b
    return out


def _run_row(args, env):
    cmd = [sys.executable, __file__, "--row", *map(str, args)]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"row {args} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


#: Timings of a row that --repeat takes the minimum of, each on its own.
TIMES = ("basis_s", "asm_s", "direct_s", "amg_s")


def min_of(reps):
    """One row from repeated runs: each timing's minimum over them (the issue's
    "min of 3"), the rest from the first, the runs' timings kept as lists."""
    r = dict(reps[0])
    for k in TIMES:
        if k in r:
            r[k] = min(q[k] for q in reps)
            if len(reps) > 1:
                r[k + "_runs"] = [q[k] for q in reps]
    return r


def print_ratios(rows):
    """The coupled and meshfree rows' times against FE's at each size."""
    by = {(r["nodes"], r["model"]): r for r in rows}
    for nodes in sorted({r["nodes"] for r in rows}):
        fe = by.get((nodes, "fe"))
        for model in ("mf10", "mf"):
            r = by.get((nodes, model))
            if fe and r:
                tot = lambda q: q["basis_s"] + q["asm_s"] + q["amg_s"]  # noqa: E731
                print(f"{nodes:.3g} nodes, {model}: total (basis + asm + AMG-CG) "
                      f"{tot(r) / tot(fe):.2f} x FE; basis + asm "
                      f"{(r['basis_s'] + r['asm_s']) / (fe['basis_s'] + fe['asm_s']):.2f} x FE; "
                      f"peak / resident {r['peak_mb'] / max(r['resident_mb'], 1):.2f}")


def fit_exponent(n, t):
    """p of t ~ N^p (least squares in log-log), or None with fewer than 2 sizes."""
    if len(n) < 2:
        return None
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=float, nargs="*", default=[4e4, 1.6e5],
                    help="2D node counts (square grids)")
    ap.add_argument("--models", nargs="*", default=["fe", "mf10", "mf"])
    ap.add_argument("--hex", type=int, nargs="*", default=[30],
                    help="3D: nodes per side of the pure meshfree hexahedral bases")
    ap.add_argument("--threads", type=int, default=None,
                    help="threads for the meshfree basis build (default: all cores)")
    ap.add_argument("--direct-max", type=float, default=2e5,
                    help="largest meshfree system solved directly (FE: always)")
    ap.add_argument("--no-direct", action="store_true",
                    help="no direct solves at all (FE's takes 30 s at 1e6 here)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each 2D row this many times (interleaved across the models, "
                         "each in its own process) and report each timing's minimum")
    ap.add_argument("--out", default=str(HERE / "results" / "scale.json"))
    ap.add_argument("--code", default=None,
                    help="run the rows on another checkout of the package (its root), "
                         "e.g. a git worktree of an older commit, for before/after")
    ap.add_argument("--compare", default=None, metavar="ROOT",
                    help="also run every row on another checkout (its root), each "
                         "right after this one's, and report both: before/after on a "
                         "machine whose speed drifts within minutes")
    ap.add_argument("--row", nargs="*", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.repeat < 1:
        ap.error(f"--repeat {a.repeat}: use 1 or more")
    if a.compare and a.code:
        ap.error("--compare and --code: give one (--code runs all rows on one checkout)")
    if a.row:
        kind = a.row[0]
        if kind == "2d":
            r = row_2d(a.row[1], float(a.row[2]), float(a.row[3]), warm=True)
        else:
            r = row_hex(a.row[1], int(a.row[2]), warm=True)
        print(json.dumps(r))
        return
    env = dict(os.environ)
    # one BLAS thread: OpenBLAS' own threads spin against ours and make AMG's
    # small dense and vector operations up to 10x slower on a busy machine
    env.setdefault("OPENBLAS_NUM_THREADS", "1")

    def with_package(root):
        """``env`` importing skfem_meshfree from checkout ``root`` (refused
        unless it has one: Python skips a missing PYTHONPATH entry silently)."""
        root = Path(root).resolve()
        if not (root / "skfem_meshfree" / "__init__.py").exists():
            ap.error(f"{root} holds no skfem_meshfree package; give a checkout's root")
        return dict(env, PYTHONPATH=os.pathsep.join(
            [str(root)] + [p for p in [env.get("PYTHONPATH")] if p]))

    env = with_package(a.code or HERE.parent)
    if a.threads:
        env["SKFEM_MESHFREE_THREADS"] = env["NUMBA_NUM_THREADS"] = str(a.threads)
    envs = {"": env}
    if a.compare:
        envs["compare"] = with_package(a.compare)
    rows, runs, compare_rows = [], [], []
    for nodes in a.sizes:
        reps = {(code, model): [] for code in envs for model in a.models}
        for rep in range(a.repeat):  # interleaved: fe, mf10, mf, fe, mf10, mf, ...
            for model in a.models:
                # with --compare: both checkouts, the one first that went second before
                for code, e in list(envs.items())[::-1 if rep % 2 else 1]:
                    r = _run_row(["2d", model, nodes, -1 if a.no_direct else a.direct_max], e)
                    if code:
                        r["code"] = a.compare
                    reps[code, model].append(r)
                    runs.append(r)
        for code in envs:
            for model in a.models:
                (compare_rows if code else rows).append(min_of(reps[code, model]))
    for code, rr in (("", rows), (a.compare, compare_rows)):
        if not rr:
            continue
        print(f"\n{code or a.code or 'this checkout'}, minimum of {a.repeat}:")
        print("| nodes | model | basis s | asm s | direct s | AMG-CG s (its) | peak MB during "
              "basis (resident after) | nnz/row | max nodal error |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in rr:
            d = f"{r['direct_s']:.2f}" if "direct_s" in r else "-"
            print(f"| {r['nodes']:.3g} | {r['model']} | {r['basis_s']:.2f} | {r['asm_s']:.2f} | "
                  f"{d} | {r['amg_s']:.2f} ({r['amg_iterations']}) | {r['peak_mb']:.0f} "
                  f"({r['resident_mb']:.0f}) | {r['nnz_per_row']:.1f} | {r['error']:.2e} |",
                  flush=True)
        print_ratios(rr)
    if a.compare:  # FE does not depend on the checkout: the lower FE minimum for both
        pooled = [min((q for q in rows + compare_rows if q["model"] == "fe"
                       and q["nodes"] == nodes), key=lambda q: q["basis_s"] + q["asm_s"]
                      + q["amg_s"]) for nodes in sorted({q["nodes"] for q in rows})
                  if "fe" in a.models]
        for code, rr in (("", rows), (a.compare, compare_rows)):
            print(f"\n{code or 'this checkout'} against the lower FE minimum of both series:")
            print_ratios(pooled + [q for q in rr if q["model"] != "fe"])
    fits = {}
    for model in a.models:
        rr = [r for r in rows if r["model"] == model]
        n = [r["nodes"] for r in rr]
        for key in ("basis_s", "asm_s", "amg_s"):
            fits[f"{model}_{key}"] = fit_exponent(n, [r[key] for r in rr])
    for model in a.models:
        line = ", ".join(f"{k.split('_', 1)[1]} N^{v:.2f}" for k, v in fits.items()
                         if k.startswith(model + "_") and v is not None)
        if line:
            print(f"{model}: {line}")
    hexrows = []
    for i, n in enumerate(a.hex):
        for j, model in enumerate(("fe", "mf")):
            for code, e in list(envs.items())[::-1 if (i + j) % 2 else 1]:
                r = _run_row(["hex", model, n], e)
                if code:
                    r["code"] = a.compare
                hexrows.append(r)
                print(f"hex {r['nodes']} nodes {model}{' (' + a.compare + ')' if code else ''}: "
                      f"basis {r['basis_s']:.2f} s, peak {r['peak_mb']:.0f} MB, resident "
                      f"{r['resident_mb']:.0f} MB, {r.get('nbfun', 0)} local functions",
                      flush=True)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    out = dict(rows=rows, fits=fits, hex=hexrows, threads=a.threads,
               cores=os.cpu_count(), repeat=a.repeat, runs=runs)
    if a.compare:
        compare_fits = {}
        for model in a.models:
            rr = [r for r in compare_rows if r["model"] == model]
            for key in ("basis_s", "asm_s", "amg_s"):
                compare_fits[f"{model}_{key}"] = fit_exponent([r["nodes"] for r in rr],
                                                              [r[key] for r in rr])
        out.update(compare=a.compare, compare_rows=compare_rows, compare_fits=compare_fits)
    with open(a.out, "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
