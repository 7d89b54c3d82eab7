"""
bones.py
--------

What holds the skin to the bones: the control targets (the rest skin moved by the jaw and the
eyelids, with smooth weights) and the skull backing (where the skin lies on bone: its anchor on
the skull, the skull normal there and the tissue depth, which set the attachment stiffness and
the thickness term).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from usd_autorig.expressions.controls import FaceControls, eyelid_weights, jaw_weights, move_with_jaw, rotate_about
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.geometry.surface import vertex_normals
from usd_autorig.muscles.model import Skull
from usd_autorig.simulation.frame import WorkingFrame
from usd_autorig.simulation.region import LocalVertices

__all__ = ["moves_jaw", "BoneTargets", "SkullBacking"]


def moves_jaw(r: Recipe) -> bool:
    """True when the recipe opens, pushes or shifts the jaw."""
    return bool(r.jaw_open or r.jaw_forward or r.jaw_sideways)


@dataclass(frozen=True, slots=True, eq=False)
class BoneTargets:
    """Where the jaw and the eyelids move the rest skin (working frame).

    Attributes
    ----------
    rest : (n, 3) float64
        Rest positions of the head vertices, working frame.
    controls : FaceControls or None
        The face controls in the working frame; None for a bare surface (nothing moves).
    jaw : (n,) float64
        Jaw weight of every vertex in [0, 1] (0 off the skin).
    lids : two pairs of (n,) float64
        Per eye (right, left), the upper and lower lid weights in [0, 1] (0 off the skin).
    close_angle : two floats
        Per eye, the angle (radians) that turns the upper lid margin onto the lower one about the
        eyeball centre (at least 10 degrees).
    """

    rest: NDArray[np.float64]
    controls: FaceControls | None
    jaw: NDArray[np.float64]
    lids: tuple
    close_angle: tuple[float, float]

    @classmethod
    def build(cls, rest: NDArray[np.float64], skin_faces: NDArray[np.int64], controls: FaceControls | None,
              lips, lids, skin: NDArray[np.bool_]) -> BoneTargets:
        """The control weights of a head: ``rest`` (n, 3) working frame, ``skin_faces`` (k, 3) int64,
        ``controls`` working frame (or None), the lip and lid analyses
        (:func:`~usd_autorig.expressions.controls.analyse_lips`) and the ``skin`` (n,) bool."""
        zero = np.zeros(len(rest))
        if controls is None:
            return cls(rest, None, zero, ((zero, zero), (zero, zero)), (np.radians(30.0),) * 2)
        cw = controls
        w_jaw = jaw_weights(rest, cw, lips, skin_faces) * skin
        w_lid = [eyelid_weights(rest, cw, i, lids[i]) for i in range(2)]
        w_lid = tuple((wu * skin, wl * skin) for wu, wl in w_lid)
        # eye closing angles: rotate the upper margin down onto the lower one about the eyeball centre
        close = []
        for i in range(2):
            a = [np.arctan2((p - cw.eye_centres[i]) @ cw.up, (p - cw.eye_centres[i]) @ cw.forward)
                 for p in (cw.lid_upper[i], cw.lid_lower[i])]
            close.append(max(a[0] - a[1], np.radians(10.0)))
        return cls(rest, cw, w_jaw, w_lid, (close[0], close[1]))

    def targets(self, r: Recipe, vertices: NDArray[np.int64]) -> NDArray[np.float64]:
        """(k, 3) float64: the rest positions of ``vertices`` (k,) int64 (head indices) moved by the
        recipe's jaw and eyelid controls, working frame."""
        cw = self.controls
        v0 = self.rest[vertices]
        out = v0.copy()
        wj = self.jaw[vertices]
        jaw_idx = np.flatnonzero(wj > 0)
        if len(jaw_idx) and moves_jaw(r):
            out[jaw_idx] = move_with_jaw(v0[jaw_idx], cw, r, wj[jaw_idx])
        for i in range(2):
            wu, wl = self.lids[i]
            up_angle = r.eyelid_upper[i] * self.close_angle[i] * (1.0 if r.eyelid_upper[i] > 0 else 0.35)
            lo_angle = -r.eyelid_lower[i] * self.close_angle[i] * 0.4
            pitch = np.radians(r.eye_pitch[i])
            yaw = np.radians(r.eye_yaw[i])
            for w, ang in ((wu[vertices], up_angle - 0.5 * pitch), (wl[vertices], lo_angle - 0.35 * pitch)):
                idx = np.flatnonzero(w > 0)
                if len(idx) == 0 or (ang == 0 and yaw == 0):
                    continue
                p = rotate_about(out[idx], cw.eye_centres[i], cw.left, ang * w[idx])
                if yaw:
                    p = rotate_about(p, cw.eye_centres[i], cw.up, 0.15 * yaw * w[idx])
                out[idx] = p
        return out


@dataclass(frozen=True, slots=True, eq=False)
class SkullBacking:
    """Where the solved skin lies on the skull (working frame).

    A region vertex is bone-backed when its closest skull vertex faces it (the vertex is in
    front along the skull normal by more than 0.6 of its distance) and is near (closer than
    0.12 face sizes, so not across the mouth or an orbit).

    Attributes
    ----------
    present : bool
        False without a skull (or with an empty one): every array below is then empty and the
        stiffness is 1.
    vertices : (s, 3) float64
        Skull vertices, working frame.
    faces : (t, 3) int64
        Skull triangles.
    skin_vertex : (s,) int64 or None
        Per skull vertex, the skin vertex it was fitted under (``Skull.skin_vertex``), when valid.
    index : (k,) int64
        Head indices of the bone-backed vertices.
    local : (k,) int64
        Their local numbers (:class:`~usd_autorig.simulation.region.LocalVertices`).
    rest : (k, 3) float64
        Their rest positions, working frame.
    anchor, normal : (k, 3) float64
        Their closest skull vertex and its unit normal, working frame.
    depth : (k,) float64
        Their tissue depth along that normal, working units.
    stiffness : (n,) float64
        Attachment stiffness factor of every head vertex: ``median depth / depth`` clipped to
        [0.3, 3] on the bone-backed ones (thin tissue holds harder), 1 elsewhere.
    """

    present: bool
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    skin_vertex: NDArray[np.int64] | None
    index: NDArray[np.int64]
    local: NDArray[np.int64]
    rest: NDArray[np.float64]
    anchor: NDArray[np.float64]
    normal: NDArray[np.float64]
    depth: NDArray[np.float64]
    stiffness: NDArray[np.float64]

    @classmethod
    def build(cls, skull: Skull | None, frame: WorkingFrame, rest: NDArray[np.float64],
              local: LocalVertices) -> SkullBacking:
        """The backing of the region of ``local`` at ``rest`` (n, 3) working frame by a file-space ``skull``."""
        n = len(rest)
        stiff = np.ones(n)
        if skull is None or len(skull.vertices) == 0:
            none = np.zeros(0, np.int64)
            empty = np.zeros((0, 3))
            return cls(False, empty, np.zeros((0, 3), np.int64), None, none, none, empty, empty, empty, np.zeros(0),
                       stiff)
        sv = frame.points(skull.vertices)
        sf = np.ascontiguousarray(skull.faces, dtype=np.int64)
        sn = vertex_normals(sv, sf)
        src = None if skull.skin_vertex is None else np.asarray(skull.skin_vertex, np.int64)
        src = src if src is not None and len(src) == len(sv) and (src < n).all() and (src >= 0).all() else None
        idx = np.flatnonzero(local.region)
        _, j = cKDTree(sv).query(rest[idx])
        anchor, normal = sv[j], sn[j]
        depth = np.einsum("ij,ij->i", rest[idx] - anchor, normal)
        ok = depth > 1e-4
        # a vertex is bone-backed when its closest skull point faces it and is near (not across the mouth/orbit)
        dist = np.linalg.norm(rest[idx] - anchor, axis=1)
        ok &= dist < 0.12
        ok &= depth > 0.6 * dist
        index = idx[ok]
        depth = depth[ok]
        ref = np.median(depth) if ok.any() else 1.0
        stiff[index] = np.clip(ref / depth, 0.3, 3.0)
        return cls(True, np.ascontiguousarray(sv), sf, src, index, np.searchsorted(local.vertices, index),
                   rest[index], anchor[ok], normal[ok], depth, stiff)
