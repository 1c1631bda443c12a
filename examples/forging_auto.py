"""The forging example with its meshfree zone chosen by ``auto_zones``.

``examples/forging.py`` puts the meshfree zone by hand: x < 1.0 in, the full
height, half the block.  Here :func:`skfem_meshfree.explicit.auto_zones`
chooses it from an FE-only pilot run: the same set-up (``build(mesh,
meshfree)`` below: forging.py's block, material, fixes and punch contact,
with the meshfree zone given as a mask over the mesh's elements), on the
40 x 30 mesh or on a coarser pilot mesh (``--pilots 20 40``: 20 x 15 and
40 x 30), driven until its first fold.  Its cells whose corner-Jacobian
ratio fell below ``--threshold`` are flagged and grown by ``--layers``
rings of cells (default ``ceil(support) + 1`` = 3).  Then the coupled model
on each automatic zone, and on the hand zone, is driven on until it fails
(a fold, or the stable step below forging.py's ``DT_MIN`` of the first),
as forging.py drives its runs, and compared: the stroke reached
(stroke = H + R - the punch centre's height), the punch force (the largest
relative difference of the running means over 0.02 in from 0.1 in to the
smaller stroke, against the hand zone's) and the cost (pilot + coupled wall
time, model set-up included, against the hand-zoned coupled run and
against FE-only to its fold, which is the 40 x 30 pilot itself).

It also runs a problem that never distorts (``calm``): the same block,
elastic, the punch pressed 0.05 in at 10 in/s, where the zone must come out empty,
with the cost of a coarse (8 x 6) pilot plus the FE-only run against the
FE-only run alone.

Writes ``forging_auto.json`` and ``forging_auto_zones.png`` (each pilot's
flagged cells and the grown zone, the hand zone outlined) into ``--out``
(default the current folder, created if missing).  Run ``python
examples/forging_auto.py`` (about 5 minutes on 2 cores; each ``--variants``
entry adds a coupled run, about a minute); ``--quick``: a 20 x 15 block with
a 10 x 7 pilot, the same runs (about 30 s).
"""
import argparse
import importlib.util
import json
import math
import time
from pathlib import Path

import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    InvertedElementError,
    J2Plasticity,
    LinearElastic,
    Model,
    RigidCircle,
    StableStepCollapseError,
    auto_zones,
)
from skfem_meshfree.explicit.auto_zones import zones_from_ratios

HERE = Path(__file__).resolve().parent


def _example(name):
    """``examples/<name>.py`` as a module (the examples are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


#: forging.py: its constants (block, material, punch, DT_MIN) and helpers.
fg = _example("forging")

#: The punch speed (in/s): forging.py's default.
SPEED = 40.0
#: How far the runs are driven (in): past the anvil, as forging.py does; each
#: stops at its failure.
STROKE = 1.55


def block(n):
    """forging.py's block, n x 3n/4 Q1 cells."""
    return skfem.MeshQuad.init_tensor(np.linspace(0, fg.W, n + 1),
                                      np.linspace(0, fg.H, 3 * n // 4 + 1))


def hand_zone(mesh):
    """forging.py's meshfree zone: the cells whose centre has x < 1.0 in."""
    return mesh.p[0, mesh.t].mean(axis=0) < 1.0


def build(mesh, meshfree, speed=SPEED, material=None, support=fg.SUPPORT, order=fg.ORDER):
    """forging.py's model on ``mesh`` with the meshfree zone ``meshfree`` (a
    boolean mask over its elements; all False: FE-only): J2 (or
    ``material``), F-bar, the symmetry plane and the anvil fixed, the punch
    in segment contact with the top face up to x = 1.5 in, the zone's top
    face made of particles (FE-type nodes on its interface with FE, the
    symmetry plane and the anvil)."""
    e = skfem.ElementVector(skfem.ElementQuad1())
    mf, fe = np.nonzero(meshfree)[0], np.nonzero(~meshfree)[0]
    bases = []
    if len(fe):
        bases.append(skfem.Basis(mesh, e, elements=fe, intorder=3))
    if len(mf):
        bases.append(MeshfreeBasis(mesh, e, elements=mf, order=order, support=support,
                                   boundary=fg.essential_edges))
    model = Model(bases, material=material or J2Plasticity(**fg.MAT), density=fg.RHO)
    nd = bases[0].nodal_dofs
    model.fix(nd[0, np.isclose(mesh.p[0], 0.0)], displacement=0.0)
    model.fix(nd[1, np.isclose(mesh.p[1], 0.0)], displacement=0.0)
    top = np.nonzero(np.isclose(mesh.p[1], fg.H) & (mesh.p[0] <= 1.5 + 1e-9))[0]
    velocity, _ = fg.punch_motion(speed)
    punch = RigidCircle([0.0, fg.H + fg.R], fg.R, velocity=velocity)
    model.add_contact(punch, top, friction=fg.FRICTION, name="punch", method=fg.CONTACT)
    return model


def curve(result):
    """(stroke, full-width punch force) of a run's samples."""
    s = fg.H + fg.R - result.tool_position["punch"][:, 1]
    return s, 2 * np.abs(result.contact_force["punch"][:, 1])


def drive(mesh, meshfree, t_end, progress=False, build=build):
    """``build(mesh, meshfree)`` run until ``t_end`` or its failure, as
    forging.py runs (samples every RECORD_EVERY steps, DT_MIN, folds stop
    it); returns (summary, (stroke, force)).  The wall time counts the model's
    set-up and the run."""
    t0 = time.perf_counter()
    model = build(mesh, meshfree)
    failure = None
    try:
        r = model.run(t_end, record_every=fg.RECORD_EVERY, dt_min=fg.DT_MIN,
                      fold_check="error", progress=progress)
    except (InvertedElementError, StableStepCollapseError) as err:
        r = err.result
        failure = {"kind": type(err).__name__, "zone": err.zone, "element": err.cell,
                   "x": None if err.cell is None else
                   [float(v) for v in mesh.p[:, mesh.t[:, err.cell]].mean(axis=1)]}
    wall = time.perf_counter() - t0
    s, f = curve(r)
    return {"reached stroke in": float(s[-1]), "failure": failure, "steps": int(r.steps),
            "wall s": wall, "meshfree cells": int(np.count_nonzero(meshfree))}, (s, f)


def extent(mesh, mask):
    """The bounding box [[x0, x1], [y0, y1]] of the cells in ``mask``."""
    if not mask.any():
        return None
    x = mesh.p[:, mesh.t[:, mask].ravel()]
    return [[float(x[0].min()), float(x[0].max())], [float(x[1].min()), float(x[1].max())]]


def zone_summary(mesh, flagged, zone):
    return {"flagged cells": int(flagged.sum()), "cells": int(zone.sum()),
            "fraction of the block": float(zone.mean()), "extent in": extent(mesh, zone),
            "hand-zone cells inside": int((zone & hand_zone(mesh)).sum())}


def pilots(mesh, sizes, t_end, threshold, layers, progress):
    """One ``auto_zones`` per pilot size; returns {n: (AutoZones, pilot mesh, summary)}."""
    out = {}
    for n in sizes:
        pm = block(n)
        z = auto_zones(build, mesh, t_end, pilot_mesh=pm, threshold=threshold,
                       layers=layers, support=fg.SUPPORT, progress=progress)
        s_pilot = curve(z.pilot_result)[0][-1] if len(z.pilot_result.time) else 0.0
        out[n] = (z, pm, {"pilot": f"{n} x {3 * n // 4}", "pilot wall s": z.pilot_wall,
                          "pilot end stroke in": float(s_pilot),
                          "pilot folded": z.pilot_folded,
                          "pilot smallest ratio": float(z.min_ratio.min()),
                          "threshold": z.threshold, "layers": z.layers,
                          **zone_summary(mesh, z.flagged, z.meshfree)})
    return out


def compare_to_hand(run, hand, pilot_wall, fe_wall=None):
    """Stroke, force difference and cost (with the pilot's ``pilot_wall``) of a
    coupled run against the hand zone's (and against FE-only's ``fe_wall``)."""
    (a, ca), (h, ch) = run, hand
    top = min(a["reached stroke in"], h["reached stroke in"])
    diff = fg.compare(ca, ch, 0.1, top - 0.03, window=0.02) if top > 0.15 else None
    total = pilot_wall + a["wall s"]
    out = {"stroke / hand stroke": a["reached stroke in"] / h["reached stroke in"],
           "max force difference vs hand, running means, 0.1 in to the smaller stroke": diff,
           "pilot + coupled wall s": total,
           "total / hand-zoned coupled wall": total / h["wall s"]}
    if fe_wall is not None:
        out["total / FE-only wall"] = total / fe_wall
    return out


def calm(n=40, pilot_n=8, stroke=0.05, speed=10.0, progress=False):
    """A problem that never distorts: the block elastic, the punch pressed
    0.05 in at 10 in/s.  The zone must be empty; returns the cost of the
    pilot plus the FE-only run against the FE-only run alone."""
    mesh = block(n)
    elastic = LinearElastic(E=fg.MAT["E"], nu=fg.MAT["nu"])
    t_end = fg.punch_motion(speed)[1](stroke)

    def elastic_build(m, mask):
        return build(m, mask, speed=speed, material=elastic)
    z = auto_zones(elastic_build, mesh, t_end, pilot_mesh=block(pilot_n), progress=progress)
    fe, _ = drive(mesh, np.zeros(mesh.nelements, bool), t_end, progress, build=elastic_build)
    return {"mesh": f"{n} x {3 * n // 4}", "pilot": f"{pilot_n} x {3 * pilot_n // 4}",
            "stroke in": stroke, "speed in/s": speed, "zone cells": z.cells,
            "pilot folded": z.pilot_folded, "pilot smallest ratio": float(z.min_ratio.min()),
            "pilot wall s": z.pilot_wall, "FE-only wall s": fe["wall s"],
            "(pilot + FE-only) / FE-only": (z.pilot_wall + fe["wall s"]) / fe["wall s"]}


def figure(mesh, found, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, axs = plt.subplots(1, len(found), figsize=(4.6 * len(found), 3.4), squeeze=False)
    polys = mesh.p[:, mesh.t].transpose(2, 1, 0)
    for ax, (z, _, s) in zip(axs[0], found.values()):
        colour = np.where(z.flagged, 2, np.where(z.meshfree, 1, 0))
        ax.add_collection(PolyCollection(polys, array=colour, cmap="Blues", clim=(0, 2.5),
                                         edgecolors="k", linewidths=0.15))
        ax.plot([1.0, 1.0], [0, fg.H], "r--", lw=1, label="hand zone edge (x = 1.0)")
        ax.set_xlim(0, fg.W)
        ax.set_ylim(0, fg.H)
        ax.set_aspect("equal")
        ax.set_title(f"pilot {s['pilot']}: {s['flagged cells']} flagged, {s['cells']} "
                     f"meshfree ({100 * s['fraction of the block']:.0f}%)", fontsize=8)
        ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(Path(out) / "forging_auto_zones.png", dpi=150)
    plt.close(fig)


def warm_up():
    """Both kinds of model on an 8 x 6 block for a few steps, untimed: numba
    compiles (or loads) its kernels on their first call."""
    m = block(8)
    for mask in (np.zeros(m.nelements, bool), hand_zone(m)):
        drive(m, mask, fg.punch_motion(SPEED)[1](1e-4))
    auto_zones(build, m, fg.punch_motion(SPEED)[1](1e-4))


def main(n=40, sizes=(20, 40), stroke=STROKE, threshold=0.7, layers=None, variants=(),
         out=".", progress=False, calm_check=True, plot=True):
    """Pilots, the coupled runs on their zones (and on the ``variants``,
    ``(pilot size, threshold, layers)`` re-zoned from the same pilots), the
    hand zone and, unless the 40 x 30 pilot ran, FE-only; the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    warm_up()
    mesh = block(n)
    t_end = fg.punch_motion(SPEED)[1](stroke)
    found = pilots(mesh, sizes, t_end, threshold, layers, progress)
    hand = drive(mesh, hand_zone(mesh), t_end, progress)
    if n in found:  # the pilot on the mesh itself is FE-only to its fold
        z = found[n][0]
        fe_wall, fe_stroke = z.pilot_wall, found[n][2]["pilot end stroke in"]
    else:
        fe, _ = drive(mesh, np.zeros(mesh.nelements, bool), t_end, progress)
        fe_wall, fe_stroke = fe["wall s"], fe["reached stroke in"]
    summary = {"mesh": f"{n} x {3 * n // 4}", "speed in/s": SPEED,
               "hand zone": {**hand[0], **zone_summary(mesh, hand_zone(mesh),
                                                      hand_zone(mesh))},
               "FE-only": {"reached stroke in": fe_stroke, "wall s": fe_wall},
               "automatic": []}
    cases = [(k, threshold, found[k][0].layers) for k in found] + list(variants)
    for k, th, ly in cases:
        z, pm, s = found[k]
        ly = z.layers if ly is None else ly
        flagged, zone = zones_from_ratios(z.min_ratio, pm, mesh, th, ly)
        row = {**s, "threshold": th, "layers": ly, **zone_summary(mesh, flagged, zone)}
        if zone.any():
            run = drive(mesh, zone, t_end, progress)
            row["coupled"] = run[0]
            row.update(compare_to_hand(run, hand, z.pilot_wall, fe_wall))
        summary["automatic"].append(row)
        print(json.dumps({a: b for a, b in row.items()}, default=str))
    if calm_check:
        summary["calm block"] = calm(n, progress=progress)
    if plot:
        figure(mesh, found, out)
    print(json.dumps({a: b for a, b in summary.items() if a != "automatic"}, default=str))
    (out / "forging_auto.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary


def _variants(text):
    """'20:0.5:3' -> (20, 0.5, 3); layers may be empty (the default)."""
    k, th, ly = (text.split(":") + ["", ""])[:3]
    return int(k), float(th), (int(ly) if ly else None)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=40, help="elements along x of the block")
    ap.add_argument("--pilots", type=int, nargs="+", default=[20, 40],
                    help="elements along x of each pilot mesh")
    ap.add_argument("--threshold", type=float, default=0.7)
    ap.add_argument("--layers", type=int, default=None,
                    help=f"rings grown (default ceil(support) + 1 = "
                         f"{math.ceil(fg.SUPPORT) + 1})")
    ap.add_argument("--variants", type=_variants, nargs="*", default=[],
                    help="more zones from the same pilots: PILOT:THRESHOLD[:LAYERS] each")
    ap.add_argument("--quick", action="store_true",
                    help="20 x 15 with a 10 x 7 pilot")
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    args = ap.parse_args()
    if args.quick:
        main(20, (10,), STROKE, args.threshold, args.layers, out=args.out,
             progress=args.progress, calm_check=False)
    else:
        main(args.n, tuple(args.pilots), STROKE, args.threshold, args.layers,
             tuple(args.variants), args.out, args.progress)
