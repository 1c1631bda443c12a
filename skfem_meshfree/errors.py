"""Every public error and warning of the package.

Each keeps the builtin base it had (so ``except ValueError`` keeps working)
and adds one of two common bases, so that a script can catch anything the
package raises with ``except MeshfreeError`` and filter every warning of it
with ``warnings.simplefilter("ignore", MeshfreeWarning)``.

The explicit solver's run-time failures (``SimulationError`` and its
subclasses) live in :mod:`skfem_meshfree.explicit.errors`; they derive from
:class:`MeshfreeError` too.
"""

__all__ = ["MeshfreeError", "MeshfreeWarning", "InvalidMeshError", "InconsistentMomentError",
           "SupportTooLargeError", "MeshfreeDerivativeError", "SolverError",
           "NonBilinearFormWarning", "Order2BoundaryWarning", "InterfaceOrderWarning",
           "SupportOverlapWarning", "ScikitFemMismatchWarning"]


class MeshfreeError(Exception):
    """Base of every error the package raises on purpose."""


class MeshfreeWarning(UserWarning):
    """Base of every warning the package issues."""


class InvalidMeshError(MeshfreeError, ValueError):
    """The mesh of a meshfree zone cannot carry shape functions: non-finite
    coordinates, coincident nodes, or zero-measure or tangled elements."""


class InconsistentMomentError(MeshfreeError, ValueError):
    """The reproducing conditions have no solution at some point."""


class SupportTooLargeError(MeshfreeError, ValueError):
    """The neighbour lists of the requested support would not fit in memory.

    ``estimate`` (bytes), ``pairs`` (point-particle pairs) and ``limit``
    (bytes) hold the figures of the message.
    """

    def __init__(self, message, estimate=None, pairs=None, limit=None):
        super().__init__(message)
        self.estimate, self.pairs, self.limit = estimate, pairs, limit


class MeshfreeDerivativeError(MeshfreeError, NotImplementedError):
    """A form reads derivatives that a MeshfreeBasis does not provide.

    Meshfree bases give values and first derivatives (``u``, ``grad(u)`` and
    what :mod:`skfem.helpers` builds from them); no second or higher
    derivatives (``hess``/``dd``, ``grad3``, ...).
    """


class SolverError(MeshfreeError, RuntimeError):
    """An iterative solve did not converge; ``residual`` and ``iterations`` say
    how far it got."""

    def __init__(self, message, residual=None, iterations=None):
        super().__init__(message)
        self.residual, self.iterations = residual, iterations


class NonBilinearFormWarning(MeshfreeWarning):
    """A form assembled on a MeshfreeBasis is not bilinear in ``(u, v)``.

    The fast path would give a different matrix, so scikit-fem's generic path
    (one form call per pair of local functions, slow) assembles it.
    """


class Order2BoundaryWarning(MeshfreeWarning):
    """n = 2 particle functions do not vanish on the boundary.

    Silence it with ``warnings.simplefilter("ignore", Order2BoundaryWarning)``
    once boundary terms go through :class:`~skfem_meshfree.MeshfreeFacetBasis`.
    """


class InterfaceOrderWarning(MeshfreeWarning):
    """Order n above the FE order 1 with FE nodes on an interface: the field is
    discontinuous across the FE/meshfree interface (paper, "Comment").

    A ``UserWarning``, so existing filters keep working; silence it alone with
    ``warnings.simplefilter("ignore", InterfaceOrderWarning)``.
    """


class SupportOverlapWarning(MeshfreeWarning):
    """The supports span so many node rows that the stiffness is likely nearly
    singular: solvers slow down or fail.

    The message names a support (and ``support_shape="directional"`` where
    the cells are stretched) that would fit.  Silence it alone with
    ``warnings.simplefilter("ignore", SupportOverlapWarning)``.
    """


class ScikitFemMismatchWarning(MeshfreeWarning):
    """The installed scikit-fem is not the one the assembly hooks are written
    for (see :mod:`skfem_meshfree._skfem_hooks`): they are not installed, and
    ``asm`` on a meshfree basis takes scikit-fem's generic, slower path."""


# -- the explicit API's input checks (skfem_meshfree.explicit.inputs) ----------

class InputValueError(MeshfreeError, ValueError):
    """An argument of the explicit API has a value that cannot work: out of its
    range, of the wrong shape or length, not finite, a DOF out of range or
    prescribed twice, zones that overlap or leave the body in pieces.  The
    message names the argument, what it got and what would work."""


class InputTypeError(MeshfreeError, TypeError):
    """An argument of the explicit API is of a type that cannot work: a string
    or ``None`` where a number is wanted, floats where DOF indices are, a list
    where a dict is, a value where a function of time is."""


class IncompleteRunError(MeshfreeError, RuntimeError):
    """``Model.run`` refuses to continue from a run that stopped part-way
    through a step (interrupted, or stopped by an error after its time had
    advanced): the model's time, displacements, velocities and history are
    not of one instant.  Build the model again to run it further."""


class UnusedElementsWarning(MeshfreeWarning):
    """Some elements of the mesh are in no basis of an explicit ``Model``: the
    body has no mass or stiffness there.  Silence it with
    ``Model(..., allow_unused_elements=True)`` where the gap is meant."""


class UnmergedNodesWarning(MeshfreeWarning):
    """Two nodes of an FE zone lie at one place: an unmerged seam, a crack the
    two sides do not feel across (``mesh.remove_duplicate_nodes()`` merges
    them; a crack that is meant can stay)."""


class InitialPenetrationWarning(MeshfreeWarning):
    """A rigid tool of ``add_contact`` starts inside the body, by less than a
    tenth of a node's size (deeper is refused): the contact force at t = 0
    pushes those nodes out, work the problem may not mean."""


__all__ += ["InputValueError", "InputTypeError", "IncompleteRunError",
            "UnusedElementsWarning", "UnmergedNodesWarning", "InitialPenetrationWarning"]
