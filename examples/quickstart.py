"""Quickstart: a plate with a hole, meshfree around the hole, FE elsewhere.

Quarter of a square plate (side 2 x 5) with a circular hole of radius a = 1,
plane stress, loaded by the exact Kirsch tractions of an infinite plate under
uniaxial tension sigma_0 = 1 in x.  Elements whose centroid lies within
``mf_radius`` of the hole's centre form the meshfree zone (coupled RKPM,
eq. 17: FE functions on the zone boundary); the rest is ordinary scikit-fem Q1.
Symmetry conditions u_x = 0 on x = 0 and u_y = 0 on y = 0 go through plain
``skfem.condense``; the tractions through a plain ``skfem.FacetBasis``.

Prints the displacement L2 and energy-norm errors against the exact solution,
the stress concentration sigma_xx(0, a) (exact 3), the same figures for pure
FE on the same mesh, and the time spent in basis construction, assembly and
solve (those of a second solve on the same mesh: numba's compilation, or the
loading of its cached kernels, is in the first); writes
``quickstart.vtu`` (meshio) and ``quickstart.png``.

Run ``python examples/quickstart.py`` (``--out DIR``: the folder for the files,
default the current folder, created if missing; ``--nr``, ``--nt``: the mesh).
"""
import argparse
import time
from pathlib import Path

import meshio
import numpy as np
import skfem
from skfem.helpers import ddot, dot, sym_grad
from skfem.models.elasticity import lame_parameters, linear_elasticity, linear_stress

from skfem_meshfree import MeshfreeBasis

E, NU, SIGMA0, A, L = 1000.0, 0.3, 1.0, 1.0, 5.0
MU = E / (2 * (1 + NU))
KAPPA = (3 - NU) / (1 + NU)  # plane stress
# plane-stress Lame parameters for linear_elasticity (plane-strain form)
LAM, _ = lame_parameters(E, NU)
LAM = 2 * LAM * MU / (LAM + 2 * MU)


def exact_displacement(x):
    """Kirsch displacements (plane stress), x of shape (2, ...)."""
    r = np.sqrt(x[0] ** 2 + x[1] ** 2)
    t = np.arctan2(x[1], x[0])
    c = A * SIGMA0 / (8 * MU)
    ux = c * (r / A * (KAPPA + 1) * np.cos(t)
              + 2 * A / r * ((1 + KAPPA) * np.cos(t) + np.cos(3 * t))
              - 2 * A ** 3 / r ** 3 * np.cos(3 * t))
    uy = c * (r / A * (KAPPA - 3) * np.sin(t)
              + 2 * A / r * ((1 - KAPPA) * np.sin(t) + np.sin(3 * t))
              - 2 * A ** 3 / r ** 3 * np.sin(3 * t))
    return np.array([ux, uy])


def exact_stress(x):
    """Kirsch stresses (sxx, syy, sxy)."""
    r = np.sqrt(x[0] ** 2 + x[1] ** 2)
    t = np.arctan2(x[1], x[0])
    a2, a4 = A ** 2 / r ** 2, A ** 4 / r ** 4
    sxx = SIGMA0 * (1 - a2 * (1.5 * np.cos(2 * t) + np.cos(4 * t)) + 1.5 * a4 * np.cos(4 * t))
    syy = SIGMA0 * (-a2 * (0.5 * np.cos(2 * t) - np.cos(4 * t)) - 1.5 * a4 * np.cos(4 * t))
    sxy = SIGMA0 * (-a2 * (0.5 * np.sin(2 * t) + np.sin(4 * t)) + 1.5 * a4 * np.sin(4 * t))
    return sxx, syy, sxy


def plate_mesh(nr=12, nt=16, grading=1.6):
    """Structured quad mesh of the quarter plate: nr elements from the hole
    outwards (graded towards it), nt around (even)."""
    if nt % 2:
        raise ValueError("nt must be even (the mesh has a kink at 45 degrees).")
    th = np.linspace(0, np.pi / 2, nt + 1)
    rho = np.linspace(0, 1, nr + 1) ** grading
    inner = np.array([np.cos(th), np.sin(th)])
    outer = np.where(th <= np.pi / 4,
                     np.array([np.full_like(th, L), L * np.tan(np.minimum(th, np.pi / 4))]),
                     np.array([L / np.tan(np.maximum(th, np.pi / 4)), np.full_like(th, L)]))
    P = inner[:, None, :] * (1 - rho[None, :, None]) + outer[:, None, :] * rho[None, :, None]
    p = P.reshape(2, -1)  # index i * (nt + 1) + j for rho_i, theta_j
    idx = np.arange((nr + 1) * (nt + 1)).reshape(nr + 1, nt + 1)
    t = np.array([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(),
                  idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    m = skfem.MeshQuad1(p, t)
    return m.with_boundaries({
        "left": lambda x: np.isclose(x[0], 0.0),
        "bottom": lambda x: np.isclose(x[1], 0.0),
        "right": lambda x: np.isclose(x[0], L),
        "top": lambda x: np.isclose(x[1], L),
    })


@skfem.LinearForm
def kirsch_traction(v, w):
    sxx, syy, sxy = exact_stress(w.x)
    n = w.n
    return (sxx * n[0] + sxy * n[1]) * v[0] + (sxy * n[0] + syy * n[1]) * v[1]


@skfem.Functional
def l2_error(w):
    e = w["uh"] - exact_displacement(w.x)
    return dot(e, e)


@skfem.Functional
def l2_norm(w):
    u = exact_displacement(w.x)
    return dot(u, u)


def _strain_exact(x):
    sxx, syy, sxy = exact_stress(x)
    exx = (sxx - NU * syy) / E
    eyy = (syy - NU * sxx) / E
    exy = (1 + NU) / E * sxy
    return np.array([[exx, exy], [exy, eyy]])


@skfem.Functional
def energy_error(w):
    e = sym_grad(w["uh"]) - _strain_exact(w.x)
    return ddot(linear_stress(LAM, MU)(e), e)


@skfem.Functional
def energy_norm(w):
    e = _strain_exact(w.x)
    return ddot(linear_stress(LAM, MU)(e), e)


def solve(mesh, mf_radius=2.0, order=1, support=2.0, intorder=None,
          support_shape="directional"):
    """Solve the coupled (or, with mf_radius=0, pure FE) problem.

    ``support_shape="directional"``: supports sized per axis by the nodes'
    extents, since the cells around the hole are stretched (isotropic
    supports span up to 4 node rows across them: a ``SupportOverlapWarning``;
    the errors differ by under 5% either way).

    Returns a dict with the solution, the bases and the measured figures.
    """
    e = skfem.ElementVector(skfem.ElementQuad1())
    mid = mesh.p[:, mesh.t].mean(axis=1)
    in_mf = np.hypot(*mid) < mf_radius
    t0 = time.perf_counter()
    fe = skfem.Basis(mesh, e, elements=np.nonzero(~in_mf)[0])
    bases = [fe]
    mf = None
    if in_mf.any():
        mf = MeshfreeBasis(mesh, e, elements=np.nonzero(in_mf)[0], order=order,
                           support=support, intorder=intorder, support_shape=support_shape)
        bases.append(mf)
    t1 = time.perf_counter()
    K = skfem.asm(linear_elasticity(LAM, MU), bases)
    fb = skfem.FacetBasis(mesh, e, facets=mesh.facets_satisfying(
        lambda x: np.isclose(x[0], L) | np.isclose(x[1], L)))
    f = skfem.asm(kirsch_traction, fb)
    t2 = time.perf_counter()
    D = np.concatenate([fe.get_dofs("left").nodal["u^1"],
                        fe.get_dofs("bottom").nodal["u^2"]])
    d = skfem.solve(*skfem.condense(K, f, D=D))
    t3 = time.perf_counter()
    err2 = sum(l2_error.assemble(b, uh=b.interpolate(d)) for b in bases)
    nrm2 = sum(l2_norm.assemble(b) for b in bases)
    een2 = sum(energy_error.assemble(b, uh=b.interpolate(d)) for b in bases)
    enn2 = sum(energy_norm.assemble(b) for b in bases)
    # stress concentration at (0, a), from the basis that owns that corner
    node = int(np.argmin(np.hypot(mesh.p[0], mesh.p[1] - A)))
    x0 = mesh.p[:, [node]]
    owner = mf if (mf is not None and np.hypot(0.0, A) < mf_radius) else fe
    sxx = _stress_at(owner, d, x0)
    return {
        "u": d, "fe": fe, "mf": mf, "K": K,
        "l2_error": float(np.sqrt(err2 / nrm2)),
        "energy_error": float(np.sqrt(een2 / enn2)),
        "sxx_at_hole": float(sxx),
        "ndofs": int(K.shape[0]),
        "time_basis": t1 - t0, "time_assembly": t2 - t1, "time_solve": t3 - t2,
    }


def _stress_at(basis, d, x):
    """sigma_xx at one point, from the displacement gradient there."""
    if isinstance(basis, MeshfreeBasis):
        _, G = basis.evaluate(x)
        ux, uy = d[basis.nodal_dofs[0]], d[basis.nodal_dofs[1]]
        dux = [float((Gd @ ux)[0]) for Gd in G]
        duy = [float((Gd @ uy)[0]) for Gd in G]
    else:
        # FE: the gradient at the node, from the one element that holds it
        node = int(np.argmin(np.linalg.norm(basis.mesh.p - x, axis=0)))
        e = np.nonzero((basis.mesh.t == node).any(axis=0))[0][:1]
        loc = basis.mapping.invF(x[:, :, None], tind=e)
        dux, duy = [0.0, 0.0], [0.0, 0.0]
        sb = skfem.ElementQuad1()
        for k in range(4):
            g = sb.gbasis(basis.mapping, loc, k, tind=e)[0].grad[:, 0, 0]
            node = basis.mesh.t[k, e[0]]
            for i in range(2):
                dux[i] += g[i] * d[basis.nodal_dofs[0][node]]
                duy[i] += g[i] * d[basis.nodal_dofs[1][node]]
    exx, eyy = dux[0], duy[1]
    return 2 * MU * exx + LAM * (exx + eyy)


def nodal_displacement(res):
    """Nodal displacement values (eq. 13 in the meshfree zone)."""
    d = res["u"]
    u = res["mf"].nodal_values(d) if res["mf"] is not None else d
    nd = res["fe"].nodal_dofs
    return np.array([u[nd[0]], u[nd[1]]])


def write_outputs(mesh, res, out):
    """Write quickstart.vtu (meshio) and quickstart.png into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    u = nodal_displacement(res)
    uex = exact_displacement(mesh.p)
    zone = np.zeros(mesh.nelements)
    if res["mf"] is not None:
        zone[res["mf"].tind] = 1.0
    meshio.write(out / "quickstart.vtu", meshio.Mesh(
        np.vstack([mesh.p, np.zeros(mesh.nvertices)]).T, [("quad", mesh.t.T)],
        point_data={"displacement": np.vstack([u, np.zeros(mesh.nvertices)]).T,
                    "error": np.linalg.norm(u - uex, axis=0)},
        cell_data={"meshfree": [zone]}))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.5))
    err = np.linalg.norm(u - uex, axis=0) / np.abs(uex).max()
    for a_, title in zip(ax, ["zones (meshfree shaded)", "nodal displacement error / max|u|"]):
        a_.set_aspect("equal")
        a_.set_title(title)
    polys = mesh.p[:, mesh.t].transpose(2, 1, 0)
    ax[0].add_collection(PolyCollection(polys, facecolors=np.where(
        zone[:, None] > 0, [[0.55, 0.75, 1.0, 1.0]], [[1, 1, 1, 1.0]]),
        edgecolors="k", linewidths=0.3))
    ax[0].autoscale()
    tc = ax[1].tripcolor(*mesh.to_meshtri().p, mesh.to_meshtri().t.T, err,
                         shading="gouraud", cmap="viridis")
    fig.colorbar(tc, ax=ax[1])
    fig.suptitle(f"Plate with a hole: L2 error {res['l2_error']:.2e}, "
                 f"sxx(0,a) = {res['sxx_at_hole']:.3f} (exact 3)")
    fig.tight_layout()
    fig.savefig(out / "quickstart.png", dpi=110)
    plt.close(fig)


def warm_up(mesh):
    """Both solves on ``mesh``, untimed: numba compiles its kernels (or loads
    them from its cache) on their first call, for the array types and layouts
    this mesh gives, so that the times of the solves after this are theirs."""
    solve(mesh, mf_radius=2.0)
    solve(mesh, mf_radius=0.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=".", help="output folder (created if missing)")
    ap.add_argument("--nr", type=int, default=16)
    ap.add_argument("--nt", type=int, default=24)
    args = ap.parse_args(argv)
    mesh = plate_mesh(args.nr, args.nt)
    warm_up(mesh)
    coupled = solve(mesh, mf_radius=2.0)
    fem = solve(mesh, mf_radius=0.0)
    print(f"plate with a hole, {mesh.nelements} quads, {coupled['ndofs']} DOFs, "
          f"meshfree zone r < 2 ({len(coupled['mf'].tind)} cells, "
          f"{len(coupled['mf'].particles)} particles)")
    print(f"{'model':<22}{'L2 error':>10}{'energy err':>12}{'sxx(0,a)':>10}"
          f"{'basis s':>9}{'asm s':>8}{'solve s':>9}")
    for name, r in [("coupled FE/RKPM", coupled), ("FE Q1 (scikit-fem)", fem)]:
        print(f"{name:<22}{r['l2_error']:>10.2e}{r['energy_error']:>12.2e}"
              f"{r['sxx_at_hole']:>10.3f}{r['time_basis']:>9.3f}"
              f"{r['time_assembly']:>8.3f}{r['time_solve']:>9.3f}")
    print("(seconds of a second solve on this mesh: numba compiles its kernels, or loads "
          "them from its cache, in the first)")
    write_outputs(mesh, coupled, args.out)
    print(f"wrote {Path(args.out) / 'quickstart.vtu'} and quickstart.png")
    return coupled, fem


if __name__ == "__main__":
    main()
