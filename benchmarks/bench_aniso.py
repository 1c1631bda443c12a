"""Supports on stretched cells: isotropic against directional (issue 13).

``python benchmarks/bench_aniso.py [--n 101] [--ncond 31] [--quick]`` solves
-Laplace u = f on [0, A] x [0, 1] with u = sin(pi x / A) sin(pi y) (zero on
the boundary), n x n nodes, so that the x-spacing is A times the y-spacing,
for A = 1, 2, 4, 10: pure meshfree, n = 1, c = 2, LBI, ``boundary="fe"``
(the boundary nodes are FE nodes, condensed), with ``support_shape=
"isotropic"`` (a_I = c h_I, h_I the longest edge at the node) and
``"directional"`` (a_Id = c h_Id, the node's extent along axis d), and the
FE Q1 baseline, all in one process after JIT warm-up.  Per case: nonzeros
per row of the stiffness, basis + assembly time, direct solve
(``scipy.sparse.linalg.spsolve`` on the condensed system), AMG-CG iterations
(``pyamg.smoothed_aggregation_solver(K).solve(b, tol=1e-8, maxiter=500,
accel="cg")``; 500 means no convergence; also with ``strength="evolution"``,
a strength of connection made for anisotropic operators: the stretched
Laplacian is one, FE Q1 included), the condition number of the
condensed stiffness on ``ncond`` x ``ncond`` nodes (dense eigenvalues; "near
zero" counts eigenvalues below 1e-6 of the largest) and the relative RMS
error of the nodal values against the exact solution.

Then the graded plate with a hole (examples/problems.py, elasticity, pure RK
LBI and the coupled FE/LBI model, meshfree for r < 2) at 32 x 48 and 64 x 96,
isotropic and directional: time (basis, assembly, solve with problems.SOLVER)
and the L2 / energy errors and sigma_xx(0, a) (exact 3).

Prints a table and writes ``benchmarks/results/aniso.json``.  Timings are
wall-clock on a shared machine: compare ratios from one run.
"""
import argparse
import functools
import inspect
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import skfem
from scipy.sparse.linalg import spsolve
from skfem.models.poisson import laplace

import skfem_meshfree.basis as mfb
from skfem_meshfree.solvers import AMG_STRENGTH, AMG_STRENGTH_ANISOTROPIC
from skfem_meshfree.zones import SupportOverlapWarning

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent / "examples"))
import problems as P  # noqa: E402

ASPECTS = (1, 2, 4, 10)
SHAPES = ("isotropic", "directional")
PLATE_MODELS = ("RK LBI", "FE/LBI coupled")
#: plate supports: the isotropic rule (before), the directional one at the same
#: c and at c = 2.5 (about the isotropic rule's energy error)
PLATE_SUPPORTS = (("isotropic", 2.0), ("directional", 2.0), ("directional", 2.5))


@functools.cache
def _forwards_support_shape():
    return "support_shape" in inspect.signature(mfb.MeshfreeBasis.__init__).parameters


class support_rule:
    """Context: every MeshfreeBasis built inside uses ``support_shape`` (passed
    on by MeshfreeBasis where it takes the argument, else set on its Zone)."""

    def __init__(self, support_shape):
        self.shape = support_shape

    def __enter__(self):
        self._zone = zone = mfb.Zone
        shape = self.shape
        self.zones = 0

        def forced(*args, **kwargs):  # overrides what MeshfreeBasis passes on
            kwargs["support_shape"] = shape
            self.zones += 1
            return zone(*args, **kwargs)
        mfb.Zone = forced
        return self

    def __exit__(self, *exc):
        mfb.Zone = self._zone
        if exc[0] is None and self.zones == 0:  # the rule would have been ignored
            raise RuntimeError("support_rule: no meshfree zone was built through "
                               "skfem_meshfree.basis.Zone inside the context.")


def meshfree(mesh, elem, support_shape, **kw):
    """A MeshfreeBasis with ``support_shape``."""
    if _forwards_support_shape():
        return mfb.MeshfreeBasis(mesh, elem, support_shape=support_shape, **kw)
    with support_rule(support_shape):
        return mfb.MeshfreeBasis(mesh, elem, **kw)


def grid(n, A):
    return skfem.MeshQuad1.init_tensor(np.linspace(0.0, A, n), np.linspace(0.0, 1.0, n))


def exact(x, A):
    return np.sin(np.pi * x[0] / A) * np.sin(np.pi * x[1])


def build(mesh, A, shape):
    """Basis, stiffness and load of the Poisson problem; ``shape`` None is FE Q1."""
    e = skfem.ElementQuad1()
    if shape is None:
        b = skfem.Basis(mesh, e)
    else:
        b = meshfree(mesh, e, shape, order=1, support=2.0, integration="lbi")
    K = skfem.asm(laplace, b)
    k2 = np.pi ** 2 * (1.0 / A ** 2 + 1.0)
    f = skfem.asm(skfem.LinearForm(lambda v, w: k2 * exact(w.x, A) * v), b)
    return b, K, f


def condition(A, shape, n):
    mesh = grid(n, A)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SupportOverlapWarning)
        _, K, _ = build(mesh, A, shape)
    free = np.setdiff1d(np.arange(K.shape[0]), mesh.boundary_nodes())
    ev = np.linalg.eigvalsh(K[free][:, free].toarray())
    return float(ev[-1] / ev[0]), int((ev < 1e-6 * ev[-1]).sum())


def poisson_case(A, shape, n, ncond, amg=True):
    import pyamg
    mesh = grid(n, A)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always", SupportOverlapWarning)
        b, K, f = build(mesh, A, shape)
    t1 = time.perf_counter()
    free = np.setdiff1d(np.arange(K.shape[0]), mesh.boundary_nodes())
    Kc, fc = K[free][:, free].tocsc(), f[free]
    t2 = time.perf_counter()
    d = np.zeros(K.shape[0])
    d[free] = spsolve(Kc, fc)
    t3 = time.perf_counter()
    res = {"A": A, "shape": shape or "FE Q1", "dofs": int(len(free)),
           "nnz_per_row": float(K.nnz / K.shape[0]), "basis_asm_s": t1 - t0,
           "direct_s": t3 - t2,
           "overlap_warning": any(issubclass(w.category, SupportOverlapWarning) for w in rec)}
    if amg:
        ml = pyamg.smoothed_aggregation_solver(Kc.tocsr())
        r = []
        t4 = time.perf_counter()
        ml.solve(fc, tol=1e-8, maxiter=500, accel="cg", residuals=r)
        res["amg_s"] = time.perf_counter() - t4
        res["amg_iterations"] = len(r) - 1
        res["amg_converged"] = bool(r[-1] <= 1e-8 * np.linalg.norm(fc))
        r = []  # a strength of connection made for anisotropic operators
        pyamg.smoothed_aggregation_solver(Kc.tocsr(), strength="evolution").solve(
            fc, tol=1e-8, maxiter=500, accel="cg", residuals=r)
        res["amg_evolution_iterations"] = len(r) - 1
        res["amg_evolution_converged"] = bool(r[-1] <= 1e-8 * np.linalg.norm(fc))
        r = []  # the strength skfem_meshfree.solver("amg") uses by default
        pyamg.smoothed_aggregation_solver(Kc.tocsr(), strength=AMG_STRENGTH).solve(
            fc, tol=1e-8, maxiter=500, accel="cg", residuals=r)
        res["amg_package_iterations"] = len(r) - 1
        res["amg_package_converged"] = bool(r[-1] <= 1e-8 * np.linalg.norm(fc))
        r = []  # solver("amg", strength="anisotropic"): the preset for stretched cells
        pyamg.smoothed_aggregation_solver(Kc.tocsr(), strength=AMG_STRENGTH_ANISOTROPIC).solve(
            fc, tol=1e-8, maxiter=500, accel="cg", residuals=r)
        res["amg_anisotropic_iterations"] = len(r) - 1
        res["amg_anisotropic_converged"] = bool(r[-1] <= 1e-8 * np.linalg.norm(fc))
    uh = d if shape is None else b.nodal_values(d)
    ue = exact(mesh.p, A)
    res["nodal_error_rms"] = float(np.sqrt(np.mean((uh - ue) ** 2) / np.mean(ue ** 2)))
    res["cond"], res["near_zero"] = condition(A, shape, ncond)
    return res


def plate_case(nr, shape, model, support=2.0):
    plate = P.Plate()
    mesh = plate.mesh(nr, 3 * nr // 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SupportOverlapWarning)
        with support_rule(shape):
            r = P.solve_elastic(plate, mesh, model, support=support)
    return {"mesh": f"{nr} x {3 * nr // 2}", "model": model, "shape": shape,
            "support": support, "dofs": r["dofs"],
            "time_s": r["time_total"], "basis_s": r["time_basis"], "asm_s": r["time_asm"],
            "solve_s": r["time_solve"], "l2": r["l2"], "energy": r["energy"],
            "sxx_at_hole": r.get("sxx_at_hole")}


def main(argv=None):
    ap = argparse.ArgumentParser(description="isotropic vs directional supports")
    ap.add_argument("--n", type=int, default=101, help="nodes per side of the A grids")
    ap.add_argument("--ncond", type=int, default=31, help="nodes per side, condition numbers")
    ap.add_argument("--plate", default="32,64", help="plate levels nr (nt = 1.5 nr)")
    ap.add_argument("--quick", action="store_true", help="small grids, no plate (a smoke run)")
    ap.add_argument("--out", default=str(HERE / "results" / "aniso.json"))
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.ncond, args.plate = 21, 11, ""
    with warnings.catch_warnings():  # JIT warm-up
        warnings.simplefilter("ignore", SupportOverlapWarning)
        for shape in SHAPES:
            build(grid(6, 2), 2, shape)
    rows = []
    print(f"{'A':>3} {'support':12} {'nnz/row':>8} {'basis+asm':>9} {'direct':>8} "
          f"{'AMG it':>7} {'AMG ev':>7} {'AMG pk':>7} {'AMG an':>7} {'cond':>9} "
          f"{'near0':>5} {'err':>9} warn")
    for A in ASPECTS:
        for shape in (None,) + SHAPES:
            r = poisson_case(A, shape, args.n, args.ncond)
            rows.append(r)
            it = f"{r['amg_iterations']}" + ("" if r["amg_converged"] else "*")
            ev = (f"{r['amg_evolution_iterations']}"
                  + ("" if r["amg_evolution_converged"] else "*"))
            pk = (f"{r['amg_package_iterations']}"
                  + ("" if r["amg_package_converged"] else "*"))
            an = (f"{r['amg_anisotropic_iterations']}"
                  + ("" if r["amg_anisotropic_converged"] else "*"))
            print(f"{A:3d} {r['shape']:12} {r['nnz_per_row']:8.1f} {r['basis_asm_s']:8.2f}s "
                  f"{r['direct_s']:7.2f}s {it:>7} {ev:>7} {pk:>7} {an:>7} {r['cond']:9.3g} "
                  f"{r['near_zero']:5d} "
                  f"{r['nodal_error_rms']:9.2e} {'yes' if r['overlap_warning'] else ''}",
                  flush=True)
    print("(AMG it: pyamg's default strength; AMG ev: strength='evolution'; AMG pk: "
          "skfem_meshfree.solvers.AMG_STRENGTH, what solver('amg') uses; AMG an: "
          "solver('amg', strength='anisotropic'); * AMG-CG did not "
          "reach tol 1e-8 in 500 iterations)")
    ratios = {}
    for shape in ("FE Q1",) + SHAPES:
        base = next(r for r in rows if r["A"] == 1 and r["shape"] == shape)
        ratios[shape] = {
            str(A): {k: r[k] / base[k] for k in ("nnz_per_row", "direct_s", "amg_iterations",
                                                  "amg_evolution_iterations",
                                                  "amg_package_iterations",
                                                  "amg_anisotropic_iterations", "cond")}
            for A in ASPECTS for r in rows if r["A"] == A and r["shape"] == shape}
    plates = []
    levels = [int(s) for s in args.plate.split(",") if s]
    if levels:
        print(f"\nplate with a hole (elasticity, n = 1; time = basis + assembly + "
              f"solve)\n{'model':15} {'mesh':>8} {'support':16} {'time':>8} {'solve':>8} "
              f"{'L2':>9} {'energy':>9} {'sxx(0,a)':>8}")
    plate_ratio = {}
    for model in PLATE_MODELS:
        for shape, c in PLATE_SUPPORTS:
            for nr in levels:
                r = plate_case(nr, shape, model, c)
                plates.append(r)
                print(f"{model:15} {r['mesh']:>8} {f'{shape} {c:g}':16} {r['time_s']:7.2f}s "
                      f"{r['solve_s']:7.2f}s {r['l2']:9.3e} {r['energy']:9.3e} "
                      f"{r['sxx_at_hole']:8.4f}", flush=True)
            if len(levels) == 2:
                t = [r["time_s"] for r in plates[-2:]]
                plate_ratio[f"{model}, {shape} {c:g}"] = t[1] / (4.0 * t[0])
                print(f"{'':15} time({levels[1]}) / (4 time({levels[0]})) = "
                      f"{t[1] / (4.0 * t[0]):.2f}", flush=True)
    out = {"n": args.n, "ncond": args.ncond, "poisson": rows, "ratios_to_A1": ratios,
           "plate": plates, "plate_time_over_4x_coarse": plate_ratio}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print("wrote", args.out)
    return out


if __name__ == "__main__":
    main()
