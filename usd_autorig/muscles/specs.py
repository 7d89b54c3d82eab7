"""
specs.py
--------

The muscle set of the rig: its fixed list of 23 linear and sheet muscles with their MediaPipe
anchors, the three sphincters' names and the MediaPipe points they are measured from, and
placement of the muscles straight from MediaPipe points.

Muscles follow ``docs/muscles.md`` (muscle set): 23 linear and sheet muscles (11 bilateral pairs and the
midline mentalis), plus the sphincters orbicularis oris and orbicularis oculi (right, left;
:mod:`usd_autorig.muscles.sphincters`); their per-muscle properties are in
:mod:`usd_autorig.muscles.properties`. Positions are in the space of the points given (file space
for a :class:`~usd_autorig.head.Head`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MuscleSpec",
    "MUSCLE_SPECS",
    "MUSCLE_NAMES",
    "SPHINCTER_NAMES",
    "MOUTH_MP",
    "EYE_MP",
    "SPEC_BY_NAME",
    "mediapipe_endpoints",
    "mirror_name",
]

@dataclass(frozen=True, slots=True)
class MuscleSpec:
    """One linear or sheet muscle of the fixed set (``docs/muscles.md`` (muscle set)).

    Attributes
    ----------
    name : str
        Stable id with ``_R`` / ``_L`` suffix (subject's side), or none for midline.
    kind : str
        ``"linear"`` or ``"sheet"``.
    side : str
        ``"right"``, ``"left"`` or ``"midline"``.
    action_units : tuple of int
        FACS AUs.
    mp_origin, mp_insertion : int
        MediaPipe face-mesh vertex of the origin's skin anchor and of the insertion.
    """

    name: str
    kind: str
    side: str
    action_units: tuple[int, ...]
    mp_origin: int
    mp_insertion: int


def _pair(base: str, kind: str, aus: tuple[int, ...], o_r: int, o_l: int, i_r: int, i_l: int) -> list[MuscleSpec]:
    return [
        MuscleSpec(f"{base}_R", kind, "right", aus, o_r, i_r),
        MuscleSpec(f"{base}_L", kind, "left", aus, o_l, i_l),
    ]


#: the 23 linear and sheet muscles in their fixed order (docs/muscles.md, muscle set)
MUSCLE_SPECS: tuple[MuscleSpec, ...] = tuple(
    _pair("frontalis_med", "sheet", (1,), 109, 338, 107, 336)
    + _pair("frontalis_lat", "sheet", (2,), 103, 332, 63, 293)
    + _pair("corrugator", "linear", (4,), 55, 285, 105, 334)
    + _pair("llsan", "linear", (9,), 188, 412, 98, 327)
    + _pair("lls", "linear", (10,), 119, 348, 39, 269)
    + _pair("zyg_minor", "linear", (11,), 117, 346, 40, 270)
    + _pair("zyg_major", "linear", (12,), 116, 345, 57, 287)
    + _pair("risorius", "linear", (20,), 215, 435, 57, 287)
    + _pair("buccinator", "linear", (14,), 213, 433, 61, 291)
    + _pair("dao", "linear", (15,), 170, 395, 61, 291)
    + _pair("dli", "sheet", (16,), 32, 262, 181, 405)
    + [MuscleSpec("mentalis", "linear", "midline", (17,), 18, 199)]
)
MUSCLE_NAMES: tuple[str, ...] = tuple(s.name for s in MUSCLE_SPECS)
SPHINCTER_NAMES: tuple[str, ...] = ("orb_oris", "orb_oculi_R", "orb_oculi_L")
#: name -> spec of the 23
SPEC_BY_NAME: dict[str, MuscleSpec] = {s.name: s for s in MUSCLE_SPECS}

#: MediaPipe ids of the eight mouth landmarks, Gao's FP7, FP8 (corners R, L),
#: FP5, FP6 (upper, lower lip midpoints), FP13, FP14, FP15, FP16
MOUTH_MP: tuple[int, ...] = (61, 291, 0, 17, 37, 267, 84, 314)
#: MediaPipe ids of (outer corner, inner corner, upper lid, lower lid) per eye
EYE_MP: dict[str, tuple[int, int, int, int]] = {"R": (33, 133, 159, 145), "L": (263, 362, 386, 374)}



def mirror_name(name: str) -> str:
    """The bilateral partner's name (``zyg_major_R`` -> ``zyg_major_L``); midline names map to themselves."""
    if name.endswith("_R"):
        return name[:-2] + "_L"
    if name.endswith("_L"):
        return name[:-2] + "_R"
    return name


def mediapipe_endpoints(dense478) -> NDArray[np.float64]:
    """(23, 2, 3) skin anchors (origin, insertion) of the muscles straight from MediaPipe points.

    The origins are *skin* points here; project them onto a skull (:mod:`usd_autorig.muscles.skull`).
    """
    p = np.asarray(dense478, dtype=np.float64)
    return np.stack([[p[s.mp_origin], p[s.mp_insertion]] for s in MUSCLE_SPECS])
