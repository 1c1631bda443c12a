"""An elastic-plastic block hitting a rigid wall: coupled FE / meshfree, plane strain.

A steel-like block, 20 x 10 mm (plane strain, half model about y = 0), moves at
v0 toward a rigid frictionless wall at x = 0 that it touches at t = 0.  The
wall is modelled by holding the impact face's normal displacement at zero
from t = 0 (exact until the block rebounds, which it does not within
``t_end``).  Meshfree (n = 1, c = 2, LBI, ``boundary="fe"``) over the third of
the block next to the wall, where the plastic flow is, FE Q1 with F-bar beyond.

Material: E = 200 GPa, nu = 0.3, J2 with sigma_y = 300 MPa and H = 1 GPa,
rho = 7.8e-9 t/mm^3 (mm, s, N, MPa).  v0 = 200 m/s.

Writes, into ``--out DIR`` (default the current folder, created if missing),
an XDMF time series (``plate_impact.xdmf``: displacement, velocity, plastic
strain and von Mises stress per element; open it in ParaView and "Warp By
Vector" the displacement), ``plate_impact.png`` (energies against time) and
``plate_impact.json`` (the printed summary), and prints the final length, the
largest effective plastic strain, the energy balance and the wall time of the
run (after a warm-up: the same mesh first runs 1 us, so numba's compilation,
or the loading of its cached kernels, is outside the clock).

Run ``python examples/plate_impact.py`` (40 x 10 elements, 20 us; ``--quick``:
20 x 5, 5 us).
"""
import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import J2Plasticity, Model

L, H = 20.0, 5.0  # half model: 0 <= y <= H
V0 = 200e3  # mm/s


def simulate(nx=40, ny=10, t_end=20e-6, output=None, progress=True):
    """Build the block on nx x ny elements and run it to ``t_end`` (``output``:
    the XDMF file); returns the mesh and the :class:`Result`."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, L, nx + 1), np.linspace(0, H, ny + 1))
    m = m.with_subdomains({"mf": lambda x: x[0] < L / 3, "fe": lambda x: x[0] >= L / 3})
    e = skfem.ElementVector(skfem.ElementQuad1())
    fe = skfem.Basis(m, e, elements="fe", intorder=3)
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)
    mat = J2Plasticity(E=200e3, nu=0.3, yield_stress=300.0, hardening=1000.0)
    model = Model([fe, mf], material=mat, density=7.8e-9)
    wall = fe.get_dofs(lambda x: x[0] == 0.0).nodal["u^1"]
    model.fix(wall, displacement=0.0)
    model.fix(fe.get_dofs(lambda x: x[1] == 0.0).nodal["u^2"], displacement=0.0)  # symmetry
    v = np.zeros(model.N)
    v[fe.nodal_dofs[0]] = -V0
    model.set_initial_velocity(v)
    far = fe.get_dofs(lambda x: x[0] == L).nodal["u^1"]
    r = model.run(t_end, record={"far": far, "wall": wall}, progress=progress, output=output)
    return m, r


def warm_up(nx=40, ny=10):
    """The same mesh run for 1 us, untimed, with its output: numba compiles the
    kernels of a run (or loads them from its cache) on their first call."""
    with tempfile.TemporaryDirectory() as d:
        simulate(nx, ny, 1e-6, str(Path(d) / "warm_up.xdmf"), progress=False)


def main(nx=40, ny=10, t_end=20e-6, out=".", plot=True, progress=True):
    """The impact on nx x ny elements to ``t_end``; returns the printed summary
    and the :class:`Result`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    warm_up(nx, ny)
    m, r = simulate(nx, ny, t_end, str(out / "plate_impact.xdmf"), progress)
    ep = max(p.max() for p in r.plastic_strain)
    summary = {
        "elements": int(m.nelements),
        "final length mm": float(L + r.displacement["far"][-1].mean()),
        "max effective plastic strain": float(ep),
        "max energy balance error": float(r.energy["balance"][10:].max()),
        "kinetic energy left / initial": float(r.energy["kinetic"][-1]
                                                / r.energy["kinetic"][0]),
        "steps": int(r.steps),
        "stable dt estimates": len(r.stable_dt),
        "stable dt first, last (us)": [round(float(r.stable_dt[0][2]) * 1e6, 5),
                                       round(float(r.stable_dt[-1][2]) * 1e6, 5)],
        "wall s": round(r.wall_time, 2),
    }
    for k, val in summary.items():
        print(f"{k:32s} {val}")
    if plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 3.5))
        t = r.time * 1e6
        for k in ("kinetic", "internal", "external"):
            ax.plot(t, r.energy[k], label=k)
        ax.plot(t, r.energy["kinetic"] + r.energy["internal"] - r.energy["external"],
                "k--", label="kinetic + internal - external")
        ax.set_xlabel("t (us)")
        ax.set_ylabel("energy (N mm)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "plate_impact.png", dpi=120)
        plt.close(fig)
    return summary, r


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 x 5 elements, 5 us")
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    args = ap.parse_args()
    if args.quick:
        s, _ = main(20, 5, 5e-6, args.out)
    else:
        s, _ = main(out=args.out)
    (Path(args.out) / "plate_impact.json").write_text(json.dumps(s, indent=1))
