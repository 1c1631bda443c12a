r"""Mass matrices of any basis of the package (FE, meshfree or a list of both).

- Consistent mass (eq. 12): :math:`M_{IJ} = \int_\Omega \rho\, \Psi_I \cdot \Psi_J \,d\Omega`.
- Row-sum lumped mass (eq. 19): :math:`M_I = \sum_J M_{IJ} = \int_\Omega \rho\, \Psi_I \,d\Omega`
  (per component for vector fields), since the shape functions sum to one.

Both go through scikit-fem's ``asm`` (so a list ``[fe, mf]`` gives the global
matrix), with the basis' own quadrature; the lumped vector is assembled as the
linear form :math:`\int \rho\, v`, which equals the row sums of the consistent
matrix to round-off.

Examples
--------
>>> import numpy as np, skfem
>>> from skfem_meshfree import MeshfreeBasis
>>> from skfem_meshfree.mass import consistent_mass, lumped_mass
>>> m = skfem.MeshLine1.init_tensor(np.linspace(0.0, 2.0, 9))
>>> mf = MeshfreeBasis(m, skfem.ElementLineP1())
>>> bool(np.isclose(lumped_mass(mf, rho=3.0).sum(), 6.0))
True
>>> bool(np.allclose(consistent_mass(mf) @ np.ones(mf.N), lumped_mass(mf)))
True
"""
import numpy as np
import skfem
from skfem.helpers import dot


def _check_rho(r, where):
    try:
        r = np.asarray(r, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"rho must be a positive number or a callable of x, got "
                         f"{r!r}.") from None
    ok = np.isfinite(r) & (r > 0)
    if not np.all(ok):
        raise ValueError(f"rho must be a positive, finite density{where}; got "
                         f"{r[~ok].ravel()[0]:g}: a zero or negative density gives zero "
                         "or negative masses.")
    return r


def _checked_rho(rho):
    """``rho`` (a number or a callable), checked now if it is a number."""
    if not callable(rho):
        _check_rho(rho, "")
    return rho


def _rho_at(rho, w):
    if callable(rho):
        return _check_rho(rho(w.x), " at every integration point")
    return rho


def _bases(basis):
    return basis if isinstance(basis, (list, tuple)) else [basis]


def _is_vector(basis):
    return isinstance(_bases(basis)[0].elem, skfem.ElementVector)


def consistent_mass(basis, rho=1.0):
    """Consistent mass matrix, eq. (12).

    Parameters
    ----------
    basis : basis or list of bases
        Any scikit-fem basis, a :class:`~skfem_meshfree.MeshfreeBasis`, or a
        list of them on one mesh (the sum is returned).
    rho : float or callable
        Density, a number or a function of the coordinates ``x`` (dim, ...);
        it must be positive (a ValueError says so otherwise).

    Returns
    -------
    scipy.sparse.csr_matrix
    """
    rho = _checked_rho(rho)
    if _is_vector(basis):
        form = skfem.BilinearForm(lambda u, v, w: _rho_at(rho, w) * dot(u, v))
    else:
        form = skfem.BilinearForm(lambda u, v, w: _rho_at(rho, w) * u * v)
    return skfem.asm(form, list(_bases(basis)))


def lumped_mass(basis, rho=1.0):
    r"""Row-sum lumped mass, eq. (19): :math:`M_I = \int \rho \Psi_I`.

    Returns the diagonal as a vector of length N (for vector fields, each
    component's DOFs get the integral of their scalar function).  ``rho``
    (number or callable of ``x``) must be positive: a ValueError says so.
    """
    rho = _checked_rho(rho)
    if _is_vector(basis):
        nc = _bases(basis)[0].elem.dim
        form = skfem.LinearForm(
            lambda v, w: _rho_at(rho, w) * sum(v[c] for c in range(nc)))
    else:
        form = skfem.LinearForm(lambda v, w: _rho_at(rho, w) * v)
    return skfem.asm(form, list(_bases(basis)))
