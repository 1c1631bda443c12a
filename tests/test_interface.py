"""The interface constraint, eq. (5), and the boundary extension, eq. (17)."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.layout import expand_components
from skfem_meshfree.zones import interface_nodes

from .helpers import element_for, make_mesh, with_zones


def facet_points(m, tind, which, npf=4, seed=0):
    """Random points on facets of the zone ``tind``: ``which`` is
    'interface' (shared with other elements) or 'boundary' (domain)."""
    rng = np.random.default_rng(seed)
    inside = np.zeros(m.nelements, dtype=bool)
    inside[tind] = True
    f2t = m.f2t
    zone_side = inside[f2t[0]] | ((f2t[1] >= 0) & inside[np.maximum(f2t[1], 0)])
    other = np.where(inside[f2t[0]], f2t[1], f2t[0])
    if which == "interface":
        sel = zone_side & (other >= 0) & ~inside[np.maximum(other, 0)]
    else:
        sel = zone_side & (f2t[1] < 0)
    facets = np.nonzero(sel)[0]
    cell = np.where(inside[f2t[0, facets]], f2t[0, facets], f2t[1, facets])
    fn = m.facets[:, facets]
    pts, cells = [], []
    for _ in range(npf):
        lam = rng.dirichlet(np.ones(fn.shape[0]), len(facets)).T
        if m.facets.shape[0] == 4:  # quadrilateral face of a hexahedron: bilinear
            s, t = rng.uniform(size=(2, len(facets)))
            lam = np.array([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t])
        pts.append(np.einsum("kf,dkf->df", lam, m.p[:, fn]))
        cells.append(cell)
    return np.hstack(pts), np.concatenate(cells)


KINDS = ["line", "tri", "quad", "tet", "hex"]


def particle_columns(mf, V):
    return np.abs(V[:, mf.particles].toarray()).max()


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("boundary", ["fe", "interface"])
def test_particles_vanish_on_the_interface(kind, boundary):
    m = with_zones(make_mesh(kind, 8, 0.0 if kind == "line" else 0.2, 4))
    mf = MeshfreeBasis(m, element_for(kind), elements="mf", order=1, support=2.0,
                       boundary=boundary)
    x, cells = facet_points(m, mf.tind, "interface")
    V, _ = mf.evaluate(x, cells=cells)
    assert particle_columns(mf, V) < 1e-12


@pytest.mark.parametrize("kind", KINDS)
def test_boundary_extension_vanishes_on_the_zone_boundary(kind):
    m = with_zones(make_mesh(kind, 8, 0.0 if kind == "line" else 0.2, 4))
    e = element_for(kind)
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0, boundary="fe")
    x, cells = facet_points(m, mf.tind, "boundary")
    V, _ = mf.evaluate(x, cells=cells)
    assert particle_columns(mf, V) < 1e-12
    # without the extension, particle functions reach the domain boundary
    mi = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0, boundary="interface")
    Vi, _ = mi.evaluate(x, cells=cells)
    assert particle_columns(mi, Vi) > 1e-2


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("vector", [False, True])
def test_fe_and_meshfree_sides_agree_along_the_interface(kind, vector):
    m = with_zones(make_mesh(kind, 8, 0.0 if kind == "line" else 0.2, 9))
    e = element_for(kind)
    if vector:
        e = skfem.ElementVector(e)
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)
    full = skfem.Basis(m, e)
    d = np.random.default_rng(0).normal(size=mf.N)
    x, cells = facet_points(m, mf.tind, "interface", npf=2)
    V, _ = mf.evaluate(x, cells=cells)
    # FE side: the trace of the P1/Q1 field on a facet depends on its nodes only
    fe_side = full.probes(x) @ d
    mf_side = expand_components(V, mf.nodal_dofs, mf.N) @ d
    assert np.abs(fe_side - mf_side).max() < 1e-11 * np.abs(d).max()


@pytest.mark.parametrize("kind", KINDS)
def test_kronecker_delta_at_fe_nodes(kind):
    m = with_zones(make_mesh(kind, 8, 0.0 if kind == "line" else 0.2, 2))
    mf = MeshfreeBasis(m, element_for(kind), elements="mf", order=1, support=2.0)
    nodes = mf.fe_nodes
    cells, local = mf.zone.node_cells(nodes)
    V, _ = mf.evaluate(m.p[:, nodes], cells=cells)
    V = V.toarray()
    assert np.abs(V[np.arange(len(nodes)), nodes] - 1).max() < 1e-12
    V[np.arange(len(nodes)), nodes] = 0.0
    assert np.abs(V).max() < 1e-12


def test_interface_nodes_are_fe_nodes_in_both_modes():
    m = with_zones(make_mesh("quad", 8))
    for bd in ("fe", "interface"):
        mf = MeshfreeBasis(m, element_for("quad"), elements="mf", boundary=bd)
        assert set(interface_nodes(m, mf.tind)) <= set(mf.fe_nodes)
        assert not set(mf.particles) & set(mf.fe_nodes)


def test_higher_order_than_fe_warns_about_discontinuity():
    m = with_zones(make_mesh("quad", 8))
    with pytest.warns(UserWarning, match="discontinuous"):
        MeshfreeBasis(m, element_for("quad"), elements="mf", order=2, support=3.5)
