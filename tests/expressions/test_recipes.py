"""Tests of expression recipes: the library, JSON and USD round trips, and the expressions command."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from pxr import Usd, UsdGeom, Vt

import usd_autorig  # noqa: F401  (registers the schema before pxr stages are made)
from usd_autorig.expressions.recipes import (
    ARKIT_52,
    EMOTIONS,
    Recipe,
    default_recipes,
    library,
    mirror_recipe,
    recipes_from_json,
    recipes_to_json,
)
from usd_autorig.usd.expressions import author_expressions, read_expressions


def test_library_names_and_sides():
    lib = library()
    names = [r.name for r in lib]
    assert tuple(n for n in names if n in ARKIT_52) == ARKIT_52
    assert len(ARKIT_52) == 52 and len(set(ARKIT_52)) == 52
    assert all(e in names for e in EMOTIONS)
    by = {r.name: r for r in lib}
    # Left = the subject's left: left-side muscles drive ...Left shapes
    assert any(m.endswith("_L") for m in by["mouthSmileLeft"].muscles)
    assert not any(m.endswith("_R") for m in by["mouthSmileLeft"].muscles)
    # every shape does something, and shapes a surface model cannot make are flagged
    assert all(not r.is_zero for r in lib)
    assert by["tongueOut"].support == "unsupported" and by["tongueOut"].note
    assert by["eyeLookUpLeft"].support == "approximated"
    assert all(r.support in ("full", "approximated", "unsupported") for r in lib)


def test_mirror_recipe_swaps_sides():
    r = Recipe("x", "custom", ("zyg_major_L", "orb_oris:press:left"), (0.5, 0.2), jaw_sideways=0.1,
               eyelid_upper=(0.0, 1.0), eye_yaw=(5.0, 7.0))
    m = mirror_recipe(r)
    assert m.muscles == ("zyg_major_R", "orb_oris:press:right")
    assert m.jaw_sideways == -0.1 and m.eyelid_upper == (1.0, 0.0) and m.eye_yaw == (-7.0, -5.0)
    assert mirror_recipe(m) == r


def test_library_pairs_are_mirror_images_and_gains_symmetric():
    from usd_autorig.expressions.recipes import muscle_gains, symmetric_gains, symmetric_recipes

    by = {r.name: r for r in library()}
    pairs = [n for n in ARKIT_52 if n.endswith("Left")]
    assert len(pairs) == 20  # ARKit has twenty ...Left names (their ...Right twins)
    for n in pairs:
        right = by[n[:-4] + "Right"]
        m = mirror_recipe(right, n)
        assert m.activation_dict() == by[n].activation_dict(), n
        assert (m.jaw_open, m.jaw_forward, m.jaw_sideways) == (by[n].jaw_open, by[n].jaw_forward, by[n].jaw_sideways)
        assert (m.eyelid_upper, m.eyelid_lower, m.eye_yaw, m.eye_pitch) == (
            by[n].eyelid_upper, by[n].eyelid_lower, by[n].eye_yaw, by[n].eye_pitch)
    gains = muscle_gains()
    assert all(gains[k] == gains[k[:-2] + "_R"] for k in gains if k.endswith("_L"))
    assert symmetric_gains({"a_L": 1.0, "a_R": 3.0, "b": 2.0}) == {"a_L": 2.0, "a_R": 2.0, "b": 2.0}
    # a pair made of unequal recipes meets in the middle; other shapes are left alone
    left = Recipe("fooLeft", "arkit", ("zyg_major_L",), (0.4,), jaw_sideways=0.02)
    right = Recipe("fooRight", "arkit", ("risorius_R", "zyg_major_R"), (0.2, 0.8), jaw_sideways=-0.04)
    other = Recipe("joy", "emotion", ("zyg_major_L",), (0.3,))
    a, b, c = symmetric_recipes([left, right, other])
    assert a.activation_dict() == {"risorius_L": 0.1, "zyg_major_L": 0.6} and a.jaw_sideways == 0.03
    assert b == mirror_recipe(a, "fooRight") and c == other


def test_recipes_json_round_trip():
    recipes = default_recipes()
    back = recipes_from_json(recipes_to_json(recipes))
    assert [r.name for r in back] == [r.name for r in recipes]
    for a, b in zip(recipes, back):
        assert a.activation_dict() == pytest.approx(b.activation_dict())
        assert (a.jaw_open, a.eyelid_upper, a.support, a.note) == (b.jaw_open, b.eyelid_upper, b.support, b.note)
        assert (a.needs_eyes, a.calibrated) == (b.needs_eyes, b.calibrated)


def test_recipe_flags_keep_the_json_extra_keys():
    gaze = Recipe("eyeLookUpLeft", "arkit", eye_pitch=(0.0, 20.0), needs_eyes=True, calibrated=True)
    text = recipes_to_json([gaze, Recipe("plain")])
    assert '"extra": {\n    "calibrated": true,\n    "needs": "eyes"\n   }' in text
    assert text.count('"extra"') == 1
    back, plain = recipes_from_json(text)
    assert (back.needs_eyes, back.calibrated, plain.needs_eyes, plain.calibrated) == (True, True, False, False)
    shipped = {r.name: r for r in library()}
    assert shipped["eyeLookUpLeft"].needs_eyes and not shipped["jawOpen"].needs_eyes
    for bad in ('{"needs": "teeth"}', '{"calibrated": 1}', '{"colour": "red"}', '[1]'):
        with pytest.raises(ValueError, match="'extra' takes only"):
            recipes_from_json('{"recipes": [{"name": "x", "extra": ' + bad + '}]}')


def test_recipes_survive_usd_round_trip(tmp_path):
    recipes = default_recipes()
    assert {r.name: r.corrective_of for r in recipes if r.corrective_of} == {"mouthClose": "jawOpen"}
    stage = Usd.Stage.CreateNew(str(tmp_path / "rig.usda"))
    prims = author_expressions(stage, "/Rig/Expressions", recipes)
    assert all(p.GetTypeName() == "AutorigExpression" for p in prims)
    stage.GetRootLayer().Save()
    again = Usd.Stage.Open(str(tmp_path / "rig.usda"))
    back = read_expressions(again.GetPrimAtPath("/Rig/Expressions"))
    assert [r.name for r in back] == [r.name for r in recipes]
    for a, b in zip(recipes, back):
        assert a.muscles == b.muscles
        np.testing.assert_allclose(a.activations, b.activations, rtol=1e-6)
        assert (a.category, a.support, a.note, a.corrective_of) == (b.category, b.support, b.note, b.corrective_of)
        np.testing.assert_allclose([a.jaw_open, a.jaw_forward, a.jaw_sideways, *a.eyelid_upper, *a.eyelid_lower,
                                    *a.eye_yaw, *a.eye_pitch],
                                   [b.jaw_open, b.jaw_forward, b.jaw_sideways, *b.eyelid_upper, *b.eyelid_lower,
                                    *b.eye_yaw, *b.eye_pitch], rtol=1e-6, atol=1e-7)
    one = read_expressions(again.GetPrimAtPath("/Rig/Expressions/jawOpen"))
    assert len(one) == 1 and one[0].jaw_open == pytest.approx(recipes[[r.name for r in recipes].index("jawOpen")].jaw_open)


def _on(p):
    p = np.asarray(p, float)
    return p / np.linalg.norm(p)


def _sphere_rig(path):
    """A sphere 'head' rig: skin mesh with AutorigRigAPI, gao37 landmarks and two linear muscles."""
    s = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/Head")
    mesh = UsdGeom.Mesh.Define(stage, "/Head/Skin")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(s.vertices, np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(s.faces)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in np.asarray(s.faces).ravel()]))
    prim = mesh.GetPrim()
    prim.AddAppliedSchema("AutorigRigAPI")
    pts = {
        "FP01": [-0.28, 0.3, 0.91], "FP02": [0.28, 0.3, 0.91], "FP05": [0, -0.4, 0.92], "FP06": [0, -0.5, 0.87],
        "FP07": [-0.25, -0.45, 0.86], "FP08": [0.25, -0.45, 0.86], "FP09": [-0.12, 0.3, 0.95],
        "FP10": [0.12, 0.3, 0.95], "FP11": [-0.45, 0.3, 0.85], "FP12": [0.45, 0.3, 0.85],
        "CP01": [-0.95, 0.1, 0.2], "CP08": [0, -0.85, 0.5], "CP15": [0.95, 0.1, 0.2],
    }
    names = [f"FP{i:02d}" for i in range(1, 23)] + [f"CP{i:02d}" for i in range(1, 16)]
    xyz = [10 * _on(pts.get(n, [0, 0, 1])) for n in names]
    lm = stage.DefinePrim("/Head/Rig/Landmarks", "AutorigLandmarks")
    lm.GetAttribute("names").Set(Vt.TokenArray(names))
    lm.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(np.asarray(xyz, np.float32)))
    muscles = []
    for sfx, sx in (("_R", -1.0), ("_L", 1.0)):
        m = stage.DefinePrim(f"/Head/Rig/Muscles/zyg_major{sfx}", "AutorigLinearMuscle")
        o, i = 9 * _on([0.6 * sx, 0.05, 0.8]), 10 * _on([0.3 * sx, -0.45, 0.86])
        m.GetAttribute("origin").Set(tuple(float(x) for x in o))
        m.GetAttribute("insertion").Set(tuple(float(x) for x in i))
        m.GetAttribute("side").Set("left" if sx > 0 else "right")
        m.GetAttribute("influenceAngle").Set(40.0)
        L = float(np.linalg.norm(i - o))
        m.GetAttribute("startRadius").Set(0.9 * L)
        m.GetAttribute("falloffRadius").Set(1.4 * L)
        muscles.append(m.GetPath())
    prim.CreateRelationship("autorig:skin").SetTargets([prim.GetPath()])
    prim.CreateRelationship("autorig:landmarks").SetTargets([lm.GetPath()])
    prim.CreateRelationship("autorig:muscles").SetTargets(muscles)
    stage.GetRootLayer().Save()
    return len(s.vertices)


def test_expressions_command_on_a_sphere_rig(tmp_path):
    from usd_autorig.cli import main

    rig = tmp_path / "rig.usda"
    n = _sphere_rig(rig)
    before = rig.read_bytes()
    out = tmp_path / "out.usda"
    assert main(["-q", "expressions", str(rig), "-o", str(out)]) == 0
    assert rig.read_bytes() == before  # the input is untouched
    stage = Usd.Stage.Open(str(out))
    skin = stage.GetPrimAtPath("/Head/Skin")
    targets = skin.GetRelationship("autorig:expressions").GetTargets()
    names = [t.name for t in targets]
    assert tuple(x for x in names if x in ARKIT_52) == ARKIT_52
    smile = stage.GetPrimAtPath("/Head/Skin/Expressions/mouthSmileLeft")
    idx = np.asarray(smile.GetAttribute("autorig:pointIndices").Get())
    off = np.asarray(smile.GetAttribute("autorig:offsets").Get())
    assert len(idx) == len(off) > 0 and idx.max() < n
    assert np.abs(off).max() > 0.1
    # a shape the rig cannot make fully is flagged, with a reason
    tongue = stage.GetPrimAtPath("/Head/Skin/Expressions/tongueOut")
    assert tongue.GetAttribute("support").Get() == "unsupported" and tongue.GetAttribute("note").Get()
    # same input -> byte-identical output
    out2 = tmp_path / "out2.usda"
    assert main(["-q", "expressions", str(rig), "-o", str(out2)]) == 0
    assert out2.read_bytes() == out.read_bytes()


def test_expressions_command_rejects_bad_input(tmp_path):
    from usd_autorig.cli import main

    bad = tmp_path / "bad.usda"
    bad.write_text("not usd")
    assert main(["-q", "expressions", str(bad), "-o", str(tmp_path / "o.usda")]) == 2
    assert not (tmp_path / "o.usda").exists()
    assert main(["-q", "expressions", str(tmp_path / "missing.usda")]) == 2


def test_contact_sheet_draws_a_corrective_over_its_base():
    import trimesh

    from usd_autorig.render.contact_sheet import render_contact_sheet

    sphere = trimesh.creation.icosphere(subdivisions=3)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    push = np.where(v[:, 2:3] > 0.5, [0.0, 0.0, 0.3], 0.0)  # the front cap pushed out
    shapes = {"base": push, "fix": push, "both": 2 * push}
    tile = 64
    sheet = render_contact_sheet(v, f, shapes, centre=np.zeros(3), up=np.array([0.0, 1.0, 0.0]),
                                 forward=np.array([0.0, 0.0, 1.0]), face_size=1.0, tile=tile, columns=4,
                                 over={"fix": "base"})

    def tile_of(k):
        return sheet[:tile, k * tile : (k + 1) * tile]

    neutral, base, fix, both = (tile_of(k) for k in range(4))
    assert np.abs(fix.astype(int) - both.astype(int)).max() <= 2  # drawn on top of its base (to rounding)
    assert not np.array_equal(fix, base) and not np.array_equal(base, neutral)
