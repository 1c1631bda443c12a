"""numba's first-call cost: cold (empty cache) and warm (cache filled) runs of three
small workloads, each in a fresh process, side by side with the same FE-only work in
scikit-fem (which compiles nothing).

- ``static``: a coupled Q1 / meshfree Poisson model on 20 x 20 quads (basis, ``asm``,
  ``solve``), against the FE-only model on the same mesh;
- ``explicit2d``: a coupled 2D J2 block, 5 explicit steps;
- ``explicit3d``: a coupled 3D J2 block (hexahedra), 5 explicit steps;
- ``quickstart``: ``examples/quickstart.py`` as a user runs it (output to a temporary
  folder);
- ``warmup``: ``python -m skfem_meshfree warmup`` (what it costs on an empty cache).

Cold runs point ``NUMBA_CACHE_DIR`` at an empty folder; warm runs reuse it.  CPU time
is the child's user + system time (what compiling costs whatever the machine's load),
wall time its elapsed time.

    python benchmarks/bench_compile.py [--out benchmarks/results/compile.json] [--repeat 1]
        [--only quickstart explicit2d ...] [--after-warmup]

``--after-warmup`` runs ``python -m skfem_meshfree warmup`` on each fresh cache first,
then the workload twice: its "cold" figures are then those of a first run after warmup.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WORK = {
    "static": """
import numpy as np, skfem
from skfem.models.poisson import laplace, unit_load
from skfem_meshfree import MeshfreeBasis
m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 21), np.linspace(0, 1, 21))
m = m.with_subdomains({"fe": lambda x: x[0] < 0.5, "mf": lambda x: x[0] >= 0.5})
e = skfem.ElementQuad1()
fe = skfem.Basis(m, e, elements="fe")
mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)
K = skfem.asm(laplace, [fe, mf]); f = skfem.asm(unit_load, [fe, mf])
d = skfem.solve(*skfem.condense(K, f, D=fe.get_dofs()))
""",
    "static_fe": """
import numpy as np, skfem
from skfem.models.poisson import laplace, unit_load
import skfem_meshfree  # noqa: F401  (the package imported, its FE path)
m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 21), np.linspace(0, 1, 21))
b = skfem.Basis(m, skfem.ElementQuad1())
K = skfem.asm(laplace, b); f = skfem.asm(unit_load, b)
d = skfem.solve(*skfem.condense(K, f, D=b.get_dofs()))
""",
    "explicit2d": None,
    "explicit3d": None,
    "quickstart": """
import runpy, sys, tempfile
sys.argv = ["quickstart.py", "--out", tempfile.mkdtemp()]
runpy.run_path("examples/quickstart.py", run_name="__main__")
""",
    "warmup": """
from skfem_meshfree.__main__ import main
main(["warmup", "--quiet"])
""",
}

# a coupled J2 block (FE for x >= 0.5), fixed at x = 1, struck at x = 0: 5 steps
_EXPLICIT = """
import numpy as np, skfem
from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import J2Plasticity, Model
{mesh}
m = m.with_subdomains({{"fe": lambda x: x[0] >= 0.5, "mf": lambda x: x[0] < 0.5}})
fe = skfem.Basis(m, e, elements="fe", intorder=3)
mf = MeshfreeBasis(m, e, elements="mf", support=2.0)
md = Model([fe, mf], J2Plasticity(E=200e3, nu=0.3, yield_stress=250.0), density=7.8e-9)
md.fix(fe.get_dofs(lambda x: x[0] == 1.0).all(), displacement=0.0)
v = np.zeros(fe.N); v[fe.nodal_dofs[0]] = -1e3 * (1 - m.p[0])
md.set_initial_velocity(v)
dt = 0.9 * md.stable_time_step()
md.run(5 * dt, dt=dt, progress=False)
"""
WORK["explicit2d"] = _EXPLICIT.format(mesh=(
    "m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))\n"
    "e = skfem.ElementVector(skfem.ElementQuad1())"))
WORK["explicit3d"] = _EXPLICIT.format(mesh=(
    "g = np.linspace(0, 1, 5)\nm = skfem.MeshHex.init_tensor(g, g, g)\n"
    "e = skfem.ElementVector(skfem.ElementHex1())"))


def child(code, cache, root):
    """Run ``code`` in a fresh interpreter; its CPU (user + system) and wall seconds."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(root))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=root,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "compile.json"))
    ap.add_argument("--repeat", type=int, default=1, help="cold/warm pairs per workload")
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[1]),
                    help="checkout to import skfem_meshfree from")
    ap.add_argument("--only", nargs="*", default=[w for w in WORK if w != "warmup"],
                    choices=list(WORK))
    ap.add_argument("--after-warmup", action="store_true",
                    help="run the warmup command on each fresh cache first")
    args = ap.parse_args(argv)
    rows = []
    for name in args.only:
        for rep in range(args.repeat):
            with tempfile.TemporaryDirectory() as cache:
                if args.after_warmup:
                    child(WORK["warmup"], cache, args.root)
                cold = child(WORK[name], cache, args.root)
                warm = child(WORK[name], cache, args.root)
            row = {"workload": name, "repeat": rep, "after warmup": args.after_warmup,
                   "cold cpu s": cold[0], "cold wall s": cold[1],
                   "warm cpu s": warm[0], "warm wall s": warm[1]}
            rows.append(row)
            print(f"{name:11s} cold {cold[0]:7.1f} s CPU {cold[1]:7.1f} s wall | "
                  f"warm {warm[0]:6.1f} s CPU {warm[1]:6.1f} s wall", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        code = subprocess.run(["git", "-C", args.root, "describe", "--always", "--dirty"],
                              capture_output=True, text=True).stdout.strip()
    except OSError:
        code = ""
    out.write_text(json.dumps({"command": "python benchmarks/bench_compile.py "
                               + " ".join(argv if argv is not None else sys.argv[1:]),
                               "root": args.root, "code": code, "machine": "2-core VM",
                               "cpus": os.cpu_count(), "rows": rows}, indent=1))
    return rows


if __name__ == "__main__":
    main()
