"""Tests of usd_autorig.muscle_layer and the `usdautorig muscles` / `usdautorig dataset` commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

import usd_autorig  # noqa: F401
from usd_autorig import anatomy as A
from usd_autorig import schema
from usd_autorig.cli import main


def _landmarks_json(path, dense):
    path.write_text(json.dumps({"dense478": [p.tolist() for p in dense], "detector": "template correspondence (test)"}))
    return path


@pytest.mark.slow
def test_muscles_command_writes_a_valid_rig(tmp_path, shared_data):
    from pxr import Usd, UsdGeom

    from usd_autorig.load import load
    from usd_autorig.muscle_prims import read_muscles, read_skull

    src = shared_data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0002.obj"
    head = load(src)
    lm = _landmarks_json(tmp_path / "lm.json", A.template_mediapipe(head.vertices, A.load_template("ict")))
    out, png = tmp_path / "rig.usda", tmp_path / "rig.png"
    assert main(["-q", "muscles", str(src), "-o", str(out), "--overlay", str(png), "--landmarks", str(lm)]) == 0
    assert png.stat().st_size > 10000
    stage = Usd.Stage.Open(str(out))
    types = [p.GetTypeName() for p in stage.Traverse()]
    assert types.count(schema.LINEAR_MUSCLE) == 17 and types.count(schema.SHEET_MUSCLE) == 6
    assert types.count(schema.SPHINCTER_MUSCLE) == 3 and types.count(schema.SKULL) == 1
    assert types.count(schema.LANDMARKS) == 2
    skin = next(p for p in stage.Traverse() if p.HasAPI(schema.RIG_API))
    muscles = read_muscles(skin)
    assert [m.name for m in muscles] == list(A.MUSCLE_NAMES) + list(A.SPHINCTER_NAMES)
    for p in stage.Traverse():
        if p.GetTypeName() in (schema.LINEAR_MUSCLE, schema.SHEET_MUSCLE, schema.SPHINCTER_MUSCLE):
            assert p.IsA(Usd.Typed) and p.GetAttribute("origin").GetTypeName() == "point3f"
            assert p.GetAttribute("origin").HasAuthoredValue() and p.GetAttribute("insertion").HasAuthoredValue()
    skull_prim = stage.GetPrimAtPath(skin.GetRelationship("autorig:skull").GetTargets()[0])
    assert skull_prim.IsA(UsdGeom.Mesh) and UsdGeom.Imageable(skull_prim).GetPurposeAttr().Get() == "guide"
    skull = read_skull(skull_prim)
    assert skull.skin_vertex.max() < len(head.vertices)
    # insertions are anchored on the skin mesh's fan triangulation
    pts = np.asarray(skin.GetAttribute("points").Get(), dtype=np.float64)
    faces = head.faces
    for m in muscles[:23]:
        assert np.allclose(m.insertion_barycentric @ pts[faces[m.insertion_face]], m.insertion, atol=1e-4)
    # determinism: the same input gives the same file
    out2 = tmp_path / "rig2.usda"
    assert main(["-q", "muscles", str(src), "-o", str(out2), "--landmarks", str(lm)]) == 0
    strip = lambda t: t.replace("rig2.usda", "rig.usda")  # noqa: E731  (asset identifier names the file)
    assert strip(out2.read_text()) == out.read_text()


def test_muscles_command_errors(tmp_path, shared_data):
    src = shared_data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0002.obj"
    assert main(["-q", "muscles", str(tmp_path / "missing.obj"), "-o", str(tmp_path / "x.usda")]) == 2
    assert main(["-q", "muscles", str(src), "-o", str(tmp_path / "nodir" / "x.usda")]) == 4
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["-q", "muscles", str(src), "-o", str(tmp_path / "x.usda"), "--landmarks", str(bad)]) == 2
    assert not (tmp_path / "x.usda").exists()


def test_dataset_command_rejects_bad_seeds(tmp_path):
    assert main(["-q", "dataset", "ict", "--seeds", "5:5", "-o", str(tmp_path / "d")]) == 2
    assert main(["-q", "dataset", "ict", "--seeds", "a:b", "-o", str(tmp_path / "d")]) == 2
