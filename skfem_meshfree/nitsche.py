r"""Nitsche's method: essential boundary conditions imposed weakly.

Where particle functions do not vanish on the essential boundary (n = 2, or
``boundary="interface"``), imposing values on the FE nodes alone is not
consistent: the weak form keeps :math:`-\int_\Gamma \partial_n u\, v`.  The
symmetric Nitsche terms, assembled on a
:class:`~skfem_meshfree.MeshfreeFacetBasis` (and on a plain
:class:`skfem.FacetBasis` for FE facets), restore consistency and symmetry:

.. math::

    a_\Gamma(u, v) = -\int_\Gamma (\partial_n u\, v + u\, \partial_n v)\, d\Gamma
                     + \int_\Gamma \frac{\beta}{h} u v \, d\Gamma ,
    \qquad
    \ell_\Gamma(v) = -\int_\Gamma g\, \partial_n v \, d\Gamma
                     + \int_\Gamma \frac{\beta}{h} g v \, d\Gamma ,

with :math:`\partial_n u = \nabla u \cdot n` (Poisson) or the traction
:math:`\sigma(u) n` (elasticity, the penalty scaled by :math:`\lambda + 2\mu`).
``beta`` must exceed the basis' inverse-inequality constant; 100 is the
default (the errors depend little on it: docs/performance.md).

Examples
--------
>>> import numpy as np, skfem
>>> from skfem.models.poisson import laplace
>>> from skfem_meshfree import MeshfreeBasis, MeshfreeFacetBasis
>>> from skfem_meshfree.nitsche import nitsche_laplace, nitsche_laplace_load
>>> m = skfem.MeshQuad1.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
>>> mf = MeshfreeBasis(m, skfem.ElementQuad1(), order=2, support=3.2)
>>> fb = MeshfreeFacetBasis(mf)
>>> g = lambda x: 1.0 + x[0] - 2.0 * x[1]
>>> K = skfem.asm(laplace, mf) + skfem.asm(nitsche_laplace(), fb)
>>> f = skfem.asm(nitsche_laplace_load(g), fb)
>>> u = skfem.solve(K, f)
>>> bool(np.abs(mf.nodal_values(u) - g(m.p)).max() < 1e-10)
True
"""
import numpy as np
from skfem import BilinearForm, LinearForm
from skfem.helpers import dot, eye, grad, mul, sym_grad, trace

BETA = 100.0


def _beta(beta):
    """``beta`` as a float, refusing values that make the Nitsche terms indefinite."""
    try:
        b = float(beta)
    except (TypeError, ValueError):
        b = float("nan")
    if not np.isfinite(b) or b <= 0:
        raise ValueError(f"beta={beta!r}: the Nitsche penalty must be a positive number "
                         f"above the basis' inverse-inequality constant (default {BETA:g}; "
                         "10-1000 work, docs/static.md); beta <= 0 makes the system indefinite.")
    return b


def nitsche_laplace(beta=BETA):
    """Bilinear Nitsche terms for the Laplacian (assemble on facet bases)."""
    beta = _beta(beta)

    @BilinearForm
    def nitsche_laplace(u, v, w):
        return (-dot(grad(u), w.n) * v - u * dot(grad(v), w.n)
                + beta / w.h * u * v)

    return nitsche_laplace


def nitsche_laplace_load(g, beta=BETA):
    """Load of :func:`nitsche_laplace` for the boundary values ``g(x)``."""
    beta = _beta(beta)

    @LinearForm
    def nitsche_laplace_load(v, w):
        gx = g(w.x)
        return -gx * dot(grad(v), w.n) + beta / w.h * gx * v

    return nitsche_laplace_load


def _stress(u, lam, mu):
    e = sym_grad(u)
    return 2.0 * mu * e + lam * eye(trace(e), e.shape[0])


def nitsche_elasticity(lam, mu, beta=BETA):
    """Bilinear Nitsche terms for linear elasticity (Lamé parameters)."""
    beta = _beta(beta)
    k = lam + 2.0 * mu

    @BilinearForm
    def nitsche_elasticity(u, v, w):
        return (-dot(mul(_stress(u, lam, mu), w.n), v)
                - dot(u, mul(_stress(v, lam, mu), w.n))
                + beta * k / w.h * dot(u, v))

    return nitsche_elasticity


def nitsche_elasticity_load(g, lam, mu, beta=BETA):
    """Load of :func:`nitsche_elasticity` for boundary displacements ``g(x)``
    (returns an array ``(dim, ...)``)."""
    beta = _beta(beta)
    k = lam + 2.0 * mu

    @LinearForm
    def nitsche_elasticity_load(v, w):
        gx = g(w.x)
        return (-dot(gx, mul(_stress(v, lam, mu), w.n))
                + beta * k / w.h * dot(gx, v))

    return nitsche_elasticity_load
