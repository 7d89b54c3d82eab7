"""
repair.py
---------

The fold repair after the solve: where a triangle has folded over (the skin bunched past what the
membrane resolved in the iterations), the displacement around it is relaxed toward its
neighbours' mean over a growing ring; the folds the relaxation leaves are settled by rigid patches
(:meth:`usd_autorig.geometry.folds.FoldPatches.settle`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from usd_autorig.geometry.folds import FoldPatches, folded_over
from usd_autorig.geometry.surface import laplacian_smooth, neighbour_mean, triangle_incidence
from usd_autorig.simulation.region import LocalVertices
from usd_autorig.simulation.settings import SolverSettings

__all__ = ["FoldRepair"]

log = logging.getLogger(__name__)

#: when the relaxation leaves a shape folded with the held vertices moving only at the folds and
#: the ring around them, it is relaxed again with them free these many rings around the folds, in
#: turn, then everywhere
HELD_LOOSE_RINGS = (4, 10)

#: the (core, blend) sizes (face sizes) of the second, unsplit settle round a mouth corner
_SMALL_STEPS = ((0.02, 0.05), (0.04, 0.1), (0.06, 0.15))


@dataclass(frozen=True, slots=True, eq=False)
class FoldRepair:
    """The skin the repair works on: every skin triangle within the local vertices (working frame).

    Attributes
    ----------
    settings : SolverSettings
        ``untangle_rounds`` and ``untangle_smoothing`` size the relaxation.
    local : LocalVertices
    triangles : (t, 3) int64
        Local numbers of the skin triangles whose three corners the solve touches.
    patches : FoldPatches
        Those triangles at rest (local vertices, the free ones movable): folds are found and
        settled on it, and its edge adjacency ``patches.adj`` (nl, nl) is the relaxation's.
    mean : (nl, nl) CSR float64
        The neighbour-mean operator of that adjacency
        (:func:`~usd_autorig.geometry.surface.neighbour_mean`).
    held : (nl,) bool
        The local vertices the relaxation holds where the solve put them as far as it can (the lid
        margins in contact: a relaxation growing along a closed eye blends the two lids' motion and
        undoes the blink): first it moves only those of the triangles folded before it and the ring
        around them, then those within :data:`HELD_LOOSE_RINGS` rings, then every one, each step
        only for the shapes still folded. The rigid patches move them only for a shape whose folds
        the patches around them (:attr:`around`) cannot settle.
    around : FoldPatches or None
        The fold patches with the held vertices fixed (None when none is held): tried first.
    """

    settings: SolverSettings
    local: LocalVertices
    triangles: NDArray[np.int64]
    patches: FoldPatches
    mean: csr_matrix
    held: NDArray[np.bool_]
    around: FoldPatches | None = None

    @classmethod
    def build(cls, rest: NDArray[np.float64], skin_faces: NDArray[np.int64], local: LocalVertices,
              settings: SolverSettings, lip_side: NDArray[np.int64] | None = None,
              held: NDArray[np.bool_] | None = None) -> FoldRepair:
        """The repair of ``skin_faces`` (k, 3) int64 at ``rest`` (n, 3) float64 working frame.
        ``lip_side`` (n,) int64, given where the lips are separate surfaces: 0 on the upper lip, 1 on
        the lower, -1 where either (deep in the mouth): a rigid patch stays on one lip
        (:class:`usd_autorig.geometry.folds.FoldPatches`). ``held`` (n,) bool (default none): the
        head vertices kept where the solve put them as far as the repair can (:attr:`held`)."""
        pos = local.position
        ext = pos[skin_faces[np.all(pos[skin_faces] >= 0, axis=1)]]
        side = None if lip_side is None else np.asarray(lip_side)[local.vertices]
        hold = np.zeros(len(local.vertices), bool) if held is None else held[local.vertices]
        patches = FoldPatches(rest[local.vertices], ext, np.ones(len(ext), bool), local.is_free, side=side)
        around = FoldPatches(rest[local.vertices], ext, np.ones(len(ext), bool), local.is_free & ~hold, side=side) \
            if hold.any() else None
        return cls(settings, local, ext, patches, neighbour_mean(patches.adj), hold, around)

    def settle(self, x: NDArray[np.float64], finish=None, split: NDArray[np.bool_] | None = None):
        """Settle the folds left at positions ``x`` (3, nl, S) with rigid patches
        (:meth:`FoldPatches.settle`): the positions, and per shape the vertices moved and the folds left.
        Patches that leave the held vertices where they are go first; a shape they leave folded is
        settled again with them movable. Where the patches are split by lip, the folds they leave
        (mostly right at a mouth corner, where the two lips meet) get a second settle with small
        unsplit patches (``_SMALL_STEPS``: larger ones round a corner would average the lips and shut
        the mouth), from the first one's result.

        ``split`` (S,) bool, optional (default: every shape): the shapes whose patches are split by
        lip, those that part the lips (an open jaw). A shape with the lips together settles with
        unsplit patches: there the two lips move as one surface, and a patch cut along the seam
        would settle each half apart and tear the mouth corner the shape pulls."""
        if self.patches.side is None or split is None or np.all(split):
            return self._settle(x, finish, True)
        split = np.asarray(split, bool)
        if not split.any():
            return self._settle(x, finish, False)
        x = x.copy()
        moved = np.zeros(x.shape[2], np.int64)
        left = np.zeros(x.shape[2], np.int64)
        for flag in (True, False):
            idx = np.flatnonzero(split == flag)
            sub_finish = None if finish is None else (lambda xx, j, changed, idx=idx: finish(xx, idx[j], changed))
            xs, m, k = self._settle(np.ascontiguousarray(x[:, :, idx]), sub_finish, flag)
            x[:, :, idx], moved[idx], left[idx] = xs, m, k
        return x, moved, left

    def _settle(self, x: NDArray[np.float64], finish, split_lips: bool):
        """:meth:`settle` of shapes that all part the lips (``split_lips``) or all keep them together."""
        around, patches = self.around, self.patches
        if not split_lips and patches.side is not None:
            around = None if around is None else around.unsplit()
            patches = patches.unsplit()
        moved = np.zeros(x.shape[2], np.int64)
        if around is not None:
            x, moved, left = around.settle(x, finish=finish)
            if not left.any():
                return x, moved, left
        x, again, left = patches.settle(x, finish=finish, only=None if around is None else np.flatnonzero(left))
        moved = moved + again
        if split_lips and patches.side is not None and left.any():
            x, again, left = patches.unsplit().settle(x, finish=finish, steps=_SMALL_STEPS, only=np.flatnonzero(left))
            moved = moved + again
        return x, moved, left

    def relax(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
        """Reduce folded triangles by relaxing the displacement around them.

        ``x`` (3, nl, S): solved positions of the local vertices. Where the solve left
        triangles folded over (muscle and control targets bunching the skin past what
        the membrane resolved, mostly at the mouth corners, inside the lips and at the
        lid margins), the displacement of the free vertices around them is relaxed
        toward its neighbours' mean, over a patch that grows round after round. Each
        shape keeps the state with the fewest folds (never more than the solve left).
        The work runs on the sub-mesh the patches can reach. Returns the repaired
        positions and, per shape, how many vertices were relaxed and how many
        triangles stay folded.
        """
        x, relaxed, count = self._relax(x, 1)
        for loose in (*HELD_LOOSE_RINGS, None):
            if not (self.held.any() and count.any()):
                break
            x, again, count = self._relax(x, loose, count)
            relaxed = relaxed + again
        return x, relaxed, count

    def _relax(self, x: NDArray[np.float64], loose_rings: int | None, count: NDArray[np.int64] | None = None
               ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
        """:meth:`relax` with the held vertices moving only within ``loose_rings`` rings of the folds
        the solve left (None: everywhere). ``count`` (S,), when known: the counted folds at ``x``
        (only the shapes with some are tested again)."""
        rounds = self.settings.untangle_rounds
        relaxed = np.zeros(x.shape[2], np.int64)
        if count is None:
            bad = self.patches.folded(x) & self.patches.counted[:, None]
            best_count = bad.sum(axis=0)
            todo = np.flatnonzero(best_count)
        else:
            best_count = np.array(count, np.int64)
            todo = np.flatnonzero(best_count)
            bad = np.zeros((len(self.triangles), x.shape[2]), bool)
            bad[:, todo] = self.patches.folded(x[:, :, todo]) & self.patches.counted[:, None]
        growth = [1 + r // 2 for r in range(rounds)]  # rings added per round: the patch grows
        if count is not None and len(todo):
            # loosening the held vertices changes only the shapes whose patches can reach one: the
            # others were relaxed as far as this relaxation takes them
            reach = np.zeros((len(self.local.vertices), len(todo)))
            for k, j in enumerate(todo):
                reach[self.triangles[bad[:, j]].ravel(), k] = 1.0
            for _ in range(sum(growth)):
                reach += self.patches.adj @ reach
            todo = todo[((reach > 0) & (self.held & self.local.is_free)[:, None]).any(axis=0)]
        if len(todo) == 0 or rounds <= 0:
            return x, relaxed, best_count

        def grow(mask, rings):
            out = np.zeros(len(mask), bool)
            out[self.patches.rings(np.flatnonzero(mask), rings)] = True
            return out

        zone = np.zeros(len(self.local.vertices), bool)
        zone[self.triangles[bad[:, todo].any(axis=1)].ravel()] = True
        zone = grow(zone, sum(growth))  # every vertex a patch may reach
        near = grow(zone, 2)  # their triangles, and the triangles around those (for the ring normals)
        tri3 = np.flatnonzero(near[self.triangles].any(axis=1))
        sub_v = np.unique(self.triangles[tri3])
        lut = np.full(len(self.local.vertices), -1, np.int64)
        lut[sub_v] = np.arange(len(sub_v))
        sub_t = lut[self.triangles[tri3]]
        counted = grow(zone, 1)[self.triangles[tri3]].any(axis=1)  # the triangles whose flag can change
        inc, inc_t = triangle_incidence(len(sub_v), sub_t)
        keep = self.patches.counted[tri3] & counted
        sadj = self.patches.adj[sub_v][:, sub_v].tocsr()
        # a vertex that can move (in the zone) has all its neighbours in sub_v: its row of the
        # neighbour mean is the same on the sub-mesh
        smean = self.mean[sub_v][:, sub_v].tocsr()
        movable = (zone & self.local.is_free)[sub_v]
        rest = self.patches.rest[sub_v].T[:, :, None]

        def folds(xx):
            return folded_over(xx, sub_t, inc, inc_t) & keep[:, None]

        cur = x[:, sub_v][:, :, todo]
        folded = folds(cur)
        outside = best_count[todo] - folded.sum(axis=0)  # folds no patch can reach stay as they are
        mark = np.zeros((len(sub_v), len(todo)), bool)
        # a held vertex moves only at the folds the solve left (their corners and the rings around them)
        loose = (inc_t @ folded.astype(np.float64)) > 0
        for _ in range(loose_rings or 0):
            loose |= (sadj @ loose.astype(np.float64)) > 0
        movable = movable[:, None] & (~self.held[sub_v][:, None] | loose | (loose_rings is None))
        for rnd in range(rounds):
            mark |= (inc_t @ folded.astype(np.float64)) > 0
            for _ in range(growth[rnd]):
                mark |= (sadj @ mark.astype(np.float64)) > 0
            mark &= movable
            # vertex-major (ns, 3, T), so that one product per sweep relaxes all three components; only
            # the rows some shape marked change
            d = laplacian_smooth((cur - rest).transpose(1, 0, 2), sadj, self.settings.untangle_smoothing,
                                 mask=mark[:, None, :], mean=smean)
            cur = rest + d.transpose(1, 0, 2)
            folded = folds(cur)
            count = folded.sum(axis=0) + outside
            relaxed[todo] = mark.sum(axis=0)
            better = count < best_count[todo]
            for j in np.flatnonzero(better):
                x[:, sub_v, todo[j]] = cur[:, :, j]
            best_count[todo[better]] = count[better]
            log.debug("untangle round %d: folded %s", rnd, count)
            going = count > 0  # shapes without folds are done
            if not going.any():
                break
            todo, cur, folded, mark, outside, movable = (todo[going], cur[:, :, going], folded[:, going],
                                                         mark[:, going], outside[going], movable[:, going])
        return x, relaxed, best_count
