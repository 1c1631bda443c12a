"""Stability of the integration schemes: spectra of the free elastic stiffness.

Pure meshfree (RK functions everywhere, ``boundary="interface"`` on the whole
mesh, no FE nodes), unconstrained 2D plane-strain elasticity on the unit
square with n x n nodes.  For each scheme: the zero eigenvalues of K (three
rigid modes expected), and the lowest ten nonzero generalized eigenvalues of
K x = lambda M x (consistent mass) against a converged reference: the same
shape functions with 9 x 9 Gauss points per cell (``intorder=10``).

*Spurious low-energy modes*: eigenvalues the reference does not have, counted
as the scheme's eigenvalues below 0.9 times the reference's tenth nonzero one,
minus the reference's own count there.

Writes ``stability.json``, ``stability.md`` (the table, Markdown with no
heading: the docs include it in a page) and ``scni_spurious_mode.png`` (the
lowest spurious SCNI mode, n = 1, c = 1.5, 11 x 11 nodes) into ``--out DIR``
(default the current folder, created if missing).  Run
``python examples/stability.py`` (11 x 11 and 21 x 21 nodes, every case of
``CASES``: about 15 s); ``--quick``: 11 x 11 nodes, n = 1 with c = 1.5 alone
(a few seconds).
"""
import argparse
import functools
import json
from pathlib import Path

import numpy as np
import scipy.linalg as sl
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.mass import consistent_mass

FORM = linear_elasticity(*lame_parameters(1.0, 0.3))
CASES = [(1, 1.5), (1, 2.0), (1, 3.0), (2, 2.5), (2, 3.0)]
REFERENCE = {"integration": "gauss", "intorder": 10}


@functools.lru_cache(maxsize=4)
def spectrum(n, order, support, integration, intorder=None, segment_points=2):
    """Zero-eigenvalue count of K, generalized eigenvalues and vectors, basis.

    The last four are kept (callers must not modify them): :func:`compare`
    asks for each reference twice, and after ``--quick`` the figure finds its
    two spectra there."""
    g = np.linspace(0.0, 1.0, n)
    m = skfem.MeshQuad1.init_tensor(g, g)
    kw = {} if integration == "gauss" else {"segment_points": segment_points}
    b = MeshfreeBasis(m, skfem.ElementVector(skfem.ElementQuad1()), order=order,
                      support=support, integration=integration, intorder=intorder,
                      boundary="interface", **kw)
    K = skfem.asm(FORM, b).toarray()
    M = consistent_mass(b).toarray()
    lk = np.linalg.eigvalsh(K)
    zeros = int((lk < 1e-8 * lk.max()).sum())
    lam, X = sl.eigh(K, M)
    return zeros, lam, X, b


def compare(n, order, support, scheme, segment_points=2):
    """The figures of one scheme against the reference."""
    _, ref, _, _ = spectrum(n, order, support, **REFERENCE)
    zeros, lam, _, _ = spectrum(n, order, support, scheme, segment_points=segment_points)
    ratio = lam[3:13] / ref[3:13]
    band = 0.9 * ref[12]
    spurious = int((lam[3:] < band).sum() - (ref[3:] < band).sum())
    return {"n": n, "order": order, "support": support, "scheme": scheme,
            "segment_points": segment_points,
            "zero_eigenvalues": zeros, "ratio_min": float(ratio.min()),
            "ratio_max": float(ratio.max()), "spurious_modes": spurious}


def study(sizes=(11, 21), cases=CASES):
    """:func:`compare` for LBI and SCNI, every size and (order, support) case."""
    return [compare(n, o, c, s) for n in sizes for o, c in cases for s in ("lbi", "scni")]


def plot_spurious_mode(path, n=11, support=1.5):
    """The lowest SCNI mode with no counterpart in the reference spectrum."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    _, ref, _, _ = spectrum(n, 1, support, **REFERENCE)
    _, lam, X, b = spectrum(n, 1, support, "scni", segment_points=2)
    # the first mode that drops out of step with the reference spectrum: a
    # spurious mode inserted below the physical one of the same index
    k = next(i for i in range(3, len(lam)) if lam[i] < 0.9 * ref[i])
    d = b.nodal_values(X[:, k])
    ux, uy = d[b.nodal_dofs[0]], d[b.nodal_dofs[1]]
    s = 0.08 / np.abs(np.r_[ux, uy]).max()
    p = b.mesh.p
    fig, ax = plt.subplots(figsize=(5, 5))
    for q, style in ((p, dict(color="0.8", lw=0.6)),
                     (p + s * np.array([ux, uy]), dict(color="C3", lw=1.0))):
        for row in b.mesh.t.T:
            cyc = np.r_[row, row[0]]
            ax.plot(q[0, cyc], q[1, cyc], **style)
    ax.set_aspect("equal")
    ax.set_title(f"SCNI spurious mode, n=1, c={support}, {n}x{n} nodes\n"
                 f"mode {k - 2} of the spectrum: lambda = {lam[k]:.3g}, "
                 f"reference mode {k - 2}: {ref[k]:.3g}",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return float(lam[k])


def markdown(rows):
    out = ["| nodes | order | c | scheme | zero eigenvalues | lowest ten / reference | "
           "spurious low-energy modes |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['n']}x{r['n']} | {r['order']} | {r['support']} | {r['scheme']} | "
                   f"{r['zero_eigenvalues']} | {r['ratio_min']:.3f}-{r['ratio_max']:.3f} | "
                   f"{r['spurious_modes']} |")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    ap.add_argument("--quick", action="store_true",
                    help="11 x 11 nodes, n = 1 with c = 1.5 only")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = study((11,), [(1, 1.5)]) if args.quick else study()
    md = markdown(rows)
    print(md)
    (out / "stability.md").write_text(md)
    (out / "stability.json").write_text(json.dumps(rows, indent=1))
    lam = plot_spurious_mode(out / "scni_spurious_mode.png")
    print(f"wrote {out}/stability.md, stability.json, scni_spurious_mode.png "
          f"(mode at lambda = {lam:.3g})")
    return rows


if __name__ == "__main__":
    main()
