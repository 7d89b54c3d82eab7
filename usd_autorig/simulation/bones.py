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

from usd_autorig.expressions.controls import (
    FaceControls,
    eyelid_weights,
    jaw_weights,
    move_with_jaw,
    rotate_about,
    smoothstep,
)
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.geometry.surface import vertex_normals
from usd_autorig.muscles.model import Skull
from usd_autorig.simulation.frame import WorkingFrame
from usd_autorig.simulation.region import LocalVertices

__all__ = ["moves_jaw", "LidMargins", "BoneTargets", "SkullBacking"]


#: attachment weight of the lid-margin vertices, in lid weights (a lid's middle has 1): the margins
#: hold their contact against the membrane that the closing lid stretches (12 left the solved margin
#: of three held-out ICT eyes at 0.86-0.89 of the gap; 20 let one MakeHuman eye's repair undo more)
CONTACT_WEIGHT = 16.0


#: the share of its gap a closing upper margin covers at eyeBlink 1: its contact target stops a
#: sliver short of the lower margin, so the triangles across the corners of the opening keep their side
#: (0.97 left the solved margin at 0.87-0.89 of the gap on three of ten held-out ICT eyes)
SEAL = 0.99

#: the share of the gap the lower lid rises at eyeBlink 1 (a rigger's blink: the upper lid travels
#: most, the lower rises a little, and they meet on a curve below the eye's mid-height; the canthi,
#: where the gap is nothing, stay put)
RISE = 0.35

#: where the opening's gap (smoothed along the eye) is under this fraction of its largest, toward
#: the canthi, the margin closes by its gap over this floor, so the closing fades into the canthi
#: with the gap itself (the margin's lid weight, which tapers faster than the gap, left a crescent
#: a quarter of the eye wide open at the outer corner)
FOLLOW_FLOOR = 0.3

#: the lid above its margin takes (its weight over the margin's) to this power of the closing: the
#: tarsal lid turns with the margin and the skin up to the brow stretches, where the plain ratio
#: turned the whole lid up to the brow as one box whose edges stood out as ridges
FALL = 2.0

#: the lid's thickness moving with its margin lies within this share of the margin's length of it
LEVEL_REACH = 0.1

#: the share of the margin's length at each end over which the lid above it fades to nothing
CORNER_FADE = 0.3

#: how much wider than the margin's own profile (in :attr:`LidMargins.smoothing`) the turn profile
#: of the lid high above its margin is smoothed along the eye
BROAD = 2.5


def _lid_follow(rest: NDArray[np.float64], cw: FaceControls, side: int, weight: NDArray[np.float64],
                margin: NDArray[np.int64], centre: NDArray[np.float64], band: float,
                share: NDArray[np.float64], gap: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n,) float64: how much of its margin's motion each head vertex takes (:attr:`LidMargins.follow`,
    :attr:`LidMargins.lower_follow`) for one lid of eye ``side``: ``rest`` (n, 3) working frame, the
    lid's weights (n,), its ``margin`` vertices (k,) by increasing lateral offset, the lid axis's
    ``centre`` (3,), ``band`` (radians, signed: positive for the upper lid, negative for the lower),
    ``share`` (n,) in [0, 1], how much each vertex lies on that lid's side of the opening (the lid
    analysis's label), and ``gap`` (k,), how far each margin vertex has to travel (the opening's gap
    there, any unit: only its profile along the eye counts).

    The lid's weight over the margin's at the same lateral offset (the fall-off from the margin to
    the orbital rim, without the lid's lateral taper) to the power :data:`FALL`, times the taper
    toward the corners: at the margin, the gap there (smoothed along the eye) over
    :data:`FOLLOW_FLOOR` of its largest, so the margin closes wherever the opening is open; higher up
    the lid, that and a smooth fade over :data:`CORNER_FADE` of the margin's length at each end,
    whichever is less, so the lid above is one smooth sheet and no point closes more than the margin
    below it. The skin at the margin's level or beyond it (within ``band`` of its angle or past it,
    and within :data:`LEVEL_REACH` of the margin: the lid's thickness wrapping back into the socket)
    moves with the margin, whatever its own weight (an inner-lid point of a little more weight than
    the margin's would otherwise turn past it and fold the edge over). A vertex the analysis puts
    on both lids takes a smooth share of each, nothing at an even split (the caruncle and the skin
    of the canthi stay, where a full share of each lid's motion sheared their thin triangles over)."""
    x, _, a = _polar(rest, cw, side, centre)
    xm, wm, am = x[margin], weight[margin], a[margin]
    ref = np.maximum(np.interp(x, xm, wm), 1e-9)
    width = 0.1 * max(float(xm[-1] - xm[0]), 1e-9)
    # the margin closes wherever the opening has a gap (out to the canthi); the lid above fades
    # smoothly toward the canthi over CORNER_FADE of the margin's length, so it stays one smooth sheet
    edge = np.interp(x, xm, _along(xm, gap, width)) / max(FOLLOW_FLOOR * float(gap.max()), 1e-9)
    ends = np.minimum(x - xm[0], xm[-1] - x) / (CORNER_FADE * max(float(xm[-1] - xm[0]), 1e-9))
    sheet = smoothstep(ends)
    # the lid's thickness is the skin next to the margin (not the skin out past the canthi, whose angle
    # about the axis can also lie below the margin's there)
    near = np.zeros(len(rest), bool)
    lid = np.flatnonzero(weight > 0)
    near[lid] = cKDTree(rest[margin]).query(rest[lid], distance_upper_bound=LEVEL_REACH * float(xm[-1] - xm[0]))[0] < np.inf
    level = near & (share >= 0.5) & (np.sign(band) * (a - np.interp(x, xm, am)) < abs(band))
    rel = np.where(level, 1.0, np.minimum(weight / ref, 1.0) ** FALL)
    edge = np.minimum(edge, 1.0)
    sheet = np.minimum(sheet, edge)
    taper = sheet + (edge - sheet) * rel ** 4
    # where the lid analysis is unsure which lid a point is on (at the canthi, about the caruncle), it
    # takes a smooth share of each lid's motion, nothing at an even split
    side_share = smoothstep((share - 0.5) / 0.3)
    return np.where(weight > 0, rel * taper * side_share, 0.0)


def _along(x: NDArray[np.float64], values: NDArray[np.float64], width: float) -> NDArray[np.float64]:
    """(k,) float64: ``values`` (k,) at lateral offsets ``x`` (k,) smoothed along the eye by a
    Gaussian of ``width`` (working units)."""
    dx = (x[:, None] - x[None, :]) / width
    blur = np.exp(-dx * dx)
    return (blur @ values) / blur.sum(axis=1)


def moves_jaw(r: Recipe) -> bool:
    """True when the recipe opens, pushes or shifts the jaw."""
    return bool(r.jaw_open or r.jaw_forward or r.jaw_sideways)


def _polar(p: NDArray[np.float64], cw: FaceControls, side: int,
           centre: NDArray[np.float64] | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """Points (k, 3) about one eye's lid axis (through ``centre``, default the eyeball centre, along
    ``left``): the lateral offset, the radius from the axis and the angle above ``forward``
    (radians), each (k,)."""
    rel = p - (cw.eye_centres[side] if centre is None else centre)
    y, z = rel @ cw.up, rel @ cw.forward
    return rel @ cw.left, np.hypot(y, z), np.arctan2(y, z)


def _lid_centre(points: NDArray[np.float64], cw: FaceControls, side: int, hw: float) -> NDArray[np.float64]:
    """(3,) float64: the centre of the sphere the lid margins ``points`` (k, 3) lie on, with its lateral
    position that of the opening's middle (working frame); the eyeball centre of the controls when
    the points fix no sphere (seen along the axis, all on one line) or the fit lands more than
    an eye half width ``hw`` away from it.

    The lids rest on the eyeball, so both margins lie on a sphere about its centre: turning the
    upper lid about that axis keeps it on the eyeball, where a turn about a centre set too low
    (the default sits 0.3-0.5 half widths below ICT-FaceKit's eyeballs) must also pull it inward."""
    mid = 0.5 * (cw.eye_corners[side][0] + cw.eye_corners[side][1])
    q = points - mid
    y, z = q @ cw.up, q @ cw.forward
    # |q - c|^2 = R^2 with c = (0, c_up, c_forward): linear in (c_up, c_forward, R^2 - |c|^2)
    a = np.column_stack([2.0 * y, 2.0 * z, np.ones(len(q))])
    sol, _, rank, _ = np.linalg.lstsq(a, np.einsum("ij,ij->i", q, q), rcond=1e-9)
    centre = mid + sol[0] * cw.up + sol[1] * cw.forward
    radius2 = sol[2] + sol[0] ** 2 + sol[1] ** 2
    if rank < 3 or not (np.isfinite(centre).all() and radius2 > 0
                        and np.linalg.norm(centre - cw.eye_centres[side]) < hw):
        return np.asarray(cw.eye_centres[side], dtype=np.float64).copy()
    return centre


@dataclass(frozen=True, slots=True, eq=False)
class LidMargins:
    """The two margins of one eye's opening, where the lids are separate surfaces (working frame).

    A margin is the lid's edge seen from the front (:meth:`find`). A blink gives the upper margin a
    contact target on the lower margin's own target at the same lateral offset: the turn about the
    lid axis (through the centre of the sphere the margins lie on, so the lid slides over the
    eyeball) and the radial step that take it there (:meth:`closing`), so the lids meet on any head
    whatever the shape of its opening, where a fixed turn would stop short or pass through; the
    lid above follows by its weight over the margin's, held to that target as firmly as the lid's
    middle out to the corners, and no point of it turns past the lower margin.

    Attributes
    ----------
    upper : (k,) int64
        Head indices of the upper-margin vertices, by increasing lateral offset.
    lower : (m,) int64
        Head indices of the lower-margin vertices, by increasing lateral offset.
    upper_x : (k,) float64
        The upper-margin vertices' lateral offsets (along ``left`` from the eyeball centre).
    upper_radius, upper_angle : (k,) float64
        Their radius from the lid axis through ``centre`` and angle above ``forward`` (radians), at rest.
    close_angle : (k,) float64
        Per upper-margin vertex, the angle that turns it onto the lower margin at rest (at least 0).
    weight : (k,) float64
        The upper-margin vertices' upper-lid weights.
    smoothing : float
        Width (working units: a fifth of the eye's half width) over which the lower margin's
        profile is smoothed along the eye.
    centre : (3,) float64
        The lid axis's centre for the closing (:func:`_lid_centre`, working frame): the centre of
        the sphere both margins lie on, so the closing lid slides over the eyeball.
    follow : (n,) float64
        Per head vertex, how much of the margin's closing it takes, in [0, 1] (:func:`_lid_follow`):
        its upper-lid weight over the margin's at the same lateral offset (the fall-off from the
        margin up to the orbital rim, without the lid's lateral taper, so every margin vertex lands
        whatever its weight; 1 at the margin's level and below it on the upper lid's side), times
        the fade toward the corners where the gap closes (:func:`_lid_follow`); 0 off the upper lid.
    lower_x : (m,) float64
        The lower-margin vertices' lateral offsets (by increasing offset).
    lower_gap : (m,) float64
        The rest gap (radians about the lid axis) from each lower-margin vertex up to the upper
        margin at its lateral offset, smoothed along the eye (0 at the canthi).
    lower_follow : (n,) float64
        Per head vertex, how much of the lower margin's rise it takes, in [0, 1]: as ``follow``
        with the lower-lid weights; 0 off the lower lid.
    """

    upper: NDArray[np.int64]
    lower: NDArray[np.int64]
    upper_x: NDArray[np.float64]
    upper_radius: NDArray[np.float64]
    upper_angle: NDArray[np.float64]
    close_angle: NDArray[np.float64]
    weight: NDArray[np.float64]
    smoothing: float
    centre: NDArray[np.float64]
    follow: NDArray[np.float64]
    lower_x: NDArray[np.float64]
    lower_gap: NDArray[np.float64]
    lower_follow: NDArray[np.float64]

    @classmethod
    def find(cls, rest: NDArray[np.float64], skin: NDArray[np.bool_], cw: FaceControls, side: int, lids,
             upper_weight: NDArray[np.float64], lower_weight: NDArray[np.float64]) -> LidMargins | None:
        """The margins of eye ``side`` (0 right, 1 left) of a head: ``rest`` (n, 3) working frame, the
        ``skin`` (n,) bool, ``lids`` its lid analysis and the lid weights (n,); None when the lids are
        fused (nothing to close) or a margin has fewer than 3 vertices.

        The margin is the lid's edge seen from the front: across the eye, in lateral strips a
        twentieth of its width wide between the canthi, the upper lid's lowest skin vertex and the
        lower lid's highest (by angle about the lid axis; past a canthus the lowest upper-lid vertex
        is skin beside the eye, no margin). On a lid modelled with thickness the skin wraps from there
        back into the socket; the hole's rim lies behind and beyond the visible edge."""
        if lids is None or not lids.separate:
            return None
        corners = cw.eye_corners[side]
        hw = 0.5 * float(np.linalg.norm(corners[1] - corners[0]))
        rel = rest - 0.5 * (corners[0] + corners[1])
        xc = (corners - 0.5 * (corners[0] + corners[1])) @ cw.left
        box = skin & (rel @ cw.left > xc.min()) & (rel @ cw.left < xc.max()) & (np.abs(rel @ cw.up) < 0.8 * hw) & \
            (np.abs(rel @ cw.forward) < 0.8 * hw)
        x, rad, ang = _polar(rest, cw, side)
        # the margins lie between the lid points' angles and on the front of the eye: skin that wraps
        # from the lids back into the socket (far below or behind the opening, as on MakeHuman's
        # heads) is not a margin
        _, r_lm, a_lm = _polar(np.stack([cw.lid_upper[side], cw.lid_lower[side]]), cw, side)
        box &= (ang > a_lm[1] - 0.2) & (ang < a_lm[0] + 0.2) & (rad > 0.85 * r_lm.min())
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
        centre = _lid_centre(rest[np.r_[up_i, lo_i]], cw, side, hw)
        xu, ru, au = _polar(rest[up_i], cw, side, centre)
        xl, _, al = _polar(rest[lo_i], cw, side, centre)
        close = np.maximum(au - np.interp(xu, xl, al), 0.0)
        band = 0.1 * float(np.median(close)) if len(close) else 0.0
        fol = _lid_follow(rest, cw, side, upper_weight, up_i, centre, band, 1.0 - lids.lower, close)
        gap = np.maximum(_along(xl, np.interp(xl, xu, au) - al, 0.2 * hw), 0.0)
        # the rise fades to nothing at the lower margin's ends (the canthi stay put)
        ends = np.clip(np.minimum(xl - xl[0], xl[-1] - xl) / (0.25 * max(xl[-1] - xl[0], 1e-9)), 0.0, 1.0)
        gap = gap * ends * ends * (3.0 - 2.0 * ends)
        lfol = _lid_follow(rest, cw, side, lower_weight, lo_i, centre, -band, lids.lower, lower_weight[lo_i])
        return cls(up_i, lo_i, xu, ru, au, close, upper_weight[up_i], 0.2 * hw, centre, fol, xl, gap, lfol)

    def rise(self, cw: FaceControls, side: int, x: NDArray[np.float64], follow: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k,) float64: the angle (radians about the lid axis through :attr:`centre`, negative: up) the
        lower lid turns at eyeBlink 1 at points of lateral offsets ``x`` (k,) that take ``follow``
        (k,) of the lower margin's rise: :data:`RISE` of the rest gap at that offset."""
        return -RISE * np.interp(x, self.lower_x, self.lower_gap) * follow

    def closing(self, lower_now: NDArray[np.float64], cw: FaceControls, side: int, x: NDArray[np.float64],
                follow: NDArray[np.float64],
                angle: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """How upper-lid points close onto the lower margin at ``lower_now`` (m, 3) (its targets, in
        ``lower`` order): for points at lateral offsets ``x`` (k,) that take ``follow`` (k,) of the
        closing (:attr:`follow`) and lie at ``angle`` (k,) about the lid axis through
        :attr:`centre`, the angle to turn (radians, about that axis, positive down) and the change
        of radius, each (k,).

        Every upper-margin vertex gets the turn and the radial step that put it on the lower
        margin's curve at its own lateral offset, :data:`SEAL` of the way (the curve smoothed along
        the eye, never below the lower margin's own vertices); the lid above takes ``follow`` of
        its margin's turn and step there. With ``angle`` given, no point turns past the lower
        margin at its lateral offset (the contact: the upper lid never passes through the lower)."""
        xl, rl, al = _polar(lower_now, cw, side, self.centre)
        order = np.argsort(xl, kind="stable")
        xl, rl, al = xl[order], rl[order], al[order]
        # the lower picks alternate between the rows of a thick margin: smooth its profile along the
        # eye, never below the lower margin itself (a smoothed dip would take the lid through it)
        low = np.maximum(np.interp(self.upper_x, xl, _along(xl, al, self.smoothing)), np.interp(self.upper_x, xl, al))
        turn = SEAL * (self.upper_angle - low)
        step = SEAL * (np.interp(self.upper_x, xl, _along(xl, rl, self.smoothing))
                       - _along(self.upper_x, self.upper_radius, self.smoothing))
        # at the corners a strip's lowest upper vertex can lie far up the canthus: no margin vertex
        # turns or steps further than those of the lid's middle (margin weight over half its largest)
        mid = self.weight >= 0.5 * self.weight.max()
        turn = np.clip(turn, 0.0, turn[mid].max())
        step = np.clip(step, step[mid].min(), step[mid].max())
        if angle is not None:
            # the picks of a thick margin alternate between its rows, and so would their turns: the lid
            # turns by a smooth profile over the largest turn nearby, and the contact below stops every
            # point on the lower margin's curve (a map monotonic in the angle: no triangle turns over)
            near = np.abs(self.upper_x[:, None] - self.upper_x[None, :]) < self.smoothing
            turn = _along(self.upper_x, np.where(near, turn[None, :], 0.0).max(axis=1), self.smoothing)
        turn_at = np.interp(x, self.upper_x, turn) * follow
        if angle is not None:
            # the lid above its margin turns by a profile smoothed wider along the eye the less of
            # the margin's closing it takes (the margin lands on the lower one at every lateral
            # offset; the lid above slides over the eyeball as one sheet, not column by column)
            broad = np.interp(x, self.upper_x, _along(self.upper_x, turn, BROAD * self.smoothing))
            turn_at = (follow * np.interp(x, self.upper_x, turn) + (1.0 - follow) * broad) * follow
        if angle is not None:
            low_at = np.maximum(np.interp(x, xl, _along(xl, al, self.smoothing)), np.interp(x, xl, al))
            turn_at = np.minimum(turn_at, SEAL * np.maximum(angle - low_at, 0.0))
        return turn_at, np.interp(x, self.upper_x, step) * follow


def _from_polar(x: NDArray, r: NDArray, a: NDArray, cw: FaceControls, side: int,
                centre: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """(k, 3) float64: the points of lateral offset ``x``, radius ``r`` and angle ``a`` (k,) about one
    eye's lid axis through ``centre`` (default the eyeball centre; the inverse of :func:`_polar`)."""
    origin = cw.eye_centres[side] if centre is None else centre
    return origin + x[:, None] * cw.left + (r * np.cos(a))[:, None] * cw.forward + (r * np.sin(a))[:, None] * cw.up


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
        eyeball centre (at least 10 degrees); where the eye has margins, a closing upper lid closes
        by their contact instead (:meth:`LidMargins.closing`).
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
        """(n,) float64: :data:`CONTACT_WEIGHT` on the lid-margin vertices, the closing's follow
        (:attr:`LidMargins.follow`, at most 1) on the upper lid above them, 0 elsewhere (the
        attachment of a lid's middle is 1): the whole closing lid holds its target, out to the
        corners, where the lid weight alone tapers to nothing."""
        w = np.zeros(len(self.rest))
        for m in self.margins:
            if m is not None:
                w = np.maximum(w, m.follow)
                w = np.maximum(w, m.lower_follow)
                w[m.upper] = CONTACT_WEIGHT
                w[m.lower] = CONTACT_WEIGHT
        return w

    @property
    def margin_vertices(self) -> NDArray[np.bool_]:
        """(n,) bool: the lid-margin vertices of the eyes with margins (their contact holds a closed
        eye shut: the fold repair keeps them where the solve put them)."""
        held = np.zeros(len(self.rest), bool)
        for m in self.margins:
            if m is not None:
                held[m.upper] = True
                held[m.lower] = True
        return held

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
                # the lower lid rises toward the shared closing curve, about the margins' sphere
                lf = m.lower_follow[vertices]
                # the lower lid rises only as the lids shut (from half closed on): a lid lowered by the
                # gaze (eyeLookDown's upper lid half way) leaves the lower one where the gaze puts it
                u = min(max(2.0 * t - 1.0, 0.0), 1.0)
                rise = u * u * (3.0 - 2.0 * u)
                self._turn(out, i, lf, rise * m.rise(cw, i, _polar(v0, cw, i, m.centre)[0], lf), r,
                           centre=m.centre, yaw=False)
                lower_now = self._turn(self.rest[m.lower].copy(), i, wl[m.lower],
                                       self._lower_angle(r, i, wl[m.lower]), r)
                lower_now = self._turn(lower_now, i, m.lower_follow[m.lower],
                                       rise * m.rise(cw, i, m.lower_x, m.lower_follow[m.lower]),
                                       r, centre=m.centre, yaw=False)
                follow = m.follow[vertices]
                px, _, pa = _polar(v0, cw, i, m.centre)
                turn, step = m.closing(lower_now, cw, i, px, follow, pa)
                self._turn(out, i, np.maximum(w, follow), min(t, 1.0) * turn - (1.0 - min(t, 1.0)) * 0.5 * pitch * w,
                           r, min(t, 1.0) * step, m.centre)
            else:
                scale = 1.0 if t > 0 else 0.35
                self._turn(out, i, w, (t * self.close_angle[i] * scale - 0.5 * pitch) * w, r)
        return out

    def _lower_angle(self, r: Recipe, side: int, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k,) float64: the angle the lower lid turns at points of lower-lid weight ``w`` (k,)."""
        return (-r.eyelid_lower[side] * self.close_angle[side] * 0.4 - 0.35 * np.radians(r.eye_pitch[side])) * w

    def _turn(self, p: NDArray[np.float64], side: int, w: NDArray[np.float64], angle: NDArray[np.float64],
              r: Recipe, step: NDArray[np.float64] | None = None,
              centre: NDArray[np.float64] | None = None, yaw: bool = True) -> NDArray[np.float64]:
        """Turn the points ``p`` (k, 3) of lid weights ``w`` (k,) in place about eye ``side``'s lid
        axis (through ``centre``, default the eyeball centre) by ``angle`` (k,) (radians, positive
        down), move them from the axis by ``step`` (k,) and, with ``yaw``, turn them about ``up``
        with the gaze's yaw; returns ``p``."""
        cw = self.controls
        yaw = np.radians(r.eye_yaw[side]) if yaw else 0.0
        idx = np.flatnonzero(w > 0)
        if len(idx) == 0 or (not angle[idx].any() and yaw == 0 and (step is None or not step[idx].any())):
            return p
        axis = cw.eye_centres[side] if centre is None else centre
        q = rotate_about(p[idx], axis, cw.left, angle[idx])
        if step is not None:
            x, rad, a = _polar(q, cw, side, axis)
            q = _from_polar(x, np.maximum(rad + step[idx], 0.0), a, cw, side, axis)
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
