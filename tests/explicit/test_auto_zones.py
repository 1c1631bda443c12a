"""Meshfree zones chosen from an FE-only pilot (``explicit/auto_zones.py``):
growth by rings of cells, the mapping from a pilot mesh, the pilot's
watch of corner ratios on tiny runs, the input checks, and (slow) the
forging example's automatic zone against its hand zone."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.errors import InputTypeError, InputValueError
from skfem_meshfree.explicit import AutoZones, LinearElastic, Model, auto_zones
from skfem_meshfree.explicit.auto_zones import (
    CornerRatioWatch,
    default_layers,
    grow_zone,
    map_cells,
    zones_from_ratios,
)

from ..helpers import load_example

VEC = skfem.ElementVector(skfem.ElementQuad1())


def square(n):
    return skfem.MeshQuad.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))


def cell_at(mesh, x, y):
    """The element whose centre is nearest (x, y)."""
    c = mesh.p[:, mesh.t].mean(axis=1)
    return int(np.argmin((c[0] - x) ** 2 + (c[1] - y) ** 2))


def test_growth_adds_rings_of_cells_sharing_a_vertex():
    m = square(5)
    centre = np.zeros(m.nelements, bool)
    centre[cell_at(m, 0.5, 0.5)] = True
    assert grow_zone(m, centre, 0).sum() == 1
    assert grow_zone(m, centre, 1).sum() == 9    # the 3 x 3 block: edges and corners
    assert grow_zone(m, centre, 2).sum() == 25   # the whole 5 x 5 mesh
    corner = np.zeros(m.nelements, bool)
    corner[cell_at(m, 0.9, 0.9)] = True
    ring = grow_zone(m, corner, 1)
    assert ring.sum() == 4 and ring[cell_at(m, 0.7, 0.7)] and not ring[cell_at(m, 0.5, 0.9)]
    assert not grow_zone(m, np.zeros(m.nelements, bool), 3).any()
    tri = skfem.MeshTri.init_tensor(np.linspace(0, 1, 4), np.linspace(0, 1, 4))
    one = np.arange(tri.nelements) == 0
    grown = grow_zone(tri, one, 1)
    shares = np.isin(tri.t, tri.t[:, 0]).any(axis=0)  # every triangle touching its vertices
    assert np.array_equal(grown, shares)


def test_mapping_from_a_coarse_pilot_a_fine_one_and_the_same_mesh():
    coarse, fine = square(2), square(4)
    flagged = np.zeros(coarse.nelements, bool)
    flagged[cell_at(coarse, 0.75, 0.75)] = True
    on_fine = map_cells(coarse, fine, flagged)
    centres = fine.p[:, fine.t].mean(axis=1)
    assert np.array_equal(on_fine, (centres[0] > 0.5) & (centres[1] > 0.5))
    fine_flag = np.zeros(fine.nelements, bool)
    fine_flag[cell_at(fine, 0.125, 0.125)] = True  # a finer pilot: its host cell
    back = map_cells(fine, coarse, fine_flag)
    assert back.sum() == 1 and back[cell_at(coarse, 0.25, 0.25)]
    assert np.array_equal(map_cells(fine, square(4), fine_flag), fine_flag)
    # a pilot that covers part of the mesh: the cells outside it stay out
    half = skfem.MeshQuad.init_tensor(np.linspace(0, 0.5, 3), np.linspace(0, 1, 5))
    mapped = map_cells(half, fine, np.ones(half.nelements, bool))
    assert np.array_equal(mapped, centres[0] < 0.5)


def test_zones_from_ratios_flag_below_the_threshold_and_grow():
    m = square(4)
    ratio = np.ones(m.nelements)
    ratio[cell_at(m, 0.125, 0.125)] = 0.3
    ratio[cell_at(m, 0.875, 0.875)] = 0.6
    f, z = zones_from_ratios(ratio, m, m, threshold=0.5, layers=1)
    assert f.sum() == 1 and z.sum() == 4
    f, z = zones_from_ratios(ratio, m, m, threshold=0.7, layers=0)
    assert f.sum() == 2 and np.array_equal(f, z)
    assert default_layers(2.0) == 3 and default_layers(1.0) == 2


def elastic_build(motion, corner=(1.0, 1.0)):
    """A soft elastic square; ``motion``: "translate" (every node starts
    with one velocity) or a velocity pushing the ``corner`` node in while
    the other boundary nodes are held (the corner cell's ratio there is
    about 2 (1 - push / h) - 1: the inside nodes hardly move in the few
    steps of these runs)."""
    def build(mesh, meshfree):
        bases = [skfem.Basis(mesh, VEC, elements=np.nonzero(~meshfree)[0], intorder=3)]
        if meshfree.any():
            bases.append(MeshfreeBasis(mesh, VEC, elements=np.nonzero(meshfree)[0],
                                       support=2.0))
        model = Model(bases, material=LinearElastic(E=1.0, nu=0.3), density=1.0)
        if motion == "translate":
            model.set_initial_velocity(np.tile([0.3, -0.2], (mesh.nvertices, 1)))
        else:
            node = int(np.argmin(np.sum((mesh.p.T - corner) ** 2, axis=1)))
            nd = bases[0].nodal_dofs
            model.fix(nd[:, node], velocity=np.full(2, -motion))
            edge = np.nonzero((mesh.p.min(axis=0) == 0) | (mesh.p.max(axis=0) == 1))[0]
            model.fix(nd[:, edge[edge != node]].ravel(), displacement=0.0)
        return model
    return build


def test_a_rigid_translation_flags_nothing():
    m = square(3)
    z = auto_zones(elastic_build("translate"), m, 2.0, every=1)
    assert isinstance(z, AutoZones) and not z.pilot_folded
    assert z.pilot_end == pytest.approx(2.0)
    assert np.allclose(z.min_ratio, 1.0, atol=1e-9)
    assert not z.flagged.any() and not z.meshfree.any() and z.cells == 0
    assert z.pilot_wall > 0 and len(z.pilot_result.time) > 1


def test_a_corner_pushed_in_is_flagged_and_grown_and_a_fold_stops_the_pilot():
    m = square(3)
    h = 1 / 3
    # the corner node would move 0.9 h along each axis in t = 2: its cell's
    # ratio there reaches 0 once it has moved 0.5 h, past t = 1.1
    build = elastic_build(0.45 * h)
    z = auto_zones(build, m, 2.0, threshold=0.5, layers=1, every=1)
    corner = cell_at(m, 5 / 6, 5 / 6)
    assert z.pilot_folded and z.pilot_end < 2.0
    assert z.min_ratio[corner] <= 0.0 and z.flagged[corner]
    assert z.meshfree.sum() == 4 and z.flagged.sum() >= 1
    # a smaller push (0.3 h: ratio 0.4 at the corner) flags without folding
    z = auto_zones(elastic_build(0.15 * h), m, 2.0, threshold=0.5, layers=0, every=1)
    assert not z.pilot_folded and z.pilot_end == pytest.approx(2.0)
    assert 0.3 < z.min_ratio[corner] < 0.5 and z.flagged[corner]
    assert z.min_ratio[cell_at(m, 1 / 6, 1 / 6)] > 0.9
    # the coupled model on the zone: FE and meshfree bases
    coupled = z.model(build, m)
    assert isinstance(coupled.bases[1], MeshfreeBasis)
    assert np.array_equal(coupled.bases[1].tind, np.nonzero(z.meshfree)[0])


def test_a_coarse_pilot_maps_its_flagged_cell_onto_the_mesh():
    fine, coarse = square(6), square(3)
    z = auto_zones(elastic_build(0.15 / 3), fine, 2.0, pilot_mesh=coarse, layers=0, every=1)
    assert len(z.min_ratio) == coarse.nelements and len(z.meshfree) == fine.nelements
    centres = fine.p[:, fine.t].mean(axis=1)
    assert np.array_equal(z.flagged, (centres[0] > 2 / 3) & (centres[1] > 2 / 3))


def test_the_watch_samples_at_its_interval():
    m = square(2)
    model = elastic_build("translate")(m, np.zeros(m.nelements, bool))
    watch = CornerRatioWatch(model, every=5)
    assert watch.every == 5 and not watch.needs_velocity
    watch.on_start(model.state)
    assert watch.samples == 1 and np.allclose(watch.min_ratio, 1.0)


@pytest.mark.parametrize("kwargs, error, words", [
    (dict(threshold=0.0), InputValueError, "threshold=0.0 is outside (0.0, 1.0)"),
    (dict(threshold=1.0), InputValueError, "threshold=1.0 is outside"),
    (dict(threshold=float("nan")), InputValueError, "finite"),
    (dict(threshold="0.5"), InputValueError, "finite"),
    (dict(layers=-1), InputValueError, "layers=-1: give an integer >= 0"),
    (dict(layers=1.5), InputValueError, "layers=1.5"),
    (dict(layers=True), InputValueError, "layers=True"),
    (dict(every=0), InputValueError, "every=0"),
    (dict(support=-2.0), InputValueError, "support=-2.0"),
    (dict(t_end=0.0), InputValueError, "t_end=0.0"),
    (dict(progress="yes"), InputTypeError, "progress='yes'"),
    (dict(pilot_mesh=skfem.MeshHex()), InputValueError, "pilot_mesh is 3D"),
    (dict(mesh="mesh"), InputTypeError, "mesh=str"),
    (dict(build=42), InputTypeError, "build=42 is not callable"),
    (dict(build=lambda mesh, mask: "model"), InputTypeError, "returned a str"),
])
def test_bad_input_is_refused(kwargs, error, words):
    args = dict(build=elastic_build("translate"), mesh=square(2), t_end=1.0)
    args.update(kwargs)
    with pytest.raises(error) as err:
        auto_zones(**args)
    assert words in str(err.value)


def test_a_mask_of_the_wrong_length_is_refused():
    m = square(2)
    z = AutoZones(np.zeros(3, bool), np.zeros(3, bool), None, 1.0, False, np.ones(3), 0.0)
    with pytest.raises(InputValueError, match="4 elements"):
        z.model(elastic_build("translate"), m)
    with pytest.raises(InputValueError, match="boolean mask"):
        grow_zone(m, np.zeros(4, int), 1)
    with pytest.raises(InputValueError, match="min_ratio has shape"):
        zones_from_ratios(np.ones(3), m, m)
    with pytest.raises(InputTypeError, match="not callable"):
        z.model(None, m)


@pytest.mark.slow
def test_forging_automatic_zone_against_the_hand_zone():
    """examples/forging_auto.py on 40 x 30 with a 20 x 15 pilot (about 4
    minutes), the defaults (threshold 0.7, 3 rings).  The pilot folds near
    0.73 in; 28 cells are flagged (under the punch face and on the anvil),
    108 (9% of the block) after the rings, all inside the hand zone
    (x < 1.0).  Measured: the coupled run on them reaches 0.810 in (the hand
    zone 0.812 in, both stopped by a fold of the meshfree interpolant at the
    punch face), its punch force within 0.22% of the hand zone's (running
    means over 0.02 in), pilot + coupled 0.77 times the hand-zoned run's
    wall time.  Not met with a thinner zone: at threshold 0.5, one ring
    (12 cells) folds at 0.685 in, short of the hand zone (and of FE-only,
    0.745 in)."""
    fa = load_example("forging_auto")
    fa.warm_up()
    mesh, pilot = fa.block(40), fa.block(20)
    t_end = fa.fg.punch_motion(fa.SPEED)[1](fa.STROKE)
    z = auto_zones(fa.build, mesh, t_end, pilot_mesh=pilot)
    s_pilot = fa.curve(z.pilot_result)[0][-1]
    assert z.pilot_folded and 0.68 < s_pilot < 0.78 and z.layers == 3
    hand_mask = fa.hand_zone(mesh)
    assert 0 < z.cells < 0.1 * mesh.nelements and not (z.meshfree & ~hand_mask).any()
    hand = fa.drive(mesh, hand_mask, t_end)
    auto = fa.drive(mesh, z.meshfree, t_end)
    got = fa.compare_to_hand(auto, hand, z.pilot_wall)
    assert hand[0]["reached stroke in"] == pytest.approx(0.812, abs=0.01)
    assert auto[0]["reached stroke in"] >= hand[0]["reached stroke in"] - 0.01  # the same stroke
    assert got["max force difference vs hand, running means, 0.1 in to the smaller stroke"] < 0.02
    assert got["total / hand-zoned coupled wall"] <= 1.5
    _, thin = zones_from_ratios(z.min_ratio, pilot, mesh, threshold=0.5, layers=1)
    short = fa.drive(mesh, thin, t_end)
    assert short[0]["reached stroke in"] < hand[0]["reached stroke in"] - 0.05


def test_the_forging_build_takes_a_mask():
    """examples/forging_auto.py's build: FE-only with no meshfree cell, FE
    and a meshfree zone on the hand zone, the punch in contact either way."""
    fa = load_example("forging_auto")
    m = fa.block(8)
    hand = fa.hand_zone(m)
    assert hand.sum() == m.nelements // 2
    fe = fa.build(m, np.zeros(m.nelements, bool))
    co = fa.build(m, hand)
    assert len(fe.bases) == 1 and not fe.particle_mask.any()
    assert isinstance(co.bases[1], MeshfreeBasis) and co.particle_mask.any()
    assert np.array_equal(co.bases[1].tind, np.nonzero(hand)[0])
    assert [c.name for c in fe.contacts] == [c.name for c in co.contacts] == ["punch"]
