r"""``method="constraint"``: kinematic contact (lumped mass only).

The force that puts each node exactly on the tool at the end of the step, the
kinematic contact of LS-DYNA's rigid walls (a forward-increment Lagrange
multiplier, Carpenter, Taylor and Katona 1991): with the trial half-step
velocity :math:`\tilde v^{n+1/2}` (all other forces applied) the predicted gap
:math:`\tilde g = g(x^n + \Delta t\, \tilde v^{n+1/2})` against the tool at
:math:`t^{n+1}`, and where :math:`\tilde g < 0`

.. math::  f_n = \frac{m_I\,(-\tilde g)}{\Delta t_{1/2}\, \Delta t\, |n_f|^2}\, n,

(:math:`n_f` the normal's free components, :math:`\Delta t_{1/2}` the velocity
update's step); friction by the force that stops the tangential slip over the
step, capped at :math:`\mu |f_n|`.  No spring in the stable step.

On particles (the transformation method) the nodes' velocities are coupled:
forces :math:`f_c` at the nodes change the nodal velocities by
:math:`\Delta t_{1/2}\, W f_c`, :math:`W = A_c M^{-1} A_c^T` (per component,
lumped :math:`M`), not node by node.  :func:`coupled_correction` solves for
them: first the frictionless problem exactly, a linear complementarity
problem on the Delassus matrix :math:`N W N^T` (symmetric positive definite
over the nodes that can move along their normals), by Lawson and Hanson's
active set: every held node ends the step on the tool, none ends inside it,
no force pulls; a node that would pull is released and a released one held
again when the others' forces push it in.  With friction each held node is
then stuck (no tangential slip over the step, one unknown per direction it
can move along in the tangent plane: a fixed component takes one away) or,
where its stick force would exceed :math:`\mu f_n`, slips with the force
capped along its stick direction, and the held set is brought up to date
with the friction forces.  A correction that does not settle, or whose
forces break a condition beyond round-off, raises
:class:`~skfem_meshfree.explicit.errors.SimulationError`.  With :math:`W`
diagonal (FE-type nodes) it is the node-by-node formula above.
"""
import numba
import numpy as np

from ..errors import SimulationError
from .base import ContactMethod, timed

__all__ = ["KinematicContact", "coupled_correction", "velocity_coupling"]


class KinematicContact(ContactMethod):
    """Kinematic contact (module doc): :meth:`correct` puts the nodes on the
    tool at the end of the step; no springs (``k`` zero, ``beta`` None)."""

    method = "constraint"
    kinematic = True

    def _check_options(self, view, penalty, facet_points):
        super()._check_options(view, penalty, facet_points)
        if penalty is not None:
            raise ValueError("add_contact: method='constraint' has no penalty; give "
                             "penalty=None or method='penalty'.")
        if view.mass_kind != "lumped":
            raise ValueError("add_contact: method='constraint' needs the lumped mass "
                             "(one scalar per node); use mass='lumped' or "
                             "method='penalty'.")

    def _setup(self, view, penalty, facet_points):
        self._coupling = None  # (inverse mass, W) of the last coupled correction
        return None, np.zeros(len(self.nodes))

    def _force(self, x, t, dt):
        """Gauge the penetration at the node positions x; the force comes in
        :meth:`correct`."""
        self._nodal_gap(x)
        self.force_on_tool = np.zeros(len(self.tool.offset))

    @timed
    def correct(self, d, t, v_half, a, dt_mid, dt, f, inv_mass):
        """The force that puts the nodes on the tool at t + dt, added to f
        (nnodes, dim) and, through the inverse lumped mass inv_mass (nnodes,
        dim; zero on fixed DOFs), to the accelerations a; v_half is the
        half-step velocity that a updates over dt_mid (all coefficients)."""
        nodes, rows, cols = self.nodes, self.nodal_rows, self.nodal_columns
        x = self._positions(d)
        if rows is None:
            v_trial = v_half[nodes] + dt_mid * a[nodes]
        else:
            v_trial = rows @ (v_half[cols] + dt_mid * a[cols])
        vt = self.tool.velocity(t + 0.5 * dt) if self.tool.velocity is not None else None
        vt = np.zeros(x.shape[1]) if vt is None else np.asarray(vt, dtype=np.float64)
        # the tool at t + dt: it translates, so shift the points back instead
        g, n = self.tool.gap(x + dt * v_trial - dt * vt)
        on = g < 0
        self.touching = int(on.sum())  # the nodes the correction holds on the tool
        fc = np.zeros_like(x)
        if on.any() and rows is not None:
            im = inv_mass[cols]
            if self._coupling is None or not np.array_equal(self._coupling[0], im):
                self._coupling = (im, velocity_coupling(rows, im))
            try:
                fc, held = coupled_correction(self._coupling[1], g, n, v_trial - vt, self.mu,
                                              dt_mid, dt)
            except SimulationError as e:
                raise SimulationError(f"{e} (contact {self.name!r}, t = {t:.6g})",
                                      time=t) from e
            self.touching = int(held.sum())
            fa = self._rows_t @ fc
            f[cols] += fa
            a[cols] += fa * im
        elif on.any():
            fc = nodal_correction(np.ascontiguousarray(g), np.ascontiguousarray(n), v_trial,
                                  vt, inv_mass, nodes, self.mu, dt_mid, dt, f, a)
        self.force_on_tool = self.force_on_tool - fc.sum(axis=0)


@numba.njit(cache=True)
def nodal_correction(g, n, v_trial, vt, inv_mass, nodes, mu, dt_mid, dt, f, a):
    r"""The kinematic correction of FE-type nodes, node by node (module doc):
    where the predicted gap g < 0 the normal force
    :math:`\lambda n`, :math:`\lambda = -g / (\Delta t_{1/2} \Delta t |n_f|^2 / m)`,
    and with friction ``mu`` the force that stops the tangential slip over the
    step, capped at :math:`\mu \lambda` (:func:`.base.stick_slip`).  Added to f
    and, through ``inv_mass`` (nnodes, dim; 0 on fixed DOFs), to a at ``nodes``;
    returns the nodal forces (len(nodes), dim).  ``v_trial`` are the nodes'
    trial velocities, ``vt`` the tool's."""
    nc, dim = n.shape
    fc = np.zeros((nc, dim))
    fn = np.empty(dim)
    ft = np.empty(dim)
    for i in range(nc):
        if not g[i] < 0:
            continue
        node = nodes[i]
        nf2 = 0.0
        for c in range(dim):
            nf2 += n[i, c] * n[i, c] * inv_mass[node, c]  # |n_f|^2 / m
        lam = -g[i] / (dt_mid * dt * nf2) if nf2 > 0 else 0.0
        for c in range(dim):
            fn[c] = lam * n[i, c]
        if mu > 0:
            # the tangential slip over the step after the normal correction
            vn = 0.0
            for c in range(dim):
                ft[c] = v_trial[i, c] + dt_mid * fn[c] * inv_mass[node, c] - vt[c]
                vn += ft[c] * n[i, c]
            for c in range(dim):
                im = inv_mass[node, c]
                ft[c] = -((ft[c] - vn * n[i, c]) / (dt_mid * im)) if im > 0 else -0.0
            tn = 0.0
            for c in range(dim):
                tn += ft[c] * n[i, c]
            mag2 = 0.0
            for c in range(dim):
                ft[c] -= tn * n[i, c]
                mag2 += ft[c] * ft[c]
            mag, lim = np.sqrt(mag2), mu * lam
            if mag > lim:
                for c in range(dim):
                    ft[c] *= lim / mag
            for c in range(dim):
                fn[c] = fn[c] + ft[c]
        for c in range(dim):
            fc[i, c] = fn[c]
            f[node, c] += fn[c]
            a[node, c] += fn[c] * inv_mass[node, c]
    return fc


def velocity_coupling(rows, inv_mass):
    r""":math:`W^{(c)} = A_c\,\mathrm{diag}(M^{-1}_{(c)})\,A_c^T`, (dim, nc,
    nc) dense (a contact's nodes are few: the surface), of the rows
    :math:`A_c` (nc, ncols) csr and the inverse lumped mass of their columns
    (ncols, dim; 0 on fixed DOFs)."""
    return np.stack([(rows.multiply(inv_mass[:, c]) @ rows.T).toarray()
                     for c in range(inv_mass.shape[1])])


def coupled_correction(W, g, n, vrel, mu, dt_mid, dt):
    r"""The nodal forces of the kinematic correction on coupled nodes (module doc).

    Parameters
    ----------
    W : ndarray, (dim, nc, nc)
        :func:`velocity_coupling`: forces :math:`f_c` at the contact nodes
        change their velocities by :math:`\Delta t_{1/2} W^{(c)} f_{c,(c)}`
        in component c.
    g, n : ndarray, (nc,), (nc, dim)
        Predicted gaps and the tool's unit normals there.
    vrel : ndarray, (nc, dim)
        Trial nodal velocities relative to the tool.
    mu, dt_mid, dt : float
        Coulomb coefficient, the velocity update's step, the step.

    Returns
    -------
    fc : ndarray, (nc, dim)
        Nodal forces (:math:`A_c^T f_c` on the coefficients).
    held : ndarray of bool, (nc,)
        The active set: the nodes held on the tool (a node whose normal has
        no free component, :math:`(N W N^T)_{ii} = 0`, cannot be moved off
        the tool and is never held).

    Raises
    ------
    SimulationError
        Where the active set does not settle within :math:`3 n_c + 10`
        passes, or the forces found break a condition (a held node off the
        tool, a node inside it, a pulling force, friction outside the cone)
        by more than 1e-8 of the largest penetration (force).

    Notes
    -----
    First the frictionless problem, exactly: with the Delassus matrix
    :math:`D = N W N^T` (:math:`D_{ij} = \sum_c n_{ic} W^{(c)}_{ij}
    n_{jc}`, symmetric positive semi-definite, definite over the nodes that
    can move along their normals) the gaps at the end of the step are
    :math:`w = \tilde g + \Delta t\, \Delta t_{1/2} D \lambda`, and
    :math:`w \ge 0`, :math:`\lambda \ge 0`, :math:`w^T \lambda = 0` is the
    linear complementarity problem of the convex quadratic program
    :math:`\min_{\lambda \ge 0} \tfrac12 \Delta t\, \Delta t_{1/2}
    \lambda^T D \lambda + \tilde g^T \lambda`, solved by Lawson and
    Hanson's active set (:func:`_normal_lcp`).

    With friction the held nodes then get stick unknowns
    (:func:`_held_forces`: the normal and tangential equations of all held
    nodes solved together, so that friction forces, which move the other
    nodes along their normals, keep every held node on the tool), and each
    pass makes the changes its solution asks for, in this order: stuck
    nodes over the cone slip along their stick force and slipping nodes
    whose slip runs along their friction force stick again; else the node
    that pulls most is released; else the node pushed deepest into the tool
    is held (stuck).  Once a state comes back, a pass makes one change only,
    at the first node that asks for one.
    """
    nc, dim = n.shape
    fc, held = np.zeros((nc, dim)), np.zeros(nc, dtype=bool)
    D = dt * dt_mid * np.einsum("ic,cij,jc->ij", n, W, n)
    movable = np.diag(D) > 0
    if not np.any(movable & (g < 0)):
        return fc, held
    maxit = 3 * nc + 10
    gscale = -g[movable & (g < 0)].min()
    lam = _normal_lcp(D, g, movable, 1e-12 * gscale, maxit)
    held = lam > 0
    if mu > 0:
        fc, held = _friction(W, g, n, vrel, mu, dt_mid, dt, held, movable, gscale, maxit)
    else:
        fc = lam[:, None] * n
    _check_correction(W, g, n, mu, dt_mid, dt, fc, held, movable, gscale)
    return fc, held


def _solve(M, rhs):
    """M x = rhs, in the least-squares sense where M is singular."""
    try:
        return np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(M, rhs, rcond=None)[0]


def _normal_lcp(D, g, movable, tol, maxit):
    r"""The frictionless normal forces :math:`\lambda` (nc,) of
    :func:`coupled_correction`: Lawson and Hanson's active set for
    :math:`\min \tfrac12 \lambda^T D \lambda + g^T \lambda`, :math:`\lambda
    \ge 0` over the movable nodes (D (nc, nc) symmetric, positive definite
    there), warm-started at the solution of the equations of the nodes
    with g < 0 clipped at 0 (the answer at once where none of them pulls and
    none of the others is pushed in).  Each pass solves the held set P's
    equations :math:`(g + D\lambda)_P = 0`; where a held node would pull it
    moves from the current :math:`\lambda` towards that solution only as
    far as every :math:`\lambda` stays :math:`\ge 0` and releases the
    nodes that reach 0; once none pulls, it holds the node that the forces
    push deepest into the tool (its gap below -tol, a released node too) and
    goes on.  The objective falls at every pass, so no held set comes back
    and it ends; it raises :class:`SimulationError` after maxit passes."""
    idx = np.flatnonzero(movable)
    Dm, q = D[np.ix_(idx, idx)], g[idx]
    m = len(idx)
    P = q < 0
    s = np.zeros(m)
    s[P] = _solve(Dm[np.ix_(P, P)], -q[P])
    lam = np.maximum(s, 0.0)
    P &= lam > 0
    solved = bool(np.all(s[q < 0] > 0))  # s solves the face P
    blocked = np.zeros(m, dtype=bool)
    added = -1
    for _ in range(maxit):
        if not solved:
            s = np.zeros(m)
            s[P] = _solve(Dm[np.ix_(P, P)], -q[P])
        solved = False
        neg = P & (s <= 0)
        if neg.any():
            if added >= 0 and neg[added] and lam[added] == 0:
                # the node just held does not push (round-off: its gap was
                # at 0 for the others' forces); leave it
                P[added], blocked[added] = False, True
                added = -1
                continue
            k = np.flatnonzero(neg)
            ratio = lam[k] / (lam[k] - s[k])
            alpha = ratio.min()
            lam = lam + alpha * (s - lam)
            lam[k[ratio <= alpha]] = 0.0
            lam[~P] = 0.0
            P &= lam > 0
            added = -1
            continue
        lam = s
        w = q + Dm @ lam
        cand = ~P & ~blocked & (w < -tol)
        if not cand.any():
            out = np.zeros(len(g))
            out[idx] = lam
            return out
        added = int(np.argmin(np.where(cand, w, np.inf)))
        P[added] = True
    raise SimulationError(
        f"kinematic contact: the normal forces of {m} coupled nodes did not settle "
        f"in {maxit} passes (the Delassus matrix N W N^T may be singular).")


def _tangents(n, free):
    """Unit tangential directions (nc, dim - 1, dim) that the nodes can move
    along, and which of them there are (nc, dim - 1): an orthonormal basis
    of the free components (free (nc, dim)) normal to n, dim - 1 directions
    at a free node, one fewer per fixed component."""
    dim = n.shape[1]
    nf = n * free
    nn = np.sum(nf * nf, axis=1)
    Q = (free[:, :, None] * np.eye(dim)
         - nf[:, :, None] * nf[:, None, :] / np.where(nn > 0, nn, 1.0)[:, None, None])
    val, vec = np.linalg.eigh(Q)  # eigenvalues 0 and 1, ascending
    return np.swapaxes(vec[:, :, 1:], 1, 2), val[:, 1:] > 0.5


def _friction(W, g, n, vrel, mu, dt_mid, dt, held, movable, gscale, maxit):
    """The forces (nc, dim) and the held set of :func:`coupled_correction`
    with friction, from the frictionless held set: the passes of its Notes
    (tolerances 1e-10 of the scales, so that a node at the limit does not
    flip back and forth); once a state comes back, one change a pass, at the
    first node that breaks a condition (Murty's least index);
    :class:`SimulationError` after maxit."""
    nc, dim = n.shape
    free = W[:, np.arange(nc), np.arange(nc)].T > 0
    tang, tvalid = _tangents(n, free)
    slip = np.zeros(nc, dtype=bool)
    sdir = np.zeros((nc, dim))
    held = held.copy()
    vtol = 1e-10 * max(np.abs(vrel).max(), gscale / dt)
    seen, least = set(), False
    for _ in range(maxit):
        A = np.flatnonzero(held)
        F = np.zeros((nc, dim))
        if len(A):
            F[A] = _held_forces(W[:, A[:, None], A[None, :]], g[A], n[A], vrel[A], mu,
                                slip[A], sdir[A], tang[A], tvalid[A], dt_mid, dt)
        lam = np.sum(F * n, axis=1)
        ft = F - lam[:, None] * n
        mag = np.linalg.norm(ft, axis=1)
        ftol = 1e-10 * max(np.abs(F).max(), 1e-300)
        dv = dt_mid * np.einsum("cij,jc->ic", W, F)
        w = g + dt * np.sum(n * dv, axis=1)
        # a stuck node over the cone slips first, pulling or not (its stick
        # force may pull it only through its tangential part)
        over = held & ~slip & (mag > mu * np.maximum(lam, 0.0) + ftol)
        pull = held & ~over & (lam < -ftol)
        back = held & slip & ~pull & (np.sum((vrel + dv) * sdir, axis=1) > vtol)
        pen = ~held & movable & (w < -1e-10 * gscale)
        if not (over.any() or pull.any() or back.any() or pen.any()):
            return F, held
        key = (held.tobytes(), slip.tobytes(), sdir.tobytes())
        least |= key in seen
        seen.add(key)
        if least:  # one change, at the first node that breaks a condition
            k = np.flatnonzero(over | pull | back | pen)[0]
            one = np.arange(nc) == k
            over, pull, back, pen = over & one, pull & one, back & one, pen & one
        if over.any() or back.any():  # stick -> slip, slip -> stick
            sdir[over] = ft[over] / mag[over, None]
            slip[over], slip[back], sdir[back] = True, False, 0.0
        elif pull.any():  # release the node that pulls most
            k = np.argmin(np.where(pull, lam, np.inf))
            held[k], slip[k], sdir[k] = False, False, 0.0
        else:  # hold the node pushed deepest into the tool
            held[np.argmin(np.where(pen, w, np.inf))] = True
    raise SimulationError(
        f"kinematic contact: the stick / slip states of {nc} coupled nodes (friction "
        f"{mu:g}) did not settle in {maxit} passes.")


def _held_forces(W, g, n, vrel, mu, slip, sdir, tang, tvalid, dt_mid, dt):
    """The forces (na, dim) on the held nodes of :func:`coupled_correction`,
    W (dim, na, na) theirs: every node the unknown lambda, its force lambda
    (n + mu sdir) (sdir zero but where slipping), and the equation n . dv =
    -g/dt; a stuck one also an unknown beta per direction tau it can move
    along in the tangent plane (tang, tvalid of :func:`_tangents`; a fixed
    component takes one away), its force beta tau and the equation tau . dv
    = -tau . vrel (no slip over the step).  Unknown i belongs to node at[i],
    its force is z_i b_i and its equation c_i . dv = rhs_i."""
    na = len(g)
    at, b, c, rhs = [np.arange(na)], [n + mu * sdir], [n], [-g / dt]
    ii, kk = np.nonzero(~slip[:, None] & tvalid)
    if len(ii):
        tv = tang[ii, kk]
        at.append(ii), b.append(tv), c.append(tv), rhs.append(-np.sum(tv * vrel[ii], axis=1))
    at, b, c, rhs = (np.concatenate(x) for x in (at, b, c, rhs))
    M = dt_mid * np.einsum("ic,cij,jc->ij", c, W[:, at[:, None], at[None, :]], b)
    z = _solve(M, rhs)
    F = np.zeros_like(n)
    np.add.at(F, at, z[:, None] * b)
    return F


def _check_correction(W, g, n, mu, dt_mid, dt, fc, held, movable, gscale):
    """Refuse (:class:`SimulationError`) forces fc that break a condition of
    :func:`coupled_correction` by more than 1e-8 of the scales."""
    dv = dt_mid * np.einsum("cij,jc->ic", W, fc)
    w = g + dt * np.sum(n * dv, axis=1)
    lam = np.sum(fc * n, axis=1)
    fs = max(np.abs(lam).max(), 1e-300)
    cone = np.linalg.norm(fc - lam[:, None] * n, axis=1) - mu * lam
    errs = {"a held node off the tool": np.abs(w[held]).max(initial=0.0) / gscale,
            "a node inside the tool": -w[movable].min(initial=0.0) / gscale,
            "a pulling force": -lam.min() / fs,
            "friction outside the cone": cone.max() / fs}
    bad = {k: v for k, v in errs.items() if not v <= 1e-8}
    if bad:
        raise SimulationError("kinematic contact: the coupled correction failed: " + ", ".join(
            f"{k} ({v:.3g} of the scale)" for k, v in bad.items()) + ".")
