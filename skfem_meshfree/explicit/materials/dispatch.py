r"""The one switch over the material laws.

:data:`LAWS` lists each built-in law once (id -> class).  The four numba
switches below are the only code that branches on a law id; each ends in a
refusal (``ValueError``), never in another law.  :func:`check_law` refuses,
at ``Model`` construction, a material that no kernel runs.  A law defined
outside the package brings its own jitted point update (``Material.stress``);
:func:`law_updates` wraps it into the four forms the kernels call, and
:func:`~skfem_meshfree.explicit.force.zone_kernels` compiles the kernels for
it.
"""
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import is_jitted

from .base import J2, LINEAR, NEOHOOKE, NSCRATCH, SVK, Material, initial_history
from .elastic import (
    LinearElastic,
    NeoHookean,
    StVenantKirchhoff,
    linear_plane,
    linear_point,
    linear_solid,
    neohooke_plane,
    neohooke_point,
    neohooke_solid,
    svk_plane,
    svk_point,
    svk_solid,
)
from .j2 import J2Plasticity, _j2, _j2_plane, _j2_solid
from .proxy import neohooke_proxy, push_forward, svk_proxy
from .tensor3 import _det3

#: The package's laws, by id: one line per law.  A law with its own ``stress``
#: needs only its line here (its id names it; its kernels are compiled for it);
#: a law for the cached switch kernels also needs its branch in each switch below.
LAWS = {
    LINEAR: LinearElastic,
    SVK: StVenantKirchhoff,
    NEOHOOKE: NeoHookean,
    J2: J2Plasticity,
}


def _own_update(cls):
    """A class's own point update ``stress`` (``None`` if it has none)."""
    return getattr(cls, "stress", None)


def check_law(material):
    """Raise ``TypeError`` unless the force kernels can run ``material``.

    A law is a :class:`Material` subclass with a built-in ``law_id``
    (:data:`LAWS`) or its own ``numba.njit`` point update ``stress``
    (see :class:`Material`)."""
    names = ", ".join(c.__name__ for c in LAWS.values())
    if not isinstance(material, Material):
        raise TypeError(f"material {material!r} ({type(material).__name__}) is not a "
                        f"Material; use one of {names}, or a Material subclass with a "
                        "numba-jitted `stress`.")
    cls = type(material)
    st = _own_update(cls)
    if st is not None:
        if not is_jitted(st):
            raise TypeError(f"{cls.__name__}.stress must be a numba.njit function "
                            f"stress(prm, F, hist, probe, P) -> von_mises, not "
                            f"{type(st).__name__}.")
        return
    if cls.law_id not in LAWS:
        raise TypeError(f"{cls.__name__} declares no material law the kernels can run "
                        f"(law_id={cls.law_id!r}); use one of {names}, or give the "
                        "subclass a numba-jitted `stress(prm, F, hist, probe, P) -> "
                        "von_mises`.")


@numba.njit(cache=True)
def point_stress(kind, prm, F, hist, probe, P, S):
    """First Piola stress ``P`` (3 x 3) at deformation gradient ``F``.

    ``hist`` (NHIST,) is read and, unless ``probe``, updated; with ``probe``
    J2 returns its elastic trial response (the elastic tangent at the current
    plastic state, for the stable step).  ``S`` is (NSCRATCH, 3, 3) scratch.
    Returns the von Mises stress of the Cauchy stress.
    """
    J = _det3(F)
    if kind == LINEAR:
        return linear_point(prm, F, P)
    if kind == SVK:
        return svk_point(prm, F, J, P, S[0])
    if kind == NEOHOOKE:
        return neohooke_point(prm, F, J, P, S[0])
    if kind == J2:
        return _j2(prm, F, J, hist, probe, P, S)
    raise ValueError("unknown material law id (check_law refuses it)")


@numba.njit(cache=True, inline="always")
def plane_stress_update(kind, prm, a, b, c, d, hist, g, probe):
    """:func:`point_stress` in plane strain with scalars: ``F = [[a, b], [c, d]]``,
    :math:`F_{33} = 1`.  Returns ``(P00, P01, P10, P11)`` and the von Mises
    stress; ``hist[g]`` is updated unless ``probe``."""
    J = a * d - b * c
    if kind == LINEAR:
        return linear_plane(prm, a, b, c, d)
    if kind == SVK:
        return svk_plane(prm, a, b, c, d, J)
    if kind == NEOHOOKE:
        return neohooke_plane(prm, a, b, c, d, J)
    if kind == J2:
        return _j2_plane(prm, a, b, c, d, J, hist, g, probe)
    raise ValueError("unknown material law id (check_law refuses it)")


@numba.njit(cache=True, inline="always")
def solid_stress_update(kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                        hist, g, probe):
    """:func:`point_stress` in 3D with scalars: ``F`` row-major, determinant
    ``J``.  Returns the first Piola stress (9 values, row-major) and the von
    Mises stress; ``hist[g]`` is updated unless ``probe``."""
    if kind == LINEAR:
        return linear_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22)
    if kind == SVK:
        return svk_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J)
    if kind == NEOHOOKE:
        return neohooke_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J)
    if kind == J2:
        return _j2_solid(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J, hist, g,
                         probe)
    raise ValueError("unknown material law id (check_law refuses it)")


@numba.njit(cache=True, inline="always")
def frequency_proxy(kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                    g00, g11, g22, g01, g12, g02):
    """A point's frequency-proxy tensor (6 components, xx yy zz xy yz xz) for
    law ``kind`` (:mod:`.proxy`)."""
    if kind == LINEAR:
        return g00, g11, g22, g01, g12, g02
    if kind == SVK:
        return svk_proxy(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                         g00, g11, g22, g01, g12, g02)
    if kind == NEOHOOKE:
        return neohooke_proxy(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                              g00, g11, g22, g01, g12, g02)
    if kind == J2:
        return push_forward(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                            g00, g11, g22, g01, g12, g02)
    raise ValueError("unknown material law id (check_law refuses it)")


class LawUpdates(NamedTuple):
    """A law's updates in the four forms of the switches above (same
    arguments; ``kind`` is ignored)."""

    point: object
    plane: object
    solid: object
    proxy: object


_UPDATES = {}


def law_updates(material):
    """The :class:`LawUpdates` of a law with its own ``stress`` (made once per
    class, compiled on first call, not cached on disk)."""
    cls = type(material)
    if cls not in _UPDATES:
        _UPDATES[cls] = _wrap(_own_update(cls), getattr(cls, "proxy", None) or push_forward)
    return _UPDATES[cls]


def _wrap(stress, proxy):
    """The four switch forms of the point update ``stress`` and ``proxy``."""
    @numba.njit
    def point(kind, prm, F, hist, probe, P, S):
        return stress(prm, F, hist, probe, P)

    @numba.njit
    def plane(kind, prm, a, b, c, d, hist, g, probe):
        F, P = np.zeros((3, 3)), np.empty((3, 3))
        F[0, 0], F[0, 1], F[1, 0], F[1, 1], F[2, 2] = a, b, c, d, 1.0
        v = stress(prm, F, hist[g], probe, P)
        return P[0, 0], P[0, 1], P[1, 0], P[1, 1], v

    @numba.njit
    def solid(kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J, hist, g, probe):
        F, P = np.empty((3, 3)), np.empty((3, 3))
        F[0, 0], F[0, 1], F[0, 2] = f00, f01, f02
        F[1, 0], F[1, 1], F[1, 2] = f10, f11, f12
        F[2, 0], F[2, 1], F[2, 2] = f20, f21, f22
        v = stress(prm, F, hist[g], probe, P)
        return (P[0, 0], P[0, 1], P[0, 2], P[1, 0], P[1, 1], P[1, 2], P[2, 0], P[2, 1],
                P[2, 2], v)

    @numba.njit
    def freq(kind, prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
             g00, g11, g22, g01, g12, g02):
        return proxy(prm, f00, f01, f02, f10, f11, f12, f20, f21, f22, J,
                     g00, g11, g22, g01, g12, g02)

    return LawUpdates(point, plane, solid, freq)


def stress_at(material, F, history=None, probe=False):
    """Cauchy stress and effective plastic strain of one material point.

    A convenience for material-level checks: ``F`` is a 3 x 3 deformation
    gradient; ``history`` (NHIST,) is updated in place when given.

    Returns
    -------
    sigma : ndarray, (3, 3)
    eps_p : float
    """
    check_law(material)
    F = np.ascontiguousarray(F, dtype=np.float64)
    h = initial_history(1)[0] if history is None else history
    P, S = np.empty((3, 3)), np.empty((NSCRATCH, 3, 3))
    st = _own_update(type(material))
    if st is not None:
        st(material.params(), F, h, probe, P)
    else:
        point_stress(material.law_id, material.params(), F, h, probe, P, S)
    sigma = P @ F.T / np.linalg.det(F)
    return sigma, float(h[6])
