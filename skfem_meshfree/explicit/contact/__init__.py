r"""Rigid tools and contact with Coulomb friction: penalty springs at the
nodes (``"penalty"``), the penalty pressure integrated over the contact facets
(``"segment"``, 2D) or kinematic (``"constraint"``, lumped mass).

A tool (:mod:`.tools`) is a rigid surface translating with ``velocity(t)``;
its ``gap(x)`` gives the signed distance (negative: penetration) and the unit
normals out of the tool.  Contact acts on boundary nodes at their nodal
positions: at FE-type nodes (with ``boundary="fe"`` every meshfree-zone
boundary node is one) the coefficients are the nodal values; at particles
(``boundary="interface"`` or a node selection) the values are
:math:`\hat u_c = A_c d` and the forces act on the coefficients as
:math:`A_c^T f_c`, the transformation method (:mod:`.base`).  A method
(:class:`ContactMethod`) is built from a
read-only :class:`ContactView` of the model and gets plain arrays per call:
``force(d, t, dt, f)`` once per step, ``correct(...)`` for the kinematic one,
``stiffness_times(d, v)`` and ``estimated(d)`` for the stable step.  Its
forces enter the energy balance as contact work.  The design and its limits:
docs/design.md.
"""
import warnings

from .base import ContactMethod, ContactView
from .kinematic import KinematicContact
from .penalty import PenaltyContact
from .segment import FACET_POINTS, SegmentContact
from .tools import (
    RigidCircle,
    RigidCylinder,
    RigidPlane,
    RigidPolyline,
    RigidSphere,
    RigidTool,
)

__all__ = ["RigidPlane", "RigidCircle", "RigidSphere", "RigidCylinder", "RigidPolyline",
           "RigidTool", "ContactView", "ContactMethod", "PenaltyContact", "SegmentContact",
           "KinematicContact", "CONTACT_METHODS", "METHODS", "FACET_POINTS", "contact_method",
           "Contact"]

# the tools' public home (their repr and pickles name the package, as before)
for _tool in (RigidTool, RigidPlane, RigidCircle, RigidSphere, RigidCylinder, RigidPolyline):
    _tool.__module__ = __name__
del _tool

#: The contact methods by the name ``Model.add_contact(method=...)`` takes.
CONTACT_METHODS = {"penalty": PenaltyContact, "segment": SegmentContact,
                   "constraint": KinematicContact}

METHODS = tuple(CONTACT_METHODS)


def contact_method(name):
    """The contact method class of ``name`` (a key of :data:`CONTACT_METHODS`)."""
    cls = CONTACT_METHODS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValueError(f"add_contact: method={name!r}; use 'penalty' (springs at "
                         "the nodes), 'segment' (penalty pressure integrated over the "
                         "contact facets) or 'constraint' (kinematic: the nodes are put "
                         "on the tool).")
    return cls


class _ContactType(type):
    """``Contact(model, ...)`` builds the method's class; every contact method is
    an instance of ``Contact``."""

    def __instancecheck__(cls, obj):
        return isinstance(obj, ContactMethod)

    def __subclasscheck__(cls, sub):
        return issubclass(sub, ContactMethod)

    def __call__(cls, model, tool, nodes, friction, penalty, name, method="penalty",
                 facet_points=None):
        warnings.warn("Contact(model, ...) is deprecated; use contact_method(method)"
                      "(ContactView.of(model), ...).", DeprecationWarning, stacklevel=2)
        ct = contact_method(method)(ContactView.of(model), tool, nodes, friction, penalty,
                                    name, facet_points)
        ct.estimated(model.d)
        return ct


class Contact(metaclass=_ContactType):
    """Deprecated, kept for one release: ``Contact(model, tool, nodes, friction,
    penalty, name, method="penalty", facet_points=None)`` is
    ``contact_method(method)(ContactView.of(model), tool, nodes, friction, penalty,
    name, facet_points)``, its springs taken at the model's displacements.  Every
    contact method (:class:`ContactMethod`) is an instance of it."""
