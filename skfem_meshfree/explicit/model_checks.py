"""The set-up of an explicit model, checked: the arguments of ``Model`` and
``add_contact`` (declared with :mod:`.inputs`; a tool that starts inside the
body by more than :data:`START_PENETRATION` of a node's size is refused, a
little less warned about), and the zones together.

A meshfree zone checks its own mesh when its basis is built
(:class:`~skfem_meshfree.errors.InvalidMeshError`: coincident nodes, zero-size
or tangled elements); here the bases are checked as one body, and the FE
zones' meshes as the meshfree ones are:

- no element in two bases (its mass and stiffness would count twice):
  :class:`~skfem_meshfree.errors.InputValueError` naming it;
- elements in no basis: :class:`~skfem_meshfree.errors.UnusedElementsWarning`
  naming how many and where; an ``InputValueError`` where leaving them out
  cuts the body into more pieces than the mesh has; neither with
  ``allow_unused_elements=True``;
- FE zone elements of nonzero size and untangled (the Jacobian determinant
  keeps one sign at the element's corners: a non-convex or bow-tie
  quadrilateral folds at a corner), no element folded over its neighbour
  (lines, triangles, tetrahedra, quadrilaterals: two elements sharing a
  facet lie on its two sides): ``InvalidMeshError``;
- nodes of the zones at one place (an unmerged seam, a hidden crack):
  :class:`~skfem_meshfree.errors.UnmergedNodesWarning` naming how many and where.
"""
import warnings

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from skfem import ElementVector

from ..errors import (
    InitialPenetrationWarning,
    InputTypeError,
    InputValueError,
    InvalidMeshError,
    UnmergedNodesWarning,
    UnusedElementsWarning,
)
from ..geometry import same_side_of_facets
from .distortion import corner_jacobians
from .inputs import Choice, Flag, Maybe, Range, indices, show

__all__ = ["MODEL", "CONTACT", "START_PENETRATION", "check_model_arguments",
           "check_contact_arguments", "check_start_outside", "per_basis",
           "check_zones", "zone_elements", "DEGENERATE_TOL", "COINCIDENT_TOL"]

#: Corner Jacobian determinants below this, relative to the element's largest,
#: are zero (scaled by the element's size, as in ``skfem_meshfree.checks``).
DEGENERATE_TOL = 1e-10
#: Nodes closer than this times the median element size are at one place.
COINCIDENT_TOL = 1e-8
_MEASURE = {1: "length", 2: "area", 3: "volume"}


def _fmt(x):
    return np.array2string(np.asarray(x, dtype=np.float64), precision=6)


# -- arguments -------------------------------------------------------------------------

#: Declarations of the arguments of :class:`Model` (``bases`` and ``material``
#: are checked apart).
MODEL = {
    "density": Range("the density", gt=0.0),
    "mass": Choice("the mass: row-sum lumped (eq. 19) or consistent (eq. 12)",
                   ("lumped", "consistent")),
    "fbar": Maybe(Flag("fbar switches F-bar on or off"), "on for plastic materials"),
    "mass_scale": Range("the uniform density factor", ge=1.0),
    "allow_unused_elements": Flag("allow_unused_elements accepts elements in no basis"),
}

#: Declarations of the arguments of ``Model.add_contact`` (``tool``, ``nodes``;
#: ``method`` and ``facet_points`` are the contact method's to check).
CONTACT = {
    "friction": Range("the Coulomb coefficient", ge=0.0),
    "penalty": Maybe(Range("the penalty factor beta", gt=0.0), "0.1"),
}


def check_contact_arguments(nnodes, tool, nodes, friction, penalty):
    """The nodes of ``add_contact`` (:func:`.inputs.indices`), its tool and
    numbers checked."""
    if not (callable(getattr(tool, "gap", None)) and hasattr(tool, "dim")):
        raise InputTypeError(f"add_contact: tool={show(tool)}: give a rigid tool (RigidPlane, "
                             "RigidCircle, RigidSphere, RigidCylinder, RigidPolyline, or a "
                             "RigidTool subclass with gap(x)), not "
                             f"{type(tool).__name__}.")
    for k, v in (("friction", friction), ("penalty", penalty)):
        CONTACT[k].check(k, v)
    return indices("add_contact: nodes", nodes, nnodes, "node")


#: A tool may start inside the body by this much of a node's size h: deeper is
#: refused; from 1e-9 h on (beyond round-off) an InitialPenetrationWarning.
START_PENETRATION = 0.1


def check_start_outside(ct, x, t):
    """Refuse a contact ``ct`` whose tool starts deeper than
    :data:`START_PENETRATION` times a node's size inside the body (the nodes
    at positions x (nodes, dim) at time t); warn beyond round-off."""
    depth = -np.asarray(ct.tool.gap(x)[0], dtype=np.float64) / ct.h
    inside = depth > 1e-9
    if not inside.any():
        return
    k = int(np.argmax(depth))
    what = (f"add_contact: the {type(ct.tool).__name__} starts inside the body at t = {t:.6g}: "
            f"node {ct.nodes[k]} (x = {_fmt(x[k])}) is {depth[k] * ct.h[k]:.4g} deep, "
            f"{depth[k]:.3g} times its size h ({int(inside.sum())} node(s) inside)")
    fix = (f"Place the tool so that it starts touching at most (move it {depth[k] * ct.h[k]:.4g} "
           "out along its normal there)")
    if depth[k] > START_PENETRATION:
        raise InputValueError(f"{what}; at most {START_PENETRATION:g} h is accepted. {fix}.")
    warnings.warn(f"{what}: the contact force at t = 0 pushes them out. {fix}, unless "
                  "that is meant.", InitialPenetrationWarning, stacklevel=3)


def per_basis(name, x, n):
    """``x`` as one value per basis: a list or tuple of ``n``, or one for all."""
    if isinstance(x, (list, tuple)):
        if len(x) != n:
            raise InputValueError(f"{name}: {len(x)} given for {n} bases; give one, or one "
                                  "per basis.")
        return list(x)
    return [x] * n


def _check_bases(bases):
    """The bases as a list, their mesh and dimension, after checking they fit one model."""
    bases = list(bases) if isinstance(bases, (list, tuple)) else [bases]
    if not bases:
        raise InputValueError("Model needs at least one basis.")
    for i, b in enumerate(bases):
        if not all(hasattr(b, a) for a in ("mesh", "elem", "nodal_dofs", "N")):
            raise InputTypeError(f"bases[{i}]={show(b)}: a Model takes skfem.Basis (FE zones) "
                                 f"and MeshfreeBasis (meshfree zones), not {type(b).__name__}.")
    mesh = bases[0].mesh
    dim = mesh.dim()
    for i, b in enumerate(bases):
        if b.mesh is not mesh:
            raise InputValueError(f"bases[{i}] is on another mesh object than bases[0]: all "
                                  "bases of a Model must be on the same mesh object.")
        if not isinstance(b.elem, ElementVector) or b.elem.dim != dim:
            raise InputValueError(
                f"Model needs vector bases: ElementVector of the mesh's linear element "
                f"({dim} components), got {type(b.elem).__name__} in bases[{i}].")
        if not np.array_equal(np.asarray(b.nodal_dofs), np.asarray(bases[0].nodal_dofs)):
            raise InputValueError(f"bases[{i}] numbers its DOFs otherwise than bases[0]: all "
                                  "bases of a Model must share one DOF numbering.")
    return bases, mesh, dim


def check_model_arguments(bases, material, density, mass, fbar, mass_scale, allow_unused):
    """The arguments of :class:`Model`, checked: returns the bases (a list),
    mesh, dim, one material, density (float) and ``fbar`` (None or bool) per
    basis and the mass scale (float)."""
    bases, mesh, dim = _check_bases(bases)
    n = len(bases)
    MODEL["mass"].check("mass", mass)
    MODEL["allow_unused_elements"].check("allow_unused_elements", allow_unused)
    scale = MODEL["mass_scale"].check("mass_scale", mass_scale)
    rho = per_basis("density", density, n)
    rho = [MODEL["density"].check(f"density[{i}]" if isinstance(density, (list, tuple))
                                  else "density", r) for i, r in enumerate(rho)]
    fb = per_basis("fbar", fbar, n)
    fb = [MODEL["fbar"].check(f"fbar[{i}]" if isinstance(fbar, (list, tuple)) else "fbar", f)
          for i, f in enumerate(fb)]
    return bases, mesh, dim, per_basis("material", material, n), rho, fb, scale


# -- zones ---------------------------------------------------------------------

def zone_elements(basis, nelements):
    """The mesh elements of a basis (``tind``; all where it is ``None``)."""
    tind = getattr(basis, "tind", None)
    return np.arange(nelements) if tind is None else np.asarray(tind, dtype=np.int64).ravel()


def check_zones(mesh, bases, allow_unused=False):
    """Check the ``bases`` of one model on ``mesh`` (the module's list);
    ``allow_unused``: accept elements in no basis without a word."""
    els = [zone_elements(b, mesh.nelements) for b in bases]
    owner = _owners(mesh, els)
    if not allow_unused:
        _check_unused(mesh, owner)
    fe = [e for b, e in zip(bases, els) if not hasattr(b, "particles")]
    if fe:
        _check_fe_elements(mesh, np.concatenate(fe), owner)
    _check_seams(mesh, owner)


def _owners(mesh, els):
    """The basis of each element (-1: none); refuses an element in two."""
    owner = np.full(mesh.nelements, -1, dtype=np.int64)
    for z, e in enumerate(els):
        u, c = np.unique(e, return_counts=True)
        if (c > 1).any():
            raise InputValueError(f"bases[{z}] lists element {u[c > 1][0]} {c.max()} times: "
                                  "its mass and stiffness would count that often.")
        shared = e[owner[e] >= 0]
        if len(shared):
            k = shared[0]
            raise InputValueError(
                f"bases[{owner[k]}] and bases[{z}] share element {k} ({len(shared)} shared "
                f"element(s), centroid x = {_fmt(mesh.p[:, mesh.t[:, k]].mean(axis=1))}): "
                "its mass and stiffness would count twice. Give each element to one basis "
                "(e.g. elements='fe' and elements='mf': subdomains that do not overlap).")
        owner[e] = z
    return owner


def _pieces(t, nnodes):
    """Connected pieces (sharing a node) of the elements t (nloc, ne)."""
    if t.shape[1] == 0:
        return 0
    rows = np.repeat(t[:1], t.shape[0] - 1, axis=0).ravel()
    g = coo_matrix((np.ones(rows.size), (rows, t[1:].ravel())), shape=(nnodes, nnodes))
    _, label = connected_components(g, directed=False)
    return len(np.unique(label[t.ravel()]))


def _check_unused(mesh, owner):
    unused = np.flatnonzero(owner < 0)
    if not len(unused):
        return
    k = unused[0]
    what = (f"{len(unused)} of the mesh's {mesh.nelements} elements are in no basis (e.g. "
            f"element {k}, centroid x = {_fmt(mesh.p[:, mesh.t[:, k]].mean(axis=1))})")
    n_all, n_used = _pieces(mesh.t, mesh.nvertices), _pieces(mesh.t[:, owner >= 0],
                                                             mesh.nvertices)
    if n_used > n_all:
        raise InputValueError(
            f"{what}, and without them the body falls into {n_used} pieces (the mesh has "
            f"{n_all}): each would move on its own. Give every element to a basis, or pass "
            "Model(..., allow_unused_elements=True) if the pieces are meant.")
    warnings.warn(f"{what}: the model has no mass or stiffness there. Give them to a basis, "
                  "or pass Model(..., allow_unused_elements=True) if the gap is meant.",
                  UnusedElementsWarning, stacklevel=4)


def _relative_corner_jacobians(mesh, tind):
    """The Jacobian determinant of each element's map at its corners (ne,
    ncorner; simplices: one value; :func:`.distortion.corner_jacobians`), over
    the element's size to the power dim."""
    t = mesh.t[:, tind]
    det = corner_jacobians(mesh.p, t, mesh)
    h = np.linalg.norm(np.ptp(mesh.p[:, t], axis=1), axis=0)
    return det / np.where(h > 0, h, 1.0)[:, None] ** mesh.dim()


def _check_fe_elements(mesh, tind, owner):
    p, t = mesh.p, mesh.t
    nodes = np.unique(t[:, tind])
    bad = ~np.all(np.isfinite(p[:, nodes]), axis=0)
    if bad.any():
        raise InvalidMeshError(f"node {nodes[bad][0]} of an FE zone has non-finite "
                               f"coordinates {_fmt(p[:, nodes[bad][0]])} ({int(bad.sum())} "
                               "such node(s)); fix the mesh's coordinates.")
    det = _relative_corner_jacobians(mesh, tind)
    big = np.abs(det).max(axis=1)
    zero = big <= DEGENERATE_TOL
    if zero.any():
        k = tind[np.flatnonzero(zero)[0]]
        raise InvalidMeshError(
            f"element {k} of FE zone bases[{owner[k]}] has zero {_MEASURE[mesh.dim()]} (nodes "
            f"{t[:, k].tolist()} at {_fmt(p[:, t[:, k]].T)}; {int(zero.sum())} such "
            "element(s)); remove or repair degenerate elements.")
    sgn = np.sign(det.sum(axis=1))
    tangled = (sgn[:, None] * det).min(axis=1) <= DEGENERATE_TOL * big
    if tangled.any():
        j = np.flatnonzero(tangled)[0]
        k, corner = tind[j], int(np.argmin(sgn[j] * det[j]))
        raise InvalidMeshError(
            f"element {k} of FE zone bases[{owner[k]}] is tangled (folded): its Jacobian "
            f"determinant is <= 0 at node {t[corner, k]} (nodes {t[:, k].tolist()} at "
            f"{_fmt(p[:, t[:, k]].T)}; {int(tangled.sum())} such element(s); a non-convex "
            "quadrilateral folds at its reflex corner); untangle or remesh it.")
    if mesh.dim() < 3 or t.shape[0] == 4:
        _check_folds(mesh, tind, owner)


def _check_folds(mesh, tind, owner):
    """Two zone elements sharing a facet, one of them in an FE zone, lie on
    its two sides (exact for convex elements)."""
    fe = np.zeros(mesh.nelements, dtype=bool)
    fe[tind] = True
    f2t = mesh.f2t
    t0, t1 = f2t[0], f2t[1]
    pair = (t1 >= 0) & (fe[t0] | fe[np.maximum(t1, 0)])
    pair &= (owner[t0] >= 0) & (owner[np.maximum(t1, 0)] >= 0)
    find = np.flatnonzero(pair)
    if not len(find):
        return
    t0, t1 = t0[find], t1[find]
    fold = same_side_of_facets(mesh.p, mesh.t, mesh.p[:, mesh.facets[:, find]], t0, t1)
    if fold.any():
        k = np.flatnonzero(fold)[0]
        raise InvalidMeshError(
            f"elements {t0[k]} and {t1[k]} (bases[{owner[t0[k]]}], bases[{owner[t1[k]]}]) lie "
            f"on the same side of their shared facet (nodes {mesh.facets[:, find[k]].tolist()}"
            f"): the mesh is folded (tangled) there ({int(fold.sum())} such facet(s)); "
            "untangle or remesh it.")


def _check_seams(mesh, owner):
    """Warn where two nodes of the zones lie at one place."""
    used = owner >= 0
    nodes = np.unique(mesh.t[:, used])
    x = mesh.p[:, nodes].T
    if len(x) < 2 or not np.all(np.isfinite(x)):
        return
    h = np.linalg.norm(np.ptp(mesh.p[:, mesh.t[:, used]], axis=1), axis=0)
    r = COINCIDENT_TOL * float(np.median(h))
    pairs = cKDTree(x).query_pairs(r, output_type="ndarray") if r > 0 else np.zeros((0, 2))
    if len(pairs):
        a, b = sorted(nodes[pairs[0]].tolist())
        zones = sorted({int(z) for z in owner[np.any(np.isin(mesh.t, [a, b]), axis=0)]
                        if z >= 0})
        warnings.warn(
            f"{len(pairs)} pair(s) of nodes of the zones lie at one place, e.g. nodes {a} and "
            f"{b} at x = {_fmt(mesh.p[:, a])} (elements of bases {zones}): an unmerged seam is "
            "a crack the body does not feel across (a load or a fixed end on one side does "
            "not reach the other). Merge them (mesh.remove_duplicate_nodes()), or keep them "
            "where the crack is meant.", UnmergedNodesWarning, stacklevel=4)
