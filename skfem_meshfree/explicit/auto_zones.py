r"""Meshfree zones chosen where an FE-only pilot run distorts.

A coupled model needs its meshfree zone where the FE mesh would distort
(under a punch, at a crack tip, in a shear band).  :func:`auto_zones` finds
it from a pilot: the user's set-up, FE-only, on the mesh or on a coarser
one, run to the end time or to its first fold; the zone is chosen once,
before the coupled run (no switch of elements during a run).  Every
``every`` steps the pilot takes each cell's smallest corner-Jacobian
ratio, current :math:`\det J` over reference :math:`\det J` at the
corners (:func:`~.distortion.corner_jacobians`), and keeps its minimum over the
run.  The cells whose minimum falls below ``threshold`` (or that fold) are
*flagged*; they are mapped to the cells of the coupled model's mesh and
grown by ``layers`` rings of neighbours (cells sharing a vertex), so that
the meshfree zone's edge, where its functions meet FE's, lies in cells
that stay near their reference shape.

Examples
--------
>>> import numpy as np, skfem
>>> from skfem_meshfree.explicit import AutoZones, LinearElastic, Model, auto_zones
>>> def build(mesh, meshfree):        # FE-only here: the block never distorts
...     e = skfem.ElementVector(skfem.ElementQuad1())
...     model = Model([skfem.Basis(mesh, e, intorder=3)],
...                   material=LinearElastic(E=1.0, nu=0.3), density=1.0)
...     v = np.zeros((mesh.nvertices, 2)); v[:, 0] = 1e-3 * mesh.p[0]
...     model.set_initial_velocity(v)
...     return model
>>> mesh = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
>>> zones = auto_zones(build, mesh, 1.0)
>>> isinstance(zones, AutoZones), int(zones.meshfree.sum()), zones.pilot_folded
(True, 0, False)
"""
import math
import numbers
import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from ..errors import InputTypeError, InputValueError
from .distortion import corner_jacobians
from .errors import InvertedElementError
from .model import Model
from .record import Observer, Result

__all__ = ["auto_zones", "AutoZones", "CornerRatioWatch", "grow_zone", "map_cells",
           "zones_from_ratios", "default_layers"]


@dataclass
class AutoZones:
    """What :func:`auto_zones` chose, and the pilot it chose it from.

    Attributes
    ----------
    meshfree : ndarray of bool, (mesh.nelements,)
        The meshfree zone over the elements of the coupled model's mesh
        (all False: nothing distorted, FE-only).
    flagged : ndarray of bool, (mesh.nelements,)
        The cells mapped from the flagged pilot cells, before the growth.
    pilot_result : Result
        What the pilot recorded (to its fold, where it folded).
    pilot_end : float
        The time the pilot reached.
    pilot_folded : bool
        Whether a fold stopped the pilot.
    min_ratio : ndarray, (pilot_mesh.nelements,)
        Each pilot cell's smallest corner-Jacobian ratio over the run.
    pilot_wall : float
        The pilot's wall time (s), its set-up included.
    threshold : float
    layers : int
        The values the zone was grown with.

    Examples
    --------
    >>> import numpy as np
    >>> z = AutoZones(np.array([True, False]), np.array([True, False]), None, 1.0,
    ...               False, np.array([0.3, 0.9]), 0.1, 0.5, 0)
    >>> z.fraction, z.cells
    (0.5, 1)
    """

    meshfree: np.ndarray
    flagged: np.ndarray
    pilot_result: Result | None
    pilot_end: float
    pilot_folded: bool
    min_ratio: np.ndarray
    pilot_wall: float
    threshold: float = 0.7
    layers: int = 0

    @property
    def cells(self):
        """Cells in the meshfree zone."""
        return int(np.count_nonzero(self.meshfree))

    @property
    def fraction(self):
        """The meshfree zone's share of the mesh's cells."""
        return self.cells / max(len(self.meshfree), 1)

    def model(self, build, mesh):
        """The coupled model: ``build(mesh, self.meshfree)``, checked.

        Parameters
        ----------
        build : callable
            ``build(mesh, meshfree) -> Model``, as given to :func:`auto_zones`.
        mesh : skfem.Mesh
            The mesh the zone was chosen for (``len(self.meshfree)`` elements).

        Returns
        -------
        Model

        Examples
        --------
        With the ``build`` and ``mesh`` given to :func:`auto_zones`::

            coupled = zones.model(build, mesh)
            result = coupled.run(t_end)
        """
        _check_build(build)
        _check_mesh(mesh, "mesh")
        mask = _check_mask(self.meshfree, mesh)
        return _built(build, mesh, mask.copy())


# -- input checks -------------------------------------------------------------------


def _check_build(build):
    if not callable(build):
        raise InputTypeError(f"build={build!r} is not callable: give a function "
                             "build(mesh, meshfree) -> Model.")


def _check_mesh(mesh, name):
    if not (hasattr(mesh, "p") and hasattr(mesh, "t") and hasattr(mesh, "nelements")):
        raise InputTypeError(f"{name}={type(mesh).__name__}: give a scikit-fem mesh.")


def _check_mask(mask, mesh, name="meshfree"):
    mask = np.asarray(mask)
    if mask.dtype != bool or mask.shape != (mesh.nelements,):
        raise InputValueError(f"{name}: a boolean mask over the mesh's {mesh.nelements} "
                              f"elements is needed, not an array of {mask.dtype} with shape "
                              f"{mask.shape}.")
    return mask


def _built(build, mesh, mask):
    model = build(mesh, mask)
    if not isinstance(model, Model):
        raise InputTypeError(f"build(mesh, meshfree) returned a {type(model).__name__}: it "
                             "must return a skfem_meshfree.explicit.Model.")
    return model


def _number(name, value, low, high):
    """A finite number in the open interval (low, high)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
            not math.isfinite(value):
        raise InputValueError(f"{name}={value!r}: give a finite number.")
    if not low < value < high:
        raise InputValueError(f"{name}={value!r} is outside ({low}, {high}).")
    return float(value)


def _count(name, value, low):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise InputValueError(f"{name}={value!r}: give an integer >= {low}.")
    return int(value)


def default_layers(support):
    """Rings grown around the flagged cells by default: ``ceil(support) + 1``.

    A meshfree function reaches ``support`` cells from its node; one more
    ring keeps the zone's edge off the flagged cells.

    Examples
    --------
    >>> default_layers(2.0), default_layers(1.5)
    (3, 3)
    """
    return int(math.ceil(support)) + 1


# -- the cells: growth and mapping ---------------------------------------------------


def _incidence(mesh):
    """Cell-vertex incidence (ncells, nvertices), CSR of ones."""
    t = np.asarray(mesh.t)
    nv, nc = t.shape
    rows = np.repeat(np.arange(nc), nv)
    return sparse.csr_matrix((np.ones(nv * nc), (rows, t.T.ravel())),
                             shape=(nc, mesh.p.shape[1]))


def grow_zone(mesh, mask, layers):
    """``mask`` (mesh.nelements,) grown by ``layers`` rings of cells sharing a vertex.

    Examples
    --------
    >>> import numpy as np, skfem
    >>> m = skfem.MeshQuad.init_tensor(np.linspace(0, 5, 6), np.linspace(0, 1, 2))
    >>> grow_zone(m, np.arange(5) == 0, 2).astype(int).tolist()
    [1, 1, 1, 0, 0]
    """
    mask = _check_mask(mask, mesh, "mask")
    layers = _count("layers", layers, 0)
    C = _incidence(mesh)
    out = mask.copy()
    for _ in range(layers):
        verts = (C.T @ out.astype(np.float64)) > 0
        out = (C @ verts.astype(np.float64)) > 0
    return out


def _same_mesh(a, b):
    return a is b or (np.shape(a.p) == np.shape(b.p) and np.shape(a.t) == np.shape(b.t)
                      and np.array_equal(a.t, b.t) and np.allclose(a.p, b.p))


def _find(mesh, x):
    """The element of ``mesh`` holding each point x (dim, npts); -1 outside."""
    finder = mesh.element_finder()
    try:
        return np.asarray(finder(*x), dtype=np.int64)
    except ValueError:  # some point outside the mesh: one at a time
        out = np.full(x.shape[1], -1, dtype=np.int64)
        for k in range(x.shape[1]):
            try:
                out[k] = int(np.asarray(finder(*x[:, k:k + 1]))[0])
            except ValueError:
                pass
        return out


def map_cells(pilot_mesh, mesh, flagged):
    """The cells of ``mesh`` that the flagged cells of ``pilot_mesh`` cover.

    A cell of ``mesh`` is flagged when its reference centroid lies in a
    flagged pilot cell, or when it holds a flagged pilot cell's centroid (a
    pilot finer than ``mesh``).  Equal meshes map cell to cell.

    Examples
    --------
    >>> import numpy as np, skfem
    >>> coarse = skfem.MeshQuad.init_tensor(np.linspace(0, 2, 3), np.linspace(0, 1, 2))
    >>> fine = skfem.MeshQuad.init_tensor(np.linspace(0, 2, 5), np.linspace(0, 1, 3))
    >>> int(map_cells(coarse, fine, np.array([True, False])).sum())
    4
    """
    flagged = _check_mask(flagged, pilot_mesh, "flagged")
    if _same_mesh(pilot_mesh, mesh):
        return flagged.copy()
    out = np.zeros(mesh.nelements, dtype=bool)
    if not flagged.any():
        return out
    host = _find(pilot_mesh, mesh.p[:, mesh.t].mean(axis=1))
    out[host >= 0] = flagged[host[host >= 0]]
    centres = pilot_mesh.p[:, pilot_mesh.t[:, flagged]].mean(axis=1)
    inside = _find(mesh, centres)
    out[inside[inside >= 0]] = True
    return out


def zones_from_ratios(min_ratio, pilot_mesh, mesh, threshold=0.5, layers=2):
    """The flagged cells (on ``mesh``) and the grown zone from a pilot's ratios.

    ``min_ratio`` (pilot_mesh.nelements,): each pilot cell's smallest
    corner-Jacobian ratio (:attr:`AutoZones.min_ratio`); a cell is flagged
    below ``threshold``.  Returns ``(flagged, meshfree)``, two boolean masks
    over ``mesh``'s elements: choose another threshold or growth from one
    pilot without running it again.

    Examples
    --------
    >>> import numpy as np, skfem
    >>> m = skfem.MeshQuad.init_tensor(np.linspace(0, 4, 5), np.linspace(0, 1, 2))
    >>> f, z = zones_from_ratios(np.array([0.2, 0.9, 1.0, 1.0]), m, m, 0.5, 1)
    >>> f.astype(int).tolist(), z.astype(int).tolist()
    ([1, 0, 0, 0], [1, 1, 0, 0])
    """
    threshold = _number("threshold", threshold, 0.0, 1.0)
    layers = _count("layers", layers, 0)
    ratio = np.asarray(min_ratio, dtype=np.float64)
    if ratio.shape != (pilot_mesh.nelements,):
        raise InputValueError(f"min_ratio has shape {ratio.shape}; the pilot mesh has "
                              f"{pilot_mesh.nelements} elements.")
    flagged = map_cells(pilot_mesh, mesh, ~(ratio >= threshold))  # NaN: flagged
    return flagged, grow_zone(mesh, flagged, layers)


# -- the pilot -----------------------------------------------------------------------


class CornerRatioWatch(Observer):
    """An observer of a run that keeps each cell's smallest corner-Jacobian ratio.

    Every ``every`` steps (and at the start, the last step and a failure)
    it takes the nodal displacements of ``model``, the corner
    :math:`\\det J` of every mesh element over its reference value
    (:func:`~.distortion.corner_jacobians`) and keeps, per cell, the
    smallest over the run in :attr:`min_ratio`.

    Parameters
    ----------
    model : Model
    every : int
        Steps between samples, e.g. 20 (``run.run(model, t_end, StepControl(),
        observers=[CornerRatioWatch(model, 20)])``).
    """

    needs_velocity = False

    def __init__(self, model, every):
        self.model, self.every = model, int(every)
        mesh = model.mesh
        self.t = np.ascontiguousarray(mesh.t, dtype=np.int64)
        self.J0 = corner_jacobians(mesh.p, self.t, mesh)
        self.min_ratio = np.full(mesh.nelements, np.inf)
        self.samples = 0

    def _measure(self, state):
        d = state.d
        if self.model.particle_mask.any():
            d = self.model.nodal(d)
        x = self.model.mesh.p + d.T
        ratio = (corner_jacobians(x, self.t, self.model.mesh) / self.J0).min(axis=1)
        np.minimum(self.min_ratio, np.where(np.isfinite(ratio), ratio, -np.inf),
                   out=self.min_ratio)
        self.samples += 1

    on_start = on_sample = on_end = _measure

    def on_failure(self, state, error):
        self._measure(state)


def pilot_run(model, t_end, every=20, progress=False):
    """Run ``model`` to ``t_end`` or its first fold, watching its cells.

    The run is ``Model.run(t_end, fold_check="error", fold_check_every=every,
    record_every=every, progress=progress)`` with a :class:`CornerRatioWatch`
    among its observers;
    a fold (:class:`InvertedElementError`) stops it and its ``.result`` is
    kept.  Returns ``(result, min_ratio, end_time, folded, wall_s)``, e.g.
    ``pilot_run(model, 1e-3)``.
    """
    watch = CornerRatioWatch(model, every)
    t0 = time.perf_counter()
    folded = False
    try:
        result = model.run(t_end, record_every=every, progress=progress, observers=[watch],
                           fold_check="error", fold_check_every=every)
        end = float(model.t)
    except InvertedElementError as err:
        result, end, folded = err.result, float(err.time), True
        if err.cell is not None:
            watch.min_ratio[int(err.cell)] = min(watch.min_ratio[int(err.cell)], 0.0)
    return result, watch.min_ratio, end, folded, time.perf_counter() - t0


def auto_zones(build, mesh, t_end, pilot_mesh=None, threshold=0.7, layers=None,
               support=2.0, every=20, progress=False):
    """Choose the meshfree zone of a coupled model from an FE-only pilot run.

    Parameters
    ----------
    build : callable
        ``build(mesh, meshfree) -> Model``: the set-up (bases, material,
        fixes, contacts) on ``mesh``, with ``meshfree`` a boolean mask over
        its elements (all False: FE-only).  E.g. ``build(m, mask)`` making
        ``skfem.Basis(m, e, elements=np.nonzero(~mask)[0])`` and
        ``MeshfreeBasis(m, e, elements=np.nonzero(mask)[0])``.
    mesh : skfem.Mesh
        The coupled model's mesh.
    t_end : float
        The pilot's end time (``Model.run``'s), e.g. the coupled run's.
    pilot_mesh : skfem.Mesh, optional
        The pilot's mesh (default ``mesh``): a coarser one costs less, e.g.
        half the cells along each axis.
    threshold : float
        A pilot cell is flagged where its smallest corner ratio over the run
        falls below this, in (0, 1); e.g. 0.5: a corner lost half its area.
        The default 0.7 keeps the punch force of the forging example within
        1% of a hand-placed zone's on 40 x 30 and 80 x 60 (0.5: 1.5% and
        2.7%, with a zone a third the size that runs further).
    layers : int, optional
        Rings of neighbouring cells (sharing a vertex) grown around the
        flagged cells, >= 0; default ``ceil(support) + 1``.
    support : float
        The meshfree zone's support (in cells), e.g. ``MeshfreeBasis``'s
        ``support=2.0``: sets the default ``layers``.
    every : int
        Steps between the pilot's samples of the ratios (and its fold checks
        and records), e.g. 20.
    progress : bool
        The pilot's progress bar.

    Returns
    -------
    AutoZones
        ``.meshfree`` for ``build`` (:meth:`AutoZones.model`), the flagged
        cells, the pilot's result, end time, fold and wall time.

    Raises
    ------
    InputValueError, InputTypeError
        Bad arguments, or a ``build`` that returns no :class:`Model`.

    Examples
    --------
    A complete one is the module's; with a set-up ``build`` of one's own::

        zones = auto_zones(build, mesh, t_end, pilot_mesh=coarse)
        result = zones.model(build, mesh).run(t_end)
    """
    _check_build(build)
    _check_mesh(mesh, "mesh")
    pilot_mesh = mesh if pilot_mesh is None else pilot_mesh
    _check_mesh(pilot_mesh, "pilot_mesh")
    if pilot_mesh.p.shape[0] != mesh.p.shape[0]:
        raise InputValueError(f"pilot_mesh is {pilot_mesh.p.shape[0]}D, mesh "
                              f"{mesh.p.shape[0]}D.")
    t_end = _number("t_end", t_end, 0.0, math.inf)
    threshold = _number("threshold", threshold, 0.0, 1.0)
    support = _number("support", support, 0.0, math.inf)
    layers = default_layers(support) if layers is None else _count("layers", layers, 0)
    every = _count("every", every, 1)
    if not isinstance(progress, (bool, np.bool_)):
        raise InputTypeError(f"progress={progress!r}: give True or False.")
    t0 = time.perf_counter()
    model = _built(build, pilot_mesh, np.zeros(pilot_mesh.nelements, dtype=bool))
    result, ratio, end, folded, _ = pilot_run(model, t_end, every, bool(progress))
    flagged, meshfree = zones_from_ratios(ratio, pilot_mesh, mesh, threshold, layers)
    return AutoZones(meshfree, flagged, result, end, folded, ratio,
                     time.perf_counter() - t0, threshold, layers)
