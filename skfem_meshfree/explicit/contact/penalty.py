r"""``method="penalty"``: penalty springs at the nodes with Coulomb friction.

Normal force :math:`f_n = k_I \max(-g, 0)\, n`, :math:`k_I = \beta (\lambda +
2\mu) A_I / h_I` (default :math:`\beta = 0.1`); tangential force by a
regularized stick law with a return map for slip: trial :math:`f_t^{tr} = f_t
- k_I \Delta u_t` (the node's tangential motion relative to the tool over the
step), kept if :math:`|f_t^{tr}| \le \mu |f_n|` (stick), else scaled back to
:math:`\mu |f_n|` (slip).  See docs/design.md for the design.
"""
import numpy as np

from .base import ContactMethod, penalty_factor, stick_slip

__all__ = ["PenaltyContact"]


class PenaltyContact(ContactMethod):
    """Penalty springs :math:`k_I = \\beta (\\lambda + 2\\mu) A_I / h_I` at
    the nodes, with the stick/slip friction of the module doc; ``ft``
    (nodes, dim) the tangential forces of the last step."""

    method = "penalty"

    def __init__(self, view, tool, nodes, friction, penalty, name, facet_points=None):
        super().__init__(view, tool, nodes, friction, penalty, name, facet_points)
        self.ft = np.zeros((len(self.nodes), view.dim))  # tangential forces
        self.x_prev = None  # the nodes' positions at the last step

    def _setup(self, view, penalty, facet_points):
        beta = penalty_factor(penalty)
        return beta, beta * view.wave_modulus * self.area / self.h

    def _force(self, x, t, dt):
        """The springs' forces (nodes, dim) at node positions x, the tool at
        t; updates the friction state (once per step)."""
        n, pen, on = self._nodal_gap(x)
        fn = (self.k * pen)[:, None] * n
        if self.x_prev is None:  # no slip before the first call
            self.x_prev = x.copy()
            self.tool_prev = self.tool.offset.copy()
        du = (x - self.x_prev) - (self.tool.offset - self.tool_prev)
        self.x_prev = x.copy()
        self.tool_prev = self.tool.offset.copy()
        if self.mu > 0:
            ft = stick_slip(self.ft - (du * self.k[:, None]), n, self.mu * self.k * pen)
            ft[~on] = 0.0
            self.ft = ft
        else:
            ft = 0.0
        fc = fn + ft
        self.force_on_tool = -fc.sum(axis=0)
        return fc
