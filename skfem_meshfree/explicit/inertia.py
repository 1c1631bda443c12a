"""The mass of an explicit model: row-sum lumped (eq. 19) or consistent (eq. 12).

Both come from the zones' point tables, :math:`M_{IJ} = \\sum_g \\rho\\,s\\,
\\Psi_I(X_g) \\Psi_J(X_g)\\, dx_g` (s the mass scale); the lumped mass is its
row sum.  Accelerations are solved on the free DOFs only (active and not
prescribed); prescribed and inactive DOFs get zero.
"""
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.linalg import splu

__all__ = ["Mass"]


class Mass:
    """Lumped or consistent mass over the nodes of point ``tables``.

    Parameters
    ----------
    tables : list of PointTable
    densities : list of float
        One per table.
    mass_scale : float
    kind : {"lumped", "consistent"}
    nnodes, dim : int

    Attributes
    ----------
    lumped : ndarray, (nnodes,)
        Row-sum lumped mass.
    consistent : csr_matrix or None
        The consistent mass (``kind="consistent"`` only).
    active : ndarray of bool, (nnodes,)
        Nodes of some table.
    added_mass : float
        The mass ``mass_scale`` adds.
    """

    def __init__(self, tables, densities, mass_scale, kind, nnodes, dim):
        self.kind, self.nnodes, self.dim = kind, nnodes, dim
        m = np.zeros(nnodes)
        Mc = csr_matrix((nnodes, nnodes))
        for t, rho in zip(tables, densities):
            w = rho * mass_scale * t.dx
            rows = np.repeat(np.arange(t.npoints), np.diff(t.ptr))
            m += np.bincount(t.nodes, weights=t.val * w[rows], minlength=nnodes)
            if kind == "consistent":
                V = csr_matrix((t.val, t.nodes, t.ptr), shape=(t.npoints, nnodes))
                Mc = Mc + (V.T.multiply(w[None, :]) @ V).tocsr()
        self.active = np.zeros(nnodes, dtype=bool)
        for t in tables:
            self.active[t.nodes] = True
        bad = np.nonzero(self.active & ~(m > 0))[0]
        if len(bad):
            raise ValueError(
                f"the row-sum lumped mass is not positive at {len(bad)} node(s), e.g. "
                f"node {bad[0]} (mass {m[bad[0]]:.3g}); a meshfree support that is too "
                "small or too large makes some integrals of shape functions "
                "non-positive: use support 1.5-2.5 (order 1) or mass='consistent'.")
        self.lumped = m
        self.added_mass = (mass_scale - 1.0) * m.sum() / mass_scale
        self.consistent = Mc.tocsr() if kind == "consistent" else None
        self._factors = {}
        self._inverse = None
        self._inverse_key = None

    def inverse(self, fixed):
        """The lumped inverse mass (nnodes, dim), zero on ``fixed`` and inactive
        DOFs, cached while ``fixed`` stays the same; ``None`` for the
        consistent mass."""
        if self.kind != "lumped":
            return None
        if self._inverse is None or self._inverse_key != fixed.tobytes():
            inv = np.zeros((self.nnodes, self.dim))
            inv[self.active] = 1.0 / self.lumped[self.active, None]
            inv[fixed] = 0.0
            self._inverse, self._inverse_key = inv, fixed.tobytes()
        return self._inverse

    def solve(self, r, fixed):
        """Accelerations of the free DOFs from the residual r (nnodes, dim) with
        the consistent mass (one factorization per component and set of fixed
        DOFs, kept); zero on ``fixed`` and inactive DOFs."""
        a = np.zeros_like(r)
        for c in range(self.dim):
            free = self.active & ~fixed[:, c]
            key = (c, free.tobytes())
            lu = self._factors.get(key)
            if lu is None:
                lu = self._factors[key] = (splu(self.consistent[free][:, free].tocsc()), free)
            a[lu[1], c] = lu[0].solve(r[lu[1], c])
        return a

    def accelerations(self, f_int, f_ext, f_contact, fixed, loads, contacts):
        """:math:`M^{-1}(f_{ext} + f_{contact} - f_{int})` on free DOFs, zero on
        prescribed and inactive ones (``loads``, ``contacts``: whether the model
        has any, so that zero terms cost nothing)."""
        if self.kind == "lumped":
            inv = self.inverse(fixed)
            a = f_ext - f_int if loads else -f_int
            if contacts:
                a += f_contact
            a *= inv
            return a
        return self.solve(f_ext + f_contact - f_int, fixed)

    def reactions(self, fix, a, a_fix, f_int, f_ext, f_contact):
        """Force the prescribed flat DOFs ``fix`` need: :math:`(M a)_c +
        f_{int} - f_{ext} - f_{contact}` with their prescribed accelerations
        ``a_fix``."""
        if len(fix) == 0:
            return np.zeros(0)
        if self.kind == "lumped":
            ma = self.lumped[fix // self.dim] * a_fix
        else:
            af = a.copy()
            af.reshape(-1)[fix] = a_fix
            ma = (self.consistent @ af).reshape(-1)[fix]
        return (ma + f_int.reshape(-1)[fix] - f_ext.reshape(-1)[fix]
                - f_contact.reshape(-1)[fix])

    def times(self, a):
        """:math:`M a` of an (nnodes, dim) array."""
        if self.kind == "lumped":
            return self.lumped[:, None] * a
        return self.consistent @ a

    def on_free(self, free):
        """``(apply, solve)``: :math:`M v` and :math:`M^{-1} v` for vectors of
        the free DOFs (``free``, (nnodes, dim) bool), as the stable-step
        estimate needs them."""
        if self.kind == "lumped":
            mf = np.broadcast_to(self.lumped[:, None], free.shape)[free]

            def apply(v):
                return mf * v

            def solve(v):
                return v / mf
            return apply, solve

        def apply(v):
            vv = np.zeros((self.nnodes, self.dim))
            vv[free] = v
            return (self.consistent @ vv)[free]

        def solve(v):
            vv = np.zeros((self.nnodes, self.dim))
            vv[free] = v
            return self.solve(vv, ~free | ~self.active[:, None])[free]
        return apply, solve
