"""The paper's first example: 1D Helmholtz, consistent against lumped mass.

u'' + k^2 u = 0 on [0, 2.5], u(0) = 1, u(2.5) = 0, weak form
int u'v' - k^2 int u v = 0; exact u = sin(k (2.5 - x)) / sin(2.5 k).
Twelve uniformly spaced particles; k = 1 and k = 3; order 1 with normalized
support 1.5 and order 2 with support 2.5; consistent mass (eq. 12) and
row-sum lumped mass (eq. 19).

Essential conditions: each run first asks for the boundary extension
(``boundary="fe"``, eq. 17: FE end nodes, plain ``condense``).  Order 2 with
support 2.5 sees too few particles next to an FE end node and the library
refuses it (``InconsistentMomentError``); such runs then impose u(0), u(2.5)
by the transformation method (``boundary="interface"`` with
``condense_nodal``), and the figure titles say so.

Writes, into ``--out DIR`` (default the current folder, created if missing):

- ``helmholtz_k1.png``, ``helmholtz_k3.png``: laid out like the paper's
  figures 2 and 3, one panel per order; squares consistent mass, triangles
  lumped mass, solid line exact; nodal values u = A d (eq. 13);
- ``helmholtz_convergence.png``: maximum nodal error against particle count
  (12 to 200) for k = 3, both masses, both orders, with fitted rates;
- ``helmholtz_1d.json``: every figure printed.

The figures use Gauss quadrature with 8 points per cell (``intorder=15``),
the set-up of the independent check in docs/method.md; ``--schemes`` prints the
table of the 8 runs for every integration scheme the package has, and
``--no-convergence`` leaves the particle-count study (and its figure) out.
Run ``python examples/helmholtz_1d.py`` (a few seconds).
"""
import argparse
import json
from pathlib import Path

import numpy as np
import skfem
from scipy.sparse import diags
from skfem.models.poisson import laplace

from skfem_meshfree import InconsistentMomentError, MeshfreeBasis, condense_nodal
from skfem_meshfree.mass import consistent_mass, lumped_mass

L = 2.5
#: (order, normalized support) of the paper
ORDERS = ((1, 1.5), (2, 2.5))
#: integration schemes and their options, for the scheme table
SCHEMES = {
    "gauss-8": {"integration": "gauss", "intorder": 15},
    "gauss-2": {"integration": "gauss", "intorder": 3},
    "lbi": {"integration": "lbi"},
    "scni": {"integration": "scni"},
}
FIGURE_SCHEME = "gauss-8"


def exact(x, k):
    return np.sin(k * (L - x)) / np.sin(L * k)


def make_basis(n_particles, order, support, scheme=FIGURE_SCHEME):
    """The basis of one run: boundary extension if the library accepts it,
    else the plain coupled basis with nodal (transformation) conditions."""
    m = skfem.MeshLine1.init_tensor(np.linspace(0.0, L, n_particles))
    opts = SCHEMES[scheme]
    try:
        return MeshfreeBasis(m, skfem.ElementLineP1(), order=order, support=support,
                             boundary="fe", **opts), "eq. 17"
    except InconsistentMomentError:
        return MeshfreeBasis(m, skfem.ElementLineP1(), order=order, support=support,
                             boundary="interface", **opts), "transformation"


def solve(n_particles=12, k=1.0, order=1, support=1.5, lumped=False,
          scheme=FIGURE_SCHEME):
    """One run; returns the nodal values, the errors and how BCs were set."""
    mf, bc = make_basis(n_particles, order, support, scheme)
    m = mf.mesh
    K = skfem.asm(laplace, mf)
    M = diags(lumped_mass(mf)) if lumped else consistent_mass(mf)
    A = (K - k ** 2 * M).tocsr()
    D = np.array([0, m.nvertices - 1])
    g = np.zeros(mf.N)
    g[0] = 1.0
    if bc == "eq. 17":
        d = skfem.solve(*skfem.condense(A, np.zeros(mf.N), x=g, D=D))
    else:
        d = skfem.solve(*condense_nodal(A, np.zeros(mf.N), mf, D, x=g))
    u = mf.nodal_values(d)
    xf = np.linspace(0.0, L, 2001)
    ue = exact(xf, k)
    scale = np.abs(ue).max()
    # L2 error with 8-point Gauss per cell, evaluated through probes
    gx, gw = np.polynomial.legendre.leggauss(8)
    a, b = m.p[0, :-1], m.p[0, 1:]
    xq = (0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * gx[None, :]).ravel()
    wq = (0.5 * (b - a)[:, None] * gw[None, :]).ravel()
    uq = mf.probes(xq[None, :]) @ d
    l2 = np.sqrt(np.sum(wq * (uq - exact(xq, k)) ** 2) / np.sum(wq * exact(xq, k) ** 2))
    return {
        "n_particles": n_particles, "k": k, "order": order, "support": support,
        "mass": "lumped" if lumped else "consistent", "scheme": scheme, "bc": bc,
        "x": m.p[0].tolist(), "u": u.tolist(),
        "max_nodal_error": float(np.abs(u - exact(m.p[0], k)).max() / scale),
        "max_nodal_error_abs": float(np.abs(u - exact(m.p[0], k)).max()),
        "l2_error": float(l2),
    }


def paper_runs(scheme=FIGURE_SCHEME, n_particles=12):
    """The 8 runs of figures 2 and 3."""
    return [solve(n_particles, k, order, support, lumped, scheme)
            for k in (1.0, 3.0) for order, support in ORDERS for lumped in (False, True)]


def convergence(counts=(12, 17, 25, 35, 50, 71, 100, 141, 200), k=3.0,
                scheme=FIGURE_SCHEME):
    """Max nodal error against particle count, k = 3, and fitted rates.

    Rates are least-squares slopes over 25 to 100 particles: past the
    pre-asymptotic range and before order 2 meets its floor (about 1e-6,
    quadrature and round-off)."""
    out = []
    for order, support in ORDERS:
        for lumped in (False, True):
            errs = [solve(n, k, order, support, lumped, scheme)["max_nodal_error"]
                    for n in counts]
            fit = [i for i, n in enumerate(counts) if 25 <= n <= 100]
            rate = -np.polyfit(np.log(np.take(counts, fit)), np.log(np.take(errs, fit)), 1)[0]
            out.append({"order": order, "support": support,
                        "mass": "lumped" if lumped else "consistent",
                        "counts": list(counts), "max_nodal_error": errs,
                        "rate": float(rate)})
    return out


def print_table(runs, title):
    print(title)
    print(f"{'k':>4}{'order':>6}{'c':>5}{'mass':>12}{'BCs':>16}{'max nodal':>11}"
          f"{'(absolute)':>11}{'L2':>10}")
    for r in runs:
        print(f"{r['k']:>4g}{r['order']:>6}{r['support']:>5g}{r['mass']:>12}{r['bc']:>16}"
              f"{r['max_nodal_error']:>11.4f}{r['max_nodal_error_abs']:>11.4f}"
              f"{r['l2_error']:>10.4f}")


def plot_paper(runs, k, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    xf = np.linspace(0, L, 400)
    for ax, (order, support), tag in zip(axes, ORDERS, "ab"):
        sel = [r for r in runs if r["k"] == k and r["order"] == order]
        ax.plot(xf, exact(xf, k), "k-", lw=1.2, label="analytical")
        for r, mk in zip(sel, ("s", "^")):
            ax.plot(r["x"], r["u"], mk, mfc="none", ms=7,
                    label=f"{r['mass']} mass (max err {r['max_nodal_error']:.3f})")
        bc = sel[0]["bc"]
        bc_txt = ("BCs by boundary extension, eq. 17" if bc == "eq. 17"
                  else "BCs by transformation method")
        ax.set_title(f"({tag}) order {order}, support {support}\n{bc_txt}", fontsize=10)
        ax.set_xlabel("x")
        ax.set_ylabel("u")
        ax.legend(fontsize=8)
    fig.suptitle(f"Helmholtz, k = {k:g}, 12 particles: consistent vs lumped mass")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_convergence(conv, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for c in conv:
        style = "-" if c["mass"] == "consistent" else "--"
        mk = "s" if c["mass"] == "consistent" else "^"
        ax.loglog(c["counts"], c["max_nodal_error"], style + mk, mfc="none",
                  label=f"order {c['order']} (c={c['support']}), {c['mass']}: "
                        f"rate {c['rate']:.2f}")
    ax.axhline(0.005, color="0.6", lw=0.8)
    ax.set_xlabel("particles")
    ax.set_ylabel("max nodal error / max|u|")
    ax.set_title("Helmholtz k = 3: convergence (rates fitted on 25-100 particles)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    ap.add_argument("--schemes", action="store_true",
                    help="also print the 8 runs for every integration scheme")
    ap.add_argument("--no-convergence", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = paper_runs()
    print_table(runs, f"12 particles, scheme {FIGURE_SCHEME} (max nodal error relative to "
                      "max|u| and absolute; L2 error relative)")
    plot_paper(runs, 1.0, out / "helmholtz_k1.png")
    plot_paper(runs, 3.0, out / "helmholtz_k3.png")
    res = {"figure_scheme": FIGURE_SCHEME, "runs": runs}
    if not args.no_convergence:
        conv = convergence()
        res["convergence"] = conv
        print("k = 3, max nodal error against particle count:")
        for c in conv:
            errs = " ".join(f"{e:.4f}" for e in c["max_nodal_error"])
            print(f"  order {c['order']} {c['mass']:>10}: {errs}  rate {c['rate']:.2f}")
        plot_convergence(conv, out / "helmholtz_convergence.png")
    if args.schemes:
        res["schemes"] = {}
        for s in SCHEMES:
            r = paper_runs(s)
            res["schemes"][s] = r
            print_table(r, f"scheme {s}")
    (out / "helmholtz_1d.json").write_text(json.dumps(res, indent=1))
    print(f"wrote {out}/helmholtz_k1.png, helmholtz_k3.png, "
          f"{'' if args.no_convergence else 'helmholtz_convergence.png, '}helmholtz_1d.json")
    return res


if __name__ == "__main__":
    main()
