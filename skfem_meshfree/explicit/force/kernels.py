"""The kernels of one material law and dimension (:func:`zone_kernels`).

Built-in laws run the cached switch kernels.  For a law with its own point
update (``Material.stress``) the same kernel code is compiled again with the
law's updates (:func:`~skfem_meshfree.explicit.materials.law_updates`) bound
in place of the four switches: once per law class and process, not cached on
disk (numba's cache keys a kernel by its source, not by the functions it
calls).
"""
import types
from typing import NamedTuple

import numba
from numba.extending import is_jitted

from ..materials import check_law, law_updates
from .fused import internal_force
from .plane import internal_force_plane, plane_stresses
from .scatter import scatter_forces_nodes, scatter_solid_nodes
from .solid import internal_force_solid, solid_stresses


class ZoneKernels(NamedTuple):
    """The force kernels of one law and dimension.

    ``fused(u, ptr, nodes, grad, dx, nq, law_id, prm, hist, vm, fbar, probe, f[,
    gamma, omega]) -> bad``; ``stresses(u, ptr, nodes, grad, dx, nq, law_id,
    prm, hist, vm, fbar, probe, lo, hi, Pw, gamma, omega) -> bad`` and
    ``scatter(Pw, tptr, tent, tpt, grad, f, lo, hi)`` (``None`` in 1D)."""

    fused: object
    stresses: object
    scatter: object


_BUILTIN = {1: ZoneKernels(internal_force, None, None),
            2: ZoneKernels(internal_force_plane, plane_stresses, scatter_forces_nodes),
            3: ZoneKernels(internal_force_solid, solid_stresses, scatter_solid_nodes)}

_OWN = {}


def zone_kernels(material, dim):
    """The :class:`ZoneKernels` for ``material``'s law in ``dim`` (1, 2, 3)
    dimensions; ``TypeError`` for a material no kernel runs
    (:func:`~skfem_meshfree.explicit.materials.check_law`)."""
    check_law(material)
    base = _BUILTIN[1 if dim not in (2, 3) else dim]
    if type(material).stress is None:
        return base
    key = (type(material), dim)
    if key not in _OWN:
        upd = law_updates(material)
        swap = {"point_stress": upd.point, "plane_stress_update": upd.plane,
                "solid_stress_update": upd.solid, "frequency_proxy": upd.proxy}
        memo = {}
        _OWN[key] = ZoneKernels(*(k if k is None else _rebound(k, swap, memo)
                                  for k in base))
    return _OWN[key]


def _rebound(kernel, swap, memo):
    """``kernel`` compiled with the globals named in ``swap`` replaced, and so
    every kernel of this package it calls that uses them (same code, same
    flags, no disk cache); ``kernel`` itself where nothing changes."""
    if kernel in memo:
        return memo[kernel]
    py = kernel.py_func
    glb = dict(py.__globals__)
    changed = False
    for name in py.__code__.co_names:
        obj = glb.get(name)
        if name in swap:
            glb[name], changed = swap[name], True
        elif is_jitted(obj) and obj.py_func.__module__.startswith(__package__):
            new = _rebound(obj, swap, memo)
            if new is not obj:
                glb[name], changed = new, True
    new = kernel
    if changed:
        fn = types.FunctionType(py.__code__, glb, py.__name__, py.__defaults__,
                                py.__closure__)
        fn.__qualname__, fn.__doc__ = py.__qualname__, py.__doc__
        opts = {k: v for k, v in kernel.targetoptions.items() if k != "nopython"}
        new = numba.njit(**opts)(fn)
    memo[kernel] = new
    return new

