"""The coupled FE / RK shape functions of a zone (:mod:`skfem_meshfree.shape.coupled`)."""
import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.shape.coupled import CoupledShapeFunctions, CoupledTerms, Eq3Terms


def test_both_sums_of_eq3_reproduce_linear_fields():
    """``solve`` gives :class:`CoupledTerms` (``Eq3Terms`` is its former name);
    particles and FE nodes together reproduce a linear field."""
    assert Eq3Terms is CoupledTerms
    g = np.linspace(0.0, 1.0, 7)
    m = skfem.MeshQuad1.init_tensor(g, g)
    mf = MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=2.0)
    assert isinstance(mf.shape, CoupledShapeFunctions)
    x = np.random.default_rng(0).uniform(0, 1, (2, 40))
    cells, local = mf.locate(x)
    t = mf.shape.solve(x.T, cells, local.T)
    assert isinstance(t, CoupledTerms) and t.resid.max() < 1e-12
    ptr, nodes, val, grad = mf.shape.evaluate(x.T, cells, local.T)
    u = 1.0 + 2.0 * m.p[0] - 3.0 * m.p[1]
    uh = np.add.reduceat(val * u[nodes], ptr[:-1])
    assert np.abs(uh - (1.0 + 2.0 * x[0] - 3.0 * x[1])).max() < 1e-12
    du = np.add.reduceat(grad * u[nodes][:, None], ptr[:-1], axis=0)
    assert np.abs(du - [2.0, -3.0]).max() < 1e-10
