"""
export.py
---------

Landmarks out of the program and back: the JSON document (:func:`landmarks_json`, read back by
:func:`read_landmarks_json`) and the overlay image. The AutorigLandmarks prims are written by
:mod:`usd_autorig.usd.landmarks`.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError
from usd_autorig.head import Head
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.scheme import GAO37

__all__ = ["landmarks_json", "overlay_image", "read_landmarks_json"]

log = logging.getLogger(__name__)



def _vec(v) -> list[float] | None:
    v = np.asarray(v, dtype=np.float64)
    if not np.isfinite(v).all():
        return None
    return [float(x) for x in v]


def landmarks_json(landmarks: Landmarks, head: Head | None = None) -> dict:
    """The landmarks as a JSON-ready dict, in the input file's own coordinates and units.

    Keys: ``named`` (name -> [x, y, z]), ``dense478`` (478 x [x, y, z] or
    null), ``face_index`` / ``barycentric`` / ``confidence`` (name -> value,
    anchors into the fan triangulation of all the file's meshes, meshes in
    order), ``dense478_face_index`` / ``dense478_barycentric`` /
    ``dense478_confidence``, ``view``, ``score``, ``blendshapes``,
    ``face_transform``, ``face_frame``, ``refinement``, ``seconds``, ``input``,
    ``detector``, ``units``.
    """
    lm = landmarks
    frame = lm.frame()
    dense_ok = lm.dense_face_index >= 0
    doc = {
        "input": lm.path,
        "detector": lm.detector,
        "space": "file (the input's own coordinates and units)",
        "named": {n: _vec(p) for n, p in zip(lm.names, lm.points)},
        "dense478": [_vec(p) for p in lm.dense],
        "face_index": {n: int(f) for n, f in zip(lm.names, lm.face_index)},
        "barycentric": {n: _vec(b) for n, b in zip(lm.names, lm.barycentric)},
        "confidence": {n: round(float(c), 4) for n, c in zip(lm.names, lm.confidence)},
        "dense478_face_index": [int(f) for f in lm.dense_face_index],
        "dense478_barycentric": [_vec(b) if ok else None for b, ok in zip(lm.dense_barycentric, dense_ok)],
        "dense478_confidence": [round(float(c), 4) for c in lm.dense_confidence],
        "groups": {d.name: d.group for d in GAO37},
        "mediapipe_index": {d.name: d.mediapipe for d in GAO37},
        "view": {
            "direction": _vec(lm.view_direction),
            "up": _vec(lm.view_up),
            "center": _vec(lm.view_center) if lm.view_center is not None else None,
            "half_size": float(lm.view_half_size),
            "method": lm.view_method,
            "views_tried": int(lm.views_tried),
            "note": "direction points from the face toward the camera (orthographic)",
        },
        "score": round(float(lm.score), 4),
        "blendshapes": {k: round(float(v), 5) for k, v in sorted(lm.blendshapes.items())},
        "face_transform": [[float(x) for x in row] for row in lm.face_transform],
        "face_rotation": [[float(x) for x in row] for row in lm.face_rotation],
        "face_frame": {
            "origin": _vec(frame.origin),
            "x": _vec(frame.axes[0]),
            "y": _vec(frame.axes[1]),
            "z": _vec(frame.axes[2]),
            "scale": float(frame.scale),
            "note": "+x subject-left, +y up, +z out of the face; scale = outer-eye-corner distance",
        },
        "refinement": {
            "iterations": int(lm.refinement_iterations),
            "moves": [float(m) for m in lm.refinement_moves],
            "shift": {n: float(s) for n, s in zip(lm.names, lm.refinement_shift)},
        },
        "seconds": {k: round(float(v), 4) for k, v in lm.seconds.items()},
    }
    if head is not None:
        doc["units"] = {"meters_per_unit": head.meters_per_unit, "up_axis": head.up_axis}
    return doc


def overlay_image(head: Head, landmarks: Landmarks, pixels: int = 1024, labels: bool = True):
    """A render of the head on the landmarks' final view with the landmarks drawn and named.

    Returns
    -------
    PIL.Image.Image
        RGB, ``pixels`` square: the 37 landmarks as filled dots with their
        names (green: detected and kept, orange: moved by refinement, red:
        placed by the miss/hole rule), MediaPipe's 478 points as small grey dots.
    """
    from PIL import Image, ImageDraw, ImageFont

    from usd_autorig.render.offscreen import Scene, View, render

    lm = landmarks
    scene = Scene(head)
    center = lm.view_center if lm.view_center is not None else lm.points.mean(axis=0)
    half = lm.view_half_size if lm.view_half_size > 0 else 1.2 * float(np.ptp(lm.points, axis=0).max())
    view = View(lm.view_direction, lm.view_up, np.asarray(center), float(half), int(pixels), 1.5 * scene.diagonal)
    image = Image.fromarray(render(scene, view).color)
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default(size=max(10, pixels // 90))
    r = max(2, pixels // 300)
    ok = np.isfinite(lm.dense).all(axis=1)
    for x, y, _ in view.project(lm.dense[ok]):
        draw.ellipse([x - 1, y - 1, x + 1, y + 1], fill=(170, 170, 170))
    moved = lm.refinement_shift > 1e-9 * max(lm.frame().scale, 1e-30)
    for i, (x, y, _) in enumerate(view.project(lm.points)):
        colour = (230, 60, 40) if lm.confidence[i] < 0.5 else (250, 160, 30) if moved[i] else (40, 220, 90)
        draw.ellipse([x - r, y - r, x + r, y + r], fill=colour, outline=(0, 0, 0))
        if labels:
            draw.text((x + r + 2, y - r - 2), lm.names[i].split("_", 1)[0], fill=(255, 255, 255), font=font)
    if labels:
        legend = [f"{d.name.split('_', 1)[0]} {d.name.split('_', 1)[1]}" for d in GAO37]
        rows = int(math.ceil(len(legend) / 2))
        lh = font.size + 2 if hasattr(font, "size") else 12
        for k, text in enumerate(legend):
            col, row = divmod(k, rows)
            draw.text((6 + col * pixels // 4, 6 + row * lh), text, fill=(220, 220, 220), font=font)
    return image


def read_landmarks_json(path) -> Landmarks:
    """Landmarks from a :func:`landmarks_json` file (``usdautorig landmarks -o OUT.json``): MediaPipe's points
    (``dense478``), the 37 named ones when the file has all of them (else read off the dense ones,
    :meth:`Landmarks.from_dense`) and the detector; no anchors.

    Raises
    ------
    InputError
        The file cannot be read, is not JSON, or has no ``dense478`` list of at least 468 points.
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise InputError(f"cannot read landmarks JSON: {error}", path) from error
    dense = data.get("dense478") if isinstance(data, dict) else None
    if not isinstance(dense, list) or len(dense) < 468:
        raise InputError("landmarks JSON has no dense478 list of 478 points", path)
    pts = np.array([[np.nan] * 3 if p is None else p for p in dense], dtype=np.float64)
    detector = str(data.get("detector", "usdautorig landmarks"))
    source = str(data.get("input", path))
    named = data.get("named") or {}
    if len(named) != 37:
        return Landmarks.from_dense(pts, path=source, detector=detector)
    points = np.array([[np.nan] * 3 if named[k] is None else named[k] for k in named], dtype=np.float64)
    return Landmarks(path=source, names=tuple(named), points=points, dense=pts, detector=detector)
