"""
scheme.py
---------

The landmark schemes: the 37 landmarks of Gao et al. 2010 (names, the MediaPipe index each is
read from, curvature type, group, mirror), loaded from ``_data/landmarks_gao37.json``, and the
names of MediaPipe's dense 478-point scheme.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np
from numpy.typing import NDArray

__all__ = ['GAO37', 'GROUPS', 'NAMES', 'MEDIAPIPE_INDEX', 'LandmarkDef', 'gao37_from_dense', 'landmark_index', 'mediapipe_names']


@dataclass(frozen=True, slots=True)
class LandmarkDef:
    """One of the 37 landmarks of Gao et al. 2010.

    Attributes
    ----------
    name : str
        Stable name, e.g. ``FP07_mouth_corner_right`` (subject's own side).
    mediapipe : int
        The MediaPipe Face Landmarker index (0-477) it is read from.
    curvature : str
        Target type of the refinement: ``peak``, ``pit``, ``saddle_ridge``,
        ``nose_tip`` or ``none`` (not refined: pupils and the outline).
    group : str
        ``eyes``, ``brows``, ``nose``, ``mouth`` or ``outline``.
    window : str or None
        Search-window size of Eq. (1): ``mouth`` (L_mouth) or ``eye`` (L_eye).
    mirror : str
        The name of the mirror landmark (itself on the midline).
    fallback : tuple of int
        MediaPipe indices whose mean stands in when the point cannot be cast
        (pupils: the eyelid midpoints).
    """

    name: str
    mediapipe: int
    curvature: str
    group: str
    window: str | None
    mirror: str
    fallback: tuple[int, ...] = ()

    @property
    def refined(self) -> bool:
        return self.curvature != "none"


def _load_table() -> tuple[LandmarkDef, ...]:
    text = (resources.files("usd_autorig") / "_data" / "landmarks_gao37.json").read_text(encoding="utf-8")
    rows = json.loads(text)["landmarks"]
    return tuple(
        LandmarkDef(
            r["name"], int(r["mediapipe"]), r["curvature"], r["group"], r["window"], r["mirror"], tuple(r["fallback"] or ())
        )
        for r in rows
    )


#: the 37 landmarks, FP01-FP22 then CP01-CP15
GAO37: tuple[LandmarkDef, ...] = _load_table()


#: landmark groups, in report order
GROUPS = ("eyes", "brows", "nose", "mouth", "outline")


NAMES: tuple[str, ...] = tuple(d.name for d in GAO37)


MEDIAPIPE_INDEX: NDArray[np.int64] = np.array([d.mediapipe for d in GAO37], dtype=np.int64)


def landmark_index(name: str) -> int:
    """Position of a landmark name in :data:`GAO37` (``ValueError`` if unknown)."""
    try:
        return NAMES.index(name)
    except ValueError:
        raise ValueError(f"unknown landmark {name!r}") from None


def mediapipe_names() -> tuple[str, ...]:
    """Names of the dense scheme: ``mp000`` ... ``mp477``."""
    return tuple(f"mp{i:03d}" for i in range(478))


def gao37_from_dense(dense478) -> NDArray[np.float64]:
    """(37, 3) Gao landmarks read from MediaPipe's 478 points with the table :data:`GAO37`
    (points not placed fall back on their listed means; NaN where neither is there). No curvature
    refinement: use :func:`usd_autorig.landmarks.stage.detect_landmarks` for that."""
    p = np.asarray(dense478, dtype=np.float64)
    out = np.full((len(GAO37), 3), np.nan)
    for k, d in enumerate(GAO37):
        if d.mediapipe < len(p) and np.all(np.isfinite(p[d.mediapipe])):
            out[k] = p[d.mediapipe]
        elif d.fallback:
            out[k] = p[list(d.fallback)].mean(axis=0)
    return out
