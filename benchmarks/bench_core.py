"""Core benchmark: shape-function throughput, assembly against scikit-fem, JIT cost.

Run ``python benchmarks/bench_core.py`` (``--n 200`` is the issue's size; a
smaller ``--n`` for a quick look).  Prints the figures and writes them to
``benchmarks/results/core.json``.  All timings are wall-clock on this machine;
compare the ratios, which come from the same process.

1. Shape-function evaluation, 2D, values and gradients, on the numba kernel
   alone (neighbour lists prepared), after JIT warm-up: point-neighbour pairs
   per second on one core, n = 1 (c = 2) and n = 2 (c = 3); and values only,
   n = 1 (the points of the smoothed schemes' cell sides).
2. Pure meshfree on n x n quads, ``ElementVector(ElementQuad1())``, linear
   elasticity, Gauss integration on the FE basis' points (3 x 3): basis
   construction and ``asm`` time, stored nonzeros, time per nonzero, and the
   same for ``skfem.Basis`` on the same mesh; peak memory of each phase
   (tracemalloc, numpy allocations included).
3. Import plus first JIT compile in a fresh process with an empty numba cache,
   and a second process that reuses the cache.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity

from skfem_meshfree import MeshfreeBasis, set_fast_assembly
from skfem_meshfree.neighbours import find_neighbours
from skfem_meshfree.shape.rk import coupled_shape_functions

HERE = Path(__file__).parent


def throughput(order, support, n=100, reps=3, gradient=True):
    """Pairs per second of the coupled RK kernel (values + gradients, or
    values only)."""
    g = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(g, g)
    xp = np.c_[X.ravel(), Y.ravel()]
    h = 1.0 / n
    ap = np.full(len(xp), support * h)
    rng = np.random.default_rng(0)
    x = rng.uniform(0.1, 0.9, (200_000, 2))
    ptr, nbr = find_neighbours(x, xp, ap)
    scale = np.full(len(x), support * h)
    z = np.zeros(0, dtype=np.int64)
    fptr = np.zeros(len(x) + 1, dtype=np.int64)
    args = (x, scale, ptr, nbr, xp, ap, fptr, z, np.zeros((1, 2)), np.zeros(0),
            np.zeros((0, 2)), order)
    coupled_shape_functions(x[:10], scale[:10], ptr[:11], nbr[:ptr[10]], xp, ap,
                            fptr[:11], *args[7:], gradient=gradient)  # JIT warm-up
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        coupled_shape_functions(*args, gradient=gradient)
        best = min(best, time.perf_counter() - t)
    return {"order": order, "support": support, "gradient": gradient, "points": len(x),
            "pairs": int(len(nbr)), "seconds": best,
            "pairs_per_second": len(nbr) / best}


def _peak(fn):
    tracemalloc.start()
    t = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t  # inflated by tracing: not reported
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return out, dt, peak


def assembly(n):
    """Pure meshfree vs scikit-fem FE, n x n quads, vector linear elasticity."""
    g = np.linspace(0, 1, n + 1)
    m = skfem.MeshQuad.init_tensor(g, g)
    e = skfem.ElementVector(skfem.ElementQuad1())
    form = linear_elasticity(*lame_parameters(1.0, 0.3))
    # warm-up (JIT, scikit-fem caches) on a small mesh
    ms = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    skfem.asm(form, MeshfreeBasis(ms, e, order=1, support=2.0, integration="gauss"))
    out = {}
    makers = [("fe", lambda: skfem.Basis(m, e)),
              ("meshfree", lambda: MeshfreeBasis(m, e, order=1, support=2.0,
                                                integration="gauss"))]
    for name, make in makers:  # timing pass, no tracing
        t = time.perf_counter()
        basis = make()
        tb = time.perf_counter() - t
        t = time.perf_counter()
        K = skfem.asm(form, basis)
        ta = time.perf_counter() - t
        out[name] = {"time_basis": tb, "time_asm": ta, "nnz": int(K.nnz),
                     "Nbfun": int(basis.Nbfun), "asm_time_per_nnz": ta / K.nnz,
                     "total_time_per_nnz": (ta + tb) / K.nnz}
        if name == "meshfree":  # scikit-fem's generic loop on the same basis
            set_fast_assembly(False)
            t = time.perf_counter()
            K2 = skfem.asm(form, basis)
            out[name]["time_asm_generic"] = time.perf_counter() - t
            set_fast_assembly(True)
            out[name]["max_rel_diff_generic"] = float(abs(K - K2).max() / abs(K2).max())
            del K2
        del basis, K
    for name, make in makers:  # memory pass: tracemalloc peaks
        basis, _, pb = _peak(make)
        _, _, pa = _peak(lambda b=basis: skfem.asm(form, b))
        out[name]["peak_basis_MB"] = pb / 2**20
        out[name]["peak_asm_MB"] = pa / 2**20
        out[name]["peak_total_MB"] = (pb + pa) / 2**20
        del basis
    out["ratio_asm_time_per_nnz"] = (out["meshfree"]["asm_time_per_nnz"]
                                     / out["fe"]["asm_time_per_nnz"])
    out["ratio_generic_asm_time_per_nnz"] = (
        out["meshfree"]["time_asm_generic"] / out["meshfree"]["nnz"]
        / out["fe"]["asm_time_per_nnz"])
    out["ratio_total_time_per_nnz"] = (out["meshfree"]["total_time_per_nnz"]
                                       / out["fe"]["total_time_per_nnz"])
    out["n"] = n
    return out


JIT_SCRIPT = """
import time; t = time.perf_counter()
import numpy as np, skfem
from skfem_meshfree import MeshfreeBasis
m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
from skfem.models.poisson import laplace
b = MeshfreeBasis(m, skfem.ElementQuad1(), order=1)
b.probes(np.array([[0.3], [0.4]]))
skfem.asm(laplace, b)
print(time.perf_counter() - t)
"""


def jit_cost():
    """Import + first basis in fresh processes: empty cache, then warm cache."""
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        res = []
        for _ in range(2):
            t = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", JIT_SCRIPT], env=env,
                               capture_output=True, text=True, check=True)
            res.append({"inside": float(r.stdout.strip()),
                        "process": time.perf_counter() - t})
    return {"cold_cache_s": res[0]["inside"], "warm_cache_s": res[1]["inside"],
            "cold_process_s": res[0]["process"], "warm_process_s": res[1]["process"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description="core benchmark")
    ap.add_argument("--n", type=int, default=200, help="quads per side")
    ap.add_argument("--out", default=str(HERE / "results" / "core.json"))
    args = ap.parse_args(argv)
    res = {"throughput": [throughput(1, 2.0), throughput(2, 3.0),
                          throughput(1, 2.0, gradient=False)],
           "assembly": assembly(args.n), "jit": jit_cost()}
    for t in res["throughput"]:
        what = "shape functions" if t["gradient"] else "values only"
        print(f"{what} n={t['order']} c={t['support']}: "
              f"{t['pairs_per_second']:.3g} pairs/s ({t['pairs']} pairs, "
              f"{t['seconds']:.3f} s)")
    a = res["assembly"]
    for k in ("fe", "meshfree"):
        r = a[k]
        print(f"{k:>9} {a['n']}x{a['n']}: basis {r['time_basis']:.2f} s, asm "
              f"{r['time_asm']:.2f} s, nnz {r['nnz']}, Nbfun {r['Nbfun']}, "
              f"asm/nnz {r['asm_time_per_nnz'] * 1e9:.1f} ns, peak basis "
              f"{r['peak_basis_MB']:.0f} MB, peak asm {r['peak_asm_MB']:.0f} MB")
    print(f"meshfree generic asm (fast path off): {a['meshfree']['time_asm_generic']:.2f} s, "
          f"{a['ratio_generic_asm_time_per_nnz']:.2f}x FE per nonzero; matrices differ by "
          f"{a['meshfree']['max_rel_diff_generic']:.1e} (relative)")
    print(f"meshfree/FE asm time per nonzero: {a['ratio_asm_time_per_nnz']:.2f}x; "
          f"(basis + asm) per nonzero: {a['ratio_total_time_per_nnz']:.2f}x")
    j = res["jit"]
    print(f"import + first basis: {j['cold_cache_s']:.1f} s with an empty numba "
          f"cache, {j['warm_cache_s']:.1f} s with it warm")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2))
    print(f"wrote {args.out}")
    return res


if __name__ == "__main__":
    main()
