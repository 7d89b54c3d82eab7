"""Tests for usd_autorig.expressions.shape_names: canonical ARKit names, aliases, selections."""

from __future__ import annotations

import re

import pytest

from usd_autorig.expressions.shape_names import (
    ARKIT_52,
    ARKIT_GROUPS,
    EMOTIONS,
    MUSCLE_SHAPES,
    NEUTRAL,
    UnknownNameError,
    canonical_name,
    is_known,
    parse_shapes,
)

# MediaPipe's kBlendshapeNames (face_blendshapes_graph.cc): _neutral + 51, no tongueOut
MEDIAPIPE = (
    "_neutral browDownLeft browDownRight browInnerUp browOuterUpLeft browOuterUpRight cheekPuff "
    "cheekSquintLeft cheekSquintRight eyeBlinkLeft eyeBlinkRight eyeLookDownLeft eyeLookDownRight "
    "eyeLookInLeft eyeLookInRight eyeLookOutLeft eyeLookOutRight eyeLookUpLeft eyeLookUpRight "
    "eyeSquintLeft eyeSquintRight eyeWideLeft eyeWideRight jawForward jawLeft jawOpen jawRight "
    "mouthClose mouthDimpleLeft mouthDimpleRight mouthFrownLeft mouthFrownRight mouthFunnel mouthLeft "
    "mouthLowerDownLeft mouthLowerDownRight mouthPressLeft mouthPressRight mouthPucker mouthRight "
    "mouthRollLower mouthRollUpper mouthShrugLower mouthShrugUpper mouthSmileLeft mouthSmileRight "
    "mouthStretchLeft mouthStretchRight mouthUpperUpLeft mouthUpperUpRight noseSneerLeft noseSneerRight"
).split()

# ICT-FaceKit expression_names (53)
ICT = (
    "browDown_L browDown_R browInnerUp_L browInnerUp_R browOuterUp_L browOuterUp_R cheekPuff_L cheekPuff_R "
    "cheekSquint_L cheekSquint_R eyeBlink_L eyeBlink_R eyeLookDown_L eyeLookDown_R eyeLookIn_L eyeLookIn_R "
    "eyeLookOut_L eyeLookOut_R eyeLookUp_L eyeLookUp_R eyeSquint_L eyeSquint_R eyeWide_L eyeWide_R jawForward "
    "jawLeft jawOpen jawRight mouthClose mouthDimple_L mouthDimple_R mouthFrown_L mouthFrown_R mouthFunnel "
    "mouthLeft mouthLowerDown_L mouthLowerDown_R mouthPress_L mouthPress_R mouthPucker mouthRight "
    "mouthRollLower mouthRollUpper mouthShrugLower mouthShrugUpper mouthSmile_L mouthSmile_R mouthStretch_L "
    "mouthStretch_R mouthUpperUp_L mouthUpperUp_R noseSneer_L noseSneer_R"
).split()


def test_arkit_52_is_apples_list():
    assert len(ARKIT_52) == 52 and len(set(ARKIT_52)) == 52
    assert [len(g) for g in ARKIT_GROUPS.values()] == [7, 7, 4, 23, 5, 3, 2, 1]
    assert ARKIT_52[0] == "eyeBlinkLeft" and ARKIT_52[-1] == "tongueOut"
    for name in ARKIT_52:
        assert re.fullmatch(r"[a-z]+[A-Za-z]*", name)
        assert canonical_name(name) == name


def test_mediapipe_names_cover_arkit_except_tongue():
    shapes = {canonical_name(n) for n in MEDIAPIPE}
    assert canonical_name("_neutral") == NEUTRAL
    assert shapes - {NEUTRAL} == set(ARKIT_52) - {"tongueOut"}


def test_ict_names_map_to_arkit():
    mapped = {canonical_name(n) for n in ICT}
    assert mapped == set(ARKIT_52) - {"tongueOut"}
    assert canonical_name("mouthSmile_L") == "mouthSmileLeft"
    assert canonical_name("browInnerUp_R") == "browInnerUp"


@pytest.mark.parametrize(
    "alias, canonical",
    [
        ("eyeBlink_L", "eyeBlinkLeft"),
        ("eyeBlink_R", "eyeBlinkRight"),
        ("EyeBlinkLeft", "eyeBlinkLeft"),  # Live Link Face
        ("JawOpen", "jawOpen"),
        ("TongueOut", "tongueOut"),
        ("blendShape2.eyeBlink_L", "eyeBlinkLeft"),  # Maya node prefix
        ("head_geo.blendShape1.mouthSmile.L", "mouthSmileLeft"),
        ("MOUTHSMILELEFT", "mouthSmileLeft"),
        ("  noseSneer_R ", "noseSneerRight"),
        ("EyeClosedRight", "eyeBlinkRight"),  # Unified Expressions
        ("LipSuckUpper", "mouthRollUpper"),
        ("MouthRaiserUpper", "mouthShrugUpper"),
        ("happy", "joy"),
        ("Happiness", "joy"),
        ("zyg_major_L", "zyg_major_L"),
        ("zyg_major.L", "zyg_major_L"),
    ],
)
def test_aliases(alias, canonical):
    assert canonical_name(alias) == canonical


def test_live_link_face_header_maps_all_52():
    llf = [n[0].upper() + n[1:] for n in ARKIT_52]
    assert [canonical_name(n) for n in llf] == list(ARKIT_52)


@pytest.mark.parametrize("bad", ["", "eyeBlink", "smile", "eyeBlink_X", "blendShape2.", 3])
def test_unknown_names_raise_clearly(bad):
    with pytest.raises(UnknownNameError) as info:
        canonical_name(bad)
    assert "shape name" in str(info.value)
    assert not is_known(bad) if isinstance(bad, str) else True


def test_parse_groups_and_names():
    assert parse_shapes("arkit") == ARKIT_52
    assert parse_shapes("emotions") == EMOTIONS
    assert parse_shapes("muscles") == MUSCLE_SHAPES
    everything = parse_shapes("arkit,emotions,muscles")
    assert everything == ARKIT_52 + EMOTIONS + MUSCLE_SHAPES
    # order and duplicates do not matter; canonical order comes back
    assert parse_shapes("joy, jawOpen ,eyeBlink_L,EyeBlinkLeft,anger") == ("eyeBlinkLeft", "jawOpen", "anger", "joy")
    assert parse_shapes(["JAW", "tongue"]) == ("jawForward", "jawLeft", "jawRight", "jawOpen", "tongueOut")
    assert parse_shapes("emotions,arkit") == parse_shapes("arkit,emotions")


@pytest.mark.parametrize("bad", ["", " , ", "arkit,nope", "_neutral"])
def test_parse_rejects(bad):
    with pytest.raises(UnknownNameError):
        parse_shapes(bad)


from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@given(st.sampled_from(ARKIT_52 + EMOTIONS + MUSCLE_SHAPES), st.sampled_from(["", "blendShape1.", "a.b."]),
       st.sampled_from(["lower", "upper", "same"]))
def test_canonical_is_idempotent_and_case_blind(name, prefix, case):
    spelled = prefix + {"lower": name.lower(), "upper": name.upper(), "same": name}[case]
    assert canonical_name(spelled) == name
    assert canonical_name(canonical_name(spelled)) == name
