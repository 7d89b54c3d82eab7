"""
guard.py
--------

The skull guard: the hard non-penetration step after the solve. The skull moves as two rigid
pieces (the cranium stays, the mandible turns and shifts with each recipe's jaw); a skin point
that ends inside a piece, or closer to it than a fraction of its rest distance, is put back out,
and the push is spread over the rings around it so that the skin lifts off as a smooth bump.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from usd_autorig.expressions.controls import FaceControls, move_with_jaw
from usd_autorig.geometry.surface import ClosestPoints
from usd_autorig.simulation.bones import BoneTargets, SkullBacking, moves_jaw
from usd_autorig.simulation.repair import FoldRepair
from usd_autorig.simulation.settings import SolverSettings

__all__ = ["GuardPiece", "SkullGuard"]


@dataclass(frozen=True, slots=True, eq=False)
class GuardPiece:
    """One rigid piece of the skull and the skin points it guards (working frame).

    Attributes
    ----------
    moves_with_jaw : bool
        True for the mandible, False for the cranium.
    faces : (t, 3) int64
        The piece's triangles (skull vertex indices).
    rim : (t,) bool
        Triangles on the piece's boundary: a point closest to one is off the footprint, never behind it.
    closest : ClosestPoints
        Signed-distance queries on the piece (pseudonormal sign).
    points : (g,) int64
        Local numbers of the guarded skin points: the free ones on the piece's front side at rest.
    clearance : (g,) float64
        Distance each keeps from the piece: ``skull_clearance`` times its rest distance.
    reach : (g,) float64
        Its rest distance minus the clearance: a point that moved less than this (relative to the
        piece) cannot have come within its clearance and is not queried.
    """

    moves_with_jaw: bool
    faces: NDArray[np.int64]
    rim: NDArray[np.bool_]
    closest: ClosestPoints
    points: NDArray[np.int64]
    clearance: NDArray[np.float64]
    reach: NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class SkullGuard:
    """The skull guard of one head (working frame).

    Attributes
    ----------
    settings : SolverSettings
        ``skull_clearance`` and ``skull_spread``.
    backing : SkullBacking
        The skull and the bone-backed skin points (they also keep the clearance along their anchor's normal).
    repair : FoldRepair
        Its fold patches give the rest positions and the rings, its neighbour mean spreads the push.
    controls : FaceControls or None
        Working frame: the jaw that moves the mandible.
    mandible : (s,) bool
        Skull vertices under skin that moves with the jaw (jaw weight at least one half); empty without a skull.
    pieces : tuple of GuardPiece
        The cranium, then the mandible (a piece with no triangle is left out).
    """

    settings: SolverSettings
    backing: SkullBacking
    repair: FoldRepair
    controls: FaceControls | None
    mandible: NDArray[np.bool_]
    pieces: tuple[GuardPiece, ...]

    @classmethod
    def build(cls, backing: SkullBacking, bones: BoneTargets, repair: FoldRepair,
              settings: SolverSettings) -> SkullGuard:
        """The skull in two rigid pieces, and the skin points each piece guards.

        The mandible is the part of the skull whose skin moves with the jaw (jaw
        weight of the skin point it lies under at least one half); the cranium is
        the rest; triangles joining the two are dropped (the gap between the
        jaws). Each piece guards the free skin points on its front side at rest
        (positive signed distance): none may end behind one of its faces.
        """
        if not backing.present:
            return cls(settings, backing, repair, bones.controls, np.zeros(0, bool), ())
        import igl

        sv, sf = backing.vertices, backing.faces
        _, src = cKDTree(bones.rest).query(sv) if backing.skin_vertex is None else (None, backing.skin_vertex)
        mandible = bones.jaw[src] >= 0.5
        lf = repair.local.free
        rest = bones.rest[repair.local.vertices[lf]]
        pieces = []
        for jaw, keep in ((False, ~mandible[sf].any(axis=1)), (True, mandible[sf].all(axis=1))):
            faces = sf[keep]
            if len(faces) == 0:
                continue
            rim_v = np.zeros(len(sv), bool)
            rim_v[np.asarray(igl.boundary_facets(faces)[0]).ravel()] = True
            rim = rim_v[faces].any(axis=1)
            cp = ClosestPoints(sv, faces)
            sd, _c, _face, _n = cp.signed(rest)
            ok = sd > 0  # on the piece's front side (over its footprint or beyond its rim)
            clear = settings.skull_clearance * sd[ok]
            # a point that moved (relative to the piece) less than reach cannot have come within its clearance
            pieces.append(GuardPiece(jaw, faces, rim, cp, lf[ok], clear, sd[ok] - clear))
        return cls(settings, backing, repair, bones.controls, mandible, tuple(pieces))

    def apply(self, x: NDArray[np.float64], bones: NDArray[np.float64], recipes,
              only: NDArray[np.bool_] | None = None) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Keep the skin outside the skull: ``x``, ``bones`` (3, nl, S) local positions and control targets.

        A guarded point inside a piece, or closer to it than ``skull_clearance`` of its rest
        distance, is moved to the closest point of the piece plus that clearance along the
        piece's normal (signed distance with pseudonormals, in the piece's own frame). Only
        points that moved farther relative to a piece than their rest clearance allows are
        queried. Bone-backed points also keep that fraction of their depth along their anchor's
        normal (the anchors move with their point's controls). Returns the positions (``x``,
        changed in place) and, per shape, how many points were moved. ``only`` (nl,) bool,
        optional: consider only these points (the others are known to be clear).
        """
        backing = self.backing
        if not backing.present:
            return x, np.zeros(x.shape[2], np.int64)
        clear = self.settings.skull_clearance
        backed = backing.local
        b_anchor, b_normal, b_depth, b_rest = backing.anchor, backing.normal, backing.depth, backing.rest
        if only is not None:
            keep = only[backed]
            backed, b_anchor, b_normal = backed[keep], b_anchor[keep], b_normal[keep]
            b_depth, b_rest = b_depth[keep], b_rest[keep]
        anchor = b_anchor.T[:, :, None] + (bones[:, backed] - b_rest.T[:, :, None])
        nrm = b_normal.T[:, :, None]
        d = np.einsum("jis,jis->is", x[:, backed] - anchor, nrm)
        lift = np.maximum(clear * b_depth[:, None] - d, 0.0)
        before = x.copy()
        x[:, backed] += lift[None] * nrm
        cw = self.controls
        patches = self.repair.patches
        for piece in self.pieces:
            cp, rim = piece.closest, piece.rim
            g, g_clear, reach = piece.points, piece.clearance, piece.reach
            if only is not None:
                keep = only[g]
                g, g_clear, reach = g[keep], g_clear[keep], reach[keep]
            rest = patches.rest[g]
            for j, r in enumerate(recipes):
                pts = x[:, g, j].T
                moves = piece.moves_with_jaw and moves_jaw(r)
                if moves:  # into the mandible's rest frame
                    pts = move_with_jaw(pts, cw, r, inverse=True)
                k = np.flatnonzero(np.linalg.norm(pts - rest, axis=1) > reach)
                if len(k) == 0:
                    continue
                sd, closest, face, normal = cp.signed(pts[k])
                hit = (sd < g_clear[k]) & ~rim[face]
                if not hit.any():
                    continue
                k = k[hit]
                out = closest[hit] + g_clear[k, None] * normal[hit]
                if moves:  # back to the moved mandible
                    out = move_with_jaw(out, cw, r)
                x[:, g[k], j] = out.T
        # every push, spread with a fall-off over the rings around the pushed points so that the skin
        # lifts off the bone as a smooth bump instead of a kink (pushes point out of the skull, and a
        # neighbour takes the largest of its neighbours' mean pushes, so none is pushed in)
        push = x - before
        hold = np.abs(push).sum(axis=0) > 0  # (nl, S)
        rings = self.settings.skull_spread
        is_free = self.repair.local.is_free
        for j in np.flatnonzero(hold.any(axis=0)):
            spread = push[:, :, j].T.copy()
            # the spread reaches ``rings`` rings around the pushed points: only those rows can change
            near = patches.rings(np.flatnonzero(hold[:, j]), rings)
            near_mean, near_free = self.repair.mean[near], ~hold[near, j]
            for _ring in range(rings):
                mean = near_mean @ spread
                cur = spread[near]
                take = near_free & (np.einsum("ij,ij->i", mean, mean) > np.einsum("ij,ij->i", cur, cur))
                spread[near[take]] = mean[take]
            spread[~is_free] = 0.0
            x[:, :, j] = before[:, :, j] + spread.T
        moved = np.abs(x - before).sum(axis=0) > 0
        return x, moved.sum(axis=0)
