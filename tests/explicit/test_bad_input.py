"""Bad inputs to the explicit API (explicit/inputs.py, explicit/model_checks.py):
every case gets the exact error class and a key phrase of its message, or the
right answer; none comes back silent, unclear or hangs.

One test per class of bad input (or a parametrized family of one class).
Each case is small (a few elements, a few steps): the whole module runs in
a few seconds.
"""
import inspect
import re
import warnings

import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeError
from skfem_meshfree.errors import (
    IncompleteRunError,
    InitialPenetrationWarning,
    InputTypeError,
    InputValueError,
    InvalidMeshError,
    UnmergedNodesWarning,
    UnusedElementsWarning,
)
from skfem_meshfree.explicit import (
    J2Plasticity,
    LinearElastic,
    Material,
    Model,
    RigidCircle,
    RigidPlane,
    RigidPolyline,
    SimulationError,
    smooth_ramp,
)
from skfem_meshfree.explicit.inputs import RUN

from .common import vec

ELASTIC = LinearElastic(1.0, 0.3)


def strip(nx=4, ny=1):
    """A strip [0, nx] x [0, ny] of unit quadrilaterals."""
    return skfem.MeshQuad.init_tensor(np.arange(nx + 1.0), np.arange(ny + 1.0))


def model(m=None, **kw):
    m = strip() if m is None else m
    b = skfem.Basis(m, vec("quad"), intorder=3, **kw)
    return Model([b], material=ELASTIC, density=1.0), b


def left(b):
    return b.get_dofs(lambda x: x[0] == 0.0).all()


# -- zones: overlap, gaps, the FE zones' meshes ------------------------------------

def test_overlapping_bases_are_refused():
    """Otherwise the overlap's mass and stiffness would count twice."""
    m = strip()
    a = skfem.Basis(m, vec("quad"), intorder=3)
    b = skfem.Basis(m, vec("quad"), intorder=3, elements=np.array([2, 3]))
    with pytest.raises(InputValueError, match=r"bases\[0\] and bases\[1\] share element 2 "
                                              r"\(2 shared element\(s\)"):
        Model([a, b], material=ELASTIC, density=1.0)


def test_elements_in_no_basis_warn_naming_how_many_and_where():
    with pytest.warns(UnusedElementsWarning, match=r"1 of the mesh's 4 elements are in no "
                                                   r"basis \(e\.g\. element 3, centroid x = "
                                                   r"\[3\.5 0\.5\]\)"):
        model(elements=np.array([0, 1, 2]))


def test_elements_that_cut_the_body_in_two_are_refused_unless_allowed():
    """Otherwise the body would silently lose the elements' mass and fall apart."""
    with pytest.raises(InputValueError, match="without them the body falls into 2 pieces "
                                              r"\(the mesh has 1\).*allow_unused_elements=True"):
        model(elements=np.array([0, 1, 3]))
    m = strip()
    b = skfem.Basis(m, vec("quad"), intorder=3, elements=np.array([0, 1, 3]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnusedElementsWarning)
        md = Model([b], material=ELASTIC, density=1.0, allow_unused_elements=True)
    assert md.lumped.sum() == pytest.approx(3.0)


def _one_quad(p, t=(0, 1, 2, 3)):
    return skfem.MeshQuad(np.array(p, dtype=float).T, np.array(t)[:, None])


@pytest.mark.parametrize("p, t, phrase", [
    ([(0, 0), (1, 0), (1, 1), (0, 1)], (0, 1, 3, 2), "is tangled"),     # a bow-tie
    ([(0, 0), (1, 0), (0.3, 0.3), (0, 1)], (0, 1, 2, 3), "<= 0 at node 2"),  # reflex corner
    ([(0, 0), (1, 0), (2, 0), (1, 1)], (0, 1, 2, 3), "<= 0 at node 1"),  # a 180° corner
])
def test_tangled_fe_elements_are_refused(p, t, phrase):
    """A tangled element would run as it is.  (A zero-area element: scikit-fem's
    Basis refuses it.)"""
    b = skfem.Basis(_one_quad(p, t), vec("quad"), intorder=3)
    with pytest.raises(InvalidMeshError, match=re.escape(phrase)):
        Model([b], material=ELASTIC, density=1.0)


def test_a_triangle_folded_over_its_neighbour_is_refused():
    m = skfem.MeshTri(np.array([[0.0, 1.0, 0.0, 0.3], [0.0, 0.0, 1.0, 0.3]]),
                      np.array([[0, 1, 2], [1, 2, 3]]).T)
    b = skfem.Basis(m, vec("tri"), intorder=2)
    with pytest.raises(InvalidMeshError, match="lie on the same side of their shared facet"):
        Model([b], material=ELASTIC, density=1.0)


def test_unmerged_nodes_in_an_fe_zone_warn():
    """An unmerged seam is a hidden crack (a fixed end's reaction would be 0)."""
    p = np.array([[0, 1, 1, 0, 1, 2, 2, 1], [0, 0, 1, 1, 0, 0, 1, 1]], dtype=float)
    m = skfem.MeshQuad(p, np.array([[0, 1, 2, 3], [4, 5, 6, 7]]).T)
    with pytest.warns(UnmergedNodesWarning, match=r"2 pair\(s\) of nodes of the zones lie at "
                                                  r"one place, e\.g\. nodes 1 and 4"):
        model(m)


# -- fix ---------------------------------------------------------------------------

def test_fix_takes_a_boolean_mask_as_a_mask():
    """A mask is not read as the DOFs 0 and 1."""
    md, b = model()
    mask = np.zeros(md.N, dtype=bool)
    mask[left(b)] = True
    md.fix(mask, displacement=0.0)
    ref, _ = model()
    ref.fix(left(b), displacement=0.0)
    np.testing.assert_array_equal(md.fixed, ref.fixed)
    with pytest.raises(InputValueError, match=r"a boolean mask needs one entry per DOF \(20\)"):
        md.fix(np.ones(md.nnodes, dtype=bool), velocity=0.0)


@pytest.mark.parametrize("dofs, cls, phrase", [
    (np.array([0.0, 1.7]), InputTypeError, "DOF indices must be integers, got float64"),
    ([0, 1.5], InputTypeError, "DOF indices must be integers"),
    ("left", InputTypeError, "fix: dofs='left' is a name, not DOFs"),
    ([20], InputValueError, "DOF 20 is out of range"),
    (np.array([], dtype=int), InputValueError, "selects no DOF"),
])
def test_fix_refuses_what_is_not_dofs(dofs, cls, phrase):
    md, _ = model()
    with pytest.raises(cls, match=re.escape(phrase)):
        md.fix(dofs, displacement=0.0)


def test_per_dof_values_pair_with_the_dofs_as_given():
    """Values are not paired with the DOFs sorted."""
    md, _ = model()
    md.fix([5, 1, 3], displacement=[0.5, 0.1, 0.3])
    u = md.to_vector(md.d)
    assert (u[5], u[1], u[3]) == (0.5, 0.1, 0.3)
    md.fix([7, 7, 9], velocity=0.0)  # one number for all: a repeat is taken once
    assert md.prescribed[-1].node.size == 2
    with pytest.raises(InputValueError, match="DOF 11 is listed 2 times"):
        md.fix([11, 11], displacement=[0.0, 1.0])


@pytest.mark.parametrize("kw, cls, phrase", [
    (dict(displacement=[0.0, 1.0]), InputValueError, "2 value(s) of shape (2,) for 4 DOFs"),
    (dict(displacement=np.nan), InputValueError, "nan"),
    (dict(velocity=[0.0, np.inf, 0.0, 0.0]), InputValueError, "inf at entry 1"),
    (dict(displacement="0"), InputTypeError, "real numbers wanted"),
    (dict(velocity=lambda t: np.zeros(3)), InputValueError, "returned shape (3,) at t = 0"),
    (dict(velocity=lambda t: np.nan), InputValueError, "returned a non-finite value"),
    (dict(displacement=0.0, velocity=0.0), InputValueError, "exactly one of"),
])
def test_fix_refuses_bad_values_where_they_enter(kw, cls, phrase):
    md, b = model()
    with pytest.raises(cls, match=re.escape(phrase)):
        md.fix(left(b), **kw)


def test_conflicting_fix_calls_are_refused():
    """Two prescriptions of one DOF would both act, and book the reaction work twice."""
    md, b = model()
    md.fix(left(b), displacement=0.0)
    with pytest.raises(InputValueError, match=r"DOF \d+ \(node 0, component 0\) is prescribed "
                                              r"already, by fix call 1 \(displacement"):
        md.fix(b.nodal_dofs[0], velocity=1.0)
    md.fix(b.nodal_dofs[0, -1:], velocity=1.0)  # another DOF: fine
    with pytest.raises(InputValueError, match="with another value or kind"):
        md.fix(left(b), displacement=0.5)


def test_the_same_prescription_twice_is_taken_once():
    """A corner fixed through both of its edges (the same constant value and
    kind): the later call leaves the DOF to the earlier one, so the DOF is
    prescribed once and its reaction work booked once."""
    md, b = model()
    md.fix(left(b), displacement=0.0)
    both = np.concatenate([left(b), b.nodal_dofs[0, -1:]])
    md.fix(both, displacement=0.0)
    assert sum(len(pr.node) for pr in md.prescribed) == len(left(b)) + 1
    md.fix(left(b), displacement=0.0)  # nothing new: an empty prescription
    assert sum(len(pr.node) for pr in md.prescribed) == len(left(b)) + 1
    vals = np.arange(len(left(b)), dtype=float)
    md2, b2 = model()
    md2.fix(left(b2), displacement=vals)
    md2.fix(left(b2)[::-1], displacement=vals[::-1])  # the same values, DOF by DOF
    with pytest.raises(InputValueError, match="with another value or kind"):
        md2.fix(left(b2), displacement=vals[::-1] + 1.0)


# -- loads, initial state ------------------------------------------------------------

def test_initial_velocity_in_scikit_fems_nodal_layout():
    """(dim, nnodes) is not flattened in the wrong order."""
    md, b = model()
    v = np.zeros(md.N)
    v[b.nodal_dofs[0]] = np.arange(md.nnodes)
    md.set_initial_velocity(v[b.nodal_dofs])  # (dim, nnodes), as u[basis.nodal_dofs]
    np.testing.assert_array_equal(md.to_vector(md.vel), v)
    md.set_initial_velocity(v[b.nodal_dofs].T)  # (nnodes, dim)
    np.testing.assert_array_equal(md.to_vector(md.vel), v)
    with pytest.raises(InputValueError, match=r"got shape \(5, 4\)"):
        md.set_initial_velocity(np.zeros((5, 4)))
    v[b.nodal_dofs[1, 3]] = np.nan
    with pytest.raises(InputValueError, match=r"nan at DOF \d+ \(node 3, component 1\)"):
        md.set_initial_displacement(v)


@pytest.mark.parametrize("f, amp, cls, phrase", [
    ("nan", None, InputValueError, "add_force: f: nan at DOF 0 (node 0, component 0)"),
    ("short", None, InputValueError, "expected a vector of length N = 20"),
    ("ok", 2.0, InputTypeError, "add_force: amplitude=2.0 is not a function of time t"),
    ("ok", lambda t: np.ones(2), InputValueError, "returned shape (2,) at t = 0"),
    ("ok", lambda t: float("nan"), InputValueError, "returned a non-finite value at t = 0"),
    ("ok", lambda t: "1", InputValueError, "returned '1' at t = 0: not numbers"),
])
def test_add_force_refuses_bad_loads_where_they_enter(f, amp, cls, phrase):
    """A NaN at a fixed DOF would run to the end with NaN energies."""
    md, _ = model()
    load = {"nan": np.full(md.N, np.nan), "short": np.ones(md.N - 1), "ok": np.ones(md.N)}[f]
    with pytest.raises(cls, match=re.escape(phrase)):
        md.add_force(load, amplitude=amp)


@pytest.mark.parametrize("where", ["load", "motion", "tool"])
def test_an_input_that_turns_non_finite_during_a_run_is_named(where):
    """Named for what it is, not a later "det F <= 0 at element k"."""
    md, b = model()
    md.fix(left(b), displacement=0.0)

    def f(t):
        return (1e-3 if t == 0.0 else np.nan) * (np.ones(2) if where == "tool" else 1.0)
    if where == "load":
        md.add_force(np.ones(md.N), amplitude=f)
    elif where == "motion":
        md.fix(b.nodal_dofs[0, -1:], velocity=f)
    else:
        md.add_contact(RigidPlane([0.0, -1.0], [0.0, 1.0], velocity=f),
                       np.flatnonzero(md.mesh.p[1] == 0.0))
    name = {"load": "add_force: amplitude", "motion": r"fix\(\.\.\., velocity=\.\.\.\)",
            "tool": "RigidPlane: velocity"}[where]
    with pytest.raises(SimulationError, match=f"{name} returned a non-finite value") as err:
        md.run(1.0, progress=False)
    assert err.value.result is not None and err.value.time > 0


# -- contact -----------------------------------------------------------------------

def test_a_tool_that_starts_inside_the_body_is_refused():
    """A start 1.2 h inside the body is not accepted."""
    md, _ = model()
    bottom = np.flatnonzero(md.mesh.p[1] == 0.0)
    with pytest.raises(InputValueError, match=r"the RigidPlane starts inside the body at t = "
                                              r"0: node \d+ \(x = .*\) is 0\.6 deep"):
        md.add_contact(RigidPlane([0.0, 0.6], [0.0, 1.0]), bottom)
    with pytest.warns(InitialPenetrationWarning, match="1e-06 deep"):
        md.add_contact(RigidPlane([0.0, 1e-6], [0.0, 1.0]), bottom)
    md.add_contact(RigidPlane([0.0, 0.0], [0.0, 1.0]), bottom, name="touching")  # fine


def test_a_tool_velocity_returning_a_scalar_is_refused():
    """A scalar is not broadcast to every component."""
    with pytest.raises(InputValueError, match=r"RigidPlane: velocity returned shape \(\) "
                                              r"at t = 0.*a vector of 2 numbers"):
        RigidPlane([0.0, -1.0], [0.0, 1.0], velocity=lambda t: 1.0)


@pytest.mark.parametrize("kw, cls, phrase", [
    (dict(nodes=np.array([0.0, 1.0])), InputTypeError, "node indices must be integers"),
    (dict(friction="0.2"), InputTypeError, "friction='0.2': the Coulomb coefficient"),
    (dict(penalty=np.array([1.0, 2.0])), InputTypeError, "penalty=array([1., 2.])"),
    (dict(tool="plane"), InputTypeError, "tool='plane': give a rigid tool"),
])
def test_add_contact_refuses_bad_arguments(kw, cls, phrase):
    md, _ = model()
    args = dict(tool=RigidPlane([0.0, -1.0], [0.0, 1.0]), nodes=np.flatnonzero(md.mesh.p[1] == 0))
    args.update(kw)
    with pytest.raises(cls, match=re.escape(phrase)):
        md.add_contact(**args)


# -- Model arguments, materials ---------------------------------------------------------

@pytest.mark.parametrize("kw, cls, phrase", [
    (dict(density=np.array([1.0, 2.0])), InputTypeError, "density=array([1., 2.]): the density "
                                                          "must be a real number"),
    (dict(density="7.8e-9"), InputTypeError, "density='7.8e-9'"),
    (dict(density=[1.0, 2.0]), InputValueError, "density: 2 given for 1 bases"),
    (dict(fbar="yes"), InputTypeError, "fbar='yes': fbar switches F-bar on or off"),
    (dict(mass_scale="2"), InputTypeError, "mass_scale='2'"),
    (dict(material=Material(1.0, 0.3)), TypeError, "Material"),
    (dict(allow_unused_elements=1), InputTypeError, "allow_unused_elements=1"),
])
def test_model_refuses_bad_arguments(kw, cls, phrase):
    args = dict(material=ELASTIC, density=1.0)
    args.update(kw)
    with pytest.raises(cls, match=re.escape(phrase)):
        Model([skfem.Basis(strip(), vec("quad"))], **args)


def test_bases_that_are_not_bases_are_refused():
    with pytest.raises(InputTypeError, match=r"bases\[0\]='fe': a Model takes skfem.Basis"):
        Model(["fe"], material=ELASTIC, density=1.0)


@pytest.mark.parametrize("value", ["1e3", None, np.array([1.0, 2.0])])
def test_material_parameters_that_are_not_numbers(value):
    with pytest.raises(InputTypeError, match=r"E=.*: Young's modulus must be a real number"):
        LinearElastic(E=value, nu=0.3)
    with pytest.raises(InputTypeError, match=r"hardening=.*: the hardening modulus"):
        J2Plasticity(1.0, 0.3, 1.0, hardening=value)


# -- run ---------------------------------------------------------------------------

@pytest.mark.parametrize("kw, cls, phrase", [
    (dict(dt=0.0), InputValueError, "dt=0.0: the time step must be a positive number"),
    (dict(dt=-0.1), InputValueError, "dt=-0.1: the time step"),  # else a hang
    (dict(dt=np.nan), InputValueError, "dt=nan"),
    (dict(t_end=np.inf), InputValueError, "t_end=inf: the end time must be a finite number"),
    (dict(t_end="1.0"), InputTypeError, "t_end='1.0': the end time must be a real number"),
    (dict(t_end=0.0), InputValueError, "must be later than the model's time 0"),
    (dict(record_every=0), InputValueError, "record_every=0: the steps between samples must "
                                            "be a positive integer"),
    (dict(record_every=2.0), InputTypeError, "record_every=2.0"),
    (dict(output_every=0), InputValueError, "output_every=0"),
    (dict(energy_tolerance=0.0), InputValueError, "energy_tolerance=0.0"),
    (dict(energy_tolerance=-1), InputValueError, "energy_tolerance=-1"),
    (dict(safety="0.9"), InputTypeError, "safety='0.9'"),
    (dict(dt_min=2.0), InputValueError, "dt_min=2.0"),
    (dict(reestimate_every=0), InputValueError, "reestimate_every=0"),
    (dict(unsafe_dt="no"), InputTypeError, "unsafe_dt='no'"),
    (dict(max_steps=0), InputValueError, "max_steps=0"),
    (dict(max_steps=2.5), InputTypeError, "max_steps=2.5"),
    (dict(fold_check="maybe"), InputValueError, "fold_check='maybe': the check of folded "
                                                "elements; use one of 'error', 'warn', 'off'"),
    (dict(fold_check_every=0), InputValueError, "fold_check_every=0"),
    (dict(progress="no"), InputTypeError, "progress='no'"),
    (dict(progress=None), InputTypeError, "progress=None"),
    (dict(record=[0, 1]), InputTypeError, "record=[0, 1]: give a dict name -> DOFs"),
    (dict(record={"tip": np.array([20])}), InputValueError, "record['tip']: DOF 20 is out of "
                                                            "range"),
    (dict(record={"tip": [0.5]}), InputTypeError, "DOF indices must be integers"),
    (dict(output="run.vtk"), InputValueError, "use a file name ending in .xdmf"),
    (dict(output="no/such/folder/run.xdmf"), InputValueError, "does not exist"),
    (dict(output=3), InputTypeError, "output=3"),
])
def test_run_refuses_bad_arguments_before_it_starts(kw, cls, phrase):
    md, _ = model()
    args = dict(t_end=1.0, progress=False)
    args.update(kw)
    with pytest.raises(cls, match=re.escape(phrase)):
        md.run(**args)
    assert md.t == 0.0 and md.state.stopped is None


def test_every_run_argument_is_declared():
    """A new argument of Model.run has to be declared in inputs.RUN (or
    checked apart): check_run_arguments refuses an undeclared one."""
    names = set(inspect.signature(Model.run).parameters) - {"self"}
    assert names - set(RUN) == {"t_end", "record", "output", "observers"}


@pytest.mark.parametrize("observers, match", [
    (3, "give a list of Observer instances"),
    ([object()], "is not an Observer"),
])
def test_observers_must_be_observers(observers, match):
    md, b = model()
    with pytest.raises(InputTypeError, match=match):
        md.run(1.0, progress=False, observers=observers)


def test_record_columns_come_in_the_order_asked_for():
    """Not sorted."""
    md, b = model()
    md.fix(left(b), displacement=0.0)
    f = np.zeros(md.N)
    f[b.nodal_dofs[0, md.mesh.p[0] == 4.0]] = 1e-3
    md.add_force(f)
    asked = [int(b.nodal_dofs[0, 9]), int(b.nodal_dofs[0, 4]), int(b.nodal_dofs[0, 9])]
    r = md.run(2.0, record={"x": asked}, progress=False)
    np.testing.assert_array_equal(r.displacement["x"][-1], r.u[asked])
    assert r.displacement["x"][-1][0] > r.displacement["x"][-1][1] > 0


def test_run_after_an_interrupt_is_refused():
    """Its time and displacement advanced, its velocity the initial one: no resume."""
    md, b = model()
    md.fix(left(b), displacement=0.0)

    def amp(t):
        if t > 0.5:
            raise KeyboardInterrupt
        return 1.0
    md.add_force(np.ones(md.N), amplitude=amp)
    with pytest.raises(KeyboardInterrupt):
        md.run(5.0, progress=False)
    t = md.t
    with pytest.raises(IncompleteRunError, match=r"the last run stopped at t = .* with "
                                                 r"KeyboardInterrupt, part-way through a step.*"
                                                 r"Build the model again"):
        md.run(10.0, progress=False)
    assert md.t == t and issubclass(IncompleteRunError, MeshfreeError)


def test_a_run_refused_before_its_first_step_can_be_run_again():
    md, b = model()
    md.fix(left(b), displacement=0.0)
    md.set_initial_velocity(np.ones(md.N))
    v = md.vel.copy()
    with pytest.raises(ValueError, match="exceeds the stable step"):
        md.run(1.0, dt=10.0, progress=False)
    np.testing.assert_array_equal(md.vel, v)
    assert md.run(0.5, progress=False).time[-1] == pytest.approx(0.5)


def test_smooth_ramp_checks_its_arguments():
    with pytest.raises(InputTypeError, match="smooth_ramp: duration='1'"):
        smooth_ramp("1")
    with pytest.raises(InputValueError, match="smooth_ramp: value: nan"):
        smooth_ramp(1.0, np.nan)


@pytest.mark.parametrize("make, phrase", [
    (lambda: RigidCircle("ab", 1.0), "center='ab': real numbers wanted"),
    (lambda: RigidPolyline([["a", 1], [2, 3]]), "points=[['a', 1], [2, 3]]: real numbers"),
    (lambda: RigidPlane(["x", 0], [0, 1]), "point=['x', 0]: real numbers wanted"),
])
def test_tool_coordinates_that_are_not_numbers_are_named(make, phrase):
    with pytest.raises(InputTypeError, match=re.escape(phrase)):
        make()
