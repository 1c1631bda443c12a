"""What the contact methods share (explicit/contact/base.py and the name
table): validation, the model's read-only view, node sizes and areas, the
return map, contact points."""

import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import LinearElastic, Model, RigidPlane
from skfem_meshfree.explicit.contact import (
    CONTACT_METHODS,
    METHODS,
    Contact,
    ContactMethod,
    ContactView,
    KinematicContact,
    PenaltyContact,
    SegmentContact,
    contact_method,
)
from skfem_meshfree.explicit.contact.base import node_size_and_area, stick_slip

from .contact_cases import Q1, bottom_face_model


def _square(n=3, **kw):
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, n), np.linspace(0, 1, n))
    return m, Model([skfem.Basis(m, Q1)], material=LinearElastic(1.0, 0.3), density=1.0, **kw)


def test_contact_nodes_on_the_boundary_particles_included():
    """Contact nodes must lie on the mesh boundary; particles there are taken
    (through the nodal rows of A, tests/explicit/test_contact_particles.py)
    unless a subclass overrides force() (it would add to f[nodes] directly)."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 7), np.linspace(0, 1, 7))
    mf = MeshfreeBasis(m, Q1, support=2.0, boundary=lambda x: x[1] == 0.0)
    md = Model([mf], material=LinearElastic(1.0, 0.3), density=1.0)
    inner = np.setdiff1d(mf.particles, m.boundary_nodes())[:3]
    with pytest.raises(ValueError, match="not on the boundary"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), inner)
    top = np.flatnonzero(m.p[1] == 1.0)
    assert md.particle_mask[top].any()
    ct = md.add_contact(RigidPlane([0, 1], [0, -1]), top, name="top")
    assert ct.nodal_rows is not None and ct.nodal_rows.shape[0] == len(top)
    bottom = md.add_contact(RigidPlane([0, 0], [0, 1]), mf.selected_nodes, name="bottom")
    assert bottom.nodal_rows is None  # FE-type nodes only: identity rows, not formed

    class OwnForce(PenaltyContact):
        def force(self, d, t, dt, f):
            f[self.nodes] += 1.0
    with pytest.raises(ValueError, match="overrides force"):
        OwnForce(ContactView.of(md), RigidPlane([0, 1], [0, -1]), top, 0.0, None, "c")
    OwnForce(ContactView.of(md), RigidPlane([0, 0], [0, 1]), mf.selected_nodes, 0.0, None, "c")
    with pytest.raises(ValueError, match="exists already"):
        md.add_contact(RigidPlane([0, 0], [0, 1]), mf.fe_nodes, name="top")


@pytest.mark.parametrize("bad, match", [
    (dict(friction=-0.1), "friction"), (dict(penalty=0.0), "penalty"),
    (dict(method="lagrange"), "method='lagrange'; use 'penalty'"),
    (dict(method="constraint", penalty=1.0), "has no penalty"),
    (dict(facet_points=3), "facet_points is for method='segment'"),
    (dict(method="segment", facet_points=0), "facet_points=0 must be an integer"),
    (dict(method="segment", facet_points=2.5), "facet_points=2.5 must be an integer"),
])
def test_contact_bad_parameters(bad, match):
    m, md = _square()
    with pytest.raises(ValueError, match=match):
        md.add_contact(RigidPlane([0, 0], [0, 1]), [0, 1], **bad)


def test_contact_bad_nodes_and_tool():
    m, md = _square()
    view = ContactView.of(md)
    plane = RigidPlane([0, 0], [0, 1])
    for nodes, match in (([], "no nodes given"), ([0, 99], r"must lie in \[0, 9\)")):
        with pytest.raises(ValueError, match=match):
            PenaltyContact(view, plane, nodes, 0.0, None, "c")
    with pytest.raises(ValueError, match="is a 3D tool, the model is 2D"):
        PenaltyContact(view, RigidPlane([0, 0, 0], [0, 0, 1]), [0, 1], 0.0, None, "c")


def test_the_name_table():
    assert METHODS == ("penalty", "segment", "constraint") == tuple(CONTACT_METHODS)
    assert contact_method("penalty") is PenaltyContact
    assert contact_method("segment") is SegmentContact
    assert contact_method("constraint") is KinematicContact
    for name, cls in CONTACT_METHODS.items():
        assert issubclass(cls, ContactMethod) and cls.method == name
        assert cls.kinematic == (name == "constraint")
    with pytest.raises(ValueError, match=r"method=\['penalty'\]; use 'penalty'"):
        contact_method(["penalty"])


def test_the_view_is_read_only_and_the_factory_is_deprecated():
    m, md = _square()
    view = ContactView.of(md)
    assert (view.dim, view.nnodes, view.mass_kind) == (2, 9, "lumped")
    assert view.wave_modulus == md.materials[0].lam + 2 * md.materials[0].mu
    assert view.cell_volume.sum() == pytest.approx(1.0)
    for a in (view.is_particle, view.active, view.cell_volume):
        assert not a.flags.writeable
    with pytest.raises(AttributeError):
        view.dim = 3
    with pytest.warns(DeprecationWarning, match="Contact"):
        ct = Contact(md, RigidPlane([0, 0], [0, 1]), [0, 1, 2], 0.0, None, "c")
    assert isinstance(ct, PenaltyContact)
    # every method class is a Contact, as the one class of that name was
    md.add_contact(RigidPlane([0, -1], [0, 1]), [0, 1, 2], method="segment", name="s")
    assert all(isinstance(c, Contact) for c in md.contacts) and isinstance(ct, Contact)
    assert issubclass(KinematicContact, Contact) and not isinstance(md, Contact)
    with pytest.warns(DeprecationWarning, match="Contact"):
        with pytest.raises(ValueError, match="method='x'"):
            Contact(md, RigidPlane([0, 0], [0, 1]), [0, 1, 2], 0.0, None, "c", method="x")


def test_node_sizes_and_areas():
    """h: the mean size of a node's elements; A: half of each of its
    contact facets (a corner node of the face: one half)."""
    m, md, bot = bottom_face_model([0.0, 0.1, 0.35, 0.45, 1.0])
    h, a = node_size_and_area(ContactView.of(md), np.sort(bot))
    x = m.p[0, np.sort(bot)]
    order = np.argsort(x)
    assert np.allclose(a[order], [0.05, 0.175, 0.175, 0.325, 0.275])
    assert np.allclose(h[order][0], np.sqrt(0.1 * 0.25))


def test_stick_slip_projects_and_caps():
    """The return map: onto the tangent plane, then capped at lim."""
    n = np.array([[0.0, 1.0], [0.0, 1.0]])
    ft = np.array([[0.5, 3.0], [-4.0, 1.0]])
    out = stick_slip(ft, n, np.array([1.0, 1.0]))
    assert out is ft
    assert np.allclose(out, [[0.5, 0.0], [-1.0, 0.0]])


def test_contact_points_are_the_nodes():
    m, md, bot = bottom_face_model([0.0, 0.5, 1.0])
    nod = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, name="nodal")
    d = np.zeros((md.nnodes, 2))
    d[:, 1] = 0.1
    assert np.allclose(nod.contact_points(d), m.p[:, nod.nodes].T + [0, 0.1])
    assert np.array_equal(nod.contact_points(), m.p[:, nod.nodes].T)
    nod.force(d, 0.0, 0.0, np.zeros_like(d))
    assert np.array_equal(nod.contact_points(), nod.contact_points(d))


def test_fixed_springs_need_no_reestimate():
    m, md, bot = bottom_face_model([0.0, 0.5, 1.0])
    ct = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, name="nodal")
    assert not ct.needs_reestimate() and not ct.stiffened()
    v = np.ones((md.nnodes, 2))
    out = ct.stiffness_times(np.zeros_like(v), v)
    assert np.array_equal(out[ct.nodes], np.c_[ct.k, ct.k])


def test_the_old_call_forms_warn_and_agree():
    """add_force(model, ...), add_constraint(model, ...) and
    stiffness_times(model, v) of the old Contact class: deprecated, the same
    numbers as force, correct and stiffness_times + estimated."""
    m, md, bot = bottom_face_model(np.linspace(0.0, 1.0, 5))
    tool = RigidPlane([0.0, 1e-3], [0.0, 1.0])
    new, old = (md.add_contact(tool, bot, name=n, method="segment") for n in ("a", "b"))
    md.d[:, 0] = 0.5 * m.p[0]
    f_new, f_old = np.zeros((md.nnodes, 2)), np.zeros((md.nnodes, 2))
    new.force(md.d, 0.0, 0.0, f_new)
    with pytest.warns(DeprecationWarning, match="add_force"):
        old.add_force(md, 0.0, 0.0, f_old)
    assert np.array_equal(f_new, f_old)
    v = np.ones((md.nnodes, 2))
    out = new.stiffness_times(md.d, v)
    new.estimated(md.d)
    with pytest.warns(DeprecationWarning, match="stiffness_times"):
        assert np.array_equal(old.stiffness_times(md, v), out)
    assert np.array_equal(old.k_estimated, new.k_estimated)
    wall = md.add_contact(tool, bot, name="w", method="constraint")
    a, vh = np.zeros((md.nnodes, 2)), np.full((md.nnodes, 2), -0.01)
    with pytest.warns(DeprecationWarning, match="add_constraint"):
        wall.add_constraint(md, 0.0, vh, a, 1.0, 1.0, f_old, np.ones((md.nnodes, 2)))
    assert wall.touching == len(bot)


def test_a_forked_estimate_leaves_the_springs_of_record():
    """A fork's stable-step estimate changes neither the run's warm start nor the
    contacts' springs of record; the model's own estimate records them."""
    m, md, bot = bottom_face_model(np.linspace(0, 1, 5))
    ct = md.add_contact(RigidPlane([0, 0], [0, 1]), bot, method="segment")
    md.d[bot, 0] = 0.3 * m.p[0, bot]  # stretch the facets: springs grow
    before = ct.k_estimated.copy()
    md.stable_step.fork().estimate(md.d, md.fixed)
    assert np.array_equal(ct.k_estimated, before)
    md.stable_time_step()
    assert np.array_equal(ct.k_estimated, ct.springs(md.d)) and \
        not np.array_equal(ct.k_estimated, before)
