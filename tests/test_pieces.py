"""Smoothing-cell pieces (:mod:`skfem_meshfree.integration.pieces`): the fast
and fallback side keys, and the numba kernels against numpy expressions."""
import numpy as np
import pytest

import skfem_meshfree.integration.pieces as P
from skfem_meshfree.integration.lbi import cell_entries

from .helpers import make_mesh


@pytest.mark.parametrize("kind", ["quad", "tri"])
def test_pieces_2d_fallback_keys_give_the_same_pieces(kind, monkeypatch):
    """Shared sides found from mesh.t2f (the fast path) or by sorting node keys
    (the fallback, for meshes whose t2f order differs): the same pieces."""
    m = make_mesh(kind, 6, 0.2, 2)
    tind = np.arange(m.nelements)
    a = P.pieces_2d(m, tind)
    monkeypatch.setattr(P, "edge_keys_2d", lambda mesh, tind, topology=None: None)
    b = P.pieces_2d(m, tind)
    assert np.allclose(a.vol, b.vol, rtol=1e-14)
    assert len(a.xb) == len(b.xb)
    key = np.lexsort(a.xb.reshape(len(a.xb), -1).T)
    keyb = np.lexsort(b.xb.reshape(len(b.xb), -1).T)
    assert np.allclose(a.xb[key], b.xb[keyb])


@pytest.mark.parametrize("kind", ["quad", "tri", "hex"])
def test_piece_kernels_equal_the_numpy_expressions(kind):
    """The numba kernels of the LBI pieces (side points, side keys, cell
    entries) against the numpy expressions they replaced: bitwise equal."""
    m = make_mesh(kind, 6 if kind != "hex" else 3, 0.2, 2)
    tind = np.arange(1, m.nelements, 2)
    Z = P.zone_pieces(m, tind)
    nv = m.t.shape[0]
    piece = np.repeat(np.arange(len(tind)) * nv, nv) + np.tile(np.arange(nv), len(tind))
    nf = Z.face_ptr[1] - Z.face_ptr[0]
    nqb = Z.xb.shape[1]
    f = Z.face_id.reshape(-1, nf)[piece]
    sg = Z.face_sign.reshape(-1, nf)[piece]
    idx = (f[:, :, None] * nqb + np.arange(nqb)[None, None, :]).reshape(len(f), -1)
    nw = (sg[:, :, None, None] * Z.nw[f]).reshape(-1, Z.nw.shape[-1])
    ptr, idx2, nw2 = cell_entries(Z, piece)
    assert np.array_equal(ptr, np.arange(len(f) + 1) * nf * nqb)
    assert np.array_equal(idx2, idx.ravel()) and np.array_equal(nw2, nw)
    if kind == "hex":
        return
    G = P.segment_rule(2)
    A, d, _ = P.sides_2d(np.ascontiguousarray(m.p), np.ascontiguousarray(m.t[:, tind]))
    first = np.unique(np.random.default_rng(0).integers(0, len(A), 50))
    RA, RB = np.random.default_rng(1).uniform(size=(2, nv * 4, 2))
    X, N, R = P.side_points_2d(A, d, first, G, RA, RB)
    Au, du = A[first], d[first]
    assert np.array_equal(X, Au[:, None, :] + G[None, :, None] * du[:, None, :])
    assert np.array_equal(N, np.broadcast_to(
        (np.stack([du[:, 1], -du[:, 0]], -1) / len(G))[:, None, :], X.shape))
    loc = first % len(RA)
    assert np.array_equal(R, RA[loc][:, None, :] + G[None, :, None]
                          * (RB[loc] - RA[loc])[:, None, :])
    t, t2f, fac = m.t[:, tind], m.t2f[:, tind], m.facets
    lf, nfac = P.compact_ids(t2f)
    keys = []
    for k in range(nv):
        v, fn, fp = t[k], t2f[k], t2f[(k - 1) % nv]
        keys += [2 * lf[k] + (fac[1, fn] == v), 2 * lf[(k - 1) % nv] + (fac[1, fp] == v),
                 2 * nfac + np.arange(len(tind)) * nv + k,
                 2 * nfac + np.arange(len(tind)) * nv + (k - 1) % nv]
    assert np.array_equal(P.edge_keys_2d(m, tind), np.stack(keys))
    bad = t2f.copy()
    bad[0, 3] = bad[1, 3]  # a facet that is not the cell's edge (0, 1)
    assert not P.facets_follow_cells(np.ascontiguousarray(t, dtype=np.int64), bad,
                                     np.ascontiguousarray(fac, dtype=np.int64))


@pytest.mark.parametrize("kind", ["line", "tri", "quad", "tet", "hex"])
def test_pieces_fill_their_elements(kind):
    """The pieces of every cell type (:mod:`.pieces`, :mod:`.pieces_3d`, measures
    from :func:`~.pieces_base.finish_pieces`) add up to the elements' measures,
    one piece per vertex."""
    import skfem

    from skfem_meshfree.integration.pieces_base import Pieces
    m = make_mesh(kind, {"line": 8, "tri": 4, "quad": 4, "tet": 4, "hex": 4}[kind], 0.1, 3)
    tind = np.arange(m.nelements)
    Z = P.zone_pieces(m, tind)
    assert isinstance(Z, Pieces) and len(Z.vol) == m.t.shape[0] * m.nelements
    e = {"line": skfem.ElementLineP1, "tri": skfem.ElementTriP1, "quad": skfem.ElementQuad1,
         "tet": skfem.ElementTetP1, "hex": skfem.ElementHex1}[kind]()
    ref = skfem.Functional(lambda w: 1.0 + 0.0 * w.x[0]).elemental(skfem.Basis(m, e))
    assert np.allclose(Z.vol.reshape(m.nelements, -1).sum(axis=1), ref, rtol=1e-12)
    assert (Z.vol > 0).all()
