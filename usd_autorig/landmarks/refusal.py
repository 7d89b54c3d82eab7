"""
refusal.py
----------

What was seen when no face was found: which parts of a face the best view showed.

A partial scan (a CT skin cut at the nose, a mask without a mouth) draws a face score, but the
face is never confirmed. :func:`seen_parts` renders the best view of the search again, asks the
landmarker for a face on it, casts its points onto the mesh and counts, per part (eyes, brows,
nose, mouth, chin), the points that landed on the surface (on their rays or next to them): a
part is in view when most of its points did. :func:`what_was_seen` turns that into words for the refusal.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from usd_autorig.head import Head
from usd_autorig.landmarks.detect import detector
from usd_autorig.landmarks.search import SEARCH_PIXELS, Caster
from usd_autorig.render.offscreen import Scene, View, render

__all__ = ["PARTS", "seen_parts", "what_was_seen"]

log = logging.getLogger(__name__)

#: MediaPipe face-mesh points of each part (eye corners and lids, brow arcs, the nose's tip,
#: wings and bridge, lip corners and midlines, the chin)
PARTS = {
    "eyes": (33, 133, 159, 145, 263, 362, 386, 374),
    "brows": (70, 105, 107, 300, 334, 336),
    "nose": (1, 4, 98, 327, 168, 6),
    "mouth": (61, 291, 0, 17, 13, 14),
    "chin": (152, 148, 377),
}
#: a part is in view when this fraction of its points land on the surface, within NEAR outer-eye
#: distances of their rays
SEEN, NEAR = 0.6, 0.1


def seen_parts(head: Head, view: View) -> dict[str, float] | None:
    """Fraction of each of :data:`PARTS` whose points hit the mesh, on ``view``; None when no face-like pattern is there."""
    scene = Scene(head)
    caster = Caster(head)
    for pixels in (2 * SEARCH_PIXELS, 4 * SEARCH_PIXELS):
        v = replace(view, pixels=pixels)
        detection = detector().detect(render(scene, v).color, score=False)
        if detection is not None:
            break
    else:
        return None
    points, _, _, _ = caster.cast(v, detection.pixels, detection.points[:, 2])
    # on the surface: the cast point lies on its pixel's ray (a hit) or next to it (the rim of an
    # eye opening); a part cut away snaps far off its rays
    origins, directions = v.rays(detection.pixels)
    rel = points - origins
    off = np.linalg.norm(rel - directions * np.einsum("ij,ij->i", rel, directions)[:, None], axis=1)
    eyes = float(np.linalg.norm(detection.pixels[263] - detection.pixels[33])) * 2.0 * v.half_size / v.pixels
    on = off <= NEAR * eyes
    return {part: float(on[list(ids)].mean()) for part, ids in PARTS.items()}


def what_was_seen(head: Head, view: View | None) -> str:
    """A clause for the refusal: ``"eyes, brows and nose in view but no mouth and chin"``, or what else was seen."""
    if view is None:
        return "nothing face-like in any view"
    try:
        parts = seen_parts(head, view)
    except Exception as error:  # noqa: BLE001 - a diagnosis only: the refusal stands without it
        log.debug("partial-face diagnosis failed: %s", error)
        return ""
    if parts is None:
        return "nothing face-like in any view"
    seen = [p for p, f in parts.items() if f >= SEEN]
    missing = [p for p, f in parts.items() if f < SEEN]
    if not seen:
        return "a face-like pattern, but none of its parts on the surface"
    if not missing:
        return "every part of a face in view, but not face-shaped in 3D"
    return f"{_words(seen)} in view but no {_words(missing)}"


def _words(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]
