"""A wave through a coupled FE | meshfree | FE bar, against the exact triangle wave.

Bar of length L = 1, E = rho = 1 (c = 1), fixed at x = 0, a traction
sigma_0 = 1e-3 applied suddenly at x = L at t = 0.  The exact end displacement
is a triangle wave: peak 2 sigma_0 L / E at t = 2L/c, period 4L/c.  The bar is
FE (P1, 2-point Gauss) for x < 0.3 and x > 0.7 and meshfree (n = 1, c = 2,
LBI, ``boundary="fe"``) between; the FE-only bar on the same nodes runs beside
it.  Prints the peak and period errors, the largest difference between the
two bars and the wall time of each run (after a warm-up: both bars first run
to t = 0.5 on the same nodes, so numba's compilation, or the loading of its
cached kernels, is outside the clock), and writes ``wave_bar.png`` and
``wave_bar.json`` (the printed summary) into ``--out DIR`` (default the
current folder, created if missing).

Run ``python examples/wave_bar.py`` (``--n`` elements, default 100: about a
second; ``--quick``: 50 elements).
"""
import argparse
import json
from pathlib import Path

import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import LinearElastic, Model

SIGMA0 = 1e-3


def exact_tip(t, L=1.0, c=1.0):
    """Exact u(L, t) of the step-loaded bar (E = 1): a triangle wave."""
    s = np.mod(t, 4 * L / c)
    return SIGMA0 * np.where(s < 2 * L / c, c * s, c * (4 * L / c - s))


def run(n=100, coupled=True, t_end=8.0, mass="lumped"):
    """Run one bar; returns times, tip displacements and the Result."""
    m = skfem.MeshLine1.init_tensor(np.linspace(0, 1, n + 1))
    e = skfem.ElementVector(skfem.ElementLineP1())
    if coupled:
        m = m.with_subdomains({"mf": lambda x: (x[0] > 0.3) & (x[0] < 0.7),
                               "fe": lambda x: (x[0] <= 0.3) | (x[0] >= 0.7)})
        bases = [skfem.Basis(m, e, elements="fe", intorder=3),
                 MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)]
    else:
        bases = [skfem.Basis(m, e, intorder=3)]
    model = Model(bases, material=LinearElastic(E=1.0, nu=0.0), density=1.0, mass=mass)
    b = bases[0]
    model.fix(b.get_dofs(lambda x: x[0] == 0.0).all(), displacement=0.0)
    tip = b.get_dofs(lambda x: x[0] == 1.0).all()
    f = np.zeros(b.N)
    f[tip] = SIGMA0
    model.add_force(f)
    r = model.run(t_end, record={"tip": tip}, progress=False)
    return r.time, r.displacement["tip"][:, 0], r


def warm_up(n=100):
    """Both bars on ``n`` elements to t = 0.5, untimed: numba compiles the
    kernels of a run (or loads them from its cache) on their first call."""
    for coupled in (True, False):
        run(n, coupled, t_end=0.5)


def main(n=100, out=".", plot=True):
    """Both bars on ``n`` elements to t = 8 L/c; returns the printed summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    warm_up(n)
    tc, uc, rc = run(n, coupled=True)
    tf, uf, rf = run(n, coupled=False)
    first = tc < 3.0
    k = np.argmax(uc[first])
    after = (tc > 3.0) & (tc < 5.0)
    summary = {
        "elements": n,
        "peak / (2 sigma L / E)": float(uc[first][k] / (2 * SIGMA0)),
        "time of peak / (2 L / c)": float(tc[first][k] / 2.0),
        "period / (4 L / c)": float(tc[after][np.argmin(uc[after])] / 4.0),
        "max |coupled - FE| / peak": float(np.abs(np.interp(tf, tc, uc) - uf).max()
                                           / np.abs(uf).max()),
        "max |coupled - exact| / peak": float(np.abs(uc - exact_tip(tc)).max()
                                              / (2 * SIGMA0)),
        "energy balance (after t = 0.5)": float(rc.energy["balance"][tc > 0.5].max()),
        "steps": int(rc.steps),
        "wall s (coupled, FE)": [round(rc.wall_time, 3), round(rf.wall_time, 3)],
    }
    for k, v in summary.items():
        print(f"{k:34s} {v}")
    if plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(tc, exact_tip(tc) / (2 * SIGMA0), "k-", lw=1, label="exact")
        ax.plot(tf, uf / (2 * SIGMA0), "C0-", lw=1, label="FE only")
        ax.plot(tc, uc / (2 * SIGMA0), "C3--", lw=1, label="FE | meshfree | FE")
        ax.set_xlabel("t c / L")
        ax.set_ylabel("u(L, t) E / (2 sigma L)")
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "wave_bar.png", dpi=120)
        plt.close(fig)
    return summary


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="elements")
    ap.add_argument("--quick", action="store_true", help="50 elements")
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    args = ap.parse_args()
    s = main(50 if args.quick else args.n, args.out)
    (Path(args.out) / "wave_bar.json").write_text(json.dumps(s, indent=1))
