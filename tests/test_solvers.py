"""skfem_meshfree.solver: direct or AMG-preconditioned CG, and its errors."""
import logging

import numpy as np
import pytest
import scipy.sparse as sp
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity
from skfem.models.poisson import laplace, unit_load

from skfem_meshfree import MeshfreeBasis, SolverError, solver, solvers


def poisson(n=33, frac=0.3):
    m = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, n)] * 2)
    e = skfem.ElementQuad1()
    zone = m.p[0, m.t].mean(axis=0) < frac
    bases = [skfem.Basis(m, e, elements=np.nonzero(~zone)[0]),
             MeshfreeBasis(m, e, elements=np.nonzero(zone)[0])]
    K, f = skfem.asm(laplace, bases), skfem.asm(unit_load, bases)
    return K, f, m.boundary_nodes()


def test_amg_matches_direct_on_a_coupled_poisson_system():
    K, f, D = poisson()
    ud = skfem.solve(*skfem.condense(K, f, D=D))
    s = solver("amg", tol=1e-11)
    ua = skfem.solve(*skfem.condense(K, f, D=D), solver=s)
    assert s.method == "amg" and 3 <= s.iterations <= 30
    assert s.residual <= 1e-10
    assert np.abs(ua - ud).max() <= 1e-9 * np.abs(ud).max()


def test_amg_on_meshfree_elasticity():
    m = skfem.MeshQuad.init_tensor(*[np.linspace(0, 1, 25)] * 2)
    e = skfem.ElementVector(skfem.ElementQuad1())
    b = MeshfreeBasis(m, e)
    K = skfem.asm(linear_elasticity(*lame_parameters(1.0, 0.3)), b)
    f = np.ones(K.shape[0])
    D = b.get_dofs(lambda x: x[0] < 1e-9).all()
    ud = skfem.solve(*skfem.condense(K, f, D=D))
    s = solver("amg", tol=1e-10, maxiter=400)
    ua = skfem.solve(*skfem.condense(K, f, D=D), solver=s)
    assert np.abs(ua - ud).max() <= 1e-7 * np.abs(ud).max()


def test_auto_picks_by_size_and_symmetry(caplog):
    K, f, D = poisson()
    A, b, x, I = skfem.condense(K, f, D=D)
    s = solver("auto", iterative_from=10 ** 9)
    skfem.solve(A, b, x, I, solver=s)
    assert s.method == "direct" and s.iterations is None
    s = solver("auto", iterative_from=10)
    with caplog.at_level(logging.INFO, logger="skfem_meshfree.solvers"):
        skfem.solve(A, b, x, I, solver=s)
    assert s.method == "amg" and "amg for" in caplog.text
    N = sp.random(A.shape[0], A.shape[0], density=1e-3, random_state=0)
    s = solver("auto", iterative_from=10)
    s(A + 1e-3 * N, b)
    assert s.method == "direct"  # not symmetric


def test_no_convergence_raises_instead_of_returning():
    K, f, D = poisson()
    A, b, x, I = skfem.condense(K, f, D=D)
    with pytest.raises(SolverError, match=r"did not converge: relative residual .* after 2 "
                                          r"iterations") as err:
        skfem.solve(A, b, x, I, solver=solver("amg", tol=1e-14, maxiter=2))
    assert err.value.iterations == 2 and err.value.residual > 1e-14


def test_singular_system_is_not_solved_quietly():
    """Pure Neumann Poisson with a load of nonzero mean: no solution."""
    K, f, _ = poisson(n=17)
    with pytest.raises(SolverError, match="not be symmetric positive definite"):
        solver("amg", maxiter=200)(K, f)


def test_bad_arguments():
    with pytest.raises(ValueError, match=r"kind='cg'.*\('auto', 'direct', 'amg'\)"):
        solver("cg")
    with pytest.raises(ValueError, match="tol=0"):
        solver(tol=0)
    with pytest.raises(ValueError, match="maxiter=0"):
        solver(maxiter=0)


def test_missing_pyamg_is_named(monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "pyamg", None)
    with pytest.raises(ImportError, match=r"pip install pyamg"):
        solver("amg")
    K, f, D = poisson(n=9)
    A, b, x, I = skfem.condense(K, f, D=D)
    s = solver("auto", iterative_from=1)
    skfem.solve(A, b, x, I, solver=s)
    assert s.method == "direct"  # falls back, says so in the log


def test_is_symmetric():
    A = sp.random(30, 30, density=0.2, random_state=1)
    assert solvers.is_symmetric(A + A.T)
    assert not solvers.is_symmetric(A + 2 * A.T)
    assert not solvers.is_symmetric(sp.random(3, 4, density=0.5))


def test_amg_strength_default_and_override(monkeypatch):
    """solver('amg') builds its hierarchy with AMG_STRENGTH (classical, 0.1),
    fewer iterations than pyamg's default on a coupled system; strength= is
    passed on to pyamg."""
    import pyamg
    seen = []
    real = pyamg.smoothed_aggregation_solver

    def spy(A, **kw):
        seen.append(kw.get("strength"))
        return real(A, **kw)

    monkeypatch.setattr(pyamg, "smoothed_aggregation_solver", spy)
    K, f, D = poisson(n=65)
    its = {}
    for strength in (None, "symmetric"):
        s = solver("amg", tol=1e-10, strength=strength)
        skfem.solve(*skfem.condense(K, f, D=D), solver=s)
        its[strength] = s.iterations
    assert seen == [solvers.AMG_STRENGTH, "symmetric"]
    assert solvers.AMG_STRENGTH == ("classical", {"theta": 0.1})
    assert its[None] <= its["symmetric"]


def _stretched(A, n=51):
    """Condensed Poisson system on n x n nodes with x-spacing A times the
    y-spacing, directional supports (n = 1, c = 2, LBI)."""
    from skfem.models.poisson import laplace, unit_load
    m = skfem.MeshQuad1.init_tensor(np.linspace(0.0, A, n), np.linspace(0.0, 1.0, n))
    b = MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=2.0,
                      support_shape="directional")
    K, f = skfem.asm(laplace, b), skfem.asm(unit_load, b)
    return skfem.condense(K, f, D=m.boundary_nodes())


def test_amg_anisotropic_preset_on_stretched_cells():
    """strength="anisotropic" (evolution, k = 2, epsilon = 3) keeps the AMG-CG
    iterations at aspect 10 within 2x of aspect 1 for directional supports
    (51 x 51 nodes: 12 -> 16); the default classical strength does not (10 ->
    25), which is why the preset exists."""
    its = {}
    for A in (1, 10):
        sys_ = _stretched(A)
        for strength in (None, "anisotropic"):
            s = solver("amg", tol=1e-8, strength=strength)
            skfem.solve(*sys_, solver=s)
            its[A, strength] = s.iterations
    assert its[10, "anisotropic"] <= 2 * its[1, "anisotropic"]
    assert its[10, None] > 2 * its[1, None]
    assert solvers.AMG_PRESETS["anisotropic"] == solvers.AMG_STRENGTH_ANISOTROPIC
