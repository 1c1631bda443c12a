"""The internal-force kernels alone: microseconds per integration point per step.

Run ``python benchmarks/bench_kernel.py``; prints the figures and writes
``benchmarks/results/kernel.json``.  One process, one core, the kernels called
directly (no ``Model``, no threads), J2 (Hencky) with F-bar:

- 2D: the forging block (2.0 x 1.5 in, plane strain, ``examples/forging.py``'s
  material) at 40 x 30 and 80 x 60 quads: FE (Q1, 2 x 2 Gauss) over the whole
  block, and the coupled model's meshfree zone (x < 1.0, n = 1, support 2,
  LBI, FE-type nodes on the interface, the symmetry plane and the anvil);
  :func:`~skfem_meshfree.explicit.force.internal_force_plane`.
- 3D: the Taylor bar of ``examples/taylor_bar.py`` at its level 2 (5 x 40
  hexahedra, the quarter cylinder mapped from a box): FE (2 x 2 x 2 Gauss) and
  the coupled model's meshfree zone (z < L0 / 3);
  :func:`~skfem_meshfree.explicit.force.internal_force_solid`.

Each in a yielding state: the top of the block (the impact end of the bar) is
pressed in along a loading path of ``LOAD_STEPS`` kernel calls that update
the history; the timed call is the next step of that path, from the saved
history (reset before every call), so the points that load plastically take
the return map in every timing ("yielding" in the output: the share of points
whose plastic strain grows in the timed call).  With the monitor (the
frequency proxies of the stable-step follower) on and off.  The figure is the
minimum over ``--reps`` calls.

``--baseline REV``: the same timings, alternately, for the force and material
modules of git revision ``REV`` (loaded from ``git archive`` as a separate
package, in the same process), the largest relative difference of the forces,
history and von Mises stress between the two, and their instruction mixes.

The instruction mix of each kernel (``inspect_asm`` of the signature timed,
the kernel's own function, all laws of the switch included, static counts):
fused multiply-adds (``vfmadd...``), packed (``...pd``) and scalar (``...sd``)
double-precision arithmetic, divisions, square roots, calls and references to
numba's reference counting (``NRT_incref`` / ``NRT_decref``).
"""
import argparse
import collections
import importlib
import io
import json
import os
import platform
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import J2Plasticity
from skfem_meshfree.explicit.force import gamma_table
from skfem_meshfree.explicit.materials import initial_history
from skfem_meshfree.tables import point_table

HERE = Path(__file__).parent
ROOT = HERE.parent
#: The forging block and material (examples/forging.py).
W, H = 2.0, 1.5
FORGING = dict(E=6.825e7, nu=0.3, yield_stress=6000.0)
#: The Taylor bar and material (examples/taylor_bar.py), level 2.
L0, R0 = 32.4, 3.2
TAYLOR = dict(E=117e3, nu=0.35, yield_stress=400.0, hardening=100.0)
LEVEL2 = (5, 40)
#: Kernel calls of the loading path before the timed one.
LOAD_STEPS = 8

# -- the models ------------------------------------------------------------------------


def forging_tables(n):
    """The point tables of the FE block and of the coupled model's meshfree zone."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, W, n + 1), np.linspace(0, H, 3 * n // 4 + 1))
    e = skfem.ElementVector(skfem.ElementQuad1())
    fe = point_table(skfem.Basis(m, e, intorder=3))
    mz = m.with_subdomains({"mf": lambda x: x[0] < 1.0})

    def essential_edges(x):
        return np.isclose(x[0], 0.0) | np.isclose(x[1], 0.0)

    mf = point_table(MeshfreeBasis(mz, e, elements="mf", order=1, support=2.0,
                                   boundary=essential_edges))
    return m, {"fe": fe, "meshfree": mf}


def forging_field(p):
    """The loading path's end: the block's top pressed in near the punch's axis
    (nodes p, (2, nnodes)); the deformation decays over 0.5 in from the corner
    x = 0, y = H."""
    x, y = p
    w = np.exp(-(x ** 2 + (H - y) ** 2) / 0.5 ** 2)
    return np.c_[0.01 * x * w, -0.02 * (y / H) * w]


def quarter_bar(nr, nz):
    """examples/taylor_bar.py's mapped box: the unit square to the quarter disc."""
    m = skfem.MeshHex.init_tensor(np.linspace(0, 1, nr + 1), np.linspace(0, 1, nr + 1),
                                  np.linspace(0, L0, nz + 1))
    u, v, zz = m.p
    return skfem.MeshHex(np.array([R0 * u * np.sqrt(1 - v ** 2 / 2),
                                   R0 * v * np.sqrt(1 - u ** 2 / 2), zz]), m.t)


def taylor_tables():
    m = quarter_bar(*LEVEL2)
    e = skfem.ElementVector(skfem.ElementHex1())
    fe = point_table(skfem.Basis(m, e, intorder=3))
    mz = m.with_subdomains({"mf": lambda x: x[2] < L0 / 3})
    mf = point_table(MeshfreeBasis(mz, e, elements="mf", order=1, support=2.0))
    return m, {"fe": fe, "meshfree": mf}


def taylor_field(p):
    """The impact end shortened and bulged: decays over 5 mm from z = 0."""
    x, y, z = p
    w = np.exp(-z / 5.0)
    return np.c_[0.05 * x * w, 0.05 * y * w, -0.5 * w]


# -- the kernels -----------------------------------------------------------------------


def load_baseline(rev):
    """The force and material modules of git revision ``rev`` as a separate
    package (``skfem_meshfree_kernel_<sha>``) in a cache folder of the
    temporary directory: ``(sha, explicit.force module)``."""
    sha = subprocess.run(["git", "rev-parse", rev], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout.strip()
    name = f"skfem_meshfree_kernel_{sha[:12]}"
    base = Path(tempfile.gettempdir()) / "skfem_meshfree_bench_kernel"
    pkg = base / name
    if not (pkg / "explicit" / "force" / "plane.py").exists():
        keep = ("skfem_meshfree/_csr.py", "skfem_meshfree/errors.py",
                "skfem_meshfree/explicit/errors.py", "skfem_meshfree/explicit/inputs.py",
                "skfem_meshfree/explicit/force/", "skfem_meshfree/explicit/materials/")
        data = subprocess.run(["git", "archive", "--format=tar", sha, "skfem_meshfree"],
                              cwd=ROOT, check=True, capture_output=True).stdout
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            for mem in tar.getmembers():
                if mem.isfile() and mem.name.startswith(keep) and mem.name.endswith(".py"):
                    out = pkg / mem.name[len("skfem_meshfree/"):]
                    out.parent.mkdir(parents=True, exist_ok=True)
                    out.write_bytes(tar.extractfile(mem).read())
        for init in (pkg / "__init__.py", pkg / "explicit" / "__init__.py"):
            init.write_text("")  # only the kernels: no scikit-fem hooks, no driver
    if str(base) not in sys.path:
        sys.path.insert(0, str(base))
    return sha, importlib.import_module(f"{name}.explicit.force")


class Case:
    """One point table in its yielding state, and the arguments of its kernel."""

    def __init__(self, name, table, u_end, material, nnodes):
        self.name, self.table = name, table
        self.dim = table.grad.shape[1]
        self.prm, self.kind = material.params(), material.law_id
        self.u = np.ascontiguousarray(u_end * (LOAD_STEPS + 1) / LOAD_STEPS)
        self.path = [np.ascontiguousarray(u_end * k / LOAD_STEPS)
                     for k in range(1, LOAD_STEPS + 1)]
        self.nnodes = nnodes
        self.gamma = gamma_table(table.ptr, table.grad)

    def fused(self, force):
        return force.internal_force_plane if self.dim == 2 else force.internal_force_solid

    def stresses(self, force, h0, monitor):
        """The stresses and the scatter by points, once each (for their
        instruction mix): ``Pw``."""
        t = self.table
        kern = force.plane_stresses if self.dim == 2 else force.solid_stresses
        Pw = np.empty((t.npoints, self.dim * self.dim))
        omega = np.zeros(t.npoints // t.nq) if monitor else None
        kern(self.u, t.ptr, t.nodes, t.grad, t.dx, t.nq, self.kind, self.prm, h0.copy(),
             np.zeros(t.npoints), True, False, 0, t.npoints // t.nq, Pw,
             self.gamma if monitor else None, omega)
        scatter = force.scatter_forces if self.dim == 2 else force.scatter_solid
        scatter(Pw, t.ptr, t.nodes, t.grad, np.zeros((self.nnodes, self.dim)))
        return Pw

    def history(self, force):
        """The history after the loading path with ``force``'s kernel."""
        t = self.table
        h = initial_history(t.npoints)
        vm = np.zeros(t.npoints)
        f = np.zeros((self.nnodes, self.dim))
        for u in self.path:
            self.fused(force)(u, t.ptr, t.nodes, t.grad, t.dx, t.nq, self.kind, self.prm, h,
                              vm, True, False, f)
        return h

    def call(self, force, h0, monitor):
        """One timed call from the history ``h0``: seconds, and (f, hist, vm, omega)."""
        t = self.table
        h = h0.copy()
        vm = np.zeros(t.npoints)
        f = np.zeros((self.nnodes, self.dim))
        args = (self.u, t.ptr, t.nodes, t.grad, t.dx, t.nq, self.kind, self.prm, h, vm, True,
                False, f)
        omega = np.zeros(t.npoints // t.nq)
        kern = self.fused(force)
        t0 = time.perf_counter()
        bad = kern(*args, self.gamma, omega) if monitor else kern(*args)
        sec = time.perf_counter() - t0
        assert bad < 0, f"{self.name}: det F <= 0 at point {bad}"
        return sec, (f, h, vm, omega if monitor else None)


def forging_cases(n):
    m, tables = forging_tables(n)
    u = forging_field(m.p)
    mat = J2Plasticity(**FORGING)
    return [Case(f"2D forging {n} x {3 * n // 4} {k}", t, u, mat, m.nvertices)
            for k, t in tables.items()]


def taylor_cases():
    m, tables = taylor_tables()
    u = taylor_field(m.p)
    mat = J2Plasticity(**TAYLOR)
    return [Case(f"3D Taylor bar level 2 {k}", t, u, mat, m.nvertices)
            for k, t in tables.items()]


# -- the instruction mix ---------------------------------------------------------------

_ARITH = re.compile(r"^v?(add|sub|mul|div|sqrt|max|min|fmadd\w*|fmsub\w*|fnmadd\w*|fnmsub\w*)"
                    r"(p|s)d$")


def instruction_mix(kernel, monitor=None):
    """Counts in the assembly of ``kernel``'s signature with (``monitor``) or
    without the proxies: FMAs, packed and scalar double arithmetic, divisions,
    square roots, calls.  The kernel is compiled again for it, without the
    disk cache (numba shows no assembly of cached code), with the same flags;
    the functions it inlines are in the count, those it calls are not."""
    sigs = [s for s in kernel.signatures if monitor is None
            or (str(s[-1]) not in ("none", "omitted(default=None)")) == monitor]
    if not sigs:
        return None
    opts = {k: v for k, v in kernel.targetoptions.items() if k not in ("nopython", "cache")}
    again = numba.njit(**opts)(kernel.py_func)
    again.compile(sigs[0])
    asm = again.inspect_asm(sigs[0])
    count = collections.Counter()
    body = False
    for line in asm.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0].endswith(":") and not parts[0].startswith("."):
            # a function's label: count the kernel's own body, not its Python wrapper
            body = parts[0].startswith("_ZN") and not parts[0].startswith("_ZN7cpython")
            continue
        if not body or parts[0].startswith("."):
            continue
        op = parts[0]
        if "NRT_incref" in line or "NRT_decref" in line:
            count["NRT refcount"] += 1
        if op.startswith("vf") and ("madd" in op or "msub" in op):
            count["fma"] += 1
        mt = _ARITH.match(op)
        if mt:
            count["packed pd" if mt.group(2) == "p" else "scalar sd"] += 1
            if mt.group(1) == "div":
                count["div"] += 1
            elif mt.group(1) == "sqrt":
                count["sqrt"] += 1
        elif op.startswith("call"):
            count["call"] += 1
    return {k: count[k] for k in ("fma", "packed pd", "scalar sd", "div", "sqrt", "call",
                                  "NRT refcount")}


# -- the run ---------------------------------------------------------------------------


def rel(a, b):
    s = np.abs(a).max()
    return float(np.abs(a - b).max() / s) if s > 0 else float(np.abs(a - b).max())


def measure(case, kernels, reps):
    """Per monitor flag: the minimum seconds of each kernel set over ``reps``
    calls, alternately, and the outputs of the first."""
    hists = {k: case.history(force) for k, force in kernels.items()}
    out = {}
    for monitor in (False, True):
        best = dict.fromkeys(kernels, np.inf)
        res = {}
        for k, force in kernels.items():  # compile, and the outputs
            res[k] = case.call(force, hists[k], monitor)[1]
            case.stresses(force, hists[k], monitor)
        for _ in range(reps):
            for k, force in kernels.items():
                best[k] = min(best[k], case.call(force, hists[k], monitor)[0])
        out[monitor] = best, res, hists
    return out


def main(reps=30, baseline=None, out=HERE / "results" / "kernel.json", sizes=(40, 80)):
    from skfem_meshfree.explicit import force as current
    kernels = {"kernel": current}
    base_sha = None
    if baseline:
        base_sha, kernels["baseline"] = load_baseline(baseline)
    cases = [c for n in sizes for c in forging_cases(n)] + taylor_cases()
    rows = []
    for case in cases:
        npts = case.table.npoints
        for monitor, (best, res, hists) in measure(case, kernels, reps).items():
            f, h, vm, om = res["kernel"]
            row = {"case": case.name, "points": int(npts), "monitor": monitor,
                   "plastic share of points": float(np.mean(h[:, 6] > 0)),
                   "yielding share of points (timed call)":
                       float(np.mean(h[:, 6] > hists["kernel"][:, 6])),
                   "us per point per step": {k: best[k] / npts * 1e6 for k in kernels}}
            if "baseline" in kernels:
                fb, hb, vmb, omb = res["baseline"]
                row["baseline / kernel"] = best["baseline"] / best["kernel"]
                row["max relative difference to the baseline"] = {
                    "force": rel(fb, f), "history": rel(hb, h), "von Mises": rel(vmb, vm),
                    **({"proxies": rel(omb, om)} if monitor else {})}
            rows.append(row)
            us = "  ".join(f"{k} {v:.4f}" for k, v in row["us per point per step"].items())
            print(f"{case.name:38s} monitor {'on ' if monitor else 'off'} {npts:6d} pts  "
                  f"yielding {row['yielding share of points (timed call)']:.2f}  "
                  f"us/pt/step: {us}", flush=True)
    mix = {}
    for k, force in kernels.items():
        for name in ("plane_stresses", "solid_stresses"):
            kern = getattr(force, name)
            mix[f"{k}: {name}"] = {"monitor off": instruction_mix(kern, False),
                                   "monitor on": instruction_mix(kern, True)}
        for name in ("scatter_forces", "scatter_solid"):
            mix[f"{k}: {name}"] = instruction_mix(getattr(force, name))
    for k, v in mix.items():
        print(k, v)
    doc = {"machine": f"{platform.processor() or platform.machine()}, "
                      f"{os.cpu_count()} cores, {platform.system()}",
           "cpu": _cpu_name(), "reps (minimum of)": reps, "load steps": LOAD_STEPS,
           "baseline revision": base_sha, "cases": rows, "instruction mix": mix}
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(doc, indent=1))
    return doc


def _cpu_name():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=30, help="timed calls per kernel (minimum)")
    ap.add_argument("--baseline", default=None,
                    help="git revision whose kernels are timed alongside (e.g. HEAD)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[40, 80],
                    help="forging meshes (elements along x)")
    ap.add_argument("--out", default=str(HERE / "results" / "kernel.json"))
    args = ap.parse_args()
    main(args.reps, args.baseline, args.out, tuple(args.sizes))
