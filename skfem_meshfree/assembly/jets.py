r"""Unit jets, the forms' values on them, and the one linearity check.

A bilinear form is, at every integration point, a bilinear function of the
*jets* of ``u`` and ``v`` (value and gradient components), a linear form a
linear function of the jet of ``v``:

.. math::

    a(u, v)(\mathbf{x}_g) = \sum_{\alpha\beta} u_\alpha D_{\alpha\beta}(\mathbf{x}_g) v_\beta,
    \quad D_{\alpha\beta} = a(e_\alpha, e_\beta); \qquad
    l(v)(\mathbf{x}_g) = \sum_\beta c_\beta(\mathbf{x}_g) v_\beta, \quad c_\beta = l(e_\beta),

so the form is called on the unit jets :math:`e_\alpha` only (``ncomp (1 +
dim)`` of them) and :func:`check_linearity` verifies the premise once, on a
random combination of unit jets.
"""
import numpy as np
from skfem.assembly.form.form import FormExtraParams
from skfem.element import DiscreteField

__all__ = ["BILINEAR_RTOL", "unit_jets", "jet_combination", "jet_matrix", "jet_vector",
           "form_parameters", "check_linearity", "check_bilinear", "check_linear"]

#: relative tolerance of the linearity check
BILINEAR_RTOL = 1e-10

#: the contraction of a form's jet table with random coefficients, by arity
_CONTRACTION = {1: "a...,a...->...", 2: "ab...,a...,b...->..."}


def form_parameters(form, basis, kwargs):
    """The forms' ``w`` on ``basis``, as scikit-fem's ``_assemble`` builds it."""
    return FormExtraParams({
        **basis.default_parameters(),
        **form._normalize_asm_kwargs(kwargs, basis),
    })


def unit_jets(basis):
    r"""The unit jets :math:`e_\alpha` as argument tuples for a form.

    Jet ``alpha = c * (1 + dim) + t``: component ``c``; ``t = 0`` the value,
    ``t = 1 + d`` the derivative along ``d``.
    """
    nc, dim = basis.ncomp, basis.mesh.dim()
    sh = basis.dx.shape
    jets = []
    for c in range(nc):
        for t in range(1 + dim):
            if nc == 1:
                val, grad = np.zeros(sh), np.zeros((dim,) + sh)
                if t == 0:
                    val[...] = 1.0
                else:
                    grad[t - 1] = 1.0
            else:
                val, grad = np.zeros((nc,) + sh), np.zeros((nc, dim) + sh)
                if t == 0:
                    val[c] = 1.0
                else:
                    grad[c, t - 1] = 1.0
            jets.append((DiscreteField(val, grad),))
    return jets


def jet_combination(coef, basis):
    r"""The field :math:`\sum_\alpha c_\alpha e_\alpha`, ``coef`` (nj, ncells, nq)
    in the order of :func:`unit_jets`."""
    nc, dim = basis.ncomp, basis.mesh.dim()
    c = coef.reshape((nc, 1 + dim) + coef.shape[1:])
    if nc == 1:
        return DiscreteField(c[0, 0], c[0, 1:])
    return DiscreteField(c[:, 0], c[:, 1:])


def jet_matrix(form, basis, wdict):
    r""":math:`D_{\alpha\beta}` times the point measure, (nj, nj, ncells, nq)."""
    jets = unit_jets(basis)
    nj = len(jets)
    D = np.empty((nj, nj) + basis.dx.shape)
    for a in range(nj):
        for b in range(nj):
            D[a, b] = form.form(*jets[a], *jets[b], wdict)
    D *= basis.dx
    return D


def jet_vector(form, basis, wdict):
    r""":math:`c_\beta = l(e_\beta)` times the point measure, (nj, ncells, nq)."""
    jets = unit_jets(basis)
    dx = basis.dx
    C = np.empty((len(jets),) + dx.shape)
    for b, jet in enumerate(jets):
        C[b] = np.broadcast_to(np.asarray(form.form(*jet, wdict), dtype=np.float64), dx.shape)
    C *= dx
    return C


def check_linearity(form, basis, T, wdict, seed=0):
    r"""Whether ``form`` is linear in each argument on ``basis``: ``(ok, detail)``.

    ``T`` is the form's jet table with the point measure, from
    :func:`jet_matrix` (bilinear, ``(nj, nj, ncells, nq)``) or :func:`jet_vector`
    (linear, ``(nj, ncells, nq)``).  The form is evaluated once on random
    combinations of unit jets (independent coefficients per argument, uniform
    in [-1, 1] at every point, drawn in argument order) and compared pointwise
    with the contraction of ``T``, to ``BILINEAR_RTOL`` of
    :math:`\max|T| \prod_i \sum|c_i|`; a form that raises or gives NaN fails.
    """
    rng = np.random.default_rng(seed)
    nj = T.shape[0]
    dx = basis.dx
    arity = T.ndim - dx.ndim
    coefs = [rng.uniform(-1.0, 1.0, (nj,) + dx.shape) for _ in range(arity)]
    jet_axes = tuple(range(arity))
    with np.errstate(all="ignore"):
        try:
            lhs = form.form(*[jet_combination(c, basis) for c in coefs], wdict)
            lhs = np.broadcast_to(np.asarray(lhs, dtype=np.float64) * dx, dx.shape)
        except Exception as exc:  # noqa: BLE001 - any failure means: not verified
            return False, (f"it raised {type(exc).__name__} ({exc}) on a random "
                           "combination of unit jets")
        rhs = np.einsum(_CONTRACTION[arity], T, *coefs)
        # a bound of sum |a_i D_ij b_j| that needs no copy of T
        scale = np.maximum(T.max(axis=jet_axes), -T.min(axis=jet_axes))
        for c in coefs:
            scale = scale * np.abs(c).sum(axis=0)
        err = np.abs(lhs - rhs)
        tol = BILINEAR_RTOL * (scale + np.abs(lhs)) + 1e-14 * scale.max(initial=0.0)
        bad = ~(err <= tol)  # NaN counts as a mismatch
    if bad.any():
        ratio = err / np.maximum(scale, np.finfo(float).tiny)
        rel = float("nan") if np.isnan(ratio).all() else float(np.nanmax(ratio))
        return False, (f"at {int(bad.sum())} of {bad.size} integration points its value "
                       f"differs from the jet contraction (largest relative "
                       f"difference {rel:.2g})")
    return True, ""


def check_bilinear(form, basis, D, wdict, seed=0):
    """Whether ``form`` is bilinear in ``(u, v)`` on ``basis``: :func:`check_linearity`
    with ``D`` from :func:`jet_matrix`."""
    return check_linearity(form, basis, D, wdict, seed)


def check_linear(form, basis, C, wdict, seed=0):
    """Whether ``form`` is linear in ``v`` on ``basis``: :func:`check_linearity`
    with ``C`` from :func:`jet_vector`."""
    return check_linearity(form, basis, C, wdict, seed)
