"""
controls.py
-----------

Non-muscle face controls: jaw, eyelids, eyes and the pseudo-actuators, with
their smooth skin weights. Which side of the lips (and lids) each vertex is on is
:mod:`usd_autorig.expressions.lips`; the head's rigid and follower parts are
:mod:`usd_autorig.expressions.parts`.

Everything here is in **file** space (the space of ``Head.vertices``) and
is built from a handful of explicit face points (:class:`FaceControls`), so
it works from any landmark source: the project's landmark detector
(:func:`controls_from_mediapipe`), the 68 Multi-PIE points of ICT-FaceKit
(:func:`controls_from_multipie68`), or points given by hand
(:func:`face_controls`). See ``docs/expressions.md`` (the model: controls).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from usd_autorig.expressions.lips import LipAnalysis, falloff, smoothstep
from usd_autorig.geometry.surface import edge_adjacency, laplacian_smooth

__all__ = [
    "FaceControls",
    "move_with_jaw",
    "face_controls",
    "controls_from_multipie68",
    "controls_from_mediapipe",
    "controls_from_gao37",
    "controls_from_muscles",
    "jaw_weights",
    "eyelid_weights",
    "rotate_about",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, eq=False)
class FaceControls:
    """The face points and frame the non-muscle controls are built from (file space).

    Attributes
    ----------
    left, up, forward : (3,) float64
        Unit face axes: toward the subject's left, up, out of the face.
    face_size : float
        Mean of the outer-eye-corner distance and the eye-line-to-chin
        distance, file units (the unit of every relative quantity here).
    face_width : float
        Distance between the two jaw-joint points, file units.
    jaw_pivot : (3,) float64
        A point on the jaw-joint (temporomandibular) axis; the axis is ``left``.
    mouth_corners : (2, 3) float64
        (right, left) mouth corners.
    lip_upper, lip_lower : (3,) float64
        Inner-lip midpoints (where the lips meet).
    chin : (3,) float64
        Menton (lowest chin point).
    eye_centres : (2, 3) float64
        (right, left) eyeball centres.
    eye_corners : (2, 2, 3) float64
        Per eye (right, left): (inner, outer) corners.
    lid_upper, lid_lower : (2, 3) float64
        Per eye: midpoints of the upper and lower lid margins.
    cheeks : (2, 3) float64
        (right, left) buccal points for the cheek-puff pseudo-actuator.
    """

    left: NDArray[np.float64]
    up: NDArray[np.float64]
    forward: NDArray[np.float64]
    face_size: float
    face_width: float
    jaw_pivot: NDArray[np.float64]
    mouth_corners: NDArray[np.float64]
    lip_upper: NDArray[np.float64]
    lip_lower: NDArray[np.float64]
    chin: NDArray[np.float64]
    eye_centres: NDArray[np.float64]
    eye_corners: NDArray[np.float64]
    lid_upper: NDArray[np.float64]
    lid_lower: NDArray[np.float64]
    cheeks: NDArray[np.float64]

    @property
    def mouth_centre(self) -> NDArray[np.float64]:
        return 0.25 * (self.mouth_corners[0] + self.mouth_corners[1] + self.lip_upper + self.lip_lower)

    @property
    def mouth_width(self) -> float:
        return float(np.linalg.norm(self.mouth_corners[1] - self.mouth_corners[0]))

    @property
    def eye_width(self) -> float:
        return float(np.mean(np.linalg.norm(self.eye_corners[:, 1] - self.eye_corners[:, 0], axis=1)))

    @property
    def centre(self) -> NDArray[np.float64]:
        """A face centre for the working frame (between the eyes and the mouth)."""
        return 0.5 * (self.eye_centres.mean(axis=0) + self.mouth_centre)


def _unit(v: NDArray) -> NDArray:
    v = np.asarray(v, dtype=np.float64)
    return v / max(float(np.linalg.norm(v)), 1e-12)


def face_controls(
    *,
    eye_corners: NDArray,
    lid_upper: NDArray,
    lid_lower: NDArray,
    mouth_corners: NDArray,
    lip_upper: NDArray,
    lip_lower: NDArray,
    chin: NDArray,
    jaw_joints: NDArray,
    cheeks: NDArray | None = None,
) -> FaceControls:
    """Build :class:`FaceControls` from explicit face points (file space).

    Parameters
    ----------
    eye_corners : (2, 2, 3) float
        Per eye (right, left) the (inner, outer) corner.
    lid_upper, lid_lower : (2, 3) float
        Per eye the upper / lower lid margin midpoints.
    mouth_corners : (2, 3) float
        (right, left) mouth corners.
    lip_upper, lip_lower : (3,) float
        Inner-lip midpoints.
    chin : (3,) float
        Menton.
    jaw_joints : (2, 3) float
        (right, left) points near the jaw joints (in front of the ears at
        the level of the cheekbones, e.g. the first / last face-outline
        points); the pivot is placed slightly below their midpoint.
    cheeks : (2, 3) float, optional
        Buccal points; default: halfway between the mouth corners and the
        jaw joints, a little lower.
    """
    ec = np.asarray(eye_corners, float).reshape(2, 2, 3)
    lu, ll = np.asarray(lid_upper, float).reshape(2, 3), np.asarray(lid_lower, float).reshape(2, 3)
    mc = np.asarray(mouth_corners, float).reshape(2, 3)
    lip_u, lip_l, chin = (np.asarray(p, float).reshape(3) for p in (lip_upper, lip_lower, chin))
    jj = np.asarray(jaw_joints, float).reshape(2, 3)
    left = _unit(ec[1, 1] - ec[0, 1] + mc[1] - mc[0] + jj[1] - jj[0])
    eye_mid = ec.reshape(4, 3).mean(axis=0)
    mouth = 0.25 * (mc[0] + mc[1] + lip_u + lip_l)
    up = eye_mid - mouth
    up = _unit(up - (up @ left) * left)
    forward = np.cross(left, up)
    # the face points forward: the nose side of the eye/jaw-joint plane
    if (eye_mid - 0.5 * (jj[0] + jj[1])) @ forward < 0:
        raise ValueError("face points are inconsistent: the eyes lie behind the jaw joints")
    face_size = 0.5 * (np.linalg.norm(ec[1, 1] - ec[0, 1]) + abs((eye_mid - chin) @ up))
    eye_w = np.linalg.norm(ec[:, 1] - ec[:, 0], axis=1)
    surf = 0.5 * (ec[:, 0] + ec[:, 1])
    centres = surf - (0.42 * eye_w)[:, None] * forward
    pivot = 0.5 * (jj[0] + jj[1]) - 0.12 * face_size * up
    if cheeks is None:
        cheeks = 0.55 * mc + 0.45 * jj - 0.1 * face_size * up
    return FaceControls(
        left=left,
        up=up,
        forward=forward,
        face_size=float(face_size),
        face_width=float(np.linalg.norm(jj[1] - jj[0])),
        jaw_pivot=pivot,
        mouth_corners=mc,
        lip_upper=lip_u,
        lip_lower=lip_l,
        chin=chin,
        eye_centres=centres,
        eye_corners=ec,
        lid_upper=lu,
        lid_lower=ll,
        cheeks=np.asarray(cheeks, float).reshape(2, 3),
    )


def controls_from_multipie68(points: NDArray) -> FaceControls:
    """:class:`FaceControls` from the 68 Multi-PIE landmarks (0-based iBUG order, file space).

    Point 36 is the subject's right outer eye corner, 45 the left one.
    """
    p = np.asarray(points, float).reshape(68, 3)
    return face_controls(
        eye_corners=[[p[39], p[36]], [p[42], p[45]]],
        lid_upper=[0.5 * (p[37] + p[38]), 0.5 * (p[43] + p[44])],
        lid_lower=[0.5 * (p[40] + p[41]), 0.5 * (p[46] + p[47])],
        mouth_corners=[p[48], p[54]],
        lip_upper=p[62],
        lip_lower=p[66],
        chin=p[8],
        jaw_joints=[p[0], p[16]],
        cheeks=[0.5 * (p[48] + p[3]), 0.5 * (p[54] + p[13])],
    )


def controls_from_mediapipe(dense: NDArray) -> FaceControls:
    """:class:`FaceControls` from MediaPipe's 468/478 face-mesh points (file space).

    Uses the indices of ``usd_autorig/_data/landmarks_gao37.json`` (eyes 133/33, 362/263, lids
    159/145, 386/374, mouth corners 61/291, inner lips 13/14, menton 152,
    outline 234/454, cheeks 205/425).
    """
    p = np.asarray(dense, float)
    return face_controls(
        eye_corners=[[p[133], p[33]], [p[362], p[263]]],
        lid_upper=[p[159], p[386]],
        lid_lower=[p[145], p[374]],
        mouth_corners=[p[61], p[291]],
        lip_upper=p[13],
        lip_lower=p[14],
        chin=p[152],
        jaw_joints=[p[234], p[454]],
        cheeks=[p[205], p[425]],
    )


def controls_from_gao37(names, points: NDArray) -> FaceControls:
    """:class:`FaceControls` from the 37 landmarks of Gao et al. (``FP01``-``FP22``, ``CP01``-``CP15``; file space).

    The lid margins are not among the 37: they are placed above and below the
    pupils (FP01/FP02) by a fraction of the eye width.
    """
    # names may carry a description after the id ("FP01_pupil_right")
    p = {str(n).split("_")[0]: np.asarray(q, float) for n, q in zip(names, np.asarray(points, float).reshape(-1, 3))}
    need = ["FP01", "FP02", "FP05", "FP06", "FP07", "FP08", "FP09", "FP10", "FP11", "FP12", "CP01", "CP08", "CP15"]
    missing = [n for n in need if n not in p]
    if missing:
        raise ValueError(f"gao37 landmarks lack {', '.join(missing)}")
    eye_mid = 0.25 * (p["FP09"] + p["FP10"] + p["FP11"] + p["FP12"])
    up = _unit(eye_mid - 0.5 * (p["FP07"] + p["FP08"]))
    lid_u, lid_l = [], []
    for pupil, inner, outer in (("FP01", "FP09", "FP11"), ("FP02", "FP10", "FP12")):
        w = float(np.linalg.norm(p[outer] - p[inner]))
        lid_u.append(p[pupil] + 0.17 * w * up)
        lid_l.append(p[pupil] - 0.13 * w * up)
    lip_mid = 0.5 * (p["FP05"] + p["FP06"])
    return face_controls(
        eye_corners=[[p["FP09"], p["FP11"]], [p["FP10"], p["FP12"]]],
        lid_upper=lid_u,
        lid_lower=lid_l,
        mouth_corners=[p["FP07"], p["FP08"]],
        lip_upper=0.7 * lip_mid + 0.3 * p["FP05"],
        lip_lower=0.7 * lip_mid + 0.3 * p["FP06"],
        chin=p["CP08"],
        jaw_joints=[p["CP01"], p["CP15"]],
    )


def controls_from_muscles(muscles, *, oculi_width_factor: float = 1.6, oculi_height_factor: float = 2.2) -> FaceControls:
    """:class:`FaceControls` read off a rig's muscles, for heads without landmarks.

    Mouth corners and lip line from ``orb_oris`` (ends of its major axis,
    ``b`` = half the lip height), eye corners and lid margins from
    ``orb_oculi_R``/``_L`` (semi-axes = half eye width / height times the
    factors of ``docs/muscles.md``, sphincters), the chin below the ``mentalis``
    insertion and the jaw joints behind the ``zyg_major`` origins.
    """
    by = {m.name: m for m in muscles}
    need = ["orb_oris", "orb_oculi_R", "orb_oculi_L", "zyg_major_R", "zyg_major_L", "mentalis"]
    missing = [n for n in need if n not in by or (n.startswith("orb") and by[n].semi_axes is None)]
    if missing:
        raise ValueError(f"the rig lacks the muscles the face controls are read from: {', '.join(missing)}")

    def axes(m):
        c = np.asarray(m.center if m.center is not None else 0.5 * (m.origin + m.insertion), float)
        x = _unit(m.major_axis if m.major_axis is not None else np.asarray(m.insertion) - m.origin)
        y = np.asarray(m.minor_axis, float) if m.minor_axis is not None else None
        return c, x, y, float(m.semi_axes[0]), float(m.semi_axes[1])

    mc, mx, my, ma, mb = axes(by["orb_oris"])
    eyes = [axes(by["orb_oculi_R"]), axes(by["orb_oculi_L"])]
    if (eyes[1][0] - eyes[0][0]) @ mx < 0:  # orient the mouth axis toward the subject's left eye
        mx = -mx
    eye_mid = 0.5 * (eyes[0][0] + eyes[1][0])
    up = eye_mid - mc
    up = _unit(up - (up @ mx) * mx)
    my = up if my is None else _unit(my)
    corners, lu, ll = [], [], []
    for _side, (c, x, y, a, b) in enumerate(eyes):
        y = up if y is None else _unit(y)
        hw, hh = a / oculi_width_factor, b / oculi_height_factor
        inward = x if (eye_mid - c) @ x > 0 else -x
        corners.append([c + hw * inward, c - hw * inward])
        lu.append(c + hh * y)
        ll.append(c - hh * y)
    left = _unit(mx)
    fs = 0.5 * (np.linalg.norm(corners[1][1] - corners[0][1]) + 2.4 * float(np.linalg.norm(eye_mid - mc)))
    zr, zl = np.asarray(by["zyg_major_R"].origin, float), np.asarray(by["zyg_major_L"].origin, float)
    fwd = np.cross(left, up)
    joints = [zr + (0.24 * up - 0.15 * left - 0.3 * fwd) * fs, zl + (0.24 * up + 0.15 * left - 0.3 * fwd) * fs]
    chin = np.asarray(by["mentalis"].insertion, float) - 0.1 * fs * up
    return face_controls(
        eye_corners=corners,
        lid_upper=lu,
        lid_lower=ll,
        mouth_corners=[mc - ma * mx, mc + ma * mx],
        lip_upper=mc + 0.1 * mb * my,
        lip_lower=mc - 0.1 * mb * my,
        chin=chin,
        jaw_joints=joints,
    )


def rotate_about(points: NDArray, pivot: NDArray, axis: NDArray, angle: NDArray) -> NDArray:
    """Rotate points (k, 3) about the line (pivot, unit axis) by per-point angles (k,) in radians."""
    p = np.asarray(points, float) - pivot
    k = _unit(axis)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    kxp = np.cross(k, p)
    kdp = (p @ k)[:, None]
    return pivot + p * c + kxp * s + k * kdp * (1 - c)


def move_with_jaw(points: NDArray, controls: FaceControls, recipe, weight=1.0, inverse: bool = False) -> NDArray:
    """Points (k, 3) moved by a recipe's jaw: turned by ``jaw_open`` degrees about the jaw-joint axis,
    then shifted by ``jaw_forward`` / ``jaw_sideways`` face widths, all scaled by ``weight`` (a scalar
    or (k,) skin weights). ``recipe``: anything with those three attributes (a Recipe). ``inverse``
    takes moved points back to rest (a rigid motion, ``weight`` scalar). Same space as ``controls``.
    """
    c = controls
    p = np.asarray(points, float)
    w = np.broadcast_to(np.asarray(weight, float), (len(p),))
    shift = (w * recipe.jaw_forward * c.face_width)[:, None] * c.forward
    shift = shift + (w * recipe.jaw_sideways * c.face_width)[:, None] * c.left
    angle = np.radians(recipe.jaw_open) * w
    if inverse:
        return rotate_about(p - shift, c.jaw_pivot, c.left, -angle)
    return rotate_about(p, c.jaw_pivot, c.left, angle) + shift






def jaw_weights(
    vertices: NDArray, controls: FaceControls, lips: LipAnalysis | None = None, faces: NDArray | None = None,
    smoothing: float = 0.16,
) -> NDArray[np.float64]:
    """(n,) float64 jaw skin weights in [0, 1]: 1 on the chin and lower lip, 0 above the lip line.

    The weight is a smooth function of the angle about the jaw-joint axis
    (0 above the mouth line, 1 below it, fading out again under the chin
    toward the neck), and of the distance in front of the joints, then
    diffused over the surface (when ``faces`` are given) with a spread of
    ``smoothing`` face sizes, whatever the mesh resolution: as many half-step
    Laplacian sweeps as the median edge length asks for (2 (spread / edge)^2;
    40 on ICT-FaceKit's 22k-triangle head). Where the lips are separate surfaces
    the lower-lip label takes over around the mouth, so the lips part cleanly.
    """
    c = controls
    v = np.asarray(vertices, float)
    rel = v - c.jaw_pivot
    fwd, upc = rel @ c.forward, rel @ c.up
    theta = np.arctan2(-upc, fwd)  # angle below the forward direction
    def ang(p):
        r = p - c.jaw_pivot
        return float(np.arctan2(-(r @ c.up), r @ c.forward))
    t_mouth = ang(0.5 * (c.lip_upper + c.lip_lower))
    t_chin = ang(c.chin)
    r_mouth = float(np.linalg.norm(c.mouth_centre - c.jaw_pivot))
    band = 0.3 * c.face_size / r_mouth
    w = smoothstep((theta - t_mouth + 0.15 * band) / band)
    w *= 1.0 - smoothstep((theta - t_chin + np.radians(5)) / np.radians(85))
    w *= smoothstep((fwd + 0.1 * c.face_size) / (0.6 * c.face_size))
    if faces is not None and smoothing:
        # diffuse the weights over the surface so no triangle is sheared or folded by a steep blend
        f = np.asarray(faces, np.int64)
        edge = float(np.median(np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1))) / c.face_size
        sweeps = int(np.clip(round(2.0 * (smoothing / max(edge, 1e-9)) ** 2), 1, 5000))
        w = laplacian_smooth(w, edge_adjacency(len(v), f), sweeps)
    if lips is not None and lips.separate:
        lr = v - c.mouth_centre
        x = lr @ c.left / (0.5 * c.mouth_width * 1.35)
        y = lr @ c.up / (0.5 * c.mouth_width * 0.9)
        z = np.maximum(-(lr @ c.forward), 0.0) / (0.15 * c.face_size)  # depth into the mouth
        r = np.sqrt(x * x + y * y + z * z)
        f = falloff(r)
        w = f * lips.lower + (1 - f) * w
    return np.clip(w, 0.0, 1.0)


def eyelid_weights(
    vertices: NDArray, controls: FaceControls, side: int, lids: LipAnalysis
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Upper and lower lid weights (n,) for one eye (side 0 = right, 1 = left).

    1 at the lid margin, falling to 0 at the orbital rim (brow above, cheek
    below) and toward the eye corners.
    """
    c = controls
    v = np.asarray(vertices, float)
    hw = 0.5 * float(np.linalg.norm(c.eye_corners[side, 1] - c.eye_corners[side, 0]))
    mid = 0.5 * (c.eye_corners[side, 0] + c.eye_corners[side, 1])
    rel = v - mid
    x, y, z = rel @ c.left, rel @ c.up, rel @ c.forward
    near = (z > -1.2 * hw) & (z < 1.0 * hw)
    yu = (c.lid_upper[side] - mid) @ c.up
    yl = (c.lid_lower[side] - mid) @ c.up
    ru = np.sqrt((x / (1.3 * hw)) ** 2 + (np.maximum(y - yu, 0) / (1.1 * hw)) ** 2)
    rl = np.sqrt((x / (1.3 * hw)) ** 2 + (np.maximum(yl - y, 0) / (0.6 * hw)) ** 2)
    gap = max(yu - yl, 0.1 * hw)
    wu = np.where(ru < 1, np.cos(np.pi / 2 * np.minimum(ru, 1)), 0.0) * (1 - lids.lower) * near
    wu *= smoothstep((y - yl) / gap + 0.5)
    # the lid opening narrows to nothing at the corners: the lids turn less there, so a closing
    # lid meets the lower one along its whole length instead of folding over the corners
    taper = np.clip(1.0 - (x / hw) ** 2, 0.0, 1.0) ** 2
    wu *= taper
    wl = np.where(rl < 1, np.cos(np.pi / 2 * np.minimum(rl, 1)), 0.0) * lids.lower * near
    wl *= smoothstep((yu - y) / gap + 0.5) * taper
    return wu, wl
