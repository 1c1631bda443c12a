"""MeshfreeBasis as a scikit-fem basis: DOFs, asm, condense, solve, probes."""
import numpy as np
import pytest
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace, mass, unit_load

from skfem_meshfree import MeshfreeBasis

from .helpers import element_for, make_mesh, with_zones


@pytest.fixture(scope="module")
def coupled():
    m = with_zones(make_mesh("quad", 10, 0.2, 5))
    e = skfem.ElementQuad1()
    return m, e, skfem.Basis(m, e, elements="fe"), MeshfreeBasis(m, e, elements="mf")


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
@pytest.mark.parametrize("vector", [False, True])
def test_dofs_match_scikit_fem(kind, vector):
    m = make_mesh(kind, 4)
    e = element_for(kind)
    if vector:
        e = skfem.ElementVector(e)
    mf = MeshfreeBasis(m, e, order=1)
    ref = skfem.Basis(m, e)
    assert mf.N == ref.N
    assert np.array_equal(mf.nodal_dofs, ref.nodal_dofs)
    b = ref.get_dofs().flatten()
    assert np.array_equal(mf.get_dofs().flatten(), b)
    # a particle's DOFs are its node's DOFs
    for k in range(mf.Nbfun):
        node = mf.layout.loc_nodes[k // mf.ncomp]
        assert np.array_equal(mf.element_dofs[k], ref.nodal_dofs[k % mf.ncomp][node])


def test_zone_measure_and_partition_of_unity(coupled):
    m, e, fe, mf = coupled
    area = skfem.Functional(lambda w: 1.0 + 0 * w.x[0]).assemble(mf)
    assert np.isclose(area, mf.dx.sum())
    ref = skfem.Functional(lambda w: 1.0 + 0 * w.x[0]).assemble(
        skfem.Basis(m, e, elements="mf"))
    assert np.isclose(area, ref, rtol=1e-12)
    assert np.isclose(skfem.asm(unit_load, mf).sum(), area, rtol=1e-12)
    assert np.isclose(skfem.asm(mass, mf).sum(), area, rtol=1e-12)


def test_list_assembly_is_the_sum(coupled):
    m, e, fe, mf = coupled
    K = skfem.asm(laplace, [fe, mf])
    assert abs(K - (skfem.asm(laplace, fe) + skfem.asm(laplace, mf))).max() < 1e-14


def test_complementary_zones_symmetric_and_annihilate_constants(coupled):
    m, e, fe, mf = coupled
    K = skfem.asm(laplace, [fe, mf])
    assert abs(K - K.T).max() < 1e-13 * abs(K).max()
    assert np.abs(K @ np.ones(K.shape[0])).max() < 1e-12 * abs(K).max()
    Kv = skfem.asm(linear_elasticity(*lame_parameters(1.0, 0.3)),
                   [skfem.Basis(m, skfem.ElementVector(e), elements="fe"),
                    MeshfreeBasis(m, skfem.ElementVector(e), elements="mf")])
    rigid = [np.tile([1.0, 0.0], m.nvertices), np.tile([0.0, 1.0], m.nvertices),
             np.column_stack([-m.p[1], m.p[0]]).ravel()]
    for r in rigid:
        assert np.abs(Kv @ r).max() < 1e-12 * abs(Kv).max()


def test_empty_zone_gives_the_fe_matrix_exactly():
    m = make_mesh("quad", 6)
    e = skfem.ElementQuad1()
    fe = skfem.Basis(m, e)
    mf = MeshfreeBasis(m, e, elements=np.array([], dtype=np.int64))
    assert mf.nelems == 0
    K = skfem.asm(laplace, [fe, mf])
    assert (K != skfem.asm(laplace, fe)).nnz == 0
    assert skfem.asm(unit_load, mf).sum() == 0.0


def test_interpolate_reproduces_linear_fields(coupled):
    m, e, fe, mf = coupled
    d = 1.0 + 2.0 * m.p[0] - 3.0 * m.p[1]
    uh = mf.interpolate(d)
    x = mf.global_coordinates()
    assert np.abs(uh - (1 + 2 * x[0] - 3 * x[1])).max() < 1e-12
    assert np.abs(uh.grad[0] - 2.0).max() < 1e-11
    assert np.abs(uh.grad[1] + 3.0).max() < 1e-11


def test_project_is_exact_for_fields_in_the_space(coupled):
    m, e, fe, mf = coupled
    d = mf.project(lambda x: 0.5 + x[0] + 2 * x[1])
    x = mf.global_coordinates()
    assert np.abs(mf.interpolate(d) - (0.5 + x[0] + 2 * x[1])).max() < 1e-9


def test_probes_and_point_source(coupled):
    m, e, fe, mf = coupled
    rng = np.random.default_rng(0)
    x = np.vstack([rng.uniform(0.45, 1, 40), rng.uniform(0, 1, 40)])
    P = mf.probes(x)
    assert P.shape == (40, mf.N)
    assert np.abs(P @ (m.p[0] * m.p[1] * 0 + 3 * m.p[1]) - 3 * x[1]).max() < 1e-12
    assert np.allclose(mf.point_source(x[:, 0]), P.toarray()[0])
    assert np.allclose(mf.interpolator(m.p[0])(x), x[0])


def test_vector_probes_rows_by_component():
    m = with_zones(make_mesh("quad", 6, 0.2, 2))
    e = skfem.ElementVector(skfem.ElementQuad1())
    mf = MeshfreeBasis(m, e, elements="mf")
    d = np.zeros(mf.N)
    d[mf.nodal_dofs[0]] = m.p[0]
    d[mf.nodal_dofs[1]] = 2 * m.p[1]
    x = np.array([[0.6, 0.8], [0.3, 0.9]])
    u = mf.probes(x) @ d
    assert np.allclose(u, [0.6, 0.8, 0.6, 1.8], atol=1e-12)
    assert np.allclose(mf.interpolator(d)(x), [[0.6, 0.8], [0.6, 1.8]], atol=1e-12)


def test_nodal_values_and_coefficients_are_inverse(coupled):
    m, e, fe, mf = coupled
    rng = np.random.default_rng(1)
    d = rng.normal(size=mf.N)
    u = mf.nodal_values(d)
    assert np.allclose(mf.coefficients(u), d, rtol=1e-9, atol=1e-10)
    # FE-node and out-of-zone DOFs pass through
    keep = np.setdiff1d(np.arange(mf.N), mf.particles)
    assert np.array_equal(u[keep], d[keep])
    # particles: u = A d, here A reproduces linear fields
    lin = 1 + m.p[0] - m.p[1]
    assert np.allclose(mf.nodal_values(lin), lin, atol=1e-12)


def test_split_gives_scalar_bases():
    m = make_mesh("quad", 4)
    mf = MeshfreeBasis(m, skfem.ElementVector(skfem.ElementQuad1()))
    d = np.arange(mf.N, dtype=float)
    parts = mf.split(d)
    assert len(parts) == 2 and parts[0][1].ncomp == 1
    assert np.array_equal(parts[1][0], d[1::2])


def test_condense_and_solve_poisson_through_skfem(coupled):
    """-Laplace u = 1 with u = 0 on the boundary: coupled vs fine FE."""
    m, e, fe, mf = coupled
    K = skfem.asm(laplace, [fe, mf])
    f = skfem.asm(unit_load, [fe, mf])
    d = skfem.solve(*skfem.condense(K, f, D=fe.get_dofs()))
    ref_m = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, 81)] * 2)
    ref = skfem.Basis(ref_m, e)
    uref = skfem.solve(*skfem.condense(skfem.asm(laplace, ref), skfem.asm(unit_load, ref),
                                       D=ref.get_dofs()))
    x = np.array([[0.5, 0.7], [0.5, 0.4]])
    val = mf.probes(x) @ d
    assert np.allclose(val, ref.probes(x) @ uref, rtol=2e-2)


def test_repr_mentions_elements(coupled):
    assert "MeshfreeBasis" in repr(coupled[3])


@pytest.mark.parametrize("kind, vector", [(k, False) for k in ("line", "tri", "quad", "tet",
                                                                "hex")]
                         + [(k, True) for k in ("tri", "quad", "tet", "hex")])
def test_dof_locations_are_scikit_fems(kind, vector):
    """The DOF locations are written from the nodes (not mapped over every
    cell of the mesh): scikit-fem's own, to the last bit (vector fields in
    2D and 3D)."""
    from .helpers import MESHES
    m = make_mesh(kind, n=6 if kind in ("line", "tri", "quad") else 3, jitter=0.3)
    e = MESHES[kind][1]()
    if vector:
        e = skfem.ElementVector(e)
    ref = skfem.Basis(m, e).doflocs
    got = MeshfreeBasis(m, e, elements=np.arange(m.nelements // 2)).doflocs
    assert got.shape == ref.shape and np.array_equal(got, ref)
