"""The linear patch test on a coupled, distorted mesh, for every scheme.

Plane-strain elasticity on the unit square, FE Q1 for x < 0.4, meshfree
(n = 1) elsewhere, interior nodes moved at random by up to 0.2 h; exact field
u = a + B x imposed on the whole boundary.  For each integration scheme
(Gauss, SCNI, LBI) and each boundary treatment (``boundary="fe"``, eq. 17, with
``condense``; ``boundary="interface"`` with nodal data by ``condense_nodal``)
the table gives the maximum nodal error over max|u|, and the figure shows the
error field of each.

Prints the table and writes ``patch_test.png`` into ``--out DIR`` (default the
current folder, created if missing).  Run ``python examples/patch_test.py``
(a few seconds); ``examples/patch_test.ipynb`` is the same as a notebook.
"""
import argparse
from pathlib import Path

import numpy as np
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity

from skfem_meshfree import MeshfreeBasis, condense_nodal

LAM, MU = lame_parameters(1.0, 0.3)
A0 = np.array([0.1, -0.05])
B = np.array([[0.02, -0.01], [0.015, 0.03]])
SCHEMES = ("gauss", "scni", "lbi")
BOUNDARIES = ("fe", "interface")


def distorted_mesh(n=10, jitter=0.2, seed=11):
    g = np.linspace(0.0, 1.0, n + 1)
    m = skfem.MeshQuad1.init_tensor(g, g)
    rng = np.random.default_rng(seed)
    p = m.p.copy()
    inner = np.setdiff1d(np.arange(m.nvertices), m.boundary_nodes())
    p[:, inner] += jitter / n * rng.uniform(-1, 1, (2, len(inner)))
    return skfem.MeshQuad1(p, m.t).with_subdomains(
        {"fe": lambda x: x[0] < 0.4, "mf": lambda x: x[0] >= 0.4})


def patch(mesh, scheme, boundary, support=2.0):
    """Nodal error field |u_h - u| / max|u| of one run."""
    e = skfem.ElementVector(skfem.ElementQuad1())
    fe = skfem.Basis(mesh, e, elements="fe")
    mf = MeshfreeBasis(mesh, e, elements="mf", order=1, support=support,
                       integration=scheme, boundary=boundary)
    K = skfem.asm(linear_elasticity(LAM, MU), [fe, mf])
    ue = A0[:, None] + B @ mesh.p
    u = np.zeros(fe.N)
    u[fe.nodal_dofs[0]], u[fe.nodal_dofs[1]] = ue
    D = fe.get_dofs().flatten()
    if boundary == "fe":
        d = skfem.solve(*skfem.condense(K, np.zeros(fe.N), x=u, D=D))
    else:
        d = skfem.solve(*condense_nodal(K, np.zeros(fe.N), mf, D, x=u))
    r = mf.nodal_values(d) - u
    return np.hypot(r[fe.nodal_dofs[0]], r[fe.nodal_dofs[1]]) / np.abs(u).max()


def run(n=10, jitter=0.2, support=2.0):
    """All schemes and boundary treatments: a list of result dicts."""
    mesh = distorted_mesh(n, jitter)
    rows = []
    for scheme in SCHEMES:
        for boundary in BOUNDARIES:
            err = patch(mesh, scheme, boundary, support)
            rows.append({"scheme": scheme, "boundary": boundary, "support": support,
                         "max_error": float(err.max()), "field": err})
    return mesh, rows


def table(rows):
    lines = [f"{'scheme':<8}{'boundary':<12}{'max nodal error':>16}"]
    lines += [f"{r['scheme']:<8}{r['boundary']:<12}{r['max_error']:>16.2e}" for r in rows]
    return "\n".join(lines)


def plot(mesh, rows, path=None):
    import matplotlib
    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tri = mesh.to_meshtri()
    fig, axes = plt.subplots(2, 3, figsize=(12, 7.5))
    for ax, r in zip(axes.T.ravel(), rows):
        tc = ax.tripcolor(tri.p[0], tri.p[1], tri.t.T, r["field"], shading="gouraud")
        ax.axvline(0.4, color="w", lw=0.8, ls="--")
        ax.set_aspect("equal")
        ax.set_title(f"{r['scheme']}, boundary={r['boundary']!r}\n"
                     f"max error {r['max_error']:.1e}", fontsize=9)
        fig.colorbar(tc, ax=ax, shrink=0.8)
    fig.suptitle("Linear patch test, coupled FE (x < 0.4) / meshfree, distorted mesh")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
        plt.close(fig)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mesh, rows = run()
    print(table(rows))
    plot(mesh, rows, out / "patch_test.png")
    return rows


if __name__ == "__main__":
    main()
