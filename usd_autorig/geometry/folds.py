"""
folds.py
--------

Folded (inverted) triangles of a deformed surface: how they are found and how
they are settled. A triangle is folded when its unit normal is more than 90 degrees
from the mean unit normal of its one-ring, the triangles sharing a vertex with it
(each counted once per shared corner): the surface turned over against its
neighbours, whatever their size (a sum of area-weighted normals let one large
neighbour hide a crumpled strip of small ones). :class:`FoldPatches` settles folds by rigid patches
(``docs/expressions.md``, fold repair); :func:`inverted_triangles` is the
quality measure of the expression benchmark and tests.
"""

from __future__ import annotations

import copy

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csgraph, csr_matrix

from usd_autorig.geometry.align import kabsch_rotations
from usd_autorig.geometry.polygons import index_ranges
from usd_autorig.geometry.surface import edge_adjacency, triangle_incidence

__all__ = ["FoldPatches", "FoldTest", "SLIVER", "bent_edges", "folded_over", "fold_flags", "inverted_triangles",
           "new_folds", "testable"]


def _best_rigid(p: NDArray, q: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The rotation R (3, 3) and centroids (p_c, q_c) of the rigid motion that best maps points
    ``p`` (k, 3) onto ``q`` (k, 3): ``q ~ (p - p_c) @ R.T + q_c`` (least squares, no reflection)."""
    pc, qc = p.mean(axis=0), q.mean(axis=0)
    return kabsch_rotations((p - pc)[None], q - qc)[0], pc, qc


def _unit_components(normals: tuple[NDArray, NDArray, NDArray]) -> tuple[NDArray, NDArray, NDArray]:
    """The three components of unnormalised normals scaled to unit length (zero where degenerate)."""
    length = np.sqrt(normals[0] * normals[0] + normals[1] * normals[1] + normals[2] * normals[2])
    inv = np.divide(1.0, length, out=np.zeros_like(length), where=length > 0)
    return normals[0] * inv, normals[1] * inv, normals[2] * inv


#: triangles per block of :func:`folded_over`'s element-wise work (its temporaries stay in cache)
_BLOCK = 4096


def folded_over(x: NDArray, tris: NDArray, inc, inc_t) -> NDArray[np.bool_]:
    """(m, S) bool: triangles ``tris`` (m, 3) whose unit normal is more than 90 degrees from the mean
    unit normal of the triangles sharing a vertex with them (each counted once per shared corner),
    at positions ``x`` (3, n, S); ``inc`` is their (m, n) vertex incidence and ``inc_t`` its
    transpose (the fold test of :func:`inverted_triangles`). A triangle that collapsed to zero
    area counts as folded.

    The normals are worked out block by block of triangles (the temporaries stay in cache), every
    array component-major and contiguous: ``take`` gathers, and element-wise work on contiguous
    (block, S) arrays, release the interpreter lock, which the solver's other thread needs.
    """
    x = np.asarray(x, np.float64)
    shapes = x.shape[2]
    m = len(tris)
    unit = np.empty((3, m, shapes))
    for start in range(0, m, _BLOCK):
        t = tris[start : start + _BLOCK]
        a = x.take(t[:, 0], axis=1)  # (3, block, S)
        e1 = x.take(t[:, 1], axis=1)
        e1 -= a
        e2 = x.take(t[:, 2], axis=1)
        e2 -= a
        n0, n1, n2 = (unit[k, start : start + _BLOCK] for k in range(3))
        np.multiply(e1[1], e2[2], out=n0)
        n0 -= e1[2] * e2[1]
        np.multiply(e1[2], e2[0], out=n1)
        n1 -= e1[0] * e2[2]
        np.multiply(e1[0], e2[1], out=n2)
        n2 -= e1[1] * e2[0]
        length = n0 * n0
        length += n1 * n1
        length += n2 * n2
        np.sqrt(length, out=length)
        inv = np.divide(1.0, length, out=np.zeros_like(length), where=length > 0)
        n0 *= inv
        n1 *= inv
        n2 *= inv
    dot = None
    for k in range(3):  # the unit normal's dot with the other normals of its one-ring, by component
        ring = inc @ (inc_t @ unit[k])
        ring -= 3.0 * unit[k]
        ring *= unit[k]
        dot = ring if dot is None else np.add(dot, ring, out=dot)
    return dot <= 0


#: a triangle whose smallest altitude is under this fraction of its longest edge has no orientation
#: worth testing (ICT's heads have one or two: two corners 40 micrometres apart, its normal 81 degrees
#: from its one-ring's at rest; the slightest motion turns it over, and settling it undid a blink)
SLIVER = 0.01


def testable(rest: NDArray, tris: NDArray) -> NDArray[np.bool_]:
    """(t,) bool: the triangles ``tris`` (t, 3) whose fold is tested at ``rest`` (k, 3): not degenerate,
    and not a sliver (smallest altitude at least :data:`SLIVER` times the longest edge: ``2 A / L^2``)."""
    p = np.asarray(rest, np.float64)[tris]
    twice_area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    longest = np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2).max(axis=1)
    return (twice_area > 0) & (twice_area >= SLIVER * longest * longest)


def _normals(pos: NDArray, tris: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The unnormalised normals of triangles ``tris`` (t, 3) at positions ``pos`` (k, 3), as their
    three (t,) components."""
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    e1, e2 = b - a, c - a
    return (e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1], e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
            e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def _row_entries(csr, rows: NDArray) -> NDArray[np.int64]:
    """The column indices of the entries of rows ``rows`` of a CSR matrix, concatenated (a ragged gather,
    without building the sub-matrix)."""
    rows = np.asarray(rows)
    return csr.indices[index_ranges(csr.indptr[rows], csr.indptr[rows + 1] - csr.indptr[rows])]


def _marked(n: int, *indices: NDArray) -> NDArray[np.int64]:
    """The sorted distinct values of ``indices`` (each in [0, n))."""
    m = np.zeros(n, bool)
    for idx in indices:
        m[idx] = True
    return np.flatnonzero(m)


class FoldPatches:
    """A triangle sub-mesh on which folds are found and settled, one shape at a time.

    ``rest`` (k, 3) are its rest positions, ``tris`` (t, 3) its triangles (local
    indices), ``counted`` (t,) the triangles whose folds count (not folded at rest,
    :func:`testable`, and with every triangle around them in ``tris``), ``movable``
    (k,) the vertices a repair may move, ``unit`` the face size in the units of
    ``rest`` (patch sizes are fractions of it, so they do not depend on the mesh
    resolution). ``side`` (k,) int, optional, splits the surface in two (0: the upper lip, 1: the
    lower lip, -1: either, e.g. deep inside the mouth): a patch never joins vertices of sides 0
    and 1 directly, so each lip gets its own rigid motion (one rigid motion for a patch round a
    mouth corner would average the two lips and shut the mouth).
    """

    def __init__(self, rest: NDArray, tris: NDArray, counted: NDArray, movable: NDArray, unit: float = 1.0,
                 side: NDArray | None = None):
        k = len(rest)
        self.rest, self.tris, self.movable = rest, tris, movable
        self.side = None if side is None else np.asarray(side, np.int64)
        self.inc, self.inc_t = triangle_incidence(k, tris)
        self.counted = counted & testable(rest, tris) & ~self.folded(rest.T[:, :, None])[:, 0]
        adj = edge_adjacency(k, tris)
        self.adj = adj
        lengths = adj.tocoo()
        self.adj_len = coo_matrix((np.linalg.norm(rest[lengths.row] - rest[lengths.col], axis=1) / unit + 1e-12,
                                   (lengths.row, lengths.col)), shape=(k, k)).tocsr()

    def folded(self, x: NDArray) -> NDArray[np.bool_]:
        """(t, S) bool: triangles folded over at positions ``x`` (3, k, S) (see :func:`folded_over`)."""
        return folded_over(x, self.tris, self.inc, self.inc_t)

    def count(self, x: NDArray) -> NDArray[np.int64]:
        """(S,) counted folded triangles at positions ``x`` (3, k, S)."""
        return (self.folded(x) & self.counted[:, None]).sum(axis=0)

    def rings(self, seeds: NDArray, rings: int) -> NDArray[np.int64]:
        """The vertices (sorted indices) within ``rings`` edge rings of the ``seeds`` (indices)."""
        out = _marked(len(self.rest), seeds)
        for _ in range(rings):
            out = _marked(len(self.rest), out, _row_entries(self.adj, out))
        return out

    def unsplit(self) -> FoldPatches:
        """The same patches without the split into sides (a shallow copy sharing every array)."""
        out = copy.copy(self)
        out.side = None
        return out

    def _subgraph(self, keep: NDArray) -> csr_matrix:
        """The edge adjacency among the vertices ``keep`` (sorted indices), in their order."""
        lut = np.full(len(self.rest), -1, np.int64)
        lut[keep] = np.arange(len(keep))
        length = np.diff(self.adj.indptr)[keep]
        col = lut[_row_entries(self.adj, keep)]
        inside = col >= 0
        if self.side is not None:  # no edge between the two sides
            a, b = self.side[np.repeat(keep, length)], self.side[keep[np.maximum(col, 0)]]
            inside &= (a == b) | (a < 0) | (b < 0)
        # entries come row by row: the kept ones of each row make that row of the sub-matrix
        row = np.repeat(np.arange(len(keep)), length)
        indptr = np.zeros(len(keep) + 1, np.int64)
        np.cumsum(np.bincount(row[inside], minlength=len(keep)), out=indptr[1:])
        return csr_matrix((np.ones(int(indptr[-1])), col[inside], indptr), shape=(len(keep), len(keep)))

    def _reach(self, seeds: NDArray, limit: float) -> tuple[NDArray, NDArray]:
        """Distance (k,) along mesh edges from the nearest of the ``seeds`` (vertex indices), in face
        sizes, up to ``limit`` (inf beyond), and that nearest seed (k,) (negative beyond)."""
        dist, _pred, source = csgraph.dijkstra(self.adj_len, indices=seeds, limit=limit, min_only=True,
                                               return_predecessors=True)
        return dist, source

    def _local_flags(self, pos: NDArray, changed: NDArray) -> tuple[NDArray, NDArray]:
        """The triangles whose fold flag a change of the ``changed`` (k,) vertices can alter (those with a
        vertex within one ring of them) and their counted flags at positions ``pos`` (k, 3)."""
        near = _marked(len(pos), changed, _row_entries(self.adj, changed))
        tri_a = _marked(len(self.tris), _row_entries(self.inc_t, near))  # the triangles that can change
        va = _marked(len(pos), self.tris[tri_a].ravel())
        tri_b = _marked(len(self.tris), _row_entries(self.inc_t, va))  # every triangle around them
        t = self.tris[tri_b]
        nb = _unit_components(_normals(pos, t))  # three (len(tri_b),) components
        lut = np.full(len(pos), -1, np.int64)
        lut[va] = np.arange(len(va))
        corner = lut[t.T.ravel()]  # corner by corner, as (3 t,)
        ok = corner >= 0
        vsum = [np.bincount(corner[ok], weights=np.tile(c, 3)[ok], minlength=len(va)) for c in nb]
        pos_b = np.full(len(self.tris), -1, np.int64)
        pos_b[tri_b] = np.arange(len(tri_b))
        at = pos_b[tri_a]
        l0, l1, l2 = lut[self.tris[tri_a]].T
        dot = sum(c[at] * (vs[l0] + vs[l1] + vs[l2] - 3.0 * c[at]) for c, vs in zip(nb, vsum))
        return tri_a, (dot <= 0) & self.counted[tri_a]

    def _rigid_patches(self, pos: NDArray, bad: NDArray, core_size: float, blend_size: float,
                       reach: tuple[NDArray, NDArray] | None = None) -> NDArray:
        """``pos`` (k, 3) with each connected patch around the ``bad`` (t,) triangles (their vertices
        and what lies within ``core_size`` of them, face sizes) moved by its best rigid motion, blended
        back with a smooth fall-off over ``blend_size`` around it (each vertex there follows the patch
        of its nearest folded vertex). ``reach``: the :meth:`_reach` of the ``bad`` triangles' vertices
        up to at least ``core_size + blend_size``, when known (distances within a limit do not depend on
        the limit)."""
        if reach is None:
            reach = self._reach(np.unique(self.tris[bad]), core_size + blend_size)
        dist, source = reach
        far = dist > core_size + blend_size
        if far.any():
            dist, source = np.where(far, np.inf, dist), np.where(far, -9999, source)
        core = (dist <= core_size) & self.movable
        n_patch, label_core = csgraph.connected_components(self._subgraph(np.flatnonzero(core)), directed=False)
        label = np.full(len(pos), -1, np.int64)
        label[core] = label_core
        reach = np.isfinite(dist) & self.movable & ~core
        src = source[reach]
        label[reach] = np.where(src >= 0, label[np.maximum(src, 0)], -1)  # the patch of the nearest seed
        t = np.clip((np.where(np.isfinite(dist), dist, np.inf) - core_size) / blend_size, 0.0, 1.0)
        phi = np.where(core, 1.0, 1.0 - t * t * (3.0 - 2.0 * t))
        out = pos.copy()
        sel = np.flatnonzero(label >= 0)
        order = np.argsort(label[sel], kind="stable")
        sel = sel[order]
        bounds = np.searchsorted(label[sel], np.arange(n_patch + 1))
        for c in range(n_patch):
            members = sel[bounds[c] : bounds[c + 1]]
            idx = members[core[members]]
            if len(idx) < 3:
                rot, pc, qc = np.eye(3), self.rest[idx].mean(axis=0), pos[idx].mean(axis=0)
            else:
                rot, pc, qc = _best_rigid(self.rest[idx], pos[idx])
            target = (self.rest[members] - pc) @ rot.T + qc
            out[members] += phi[members, None] * (target - pos[members])
        return out

    def settle(self, x: NDArray, finish=None,
               steps=((0.02, 0.05), (0.04, 0.1), (0.06, 0.15), (0.08, 0.2), (0.1, 0.25), (0.15, 0.3), (0.2, 0.4)),
               only: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray]:
        """Replace each patch of folded skin by its best rigid motion, blended in over a few rings.

        ``x`` (3, k, S) positions. For each shape with counted folds, the movable
        vertices of its folded triangles (grown by a few rings) are split into
        connected patches; each patch is moved by the rigid motion that best fits
        its solved positions (a rigid motion folds nothing), blended back into the
        solved field around it. Each step ``(core size, blend size)`` (face sizes)
        is tried from the same state, widening the patch, until no counted fold
        remains; up to three passes follow a fold that moves. ``finish`` (optional)
        post-processes a candidate that would be kept, ``finish(trial (3, k, 1), shape,
        changed (k,) bool) -> (3, k, 1)`` (the skull guard on the vertices the trial
        moved; it may work in place); the finished candidate is counted again and kept
        only if it still qualifies. Only the triangles a trial can change are re-tested.
        Each shape keeps its state with the fewest folds. ``only`` (indices), optional: the shapes
        that may be folded (the others are known to have no counted fold and are not tested).
        Returns the positions, per shape the vertices moved and the folds left.
        """
        if only is None:
            all_flags = self.folded(x) & self.counted[:, None]
        else:
            only = np.asarray(only, np.int64)
            all_flags = np.zeros((len(self.tris), x.shape[2]), bool)
            if len(only):
                all_flags[:, only] = self.folded(x[:, :, only]) & self.counted[:, None]
        counts = all_flags.sum(axis=0)
        moved = np.zeros(x.shape[2], np.int64)
        for j in np.flatnonzero(counts):
            seen = set()
            origin = x[:, :, j].T.copy()
            flags = all_flags[:, j].copy()
            for _pass in range(3):  # later passes start from the best state of the one before
                start = x[:, :, j].T.copy()
                seen.add(tuple(np.flatnonzero(flags)))
                best = None
                reach = self._reach(np.unique(self.tris[flags]), max(c + b for c, b in steps))
                def wanted(now, left):
                    # fewer folds, or (first in the pass) as many elsewhere: followed next pass
                    return left < counts[j] or (best is None and left == counts[j]
                                                and tuple(np.flatnonzero(now)) not in seen)

                for core_size, blend_size in steps:
                    trial = self._rigid_patches(start, flags, core_size, blend_size, reach)
                    changed = np.any(trial != start, axis=1)
                    tri_a, now_a = self._local_flags(trial, np.flatnonzero(changed))
                    now = flags.copy()
                    now[tri_a] = now_a
                    left = int(now.sum())
                    if not wanted(now, left):
                        continue  # not kept either way: no need to finish it
                    if finish is not None:  # the finished candidate, re-tested where finishing moved it
                        done = finish(np.ascontiguousarray(trial.T)[:, :, None], j, changed)[:, :, 0].T
                        again = np.flatnonzero(np.any(done != trial, axis=1))
                        if len(again):
                            tri_b, now_b = self._local_flags(done, again)
                            now[tri_b] = now_b
                            left = int(now.sum())
                        trial = done
                        if not wanted(now, left):
                            continue
                    best, counts[j], best_flags = trial, left, now
                    if left == 0:
                        break
                if best is None:
                    break
                x[:, :, j] = best.T
                flags = best_flags
                if counts[j] == 0:
                    break
            moved[j] = int(np.any(x[:, :, j].T != origin, axis=1).sum())
        return x, moved, counts


class FoldTest:
    """The fold test of one mesh, built once for many shapes: which triangles a shape folds over.

    ``vertices`` (n, 3) float are the rest positions, ``faces`` (m, 3) int the triangles (all of
    them: skin and parts). A triangle counts when it is :func:`testable` (neither degenerate nor a
    sliver) and not folded at rest.
    """

    def __init__(self, vertices: NDArray, faces: NDArray):
        self.rest = np.asarray(vertices, float)
        self.faces = f = np.asarray(faces, np.int64)
        self.inc, self.inc_t = triangle_incidence(len(self.rest), f)
        self.counted = testable(self.rest, f) & ~self._flags(self.rest)

    def _flags(self, positions: NDArray) -> NDArray[np.bool_]:
        return folded_over(np.asarray(positions, float).T[:, :, None], self.faces, self.inc, self.inc_t)[:, 0]

    def folds(self, displacement: NDArray) -> NDArray[np.int64]:
        """Sorted indices into ``faces`` of the counted triangles folded over at rest + ``displacement`` (n, 3)."""
        return self.many([displacement])[0]

    def many(self, displacements) -> list[NDArray[np.int64]]:
        """:meth:`folds` of several shapes (each (n, 3)), tested together."""
        out = [np.zeros(0, np.int64) for _ in displacements]
        # at rest no counted triangle is folded: a shape that moves nothing has none
        moving = [j for j, d in enumerate(displacements) if len(self.faces) and np.any(np.asarray(d, float) != 0)]
        if not moving:
            return out
        x = np.stack([(self.rest + np.asarray(displacements[j], float)).T for j in moving], -1)  # (3, n, S)
        flags = folded_over(x, self.faces, self.inc, self.inc_t) & self.counted[:, None]
        for k, j in enumerate(moving):
            out[j] = np.flatnonzero(flags[:, k])
        return out


def fold_flags(vertices: NDArray, faces: NDArray) -> NDArray[np.bool_]:
    """(m,) bool: triangles whose unit normal is more than 90 degrees from the mean unit normal of
    their one-ring (:func:`folded_over`)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    return folded_over(v.T[:, :, None], f, *triangle_incidence(len(v), f))[:, 0]


def inverted_triangles(vertices: NDArray, faces: NDArray, displacement: NDArray) -> tuple[int, int]:
    """Count inverted triangles of a shape.

    Parameters
    ----------
    vertices : (n, 3) float
        Rest vertices.
    faces : (m, 3) int
    displacement : (n, 3) float
        The shape's displacement.

    Returns
    -------
    folded : int
        Triangles folded over in the deformed surface (their unit normal more than
        90 degrees from the mean normal of their one-ring, :func:`folded_over`) that
        were not folded at rest: the mesh turned over locally. This is the quality
        target (0).
    turned : int
        Triangles whose normal turned more than 90 degrees from its rest normal
        (also counts large legitimate rotations, e.g. inside the mouth corners
        when the lips part).
    """
    v = np.asarray(vertices, float)
    w = v + np.asarray(displacement, float)
    f = np.asarray(faces, np.int64)
    n0 = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n1 = np.cross(w[f[:, 1]] - w[f[:, 0]], w[f[:, 2]] - w[f[:, 0]])
    ok = np.linalg.norm(n0, axis=1) > 0
    folded = len(new_folds(v, f, displacement))
    turned = (np.einsum("ij,ij->i", n0, n1) <= 0) & ok
    return folded, int(turned.sum())


def new_folds(vertices: NDArray, faces: NDArray, displacement: NDArray) -> NDArray[np.int64]:
    """Indices into ``faces`` (m, 3) of the triangles folded over (:func:`fold_flags`) at
    ``vertices + displacement`` (n, 3) that were neither folded nor degenerate at rest
    ``vertices`` (n, 3): the folds a shape makes, sorted."""
    return FoldTest(vertices, faces).folds(displacement)


def bent_edges(vertices: NDArray, faces: NDArray, displacement: NDArray, degrees: float = 20.0,
               mask: NDArray | None = None) -> int:
    """How many edges a shape bends: interior edges (two triangles) whose dihedral angle changes by
    more than ``degrees`` between rest ``vertices`` (n, 3) and ``vertices + displacement`` (n, 3)
    (the crease measure of the expression benchmark). ``mask`` (n,) bool, optional: only edges
    with both ends in it. Triangles degenerate at rest or posed are left out."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(f)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    same = np.all(edges[1:] == edges[:-1], axis=1)
    first = np.flatnonzero(same)
    # interior edges: exactly two triangles (an edge shared three times or more is left out)
    single = np.ones(len(first), bool)
    single[1:] &= first[1:] != first[:-1] + 1
    single[:-1] &= first[:-1] + 1 != first[1:]
    first = first[single]
    a, b = owner[first], owner[first + 1]
    e = edges[first]
    if mask is not None:
        keep = np.asarray(mask, bool)[e].all(axis=1)
        a, b = a[keep], b[keep]

    def angles(x):
        n = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
        length = np.linalg.norm(n, axis=1)
        unit = np.divide(n, length[:, None], out=np.zeros_like(n), where=length[:, None] > 0)
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", unit[a], unit[b]), -1.0, 1.0))), length

    rest, l0 = angles(v)
    posed, l1 = angles(v + np.asarray(displacement, float))
    ok = (l0[a] > 0) & (l0[b] > 0) & (l1[a] > 0) & (l1[b] > 0)
    return int(np.count_nonzero(ok & (np.abs(posed - rest) > degrees)))
