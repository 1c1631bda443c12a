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
"""
import numpy as np

from .base import ContactMethod, stick_slip, timed

__all__ = ["KinematicContact"]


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
        return None, np.zeros(len(self.nodes))

    @timed
    def force(self, d, t, dt, f):
        """Move the tool to t and gauge the penetration at d; the force comes
        in :meth:`correct`."""
        self._nodal_gap(d, t)
        self.force_on_tool = np.zeros(len(self.tool.offset))

    @timed
    def correct(self, d, t, v_half, a, dt_mid, dt, f, inv_mass):
        """The force that puts the nodes on the tool at t + dt, added to f
        (nnodes, dim) and, through the inverse lumped mass inv_mass (nnodes,
        dim; zero on fixed DOFs), to the accelerations a; v_half is the
        half-step velocity that a updates over dt_mid."""
        nodes = self.nodes
        x = self._positions(d)
        v_trial = v_half[nodes] + dt_mid * a[nodes]
        vt = self.tool.velocity(t + 0.5 * dt) if self.tool.velocity is not None else None
        vt = np.zeros(x.shape[1]) if vt is None else np.asarray(vt, dtype=np.float64)
        # the tool at t + dt: it translates, so shift the points back instead
        g, n = self.tool.gap(x + dt * v_trial - dt * vt)
        on = g < 0
        self.touching = int(on.sum())  # the nodes the correction holds on the tool
        fc = np.zeros_like(x)
        if on.any():
            im = inv_mass[nodes[on]]  # (non, dim): 1/m on free DOFs, 0 on fixed
            no = n[on]
            nf2 = np.sum(no * no * im, axis=1)  # |n_f|^2 / m
            ok = nf2 > 0
            lam = np.where(ok, -g[on] / (dt_mid * dt * np.where(ok, nf2, 1.0)), 0.0)
            fn = lam[:, None] * no
            if self.mu > 0:
                # the tangential slip over the step after the normal correction
                vrel = v_trial[on] + dt_mid * fn * im - vt
                vtan = vrel - np.sum(vrel * no, axis=1)[:, None] * no
                with np.errstate(divide="ignore", invalid="ignore"):
                    ft = -np.where(im > 0, vtan / (dt_mid * im), 0.0)
                fn = fn + stick_slip(ft, no, self.mu * lam)
            fc[on] = fn
            f[nodes] += fc
            a[nodes] += fc * inv_mass[nodes]
        self.force_on_tool = self.force_on_tool - fc.sum(axis=0)
