"""Shared mesh builders, point samplers and the example loader for the tests."""
import sys
from pathlib import Path

import numpy as np
import skfem

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

MESHES = {
    "line": (skfem.MeshLine1, skfem.ElementLineP1),
    "tri": (skfem.MeshTri1, skfem.ElementTriP1),
    "quad": (skfem.MeshQuad1, skfem.ElementQuad1),
    "tet": (skfem.MeshTet1, skfem.ElementTetP1),
    "hex": (skfem.MeshHex1, skfem.ElementHex1),
}


def make_mesh(kind, n=8, jitter=0.0, seed=0):
    """Unit interval/square/cube mesh with n (1D, 2D) or n/2 (3D) cells per
    side; interior nodes moved by up to ``jitter`` times the grid step."""
    mtype, _ = MESHES[kind]
    if kind == "line":
        m = skfem.MeshLine1.init_tensor(np.linspace(0.0, 1.0, n + 1))
        k = n
    elif kind in ("tri", "quad"):
        g = np.linspace(0.0, 1.0, n + 1)
        m = mtype.init_tensor(g, g)
        k = n
    else:
        k = n
        g = np.linspace(0.0, 1.0, k + 1)
        m = mtype.init_tensor(g, g, g)
    if jitter:
        rng = np.random.default_rng(seed)
        p = m.p.copy()
        interior = np.setdiff1d(np.arange(m.nvertices), m.boundary_nodes())
        p[:, interior] += jitter / k * rng.uniform(-1, 1, (m.dim(), len(interior)))
        m = mtype(p, m.t)
    return m


def element_for(kind):
    return MESHES[kind][1]()


def with_zones(m, fe_zone=True, cut=0.4):
    """Subdomains 'fe' (centroid x < cut) and 'mf' (the rest)."""
    if not fe_zone:
        return m.with_subdomains({"mf": lambda x: x[0] > -np.inf})
    return m.with_subdomains({"fe": lambda x: x[0] < cut, "mf": lambda x: x[0] >= cut})


def random_points(basis, n, seed=0):
    """Random points inside random cells of a basis' zone: (dim, n), cells."""
    rng = np.random.default_rng(seed)
    m = basis.mesh
    cells = rng.choice(basis.tind, n)
    dim = m.dim()
    if m.refdom.nnodes == dim + 1 and dim > 1:  # simplex
        lam = rng.dirichlet(np.ones(dim + 1), n).T
        X = lam[1:]
    else:
        X = rng.uniform(0.0, 1.0, (dim, n))
    x = basis.mapping.F(X[:, :, None], tind=cells)[:, :, 0]
    return x, cells




def load_example(name):
    """``examples/<name>.py`` as a fresh module, by ``examples/problems.py``'s
    ``load_example`` (the one loader of the example scripts)."""
    sys.path.insert(0, str(EXAMPLES))  # the examples are scripts, not a package
    try:
        from problems import load_example as load
    finally:
        sys.path.remove(str(EXAMPLES))
    return load(name)
