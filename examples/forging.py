"""The paper's forging example (figures 4-6): a rigid cylindrical punch into a block.

Our set-up (the paper's figure 4 is not available; these are our assumptions,
chosen to match the paper's description): plane strain, half model (x >= 0), work piece
0 <= x <= 2.0 in, 0 <= y <= 1.5 in; a rigid circular punch, R = 0.5 in,
centred on x = 0, starting tangent to the top face, stroke 0.8 in; u_x = 0 at
x = 0 (symmetry); a smooth anvil (u_y = 0) at y = 0; rho = 1e-2 lbf s^2/in^4,
E = 6.825e7 psi, nu = 0.3, J2 perfectly plastic, sigma_y = 6000 psi; Coulomb
friction 0.2 between punch and block (the paper's values).  Q1 meshes
40 x 30 or 80 x 60.  Coupled model: meshfree (n = 1, c = 2, LBI) over
0 <= x <= 1.0, the full height (the column under and beside the punch, where
the FE mesh distorts), FE Q1 beyond, F-bar in both; FE-type nodes in the
meshfree zone only on its interface with FE and on the symmetry plane and the
anvil (``boundary=essential_edges``), so the contact surface under the punch
is made of particles, taken at their nodal values (``--surface fe``: every
zone-boundary node FE-type, ``boundary="fe"``).  Contact on every top-face
node with x <= 1.5 in (past 0.5 in the punch's flanks meet the material that
flows up beside it), the penalty pressure integrated over the top-face facets
(``method="segment"``, 4 Gauss points per facet; ``--contact penalty`` for
nodal springs).

Time scaling: the paper's 0.01 in/s would need about 1e8 explicit steps; the
punch here reaches ``--speed`` (default 40 in/s) over a smooth ramp of
0.05 in of stroke and keeps it.  The run is quasi-static when the kinetic
energy stays below 1% of the internal energy after the ramp and two speeds give
the same force-stroke curve (``--speeds 40 25``); both are reported.

Both models are driven on past the full stroke (``--fe-stroke``,
``--coupled-stroke``, 1.55 in: past the anvil, which no run reaches) until
they fail: a map folds (``InvertedElementError``: an FE corner Jacobian, or
det F of the meshfree interpolant at a sample between the integration points,
reaches 0) or the stable step falls below ``DT_MIN`` (1%) of the first
(``StableStepCollapseError``, LS-DYNA's DTMIN).  Writes ``forging_fe.xdmf``,
``forging_coupled.xdmf``, the figures ``forging_meshes.png`` (fig. 4: the
deformed meshes side by side at FE's last stroke, the particles as points,
folded cells filled), ``forging_plastic_strain.png`` (fig. 5),
``forging_progress.png`` (fig. 6: the coupled run at several strokes),
``forging_zoom.png`` (the punch face at three strokes, both models),
``forging_force.png`` (punch force against stroke), ``forging_distortion.png``
(the smallest corner ratio / det F against stroke) and ``forging.json`` (the
summary; ``forging_<n>.json`` for another mesh), all into ``--out DIR``
(default the current folder, created if missing).  Each run's wall time is
``Model.run``'s (the steps, contact, fold checks and XDMF frames), after a
warm-up: both models first run 1e-4 in of stroke on an 8 x 6 mesh, so numba's
compilation, or the loading of its cached kernels, is outside the clock.

Run ``python examples/forging.py`` (about 2 minutes on 2 cores; ``--n 80``
for the 80 x 60 mesh, whose two runs in ``docs/forging_80.json`` took 32
minutes; ``--quick`` for a 40 x 30 run to 0.1 in).  The summary
keeps each force-stroke curve's running mean over 0.02 in at every 0.0025 in;
an 80 x 60 run in a folder that holds the 40 x 30 ``forging.json`` also
reports the two meshes' difference (``compare_meshes``).
"""
import argparse
import json
import tempfile
import time
from pathlib import Path

import meshio
import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import (
    InvertedElementError,
    J2Plasticity,
    Model,
    RigidCircle,
    StableStepCollapseError,
)
from skfem_meshfree.explicit.distortion import FoldCheck

W, H, R = 2.0, 1.5, 0.5
SY = 6000.0
K = SY / np.sqrt(3)  # shear yield stress
MAT = dict(E=6.825e7, nu=0.3, yield_stress=SY)
RHO = 1e-2
FRICTION = 0.2
RAMP = 0.05  # in of stroke over which the punch reaches its speed
#: A run fails where its stable step falls below this fraction of the first
#: (``Model.run(dt_min=...)``, LS-DYNA's DTMIN): 100 times the steps per inch.
DT_MIN = 0.01
#: Samples of the energies and contact force every this many steps.
RECORD_EVERY = 20
#: The full stroke (in): the figures "to the full stroke" of a run driven on.
FULL_STROKE = 0.8
#: Stroke (in) past which the energy balance is also reported on its own.
SETTLED = 0.01
#: The contact method (``Model.add_contact(method=...)``): the facet-integrated
#: pressure, whose contact edge moves through a facet instead of jumping from
#: node to node (nodal springs, ``"penalty"``, step the coarse mesh's force by
#: a node's share, 3-5%, each time the outermost node leaves the punch).
CONTACT = "segment"
#: The coupled model's meshfree zone: its top face ("fe" or "particles", see
#: build), support and order.
SURFACE, SUPPORT, ORDER = "particles", 2.0, 1


def punch_motion(speed):
    """Velocity of the punch (a smooth ramp over the first RAMP in, then
    ``speed``) and the time at which it has moved by a stroke."""
    T = 2 * RAMP / speed  # ramp time: the mean speed of the ramp is speed / 2

    def velocity(t):
        s = min(t / T, 1.0)
        return np.array([0.0, -speed * (0.5 * (1 - np.cos(np.pi * s)) if s < 1 else 1.0)])

    def time_at(stroke):
        if stroke <= RAMP:  # inside the ramp: invert the cosine ramp numerically
            ts = np.linspace(0, T, 2001)
            x = speed * (ts / 2 - T / (2 * np.pi) * np.sin(np.pi * ts / T))
            return float(np.interp(stroke, x, ts))
        return T + (stroke - RAMP) / speed
    return velocity, time_at


def essential_edges(x):
    """The nodes of the symmetry plane x = 0 and the anvil y = 0 (x: (2, npts))."""
    return np.isclose(x[0], 0.0) | np.isclose(x[1], 0.0)


def build(n=40, coupled=True, surface=None, support=None, order=None):
    """Mesh, bases and the model with its boundary conditions and contact.

    ``surface``: what the meshfree zone's top face is made of, ``"fe"``
    (``boundary="fe"``: every zone-boundary node FE-type) or ``"particles"``
    (FE-type nodes only on the interface, the symmetry plane and the anvil;
    the contact acts on the particles through the nodal transform); default
    SURFACE.  ``support``, ``order``: the meshfree zone's (default SUPPORT,
    ORDER)."""
    surface = SURFACE if surface is None else surface
    support = SUPPORT if support is None else support
    order = ORDER if order is None else order
    m = skfem.MeshQuad.init_tensor(np.linspace(0, W, n + 1), np.linspace(0, H, 3 * n // 4 + 1))
    e = skfem.ElementVector(skfem.ElementQuad1())
    if coupled:
        if surface not in ("fe", "particles"):
            raise ValueError(f"surface={surface!r}; use 'fe' or 'particles'.")
        m = m.with_subdomains({"mf": lambda x: x[0] < 1.0, "fe": lambda x: x[0] >= 1.0})
        boundary = "fe" if surface == "fe" else essential_edges
        bases = [skfem.Basis(m, e, elements="fe", intorder=3),
                 MeshfreeBasis(m, e, elements="mf", order=order, support=support,
                               boundary=boundary)]
    else:
        bases = [skfem.Basis(m, e, intorder=3)]
    model = Model(bases, material=J2Plasticity(**MAT), density=RHO)
    nd = bases[0].nodal_dofs
    model.fix(nd[0, np.isclose(m.p[0], 0.0)], displacement=0.0)
    model.fix(nd[1, np.isclose(m.p[1], 0.0)], displacement=0.0)
    top = np.nonzero(np.isclose(m.p[1], H) & (m.p[0] <= 1.5 + 1e-9))[0]
    return m, bases, model, top


def run(n=40, coupled=True, stroke=0.8, speed=40.0, out=".", progress=True, frames=33,
        dt_min=DT_MIN, contact=None, surface=None, support=None, order=None,
        fold_check="error"):
    """One forging run; returns a dict of what it measured (and the Result).

    The run fails where a map folds (``InvertedElementError``: an FE corner
    Jacobian or the meshfree interpolant's det F at a sample reaches 0) or
    its stable step collapses below ``dt_min`` times the first
    (``StableStepCollapseError``); ``failure`` then says which, when (time,
    stroke) and where (zone, element, the folded point or the critical
    element's reference centroid).  ``fold_check="warn"`` runs on past a fold
    (the summary's ``"first fold"`` still says where it came)."""
    m, bases, model, top = build(n, coupled, surface, support, order)
    velocity, time_at = punch_motion(speed)
    punch = RigidCircle([0.0, H + R], R, velocity=velocity)
    contact = CONTACT if contact is None else contact
    ct = model.add_contact(punch, top, friction=FRICTION, name="punch", method=contact)
    name = "coupled" if coupled else "fe"
    tag = ("" if n == 40 else f"_{n}") + ("" if speed == 40.0 else f"_v{speed:g}")
    xdmf = Path(out) / f"forging_{name}{tag}.xdmf"
    t_end = time_at(stroke)
    dt0 = 0.9 * model.stable_time_step()
    t0 = time.perf_counter()
    failure = None
    try:
        r = model.run(t_end, output=str(xdmf), output_every=max(1, int(t_end / dt0 / frames)),
                      progress=progress, record_every=RECORD_EVERY, dt_min=dt_min,
                      fold_check=fold_check)
    except (InvertedElementError, StableStepCollapseError) as err:
        r = err.result
        inverted = isinstance(err, InvertedElementError)
        failure = {"kind": "inverted element" if inverted else "stable step collapse",
                   "time s": float(err.time), "stroke in": float(H + R - punch.position()[1]),
                   "zone": None if err.zone is None else int(err.zone),
                   "element": None if err.cell is None else int(err.cell),
                   "x": ([float(v) for v in err.x] if inverted else None if err.cell is None
                         else [float(v) for v in m.p[:, m.t[:, err.cell]].mean(axis=1)]),
                   "message": str(err)}
        if inverted:
            failure.update({"fold": err.kind, "value": float(err.value),
                            "x current": [float(v) for v in err.x_current]})
        else:
            failure["stable step / first"] = float(err.step / err.first)
    wall = time.perf_counter() - t0
    s = H + R - r.tool_position["punch"][:, 1]  # stroke
    force = 2 * np.abs(r.contact_force["punch"][:, 1])  # full width, lbf per inch depth
    after = s > RAMP
    full = s <= FULL_STROKE + 1e-9
    ke_ie = r.energy["kinetic"] / np.maximum(r.energy["internal"], 1e-300)
    pen = r.contact_penetration_history["punch"]
    return {
        "model": name, "mesh": f"{n} x {3 * n // 4}", "speed in/s": speed,
        "reached stroke in": float(s[-1]), "failure": failure,
        "steps": int(r.steps), "wall s": wall, "steps per s": r.steps / wall,
        "contact share of step time": ct.seconds / wall,
        "max energy balance error": float(r.energy["balance"][5:].max()),
        # the first contact's energies are tiny, and its kink in the force a
        # large share of them: the balance past it says more
        f"max energy balance error past {SETTLED} in": (
            float(r.energy["balance"][s > SETTLED].max()) if (s > SETTLED).any() else None),
        "max KE/IE after the ramp": float(ke_ie[after].max()) if after.any() else None,
        f"max KE/IE after the ramp, to {FULL_STROKE} in": (
            float(ke_ie[after & full].max()) if (after & full).any() else None),
        "max penetration / h": float(r.contact_penetration["punch"]),
        f"max penetration / h sampled, to {FULL_STROKE} in": float(pen[full].max()),
        "stroke of the max sampled penetration in": float(s[np.argmax(pen)]),
        "max effective plastic strain": float(max(p.max() for p in r.plastic_strain)),
        "stable dt first, last (s)": [float(r.stable_dt[0][2]), float(r.stable_dt[-1][2])],
        **distortion_summary(r, time_at, speed),
        "xdmf": str(xdmf),
    }, (s, force, r, m, bases, model, punch)


#: The summary's distortion history (every 0.01 in of stroke).
DISTORTION_KEY = ("distortion history [stroke, min FE corner ratio, min meshfree det F, "
                  "folded cells]")


def distortion_summary(r, time_at, speed):
    """The fold check's history against stroke: the first fold (stroke,
    how many cells), the smallest FE corner-Jacobian ratio and meshfree det F
    at every 0.01 in."""
    h = r.distortion
    if not h:
        return {}
    stroke = np.interp(h["time"], r.time, H + R - r.tool_position["punch"][:, 1]) \
        if len(r.time) > 1 else np.zeros(len(h["time"]))
    folded = np.nonzero(h["folded_cells"] > 0)[0]
    grid = np.arange(0.0, stroke[-1] + 1e-12, 0.01)
    k = np.minimum(np.searchsorted(stroke, grid), len(stroke) - 1)
    smallest = np.fmin(h["min_ratio"], h["min_det_F"])
    return {"first fold stroke in": float(stroke[folded[0]]) if len(folded) else None,
            "folded cells at the end": int(h["folded_cells"][-1]),
            "smallest corner ratio or det F": float(np.nanmin(smallest)),
            DISTORTION_KEY: [[float(stroke[j]), _num(h["min_ratio"][j]),
                               _num(h["min_det_F"][j]), int(h["folded_cells"][j])]
                              for j in k]}


def _num(v):
    return None if not np.isfinite(v) else float(v)


def contact_table(run_data, every=0.05):
    """Force, contact half-width and mean pressure / k at every ``every`` in,
    from the XDMF frames (the half-width: the outermost of the contact's
    points inside the punch, its nodes or with ``"segment"`` the Gauss points
    of its facets, within R 1e-3), with the
    nodes in contact, the penetration over h and KE/IE at the first sample at
    or after the frame (frames are written at sample steps)."""
    s_all, force, r, m, bases, model, punch = run_data
    ke_ie = r.energy["kinetic"] / np.maximum(r.energy["internal"], 1e-300)
    rows = []
    with meshio.xdmf.TimeSeriesReader(r.output) as rd:
        rd.read_points_cells()
        frames = [rd.read_data(k) for k in range(rd.num_steps)]
    ct = model.contacts[0]
    for t, pd, _ in frames:
        stroke = float(np.interp(t, r.time, s_all))
        # the contact's points: its nodes, or the Gauss points of its facets
        x = ct.contact_points(np.ascontiguousarray(pd["displacement"][:, :2]))
        centre = np.array([0.0, H + R - stroke])
        inside = np.linalg.norm(x - centre, axis=1) < R * (1 + 1e-3)
        width = float(x[inside, 0].max()) if inside.any() else 0.0
        F = float(np.interp(t, r.time, force))
        k = min(int(np.searchsorted(r.time, t)), len(r.time) - 1)
        rows.append({"stroke in": stroke, "force lbf/in": F, "contact half-width in": width,
                     "mean pressure / k": F / (2 * width) / K if width > 0 else None,
                     "nodes in contact": int(r.contact_nodes["punch"][k]),
                     "penetration / h": float(r.contact_penetration_history["punch"][k]),
                     "KE/IE": float(ke_ie[k])})
    # one row per `every` in of stroke
    picked, nxt = [], every
    for row in rows:
        if row["stroke in"] >= nxt - 1e-9:
            picked.append(row)
            nxt += every
    return picked


def read_frames(run_data):
    """Every XDMF frame of a run: (stroke, nodal displacements (nnodes, 2),
    effective plastic strain per cell)."""
    s_all, _, r, *_ = run_data
    with meshio.xdmf.TimeSeriesReader(r.output) as rd:
        rd.read_points_cells()
        data = [rd.read_data(k) for k in range(rd.num_steps)]
    return [(float(np.interp(t, r.time, s_all)), pd["displacement"][:, :2],
             cd["plastic_strain"][0]) for t, pd, cd in data]


def folded_cells(run_data, u, samples=11, check=None):
    """Mesh elements whose map is folded at nodal displacements u (nnodes, 2):
    FE corner Jacobians, and det F of the meshfree interpolant at ``samples``
    points per cell edge (11: dense), from the coefficients A^-1 u
    (``check``: a ``FoldCheck`` of the run's model made before, to reuse)."""
    model = run_data[5]
    if check is None:
        check = FoldCheck(model.zone_forces, "error", samples=samples)
    d = model.coefficients(np.ascontiguousarray(u))
    return np.concatenate([z.cells[(z.measure(d) <= 0).any(axis=1)] for z in check.zones])


def figures(fe, co, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    frames = {id(fe[1]): read_frames(fe[1]), id(co[1]): read_frames(co[1])}
    checks = {id(r): FoldCheck(r[5].zone_forces, "error", samples=11) for r in (fe[1], co[1])}

    def frame_at(run_data, stroke):
        fr = frames[id(run_data)]
        return fr[int(np.argmin([abs(f[0] - stroke) for f in fr]))]

    def draw(ax, run_data, stroke, colour=False, title="", zoom=False):
        m, bases = run_data[3], run_data[4]
        st, u, ep = frame_at(run_data, stroke)
        x = m.p + u.T
        polys = x[:, m.t].transpose(2, 1, 0)
        pc = PolyCollection(polys, facecolors="none" if not colour else None,
                            edgecolors="k", linewidths=0.2 if not zoom else 0.4,
                            array=ep if colour else None, cmap="viridis")
        if colour:
            pc.set_clim(0, 3.0)
        ax.add_collection(pc)
        bad = folded_cells(run_data, u, check=checks[id(run_data)])
        if len(bad):  # the folded cells, filled
            ax.add_collection(PolyCollection(polys[bad], facecolors="red", edgecolors="red",
                                             linewidths=0.6, alpha=0.8))
        for b in bases:
            if hasattr(b, "particles"):
                ax.plot(x[0, b.particles], x[1, b.particles], ".", ms=1.2 if not zoom else 2.5,
                        color="C3" if not colour else "w")
        ax.add_patch(plt.Circle((0.0, H + R - st), R, fill=False, color="C0", lw=1))
        ax.set_xlim(*((0, 0.9) if zoom else (0, W + 0.2)))
        ax.set_ylim(*((0.4, 1.7) if zoom else (0, H + 0.4)))
        ax.set_aspect("equal")
        ax.set_title(f"{title} stroke {st:.3f} in" + (f", {len(bad)} folded" if len(bad) else ""),
                     fontsize=8)
        return pc

    s_fe = fe[0]["reached stroke in"]
    s_co = co[0]["reached stroke in"]
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6))
    draw(axs[0], fe[1], s_fe, title="FE only,")
    draw(axs[1], co[1], s_fe, title="coupled,")
    fig.tight_layout()
    fig.savefig(Path(out) / "forging_meshes.png", dpi=150)
    plt.close(fig)

    fig, axs = plt.subplots(1, 3, figsize=(13, 3.6))
    draw(axs[0], fe[1], s_fe, colour=True, title="FE only, eff. plastic strain,")
    draw(axs[1], co[1], s_fe, colour=True, title="coupled,")
    pc = draw(axs[2], co[1], s_co, colour=True, title="coupled,")
    fig.colorbar(pc, ax=axs, shrink=0.7)
    fig.savefig(Path(out) / "forging_plastic_strain.png", dpi=150)
    plt.close(fig)

    fig, axs = plt.subplots(1, 4, figsize=(12, 3))
    for ax, st in zip(axs, np.linspace(min(0.2, s_co / 4), s_co, 4)):
        draw(ax, co[1], st, title="coupled,")
    fig.tight_layout()
    fig.savefig(Path(out) / "forging_progress.png", dpi=150)
    plt.close(fig)

    # the punch face, zoomed: FE-only up to its fold, coupled on
    strokes = [min(0.6, s_fe), s_fe, s_co]
    fig, axs = plt.subplots(2, 3, figsize=(11, 7.4))
    for j, st in enumerate(strokes):
        if st <= s_fe + 1e-9:
            draw(axs[0, j], fe[1], st, colour=True, title="FE only,", zoom=True)
        else:
            axs[0, j].set_axis_off()
            axs[0, j].text(0.5, 0.5, f"FE only stopped at its fold\n({s_fe:.3f} in)",
                           ha="center", va="center", transform=axs[0, j].transAxes)
        pc = draw(axs[1, j], co[1], st, colour=True, title="coupled,", zoom=True)
    fig.colorbar(pc, ax=axs, shrink=0.6, label="effective plastic strain (red: folded)")
    fig.savefig(Path(out) / "forging_zoom.png", dpi=150)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for run_data, label in ((fe[1], "FE only"), (co[1], "coupled")):
        ax.plot(run_data[0], run_data[1], label=label)
    ax.set_xlabel("stroke (in)")
    ax.set_ylabel("punch force (lbf per in depth, full width)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(Path(out) / "forging_force.png", dpi=150)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for (summary, _), label in ((fe, "FE only"), (co, "coupled")):
        hist = np.array([[row[0], np.nanmin([np.nan if v is None else v for v in row[1:3]])]
                         for row in summary.get(DISTORTION_KEY, [])])
        if len(hist):
            ax.plot(hist[:, 0], hist[:, 1], label=label)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("stroke (in)")
    ax.set_ylabel("smallest corner ratio / det F")
    ax.legend()
    fig.tight_layout()
    fig.savefig(Path(out) / "forging_distortion.png", dpi=150)
    plt.close(fig)


def running_mean(c, s, window):
    """The force-stroke curve c = (stroke, force) at the strokes s, as its
    running mean over ``window`` of stroke (``window`` <= 0: the curve)."""
    if window <= 0:
        return np.interp(s, c[0], c[1])
    fine = np.linspace(s[0] - window, s[-1] + window, 10 * len(s))
    f = np.interp(fine, c[0], c[1])
    k = max(1, int(round(window / (fine[1] - fine[0]))))
    mean = np.convolve(f, np.ones(k) / k, mode="same")
    return np.interp(s, fine, mean)


def compare(a, b, s_min, s_max, window=0.0):
    """Largest relative difference of two force-stroke curves on [s_min, s_max];
    with ``window`` > 0, of their running means over that much stroke (the
    curves step each time a node comes into contact)."""
    s = np.linspace(s_min, s_max, 400)
    fa, fb = running_mean(a, s, window), running_mean(b, s, window)
    return float(np.abs(fa - fb).max() / np.abs(fb).max())


#: Stroke spacing and window of the smoothed force-stroke curves in the JSON
#: summary (what the comparison of two meshes reads).
MEAN_STEP, MEAN_WINDOW = 0.0025, 0.02


def compare_meshes(coarse, fine, s_min=0.1):
    """Largest relative difference of the stored running means (over
    MEAN_WINDOW) of two summaries' force-stroke curves, per model, on
    [s_min, the shorter reach - MEAN_WINDOW]."""
    out = {}
    for key in ("fe", "coupled"):
        name = f"{key} force-stroke, running mean over {MEAN_WINDOW} in"
        if name not in coarse or name not in fine:
            continue
        a, b = (np.array(d[name]).T for d in (coarse, fine))
        top = min(a[0][-1], b[0][-1]) - MEAN_WINDOW
        s = np.linspace(s_min, top, 400)
        fa, fb = np.interp(s, *a), np.interp(s, *b)
        out[key] = float(np.abs(fa - fb).max() / np.abs(fb).max())
    return out


def nodes_in_contact(run_data, every):
    """``[stroke, nodes touching the punch]`` at the first sample past every
    ``every`` in of stroke: the steps of the force curve (each node that comes
    into contact, or leaves it, changes the force by a node's share)."""
    s_all, r = run_data[0], run_data[2]
    grid = np.arange(0.0, s_all[-1], every)
    k = np.minimum(np.searchsorted(s_all, grid), len(s_all) - 1)
    return [[float(g), int(c)] for g, c in zip(grid, r.contact_nodes["punch"][k])]


def steps_to(run_data, stroke):
    """Steps a run took to reach ``stroke`` (from its samples, every
    RECORD_EVERY steps)."""
    s_all, r = run_data[0], run_data[2]
    k = int(np.searchsorted(s_all, stroke - 1e-12))
    return min(k * RECORD_EVERY, int(r.steps))


def warm_up(speed=40.0, contact=None, surface=None):
    """FE-only and coupled on an 8 x 6 mesh to 1e-4 in of stroke, untimed,
    with their output: numba compiles the kernels of a run (or loads them from
    its cache) on their first call."""
    with tempfile.TemporaryDirectory() as d:
        for coupled in (False, True):
            run(8, coupled, 1e-4, speed, d, False, contact=contact, surface=surface)


def main(n=40, stroke=0.8, speeds=(40.0,), out=".", plot=True, progress=True,
         fe_stroke=None, coupled_stroke=None, contact=None, surface=None, warm=True):
    """FE-only driven to ``fe_stroke`` (default ``stroke``: where FE survives the
    full stroke it is driven on until it fails) and coupled to ``stroke`` (or
    on to ``coupled_stroke``) runs, after :func:`warm_up` unless ``warm=False``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    contact = CONTACT if contact is None else contact
    if warm:
        warm_up(speeds[0], contact, surface)
    fe = run(n, False, max(stroke, fe_stroke or stroke), speeds[0], out, progress,
             contact=contact)
    co = run(n, True, max(stroke, coupled_stroke or stroke), speeds[0], out, progress,
             contact=contact, surface=surface)
    summary = {"assumptions": __doc__.split("\n\n")[1], "contact": contact,
               "surface": SURFACE if surface is None else surface,
               "fe": fe[0], "coupled": co[0]}
    for key, data in (("fe", fe[1]), ("coupled", co[1])):  # force-stroke, every 0.01 in
        grid = np.arange(0.0, data[0][-1], 0.01)
        summary[f"{key} force-stroke"] = [[float(g), float(np.interp(g, data[0], data[1]))]
                                          for g in grid]
        fine = np.arange(0.0, data[0][-1] - MEAN_WINDOW / 2, MEAN_STEP)
        summary[f"{key} force-stroke, running mean over {MEAN_WINDOW} in"] = [
            [float(g), float(f)] for g, f in zip(fine, running_mean(data, fine, MEAN_WINDOW))]
        summary[f"{key} nodes in contact"] = nodes_in_contact(data, MEAN_STEP)
    # the force comparison: up to the full stroke, or FE's failure before it
    s_fail = min(fe[0]["reached stroke in"], co[0]["reached stroke in"], stroke)
    if s_fail > 0.1 + 0.02:
        summary["max force difference fe / coupled, 0.1 in to FE's last stroke"] = compare(
            fe[1], co[1], 0.1, s_fail - 0.01)
        summary["same, running means over 0.02 in"] = compare(
            fe[1], co[1], 0.1, s_fail - 0.03, window=0.02)
    s_both = min(fe[0]["reached stroke in"], co[0]["reached stroke in"])
    if s_both > stroke + 0.05:  # both driven on past the full stroke
        summary[f"max force difference fe / coupled, running means, 0.1 in to "
                f"{s_both:.3f} in"] = compare(fe[1], co[1], 0.1, s_both - 0.03, window=0.02)
    # wall time to the common stroke, same mesh: the share of each run's steps
    # taken to get there (the cost per step hardly changes; the step does)
    t_fe = fe[0]["wall s"] * steps_to(fe[1], s_fail) / max(fe[0]["steps"], 1)
    t_co = co[0]["wall s"] * steps_to(co[1], s_fail) / max(co[0]["steps"], 1)
    summary["coupled wall / fe wall at equal stroke"] = t_co / t_fe
    summary["steps to the common stroke, fe / coupled"] = [steps_to(fe[1], s_fail),
                                                            steps_to(co[1], s_fail)]
    summary["coupled contact table"] = contact_table(co[1])
    summary["fe contact table"] = contact_table(fe[1])
    for sp in speeds[1:]:
        other = run(n, True, stroke, sp, out, progress, contact=contact, surface=surface)
        top = min(other[0]["reached stroke in"], co[0]["reached stroke in"])
        summary[f"max force difference, speed {sp} vs {speeds[0]} in/s"] = compare(
            other[1], co[1], 0.1, top - 0.01)
        summary[f"same, running means over 0.02 in, speed {sp}"] = compare(
            other[1], co[1], 0.1, top - 0.03, window=0.02)
    coarse = out / "forging.json"
    if n != 40 and coarse.exists():  # against the 40 x 30 run in the same folder
        summary[f"max force difference 40 x 30 vs {n} x {3 * n // 4}, running means "
                f"over {MEAN_WINDOW} in"] = compare_meshes(json.loads(coarse.read_text()),
                                                          summary)
    if plot:
        figures(fe, co, out)
    for k, v in summary.items():
        if k not in ("assumptions", "coupled contact table", "fe contact table") and \
                "force-stroke" not in k and "nodes in contact" not in k:
            print(k, ":", {a: b for a, b in v.items() if a != DISTORTION_KEY}
                  if isinstance(v, dict) else v)
    (out / f"forging{'' if n == 40 else f'_{n}'}.json").write_text(json.dumps(summary, indent=1))
    return summary, fe, co


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=40, help="elements along x (40 or 80)")
    ap.add_argument("--quick", action="store_true", help="40 x 30 to 0.1 in")
    ap.add_argument("--speeds", type=float, nargs="+", default=[40.0])
    ap.add_argument("--surface", choices=("particles", "fe"), default=SURFACE,
                    help="the coupled zone's contact surface: particles (FE-type nodes on "
                         "the interface, the symmetry plane and the anvil only) or FE-type "
                         "nodes (boundary='fe')")
    ap.add_argument("--fe-stroke", type=float, default=1.55,
                    help="drive FE-only this far (it stops where a map folds or its "
                         "stable step falls below DT_MIN of the first)")
    ap.add_argument("--coupled-stroke", type=float, default=1.55,
                    help="drive the coupled run on past 0.8 in, to this stroke (same "
                         "failure rules)")
    ap.add_argument("--contact", choices=("penalty", "segment"), default=CONTACT,
                    help="the punch contact: nodal penalty springs, or the penalty "
                         "pressure integrated over the top-face facets")
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    args = ap.parse_args()
    if args.quick:
        main(40, 0.1, tuple(args.speeds), args.out, contact=args.contact,
             surface=args.surface)
    else:
        main(args.n, 0.8, tuple(args.speeds), args.out, fe_stroke=args.fe_stroke,
             coupled_stroke=args.coupled_stroke, contact=args.contact, surface=args.surface)
