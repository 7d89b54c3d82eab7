"""
shape_names.py
--------------

Shape names: the canonical ARKit 52 identifiers we write, the aliases we read.

Every blendshape and morph target the tool writes is named with Apple's
``ARFaceAnchor.BlendShapeLocation`` constant names (camelCase, ``Left``/``Right``
meaning the *subject's* left/right), the six basic emotions with plain English
names, or a muscle actuator's id (``zyg_major_L``; ``docs/muscles.md``,
the muscle set). Wherever the tool *reads* a name (``--shapes``, expression tables, imported
rigs) it accepts the spellings other tools use and maps them to one canonical
name with :func:`canonical_name`.

Alias table (matching is case-insensitive, after stripping a ``node.`` prefix)
==============================================================================

======================== ============================ ==========================
source                   example                      canonical
======================== ============================ ==========================
ARKit constants          ``eyeBlinkLeft``             ``eyeBlinkLeft``
ARKit raw string values  ``eyeBlink_L``               ``eyeBlinkLeft``
ICT-FaceKit              ``mouthSmile_L``             ``mouthSmileLeft``
ICT split halves         ``browInnerUp_L``,           ``browInnerUp``,
                         ``cheekPuff_R``              ``cheekPuff``
Live Link Face (Epic)    ``EyeBlinkLeft``             ``eyeBlinkLeft``
MediaPipe categories     ``mouthSmileLeft``;          ``mouthSmileLeft``;
                         ``_neutral``                 ``_neutral`` (see below)
Unified Expressions      ``EyeClosedLeft``,           ``eyeBlinkLeft``,
(VRCFaceTracking)        ``LipSuckUpper``,            ``mouthRollUpper``,
                         ``MouthRaiserUpper``         ``mouthShrugUpper``
Maya / FBX node prefix   ``blendShape2.eyeBlink_L``   ``eyeBlinkLeft``
Emotion synonyms         ``happiness``, ``happy``     ``joy``
======================== ============================ ==========================

Suffixes ``_L``/``_R``, ``.L``/``.R``, ``Left``/``Right`` and ``_Left``/``_Right`` are all read
as the subject's left/right. MediaPipe's ``_neutral`` category is the rest
pose, not a shape: :func:`canonical_name` returns it as ``"_neutral"`` so
readers of MediaPipe output can recognise and drop it
(:data:`NEUTRAL`); :func:`parse_shapes` rejects it. The full Unified Expressions
names used here are :data:`UNIFIED_EXPRESSIONS`; the rest of its vocabulary
splits ARKit shapes into parts and has no one-to-one ARKit equivalent.

Selections (``--shapes``)
=========================
A comma-separated list of group names and individual shape names, e.g.
``arkit,emotions``, ``emotions,jawOpen,eyeBlink_L``, ``muscles``. Groups:
``arkit`` (the 52, :data:`ARKIT_52`; also ``arkit52``), ``emotions`` (the six,
:data:`EMOTIONS`), ``muscles`` (one shape per muscle actuator,
:data:`MUSCLE_SHAPES`), and Apple's sub-groups ``eyes``, ``eyeLeft``,
``eyeRight``, ``jaw``, ``mouth``, ``brows``, ``cheeks``, ``nose``, ``tongue``.
The result keeps the canonical order (ARKit in Apple's order, then emotions,
then muscles) and has no duplicates, whatever the order asked.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

__all__ = [
    "ARKIT_GROUPS",
    "ARKIT_52",
    "EMOTIONS",
    "MUSCLE_SHAPES",
    "NEUTRAL",
    "SHAPE_GROUPS",
    "UNIFIED_EXPRESSIONS",
    "UnknownNameError",
    "canonical_name",
    "is_known",
    "parse_shapes",
]

#: Apple's grouping, in Apple's order (ARFaceAnchor.BlendShapeLocation)
ARKIT_GROUPS: dict[str, tuple[str, ...]] = {
    "eyeLeft": (
        "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft",
        "eyeLookUpLeft", "eyeSquintLeft", "eyeWideLeft",
    ),
    "eyeRight": (
        "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight",
        "eyeLookUpRight", "eyeSquintRight", "eyeWideRight",
    ),
    "jaw": ("jawForward", "jawLeft", "jawRight", "jawOpen"),
    "mouth": (
        "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
        "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
        "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
        "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
        "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
        "mouthUpperUpLeft", "mouthUpperUpRight",
    ),
    "brows": ("browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight"),
    "cheeks": ("cheekPuff", "cheekSquintLeft", "cheekSquintRight"),
    "nose": ("noseSneerLeft", "noseSneerRight"),
    "tongue": ("tongueOut",),
}

#: the 52 ARKit blendshapes, Apple's order
ARKIT_52: tuple[str, ...] = tuple(n for group in ARKIT_GROUPS.values() for n in group)

#: the six basic emotions the rig bakes and the preview animation plays, in clip order
EMOTIONS: tuple[str, ...] = ("anger", "fear", "surprise", "sadness", "joy", "disgust")

#: one shape per muscle actuator (docs/muscles.md: 11 pairs + mentalis + 3 sphincters), right before left
MUSCLE_SHAPES: tuple[str, ...] = (
    "frontalis_med_R", "frontalis_med_L",
    "frontalis_lat_R", "frontalis_lat_L",
    "corrugator_R", "corrugator_L",
    "llsan_R", "llsan_L",
    "lls_R", "lls_L",
    "zyg_minor_R", "zyg_minor_L",
    "zyg_major_R", "zyg_major_L",
    "risorius_R", "risorius_L",
    "buccinator_R", "buccinator_L",
    "dao_R", "dao_L",
    "dli_R", "dli_L",
    "mentalis",
    "orb_oris",
    "orb_oculi_R", "orb_oculi_L",
)

#: MediaPipe's rest-pose category
NEUTRAL = "_neutral"

#: groups accepted by :func:`parse_shapes`
SHAPE_GROUPS: dict[str, tuple[str, ...]] = {
    "arkit": ARKIT_52,
    "arkit52": ARKIT_52,
    "emotions": EMOTIONS,
    "muscles": MUSCLE_SHAPES,
    "eyes": ARKIT_GROUPS["eyeLeft"] + ARKIT_GROUPS["eyeRight"],
    **{k: v for k, v in ARKIT_GROUPS.items()},
}

#: VRCFaceTracking Unified Expressions names with a one-to-one ARKit shape
UNIFIED_EXPRESSIONS: dict[str, str] = {
    "EyeClosedLeft": "eyeBlinkLeft",
    "EyeClosedRight": "eyeBlinkRight",
    "LipSuckUpper": "mouthRollUpper",
    "LipSuckLower": "mouthRollLower",
    "LipFunnel": "mouthFunnel",
    "LipPucker": "mouthPucker",
    "MouthRaiserUpper": "mouthShrugUpper",
    "MouthRaiserLower": "mouthShrugLower",
    "MouthClosed": "mouthClose",
    "MouthCornerPullLeft": "mouthSmileLeft",
    "MouthCornerPullRight": "mouthSmileRight",
}

#: emotion synonyms users type
_EMOTION_ALIASES: dict[str, str] = {
    "angry": "anger",
    "afraid": "fear",
    "scared": "fear",
    "surprised": "surprise",
    "sad": "sadness",
    "happiness": "joy",
    "happy": "joy",
    "disgusted": "disgust",
}

#: ICT-FaceKit (and some Maya rigs) split these ARKit shapes into halves
_SPLIT_HALVES = ("browInnerUp", "cheekPuff")

_SIDE_SUFFIX = re.compile(r"^(?P<stem>.+?)(?:[_.](?P<a>l|r)|_?(?P<b>left|right))$", re.IGNORECASE)


class UnknownNameError(ValueError):
    """A shape name that is neither canonical nor a known alias."""


def _build_table() -> dict[str, str]:
    table: dict[str, str] = {}

    def add(alias: str, canonical: str) -> None:
        key = alias.lower()
        old = table.setdefault(key, canonical)
        if old != canonical:  # pragma: no cover - a table bug, caught by the tests
            raise AssertionError(f"alias {alias!r} maps to both {old!r} and {canonical!r}")

    for name in ARKIT_52 + EMOTIONS + MUSCLE_SHAPES:
        add(name, name)
    for name in ARKIT_52:
        for side, letter in (("Left", "L"), ("Right", "R")):
            if name.endswith(side):
                stem = name[: -len(side)]
                for form in (f"{stem}_{letter}", f"{stem}.{letter}", f"{stem}_{side}"):
                    add(form, name)
    for name in _SPLIT_HALVES:
        for letter, side in (("L", "Left"), ("R", "Right")):
            for form in (f"{name}_{letter}", f"{name}.{letter}", f"{name}{side}", f"{name}_{side}"):
                add(form, name)
    for alias, name in UNIFIED_EXPRESSIONS.items():
        add(alias, name)
    for alias, name in _EMOTION_ALIASES.items():
        add(alias, name)
    for name in MUSCLE_SHAPES:
        m = _SIDE_SUFFIX.match(name)
        if m and m.group("a"):
            stem, letter = m.group("stem"), m.group("a")
            side = "Left" if letter == "L" else "Right"
            for form in (f"{stem}.{letter}", f"{stem}_{side}", f"{stem}{side}"):
                add(form, name)
    return table


_TABLE = _build_table()


def _lookup(name: str) -> str | None:
    key = name.strip()
    if key.lower() == NEUTRAL:
        return NEUTRAL
    hit = _TABLE.get(key.lower())
    if hit is None and "." in key:
        # a node prefix such as "blendShape2." (Maya/FBX); ".L"/".R" suffixes are in the table
        return _lookup(key.split(".", 1)[1])
    return hit


def canonical_name(name: str) -> str:
    """The canonical spelling of a shape name.

    Parameters
    ----------
    name : str
        Any known spelling: ARKit constant or raw value, Live Link Face,
        MediaPipe, ICT-FaceKit, Unified Expressions, an emotion or muscle id,
        with or without a ``node.`` prefix, in any letter case.

    Returns
    -------
    str
        The canonical name (ARKit camelCase, emotion, or muscle id);
        ``"_neutral"`` for MediaPipe's rest-pose category.

    Raises
    ------
    UnknownNameError
        When the name is not in the table; the message lists where to look.
    """
    if not isinstance(name, str) or not name.strip():
        raise UnknownNameError(f"not a shape name: {name!r}")
    hit = _lookup(name)
    if hit is None:
        raise UnknownNameError(
            f"unknown shape name {name!r}: expected an ARKit name (e.g. eyeBlinkLeft, eyeBlink_L, EyeBlinkLeft), "
            f"an emotion ({', '.join(EMOTIONS)}), a muscle ({MUSCLE_SHAPES[0]}, ...) "
            f"or a group ({', '.join(sorted(SHAPE_GROUPS))}); see usd_autorig.expressions.shape_names"
        )
    return hit


def is_known(name: str) -> bool:
    """True when :func:`canonical_name` accepts ``name``."""
    try:
        canonical_name(name)
    except UnknownNameError:
        return False
    return True


_ORDER = {n: i for i, n in enumerate(ARKIT_52 + EMOTIONS + MUSCLE_SHAPES)}


def parse_shapes(selection: str | Iterable[str]) -> tuple[str, ...]:
    """Resolve a shape selection such as ``"arkit,emotions,jawOpen"``.

    Parameters
    ----------
    selection : str or iterable of str
        Comma- (or whitespace-) separated group names and shape names, or a
        sequence of them. Group names are case-insensitive; shape names accept
        every alias of :func:`canonical_name`.

    Returns
    -------
    tuple of str
        Canonical names, without duplicates, in canonical order (ARKit in
        Apple's order, then the emotions, then the muscles).

    Raises
    ------
    UnknownNameError
        For an unknown entry, ``_neutral``, or an empty selection.
    """
    if isinstance(selection, str):
        items = [s for s in re.split(r"[,\s]+", selection) if s]
    else:
        items = [s.strip() for s in selection if s and s.strip()]
    if not items:
        raise UnknownNameError("empty shape selection: name groups (arkit, emotions, muscles) or shapes")
    groups = {k.lower(): v for k, v in SHAPE_GROUPS.items()}
    chosen: set[str] = set()
    for item in items:
        group = groups.get(item.lower())
        if group is not None:
            chosen.update(group)
            continue
        name = canonical_name(item)
        if name == NEUTRAL:
            raise UnknownNameError("'_neutral' is MediaPipe's rest pose, not a shape to bake")
        chosen.add(name)
    return tuple(sorted(chosen, key=_ORDER.__getitem__))
