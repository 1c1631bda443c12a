"""Taylor bar impact in 3D: a copper bar on a rigid wall, meshfree at the impact end.

Copper bar L0 = 32.4 mm, R0 = 3.2 mm, v0 = 227 m/s onto a rigid frictionless
wall at z = 0; rho = 8930 kg/m^3, E = 117 GPa, nu = 0.35, J2 with
sigma_y = 400 MPa and linear hardening H = 100 MPa; 80 us (docs/method.md).  Units:
mm, s, N, MPa (rho in t/mm^3).  Quarter model on hexahedra (a box mapped to
the quarter cylinder), symmetry planes x = 0 and y = 0.  Models: ``fe``
(Q1, 2 x 2 x 2 Gauss, F-bar), ``coupled`` (meshfree, n = 1, c = 2, LBI,
``boundary="fe"``, over the impact third of the bar, FE beyond) and ``mf``
(pure meshfree).  The wall is kinematic node-to-plane contact on the impact
end's boundary nodes (``add_contact(..., method="constraint")``: the nodes that
reach it are put on it, like LS-DYNA's rigid walls; ``--wall penalty``: springs
a hundred times stiffer than the default, ``WALL_PENALTY``); its work is booked
in the energy balance (the wall removes kinetic energy from the nodes it
stops, at once those of the face).

Prints, per model and refinement: final length, impact-face radius (outer
rim of the face) and the radius in contact with the wall, the largest
effective plastic strain, the energy balance with and without the wall's work,
the stable-step range, time per point per step and wall time.  The clock
holds ``Model.run`` alone (the steps, the fold checks, the wall, the XDMF
frames), after a warm-up: each model first runs 1 us on the coarse level, so
numba's compilation, or the loading of its cached kernels, is outside it.
Writes ``taylor_bar.json``, ``taylor_bar.png`` (length and face radius against
time; the final shape on the symmetry plane y = 0 coloured by effective
plastic strain) and an XDMF series per run into ``--out DIR`` (default the
current folder, created if missing).

Run ``python examples/taylor_bar.py`` (``--levels 1 2 3``, ``--models fe
coupled mf``, ``--wall constraint|penalty``, ``--mesh box|ogrid``; ``--quick``:
the coarse level, 20 us).  The nine runs of all three levels and models
recorded in ``docs/taylor_bar.json`` took 816 s of run time together on 2
cores, a second job sharing them.
"""
import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import J2Plasticity, Model, RigidPlane

L0, R0, V0 = 32.4, 3.2, 227e3  # mm, mm, mm/s
MAT = dict(E=117e3, nu=0.35, yield_stress=400.0, hardening=100.0)
RHO = 8.93e-9
LEVELS = {1: (3, 24), 2: (5, 40), 3: (7, 56)}  # (elements over the radius, along the bar)
#: Penalty factor beta of the wall with ``--wall penalty`` (Contact's default is 0.1).  The impact
#: pressure is about rho c v0 = 9 GPa and the penetration about
#: p / (beta (lambda + 2 mu)) h: with beta = 0.1 the face penetrated the wall by
#: 0.25-0.59 of a cell during the shock and the rim rolled up off it (lift
#: 0.74-0.79 mm, face radius 7.57-7.63 mm).  Largest penetration measured over
#: the run (FE, levels 1-2): 4.5-6.2% of a cell with beta = 1 (level 3: radius
#: 7.40 FE, 7.44 coupled), 1.5-1.7% with beta = 10 (7.37, 7.41), for about 10%
#: more steps.
WALL_PENALTY = 10.0
#: The wall: ``"penalty"`` (springs, ``WALL_PENALTY``) or ``"constraint"``
#: (kinematic: the nodes that reach it are put on it, like LS-DYNA's rigid walls).
WALL = "constraint"


#: Cells of the O-grid's inner square and of its outer ring along a radius, by
#: the cells over the radius (LEVELS): about as many cells per section as the
#: mapped box's nr x nr (8, 21, 40 against 9, 25, 49).
OGRID = {3: (2, 1), 5: (3, 2), 7: (4, 3)}


def quarter_bar(nr, nz, mesh="box"):
    """Hexahedral quarter cylinder, extruded along z.

    ``"box"`` (default, the study's mesh): the unit square mapped to the
    quarter disc (x = u sqrt(1 - v^2/2), y = v sqrt(1 - u^2/2)); its cells at
    the 45 degree corner are flat (the smallest 0.28 of the mean at level 2).
    ``"ogrid"``: an inner square of side R0/2 and two curved blocks between its
    outer sides and the arc (``OGRID`` cells), joined (smallest cell 0.57 of
    the mean).  Measured with the O-grid at level 1 over 80 us (not yet
    studied further): FE face radius 7.33 mm (box: 7.44), coupled 7.46 with a
    ``SupportOverlapWarning`` (isotropic supports span 3.5 node rows across its
    cells), max effective plastic strain 4.47 and 4.10 (box: 2.87), energy
    balance with the wall booked 1.8e-3 and 2.0e-3 (box: 3.9e-4, 4.7e-4)."""
    z = np.linspace(0, L0, nz + 1)
    if mesh == "box":
        m = skfem.MeshHex.init_tensor(np.linspace(0, 1, nr + 1), np.linspace(0, 1, nr + 1), z)
        u, v, zz = m.p
        x = R0 * u * np.sqrt(1 - v ** 2 / 2)
        y = R0 * v * np.sqrt(1 - u ** 2 / 2)
        return skfem.MeshHex(np.array([x, y, zz]), m.t)
    nc, nring = OGRID[nr]
    s = 0.5 * R0

    def block(nu, nv, f):
        m = skfem.MeshHex.init_tensor(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), z)
        u, v, zz = m.p
        x, y = f(u, v)
        return skfem.MeshHex(np.array([x, y, zz]), m.t)

    def ring(u, v, inner, theta):  # from a side of the square out to the arc
        (x0, y0), th = inner(v), theta(v)
        return (1 - u) * x0 + u * R0 * np.cos(th), (1 - u) * y0 + u * R0 * np.sin(th)

    square = block(nc, nc, lambda u, v: (s * u, s * v))
    right = block(nring, nc, lambda u, v: ring(u, v, lambda v: (s + 0 * v, s * v),
                                               lambda v: v * np.pi / 4))
    top = block(nring, nc, lambda u, v: ring(u, v, lambda v: (s * (1 - v), s + 0 * v),
                                             lambda v: np.pi / 4 * (1 + v)))
    return square + right + top


def build(level, model, wall=None, mesh="box"):
    nr, nz = LEVELS[level]
    m = quarter_bar(nr, nz, mesh)
    e = skfem.ElementVector(skfem.ElementHex1())
    if model == "fe":
        bases = [skfem.Basis(m, e, intorder=3)]
    elif model == "mf":
        bases = [MeshfreeBasis(m, e, order=1, support=2.0)]
    else:
        m = m.with_subdomains({"mf": lambda x: x[2] < L0 / 3, "fe": lambda x: x[2] >= L0 / 3})
        bases = [skfem.Basis(m, e, elements="fe", intorder=3),
                 MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)]
    md = Model(bases, material=J2Plasticity(**MAT), density=RHO)
    nd = bases[0].nodal_dofs
    md.fix(nd[0, np.isclose(m.p[0], 0.0)], displacement=0.0)
    md.fix(nd[1, np.isclose(m.p[1], 0.0)], displacement=0.0)
    v = np.zeros(md.N)
    v[nd[2]] = -V0
    md.set_initial_velocity(v)
    # the wall: the boundary nodes of the impact end (the face and the side
    # nodes near it, which may roll onto the wall)
    bnd = m.boundary_nodes()
    wall_nodes = bnd[m.p[2, bnd] < 0.25 * L0]
    wall = WALL if wall is None else wall
    plane = RigidPlane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    if wall == "constraint":
        md.add_contact(plane, wall_nodes, method="constraint", name="wall")
    else:
        md.add_contact(plane, wall_nodes, penalty=WALL_PENALTY, name="wall")
    return m, bases, md


def run(level, model, t_end=80e-6, out=".", progress=True, wall=None, mesh="box"):
    m, bases, md = build(level, model, wall, mesh)
    nd = bases[0].nodal_dofs
    face = np.nonzero(np.isclose(m.p[2], 0.0))[0]
    end = np.nonzero(np.isclose(m.p[2], L0))[0]
    rec = {"end": nd[2, end], "face_x": nd[0, face], "face_y": nd[1, face],
           "face_z": nd[2, face]}
    md.internal_force()  # the force kernels compiled before the clock (no state change)
    t0 = time.perf_counter()
    r = md.run(t_end, record=rec, record_every=10, progress=progress,
               output=str(Path(out) / f"taylor_{model}_{level}.xdmf"))
    wall = time.perf_counter() - t0
    length = L0 + r.displacement["end"].mean(axis=1)
    fx = m.p[0, face] + r.displacement["face_x"]
    fy = m.p[1, face] + r.displacement["face_y"]
    fz = r.displacement["face_z"]
    radius = np.hypot(fx, fy)
    face_radius = radius.max(axis=1)
    touching = fz[-1] <= 1e-3 * (L0 / LEVELS[level][1])  # within the penetration band
    contact_radius = float(radius[-1][touching].max()) if touching.any() else 0.0
    E = r.energy
    e0 = E["kinetic"][0]
    # the balance without the wall's work: what the wall removed shows as error
    no_wall = np.abs(E["kinetic"] + E["internal"] - E["external"] - e0) / e0
    npts = sum(t.npoints for t in md.tables)
    return {
        "model": model, "level": level, "mesh (radius x length)": list(LEVELS[level]),
        "elements": int(m.nelements), "points": int(npts),
        "final length mm": float(length[-1]), "face radius mm": float(face_radius[-1]),
        "radius in contact mm": contact_radius,
        "rim node lift-off mm": float(fz[-1][np.argmax(radius[-1])]),
        "wall": md.contacts[0].method, "mesh": mesh,
        "max wall penetration / h": float(r.contact_penetration["wall"]),
        "max effective plastic strain": float(max(p.max() for p in r.plastic_strain)),
        "energy balance (wall work booked)": float(E["balance"][1:].max()),
        "energy balance without the wall's work (end, max)": [float(no_wall[-1]),
                                                              float(no_wall.max())],
        "wall work / initial kinetic energy": float(-E["contact"][-1] / e0),
        "stable dt min, max (us)": [float(min(s[2] for s in r.stable_dt) * 1e6),
                                    float(max(s[2] for s in r.stable_dt) * 1e6)],
        "dt used min (us)": float(r.dt.min() * 1e6),
        "stable dt estimates": len(r.stable_dt),
        "steps": int(r.steps), "wall s": wall,
        "us per point per step": wall / r.steps / npts * 1e6,
    }, (r.time, length, face_radius, m, md)


def figure(runs, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    fig, axs = plt.subplots(1, 3, figsize=(13, 4))
    for (s, (t, length, radius, _m, _md)) in runs:
        lab = f"{s['model']} L{s['level']}"
        axs[0].plot(t * 1e6, length, label=lab)
        axs[1].plot(t * 1e6, radius, label=lab)
    axs[0].axhspan(21.4, 21.6, color="0.85")
    axs[1].axhspan(7.0, 7.4, color="0.85")
    axs[0].set(xlabel="t (us)", ylabel="length (mm)")
    axs[1].set(xlabel="t (us)", ylabel="impact-face radius (mm)")
    axs[0].legend(fontsize=7)
    # the final shape of the last run on the plane y = 0, by plastic strain
    s, (t, length, radius, m, md) = runs[-1]
    x = m.p + md.nodal(md.d).T
    on = np.isclose(m.p[1], 0.0)
    cells = np.nonzero(on[m.t].sum(axis=0) == 4)[0]
    vol = np.zeros(m.nelements)
    ep = np.zeros(m.nelements)
    for tb, h in zip(md.tables, md.hist):
        vol += np.bincount(tb.cell, weights=tb.dx, minlength=m.nelements)
        ep += np.bincount(tb.cell, weights=tb.dx * h[:, 6], minlength=m.nelements)
    ep = ep / np.where(vol > 0, vol, 1)
    polys = []
    for c in cells:
        nodes = m.t[:, c][on[m.t[:, c]]]
        pts = x[[0, 2]][:, nodes].T
        ctr = pts.mean(axis=0)
        ang = np.arctan2(pts[:, 1] - ctr[1], pts[:, 0] - ctr[0])
        polys.append(pts[np.argsort(ang)])
    pc = PolyCollection(polys, array=ep[cells], cmap="viridis", edgecolors="k",
                        linewidths=0.2)
    axs[2].add_collection(pc)
    axs[2].set(xlim=(0, 9), ylim=(0, L0), aspect="equal", xlabel="x (mm)", ylabel="z (mm)",
               title=f"{s['model']} L{s['level']}: eff. plastic strain")
    fig.colorbar(pc, ax=axs[2])
    fig.tight_layout()
    fig.savefig(Path(out) / "taylor_bar.png", dpi=130)
    plt.close(fig)


def warm_up(models=("fe", "coupled", "mf"), wall=None, mesh="box"):
    """Each model on the coarse level for 1 us, untimed, with its output: numba
    compiles the kernels of a run (or loads them from its cache) on their
    first call."""
    with tempfile.TemporaryDirectory() as d:
        for model in models:
            run(1, model, 1e-6, d, False, wall, mesh)


def main(levels=(1, 2, 3), models=("fe", "coupled", "mf"), t_end=80e-6, out=".",
         plot=True, progress=True, wall=None, mesh="box", warm=True):
    """Every level and model to ``t_end`` (after :func:`warm_up`, unless
    ``warm=False``); returns the summaries."""
    Path(out).mkdir(parents=True, exist_ok=True)
    if warm:
        warm_up(models, wall, mesh)
    runs = []
    for level in levels:
        for model in models:
            s, data = run(level, model, t_end, out, progress, wall, mesh)
            print(json.dumps(s))
            runs.append((s, data))
    if plot:
        figure(runs, out)
    summary = [s for s, _ in runs]
    (Path(out) / "taylor_bar.json").write_text(json.dumps(summary, indent=1))
    return summary


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--models", nargs="+", default=["fe", "coupled", "mf"])
    ap.add_argument("--quick", action="store_true", help="level 1, 20 us")
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    ap.add_argument("--wall", choices=["constraint", "penalty"], default=WALL,
                    help="kinematic wall (default) or penalty springs (WALL_PENALTY)")
    ap.add_argument("--mesh", choices=["box", "ogrid"], default="box")
    args = ap.parse_args()
    if args.quick:
        main((1,), tuple(args.models), 20e-6, args.out, wall=args.wall, mesh=args.mesh)
    else:
        main(tuple(args.levels), tuple(args.models), 80e-6, args.out, wall=args.wall,
             mesh=args.mesh)
