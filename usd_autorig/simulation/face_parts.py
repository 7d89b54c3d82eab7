"""
face_parts.py
-------------

The parts of a head around the skin: the lips and lids (whether each pair is two separate
surfaces, and which vertices lie on which side), the rigid parts (eyeballs turned by the gaze,
lower teeth and tongue moved with the jaw) and the followers (lashes, brows, caruncles: every
other part, moved with the closest skin point and settled where it folds).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.expressions.controls import FaceControls, move_with_jaw, rotate_about
from usd_autorig.expressions.lips import LipAnalysis, analyse_lips
from usd_autorig.expressions.parts import Parts, find_parts
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.geometry.folds import FoldPatches
from usd_autorig.simulation.bones import moves_jaw
from usd_autorig.simulation.frame import WorkingFrame

__all__ = ["head_parts", "FaceParts", "EYE_OPENING_RATIO"]

#: an eye whose lid-margin midpoints are this many times further apart along the skin than straight
#: across has an opening (the path goes around a corner of the eye): its lids are separate even when
#: the lip analysis's second test fails (on MakeHuman's heads the skin wrapping into the socket lies
#: near the middle of the opening). Open eyes measure 1.97-2.48 (ICT-FaceKit, MakeHuman), fused lids
#: 1.0-1.24 (Lee Perry-Smith, the MeshMonk template).
EYE_OPENING_RATIO = 1.8


def head_parts(vertices: NDArray[np.float64], faces: NDArray[np.int64], controls: FaceControls | None) -> Parts:
    """The split of a head (``vertices`` (n, 3) file space, ``faces`` (m, 3)) into skin and parts
    (:func:`~usd_autorig.expressions.parts.find_parts`); without controls every vertex a face
    uses is skin and there are no parts."""
    if controls is not None:
        return find_parts(vertices, faces, controls)
    n = len(vertices)
    used = np.zeros(n, bool)
    used[faces.ravel()] = True
    none = np.zeros(n, bool)
    return Parts(used, (none, none), none, np.full(n, -1, np.int64), (), np.zeros((n, 3), np.int64),
                 np.zeros((n, 3)))


@dataclass(frozen=True, slots=True, eq=False)
class FaceParts:
    """The lips, the lids and the parts that move with the skin, and how they move.

    Attributes
    ----------
    parts : Parts
        The split of the head's vertices into skin, eyeballs, jaw-rigid parts and followers.
    lips : LipAnalysis or None
        The mouth (working frame); None without controls.
    lids : two LipAnalysis or None
        Per eye (right, left), the lids (working frame).
    controls : FaceControls or None
        The face controls, file space (eyeball centres, jaw).
    rest : (n, 3) float64
        Rest positions of the head, file space (from the working frame and back, as the solve sees them).
    followers : FoldPatches or None
        The follower parts' triangles and the ring around them (file space), on which their
        folds are found and settled; None when the head has no follower.
    follower_vertices : (k,) int64
        Head indices of the vertices of ``followers``.
    """

    parts: Parts
    lips: LipAnalysis | None
    lids: tuple
    controls: FaceControls | None
    rest: NDArray[np.float64]
    followers: FoldPatches | None
    follower_vertices: NDArray[np.int64]

    @classmethod
    def build(cls, parts: Parts, rest: NDArray[np.float64], faces: NDArray[np.int64], skin_faces: NDArray[np.int64],
              graph, frame: WorkingFrame, controls: FaceControls | None,
              working: FaceControls | None) -> FaceParts:
        """The parts of a head.

        Parameters
        ----------
        parts : Parts
            :func:`head_parts` of the head.
        rest : (n, 3) float64
            Rest positions, working frame.
        faces, skin_faces : (m, 3), (k, 3) int64
            All triangles, and the skin's.
        graph : (n, n) sparse
            Edge lengths of the skin, working frame.
        frame : WorkingFrame
        controls, working : FaceControls or None
            The face controls in file space and in the working frame.
        """
        lips, lids = None, (None, None)
        if working is not None:
            cw = working
            lips = analyse_lips(rest, skin_faces, graph, cw.lip_upper, cw.lip_lower, cw.mouth_width,
                                0.8 * cw.mouth_width, up=cw.up, forward=cw.forward)
            lids = tuple(
                analyse_lips(rest, skin_faces, graph, cw.lid_upper[i], cw.lid_lower[i], cw.eye_width,
                             0.9 * cw.eye_width, up=cw.up)
                for i in range(2)
            )
            lids = tuple(replace(a, separate=True) if a.geodesic_ratio > EYE_OPENING_RATIO else a for a in lids)
        rest_file = frame.to_file(rest)
        followers, sub_v = None, np.zeros(0, np.int64)
        fol = parts.follow >= 0
        if fol.any():  # fold patches: the follower triangles and the ring around them
            n = len(rest)
            touch = fol[faces].any(axis=1)
            near = np.zeros(n, bool)
            near[faces[touch].ravel()] = True
            ring = near[faces].any(axis=1)
            sub_v = np.unique(faces[ring])
            lut = np.full(n, -1, np.int64)
            lut[sub_v] = np.arange(len(sub_v))
            followers = FoldPatches(rest_file[sub_v], lut[faces[ring]], touch[ring], fol[sub_v], unit=frame.scale)
        return cls(parts, lips, lids, controls, rest_file, followers, sub_v)

    @property
    def skin(self) -> NDArray[np.bool_]:
        """(n,) bool: the skin vertices."""
        return self.parts.skin

    @property
    def has_eyeballs(self) -> bool:
        """True when both eyeballs were found."""
        return bool(self.parts.eyes[0].any() and self.parts.eyes[1].any())

    def move(self, disp: NDArray[np.float64], r: Recipe) -> NDArray[np.float64]:
        """Move the eyeballs (gaze), the lower teeth (jaw) and the followers (the skin under them)
        in one shape's (n, 3) file-space displacement, in place; returns it."""
        c = self.controls
        p = self.parts
        if c is None:
            return disp
        v = self.rest
        for i in range(2):
            idx = np.flatnonzero(p.eyes[i])
            if len(idx) and (r.eye_yaw[i] or r.eye_pitch[i]):
                q = rotate_about(v[idx], c.eye_centres[i], c.up, np.full(len(idx), np.radians(r.eye_yaw[i])))
                q = rotate_about(q, c.eye_centres[i], c.left, np.full(len(idx), -np.radians(r.eye_pitch[i])))
                disp[idx] = q - v[idx]
        idx = np.flatnonzero(p.jaw_rigid)
        if len(idx) and moves_jaw(r):
            disp[idx] = move_with_jaw(v[idx], c, r) - v[idx]
        fol = np.flatnonzero(p.follow >= 0)
        if len(fol):
            disp[fol] = np.einsum("kc,kcj->kj", p.follow_weights[fol], disp[p.follow_corners[fol]])
        return disp

    def settle(self, disp: NDArray[np.float64]) -> tuple[NDArray[np.float64], int, int]:
        """Settle folds of the followers in one shape's (n, 3) file-space displacement.

        Returns the displacement, the vertices moved and the follower folds left.
        """
        fp = self.followers
        if fp is None:
            return disp, 0, 0
        sub = self.follower_vertices
        x = (fp.rest + disp[sub]).T[:, :, None]
        if fp.count(x)[0] == 0:
            return disp, 0, 0
        x, moved, left = fp.settle(x)
        disp[sub] = x[:, :, 0].T - fp.rest
        return disp, int(moved[0]), int(left[0])
