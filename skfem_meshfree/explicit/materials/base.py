r"""The material base class, law ids, the history layout and the parameter
declarations.

A material holds its parameters, each declared with its valid range
(:class:`~skfem_meshfree.explicit.inputs.Range`, :meth:`Material.checked`;
the explicit API's one set of declared checks), and names its law: ``law_id``, a
row of the switch table (:data:`.dispatch.LAWS`), or, for a law defined
outside the package, a numba-jitted point update ``stress`` (see
:class:`Material`).  The kernels pass the law :meth:`Material.params`.
"""
import numpy as np

from ..inputs import Range

#: Law ids of the built-in switch kernels (:mod:`.dispatch`).  -1: no law.
NO_LAW, LINEAR, SVK, NEOHOOKE, J2 = -1, 0, 1, 2, 3

#: History components per point: Cp^{-1} (xx, yy, zz, xy, yz, xz), eps_p.
NHIST = 7

#: 3 x 3 scratch matrices a stress update needs.
NSCRATCH = 6


class Material:
    r"""Base class: elastic constants from (E, nu) and a parameter vector.

    A law is a subclass with either

    - ``law_id``: a built-in id (:data:`LINEAR`, ...; the switch kernels), or
    - ``stress``: a ``numba.njit`` function ``stress(prm, F, hist, probe, P) ->
      von_mises``: the first Piola stress ``P`` (3, 3, written) at the 3 x 3
      deformation gradient ``F`` (plane strain: :math:`F_{33} = 1`), ``prm``
      the vector of :meth:`params`, ``hist`` the point's (NHIST,) history
      (update it unless ``probe``); it returns the von Mises stress of the
      Cauchy stress.  Optionally ``proxy``: a ``numba.njit`` function with the
      arguments of :func:`.proxy.push_forward` (the default) giving the
      point's frequency-proxy tensor.  The kernels are compiled for it
      (:func:`~skfem_meshfree.explicit.force.zone_kernels`).

    Parameters are declared in ``PARAMETERS`` (name -> :class:`Range`) and
    checked by :meth:`checked`.  ``kind`` is an alias of ``law_id``.
    """

    law_id = NO_LAW
    kind = NO_LAW
    plastic = False
    stress = None
    proxy = None
    PARAMETERS = {"E": Range("Young's modulus", gt=0.0),
                  "nu": Range("Poisson's ratio", gt=-1.0, lt=0.5)}

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "law_id" in cls.__dict__:
            cls.kind = cls.law_id
        elif "kind" in cls.__dict__:
            cls.law_id = cls.kind

    def __init__(self, E, nu):
        E, nu = Material.checked(E=E, nu=nu)
        self.E, self.nu = E, nu
        self.lam = E * nu / ((1 + nu) * (1 - 2 * nu))
        self.mu = E / (2 * (1 + nu))

    @classmethod
    def checked(cls, **values):
        """The values (floats, in order) of the named parameters, each checked
        against its declaration in ``PARAMETERS`` (:meth:`Range.check`)."""
        for k in values:
            if k not in cls.PARAMETERS:
                raise TypeError(f"{cls.__name__} declares no parameter {k!r} (declared: "
                                f"{', '.join(cls.PARAMETERS)}).")
        return [cls.PARAMETERS[k].check(k, v) for k, v in values.items()]

    @property
    def bulk(self):
        """Bulk modulus :math:`K = \\lambda + 2\\mu/3`."""
        return self.lam + 2.0 * self.mu / 3.0

    def params(self):
        """Parameter vector of the kernels: lam, mu, K, yield stress, H."""
        return np.array([self.lam, self.mu, self.bulk, np.inf, 0.0])

    def wave_modulus(self, dim):
        """P-wave modulus of the model (plane strain / uniaxial strain: λ + 2μ)."""
        return self.lam + 2.0 * self.mu

    def __repr__(self):
        args = ", ".join(f"{k}={getattr(self, k):g}" for k in self.PARAMETERS)
        return f"{type(self).__name__}({args})"


def initial_history(npoints):
    """History of virgin material: :math:`C_p^{-1} = I`, no plastic strain."""
    h = np.zeros((npoints, NHIST))
    h[:, :3] = 1.0
    return h
