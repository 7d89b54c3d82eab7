"""
bones.py
--------

What holds the skin to the bones: the control targets (the rest skin moved by the jaw and the
eyelids, with smooth weights; a closing upper lid's margin gets a contact target on the lower
margin, :class:`LidMargins`) and the skull backing (where the skin lies on bone: its anchor on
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

__all__ = ["moves_jaw", "LidMargins", "BoneTargets", "SkullBacking"]


#: attachment weight of the lid-margin vertices, in lid weights (a lid's middle has 1): the margins
#: hold their contact against the membrane that the closing lid stretches
CONTACT_WEIGHT = 4.0


def moves_jaw(r: Recipe) -> bool:
    """True when the recipe opens, pushes or shifts the jaw."""
    return bool(r.jaw_open or r.jaw_forward or r.jaw_sideways)


def _polar(p: NDArray[np.float64], cw: FaceControls, side: int) -> tuple[NDArray, NDArray, NDArray]:
    """Points (k, 3) about one eye's lid axis (through the eyeball centre along ``left``): the
    lateral offset, the radius from the axis and the angle above ``forward`` (radians), each (k,)."""
    rel = p - cw.eye_centres[side]
    y, z = rel @ cw.up, rel @ cw.forward
    return rel @ cw.left, np.hypot(y, z), np.arctan2(y, z)


@dataclass(frozen=True, slots=True, eq=False)
class LidMargins:
    """The two margins of one eye's opening, where the lids are separate surfaces (working frame).

    A margin is the lid's edge seen from the front (:meth:`find`). A blink gives the upper margin a
    contact target on the lower margin's own target at the same lateral offset: the turn about the
    lid axis and the radial step that take it there (:meth:`closing`), so the lids meet on any head
    whatever the shape of its opening, where a fixed turn would stop short or pass through; the
    lid above follows by its weight, and the membrane solve spreads the rest.

    Attributes
    ----------
    upper : (k,) int64
        Head indices of the upper-margin vertices, by increasing lateral offset.
    lower : (m,) int64
        Head indices of the lower-margin vertices, by increasing lateral offset.
    upper_x : (k,) float64
        The upper-margin vertices' lateral offsets (along ``left`` from the eyeball centre).
    upper_radius, upper_angle : (k,) float64
        Their radius from the lid axis and angle above ``forward`` (radians), at rest.
    close_angle : (k,) float64
        Per upper-margin vertex, the angle that turns it onto the lower margin at rest (at least 0).
    weight : (k,) float64
        The upper-margin vertices' upper-lid weights: a point of the lid above follows the margin
        by its own weight over this one (at most 1), so the lid follows without a step.
    smoothing : float
        Width (working units: a fifth of the eye's half width) over which the closing profiles are
        smoothed along the eye.
    """

    upper: NDArray[np.int64]
    lower: NDArray[np.int64]
    upper_x: NDArray[np.float64]
    upper_radius: NDArray[np.float64]
    upper_angle: NDArray[np.float64]
    close_angle: NDArray[np.float64]
    weight: NDArray[np.float64]
    smoothing: float

    @classmethod
    def find(cls, rest: NDArray[np.float64], skin: NDArray[np.bool_], cw: FaceControls, side: int, lids,
             upper_weight: NDArray[np.float64], lower_weight: NDArray[np.float64]) -> LidMargins | None:
        """The margins of eye ``side`` (0 right, 1 left) of a head: ``rest`` (n, 3) working frame, the
        ``skin`` (n,) bool, ``lids`` its lid analysis and the lid weights (n,); None when the lids are
        fused (nothing to close) or a margin has fewer than 3 vertices.

        The margin is the lid's edge seen from the front: across the eye, in lateral strips a
        twentieth of its width wide, the upper lid's lowest skin vertex and the lower lid's highest
        (by angle about the lid axis). On a lid modelled with thickness the skin wraps from there
        back into the socket; the hole's rim lies behind and beyond the visible edge."""
        if lids is None or not lids.separate:
            return None
        corners = cw.eye_corners[side]
        hw = 0.5 * float(np.linalg.norm(corners[1] - corners[0]))
        rel = rest - 0.5 * (corners[0] + corners[1])
        box = skin & (np.abs(rel @ cw.left) < 1.1 * hw) & (np.abs(rel @ cw.up) < 0.8 * hw) & \
            (np.abs(rel @ cw.forward) < 0.8 * hw)
        x, _, ang = _polar(rest, cw, side)
        strip = np.floor((x + 1.1 * hw) / (0.11 * hw)).astype(np.int64)
        picked = []
        for sel, sign in ((box & (lids.lower < 0.5) & (upper_weight > 0), 1.0),
                          (box & (lids.lower >= 0.5) & (lower_weight > 0), -1.0)):
            idx = np.flatnonzero(sel)
            if len(idx) == 0:
                return None
            # per strip, the vertex of least signed angle: lowest on the upper lid, highest on the lower
            order = np.lexsort((sign * ang[idx], strip[idx]))
            idx = idx[order]
            first = np.r_[True, strip[idx][1:] != strip[idx][:-1]]
            idx = idx[first]
            picked.append(idx[np.argsort(x[idx], kind="stable")])
        up_i, lo_i = picked
        if len(up_i) < 3 or len(lo_i) < 3:
            return None
        xu, ru, au = _polar(rest[up_i], cw, side)
        close = np.maximum(au - np.interp(xu, x[lo_i], ang[lo_i]), 0.0)
        return cls(up_i, lo_i, xu, ru, au, close, upper_weight[up_i], 0.2 * hw)

    def closing(self, lower_now: NDArray[np.float64], cw: FaceControls, side: int, x: NDArray[np.float64],
                w: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """How upper-lid points close onto the lower margin at ``lower_now`` (m, 3) (its targets, in
        ``lower`` order): for points at lateral offsets ``x`` (k,) with upper-lid weights ``w`` (k,),
        the angle to turn (radians, about the lid axis, positive down) and the change of radius, each
        (k,). A margin vertex (follow 1) lands on the lower margin at its lateral offset; the lid
        above turns by ``follow`` times the margin's angle and moves by ``follow²`` times its radial
        step, ``follow`` = the point's weight over the margin's there (at most 1; over half the
        margin's largest weight where the margin's own is less, toward the corners)."""
        xl, rl, al = _polar(lower_now, cw, side)
        order = np.argsort(xl, kind="stable")
        xl, rl, al = xl[order], rl[order], al[order]
        # the picks alternate between the rows of a thick margin: smooth both profiles along the eye
        dx = (self.upper_x[:, None] - self.upper_x[None, :]) / self.smoothing
        blur = np.exp(-dx * dx)
        blur /= blur.sum(axis=1, keepdims=True)
        turn = blur @ (self.upper_angle - np.interp(self.upper_x, xl, al))
        step = blur @ (np.interp(self.upper_x, xl, rl) - self.upper_radius)
        # toward the corners, where the margin's own weight fades, the lid fades with it
        ref = np.maximum(np.interp(x, self.upper_x, self.weight), max(0.5 * float(self.weight.max()), 1e-6))
        follow = np.minimum(w / ref, 1.0)
        return np.interp(x, self.upper_x, turn) * follow, np.interp(x, self.upper_x, step) * follow


def _from_polar(x: NDArray, r: NDArray, a: NDArray, cw: FaceControls, side: int) -> NDArray[np.float64]:
    """(k, 3) float64: the points of lateral offset ``x``, radius ``r`` and angle ``a`` (k,) about one
    eye's lid axis (the inverse of :func:`_polar`)."""
    return (cw.eye_centres[side] + x[:, None] * cw.left + (r * np.cos(a))[:, None] * cw.forward
            + (r * np.sin(a))[:, None] * cw.up)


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
        eyeball centre (at least 10 degrees); where the eye has margins, the upper lid turns by
        theirs instead (:meth:`LidMargins.angle_at`).
    margins : two LidMargins or None
        Per eye, the margins of the opening (None: fused lids or no opening, the lid only turns).
    """

    rest: NDArray[np.float64]
    controls: FaceControls | None
    jaw: NDArray[np.float64]
    lids: tuple
    close_angle: tuple[float, float]
    margins: tuple = (None, None)

    @classmethod
    def build(cls, rest: NDArray[np.float64], skin_faces: NDArray[np.int64], controls: FaceControls | None,
              lips, lids, skin: NDArray[np.bool_]) -> BoneTargets:
        """The control weights of a head: ``rest`` (n, 3) working frame, ``skin_faces`` (k, 3) int64,
        ``controls`` working frame (or None), the lip and lid analyses
        (:func:`~usd_autorig.expressions.lips.analyse_lips`) and the ``skin`` (n,) bool."""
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
        margins = tuple(LidMargins.find(rest, skin, cw, i, lids[i], *w_lid[i]) for i in range(2))
        return cls(rest, cw, w_jaw, w_lid, (close[0], close[1]), margins)

    @property
    def contact(self) -> NDArray[np.float64]:
        """(n,) float64: :data:`CONTACT_WEIGHT` on the lid-margin vertices, 0 elsewhere (the
        attachment of a lid's middle is 1)."""
        w = np.zeros(len(self.rest))
        for m in self.margins:
            if m is not None:
                w[m.upper] = CONTACT_WEIGHT
                w[m.lower] = CONTACT_WEIGHT
        return w

    def targets(self, r: Recipe, vertices: NDArray[np.int64]) -> NDArray[np.float64]:
        """(k, 3) float64: the rest positions of ``vertices`` (k,) int64 (head indices) moved by the
        recipe's jaw and eyelid controls, working frame.

        A lid turns about its eyeball centre's lid axis by its weight times the recipe's control;
        the gaze pitch and yaw turn both lids a little. A closing upper lid (``eyelid_upper`` t > 0)
        of an eye with margins (:class:`LidMargins`) closes by contact instead: t times the turn
        and the radial step that put its margin on the lower margin's target (the gaze's pitch
        fading out as t grows), so at t = 1 the lids meet along the whole opening on any head."""
        cw = self.controls
        v0 = self.rest[vertices]
        out = v0.copy()
        wj = self.jaw[vertices]
        jaw_idx = np.flatnonzero(wj > 0)
        if len(jaw_idx) and moves_jaw(r):
            out[jaw_idx] = move_with_jaw(v0[jaw_idx], cw, r, wj[jaw_idx])
        for i in range(2):
            wu, wl = self.lids[i]
            m = self.margins[i]
            t = float(r.eyelid_upper[i])
            pitch = np.radians(r.eye_pitch[i])
            lower = self._lower_angle(r, i, wl[vertices])
            self._turn(out, i, wl[vertices], lower, r)
            w = wu[vertices]
            if t > 0 and m is not None:
                lower_now = self._turn(self.rest[m.lower].copy(), i, wl[m.lower],
                                       self._lower_angle(r, i, wl[m.lower]), r)
                turn, step = m.closing(lower_now, cw, i, _polar(v0, cw, i)[0], w)
                self._turn(out, i, w, min(t, 1.0) * turn - (1.0 - min(t, 1.0)) * 0.5 * pitch * w, r,
                           min(t, 1.0) * step)
            else:
                scale = 1.0 if t > 0 else 0.35
                self._turn(out, i, w, (t * self.close_angle[i] * scale - 0.5 * pitch) * w, r)
        return out

    def _lower_angle(self, r: Recipe, side: int, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k,) float64: the angle the lower lid turns at points of lower-lid weight ``w`` (k,)."""
        return (-r.eyelid_lower[side] * self.close_angle[side] * 0.4 - 0.35 * np.radians(r.eye_pitch[side])) * w

    def _turn(self, p: NDArray[np.float64], side: int, w: NDArray[np.float64], angle: NDArray[np.float64],
              r: Recipe, step: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Turn the points ``p`` (k, 3) of lid weights ``w`` (k,) in place about eye ``side``'s lid
        axis by ``angle`` (k,) (radians, positive down), move them from the axis by ``step`` (k,)
        and turn them about ``up`` with the gaze's yaw; returns ``p``."""
        cw = self.controls
        yaw = np.radians(r.eye_yaw[side])
        idx = np.flatnonzero(w > 0)
        if len(idx) == 0 or (not angle[idx].any() and yaw == 0 and (step is None or not step[idx].any())):
            return p
        q = rotate_about(p[idx], cw.eye_centres[side], cw.left, angle[idx])
        if step is not None:
            x, rad, a = _polar(q, cw, side)
            q = _from_polar(x, np.maximum(rad + step[idx], 0.0), a, cw, side)
        if yaw:
            q = rotate_about(q, cw.eye_centres[side], cw.up, 0.15 * yaw * w[idx])
        p[idx] = q
        return p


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
