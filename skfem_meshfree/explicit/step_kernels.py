r"""The compiled second half of a leapfrog step with the lumped mass.

:func:`lumped_accelerations` and :func:`lumped_finish` do in two calls (a
kinematic contact corrects the accelerations in between) what
:meth:`.integrator.CentralDifference.finish` spells out in numpy for the
consistent mass: the accelerations
:math:`a = M_L^{-1}(f_{ext} - f_{int} + f_{contact})`, the next half-step
velocity :math:`v_{n+3/2} = v_{n+1/2} + \tfrac12(\Delta t_{n+1/2} + \Delta t_{n+3/2})
a_{n+1}` of eq. (18)-(19), the prescribed DOFs' velocities over the next step,
their accelerations and reactions, and the trapezoidal work increments.  The
operations are those of the numpy path in the same order, so the states agree
bit for bit but for the dot product of the reactions' work (summed here in index
order).
"""
import numba
import numpy as np

__all__ = ["lumped_accelerations", "lumped_finish", "prescribed_values"]


@numba.njit(cache=True)
def prescribed_values(fix, is_velocity, target, d, dt, out):
    """Velocities ``out`` (nfix,) of the prescribed flat DOFs ``fix`` over a
    step ``dt`` from coefficients ``d``: ``target`` where ``is_velocity``
    (the prescribed velocity at the step's midpoint), else ``(target -
    d) / dt`` (``target`` the prescribed displacement at its end)."""
    df = d.reshape(-1)
    for k in range(len(fix)):
        if is_velocity[k]:
            out[k] = target[k]
        else:
            out[k] = (target[k] - df[fix[k]]) / dt


@numba.njit(cache=True)
def lumped_accelerations(f_int, f_ext, f_contact, inv, loads, contacts):
    """:math:`a = M_L^{-1}(f_{ext} - f_{int} + f_{contact})` (nnodes, dim),
    ``inv`` the inverse lumped mass (zero on prescribed and inactive DOFs);
    ``f_ext``, ``f_contact`` are read only where ``loads``, ``contacts``."""
    nn, dim = f_int.shape
    a = np.empty((nn, dim))
    for i in range(nn):
        for c in range(dim):
            r = f_ext[i, c] - f_int[i, c] if loads else -f_int[i, c]
            if contacts:
                r += f_contact[i, c]
            a[i, c] = r * inv[i, c]
    return a


@numba.njit(cache=True)
def lumped_finish(a, f_int, f_ext, f_contact, lumped, v_half, fix, vp, f_int0, f_ext0,
                  f_contact0, reactions0, increment, dt_now, dt_next, loads, contacts, full,
                  work):
    """The end of a step with the lumped mass after the accelerations ``a``
    (:func:`lumped_accelerations`, corrected by kinematic contacts where
    there are any): the module doc.

    Parameters
    ----------
    a : ndarray, (nnodes, dim)
    f_int, f_ext, f_contact : ndarray, (nnodes, dim)
        Forces at the new state (``f_ext``, ``f_contact`` read only where
        ``loads``, ``contacts``).
    lumped : ndarray, (nnodes,)
    v_half : ndarray, (nnodes, dim)
        Velocity over the step just taken.
    fix : ndarray of int, (nfix,)
        Prescribed flat DOFs, and ``vp`` (nfix,) their velocities over the next step.
    f_int0, f_ext0, f_contact0, reactions0 : ndarray
        The forces and reactions of the state before.
    increment : ndarray, (nnodes, dim)
        The step's displacement increment.
    dt_now, dt_next : float
    loads, contacts, full : bool
        Whether the model has loads, contacts, and whether to make the
        velocity at the new time.
    work : ndarray, (4,)
        Set to the step's increments of internal, prescribed-DOF, load and
        contact work.

    Returns
    -------
    v_half_new, a_prescribed, reactions, v : ndarray
        ``v`` is ``v_half`` where not ``full``.
    """
    nn, dim = f_int.shape
    dt_mid = 0.5 * (dt_now + dt_next)
    vn = np.empty((nn, dim))
    vnf, vhf, af = vn.reshape(-1), v_half.reshape(-1), a.reshape(-1)
    for j in range(nn * dim):
        vnf[j] = vhf[j] + dt_mid * af[j]
    fi, fe, fc = f_int.reshape(-1), f_ext.reshape(-1), f_contact.reshape(-1)
    nfix = len(fix)
    a_fix = np.empty(nfix)
    reactions = np.empty(nfix)
    inc = increment.reshape(-1)
    w_fix = 0.0
    for k in range(nfix):
        j = fix[k]
        vnf[j] = vp[k]
        a_fix[k] = (vp[k] - vhf[j]) / dt_mid
        r = lumped[j // dim] * a_fix[k] + fi[j] - fe[j] - fc[j]
        reactions[k] = r
        w_fix += (reactions0[k] + r) * inc[j]
    fi0, fe0, fc0 = f_int0.reshape(-1), f_ext0.reshape(-1), f_contact0.reshape(-1)
    w_int = w_load = w_contact = 0.0
    for j in range(nn * dim):
        w_int += (fi0[j] + fi[j]) * inc[j]
    if loads:
        for j in range(nn * dim):
            w_load += (fe0[j] + fe[j]) * inc[j]
    if contacts:
        for j in range(nn * dim):
            w_contact += (fc0[j] + fc[j]) * inc[j]
    work[0] = 0.5 * w_int
    work[1] = 0.5 * w_fix
    work[2] = 0.5 * w_load
    work[3] = 0.5 * w_contact
    if not full:
        return vn, a_fix, reactions, v_half
    v = np.empty((nn, dim))
    vf = v.reshape(-1)
    for j in range(nn * dim):
        vf[j] = vhf[j] + 0.5 * dt_now * af[j]
    for k in range(nfix):
        vf[fix[k]] = vhf[fix[k]] + 0.5 * dt_now * a_fix[k]
    return vn, a_fix, reactions, v
