"""Explicit step cost: FE-only, coupled, and what a scikit-fem user writes today.

Run ``python benchmarks/bench_explicit.py`` (``--steps`` per timing).  Prints the
figures and writes ``benchmarks/results/explicit.json``.  One process, one core
for the kernels (numba, no threads), same mesh for every model: 80 x 60 quads
of the forging block (2.0 x 1.5 in), plane strain, J2 (Hencky, perfect
plasticity, F-bar), lumped mass, the top pressed down at 10 in/s so that the
material yields under it.

1. FE-only (Q1, 2 x 2 Gauss): time per integration point per step, all-in
   (``Model.run``: gradients, stress update, forces, update, energies), the
   fused force kernel alone, and the Python overhead per step (the rest).
2. Coupled, 20% of the cells meshfree (n = 1, c = 2, LBI): per-step time and
   its ratio to FE-only.
3. Bytes moved per step by the kernel (tables read, history read and
   written, forces written) against the measured copy bandwidth of this
   machine: the physical floor of the step.
4. The scikit-fem way: the internal force by ``asm(LinearForm)`` with F
   interpolated at the quadrature points and the same J2 law in vectorized
   numpy, every step: time per step and the ratio.
5. The stable-step estimate (Lanczos): products with K per estimate, and its
   cost in steps.
"""
import argparse
import json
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


def step_cost(kind, steps):
    m, bases, model = make(kind)
    model.run(200 * 2e-7, progress=False, reestimate_every=10 ** 9, energy_tolerance=None)
    dt = r_dt(model)
    walls = []
    for n in (steps, 2 * steps):  # the difference cancels the fixed cost of a run
        t0 = time.perf_counter()
        r = model.run(model.t + n * dt, dt=dt, progress=False, reestimate_every=10 ** 9,
                      reestimate_strain=np.inf, record_every=10 ** 9, energy_tolerance=None)
        walls.append(time.perf_counter() - t0)
    wall = (walls[1] - walls[0]) / steps * r.steps / 2  # seconds for r.steps / 2 steps
    r.steps = r.steps // 2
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
    return {"points": npts, "steps": r.steps, "s per step": wall / r.steps,
            "us per point per step (all-in)": wall / r.steps / npts * 1e6,
            "us per point per step (kernel)": kern / npts * 1e6,
            "python overhead per step (us)": (wall / r.steps - kern) * 1e6,
            "kernel bytes per step": nbytes, "plastic fraction of points": plastic,
            "stable estimate": model_lanczos_cost(model, wall / r.steps)}


def r_dt(model):
    return 0.9 * model.stable_time_step()


def model_lanczos_cost(model, step_s):
    model._ritz = None
    t0 = time.perf_counter()
    model.stable_time_step()
    cold = time.perf_counter() - t0
    it_cold = model._stable_info["iterations"]
    t0 = time.perf_counter()
    model.stable_time_step()
    warm = time.perf_counter() - t0
    return {"products with K (cold, warm)": [it_cold, model._stable_info["iterations"]],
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
    fe = step_cost("fe", steps)
    co = step_cost("coupled", steps)
    sk = skfem_way(baseline_steps)
    out = {
        "machine copy bandwidth GB/s": bw / 1e9,
        "fe": fe, "coupled (20% meshfree)": co,
        "coupled / fe per step": co["s per step"] / fe["s per step"],
        "fe kernel bytes / bandwidth (us, the floor)": fe["kernel bytes per step"] / bw * 1e6,
        "skfem asm(LinearForm) s per step": sk,
        "skfem way / ours per step": sk / fe["s per step"],
    }
    print(json.dumps(out, indent=1, default=float))
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "explicit.json").write_text(json.dumps(out, indent=1, default=float))
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    main(args.steps)
