"""Tests of usd_autorig.muscles.layer and the `usdautorig muscles` / `usdautorig dataset` commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

import usd_autorig  # noqa: F401
from usd_autorig.cli import main
from usd_autorig.muscles.specs import MUSCLE_NAMES, SPHINCTER_NAMES
from usd_autorig.training.templates import ict_muscles, load_template, template_mediapipe
from usd_autorig.usd import schema


def _landmarks_json(path, dense):
    path.write_text(json.dumps({"dense478": [p.tolist() for p in dense], "detector": "template correspondence (test)"}))
    return path


@pytest.mark.slow
def test_muscles_command_writes_a_valid_rig(tmp_path, shared_data):
    from pxr import Usd, UsdGeom

    from usd_autorig.io.load import load
    from usd_autorig.usd.muscles import read_muscles, read_skull

    src = shared_data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0002.obj"
    head = load(src)
    lm = _landmarks_json(tmp_path / "lm.json", template_mediapipe(head.vertices, load_template("ict")))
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
    assert [m.name for m in muscles] == list(MUSCLE_NAMES) + list(SPHINCTER_NAMES)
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


class _KnownPredictor:
    """A stand-in predictor returning fixed endpoints (the template's, slightly off the surfaces)."""

    method = "known"

    def __init__(self, endpoints):
        self.endpoints = endpoints

    def predict(self, X):
        X = np.asarray(X)
        assert X.shape == (1, 37, 3)
        return self.endpoints.reshape(1, -1)


def test_build_muscles_with_a_predictor_projects_its_endpoints(shared_data):
    import trimesh

    from usd_autorig.io.load import load
    from usd_autorig.muscles.layer import build_muscles

    head = load(shared_data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0003.obj")
    truth = ict_muscles(head.vertices)[:23]
    ends = np.stack([[m.origin, m.insertion] for m in truth])
    ends[:, 1] += 0.05  # insertions 0.5 mm off the skin
    layer = build_muscles(head, template_mediapipe(head.vertices, load_template("ict")), _KnownPredictor(ends))
    assert layer.placement == "predictor: _KnownPredictor(known)"
    skin = trimesh.Trimesh(head.vertices, head.faces, process=False)
    skull = trimesh.Trimesh(layer.skull.vertices, layer.skull.faces, process=False)
    ins = np.stack([m.insertion for m in layer.muscles[:23]])
    org = np.stack([m.origin for m in layer.muscles[:23]])
    assert trimesh.proximity.closest_point(skin, ins)[1].max() < 1e-6
    assert trimesh.proximity.closest_point(skull, org)[1].max() < 1e-6
    # the template origins lie near the fitted skull (same depth table): projection moves them a few mm
    assert np.median(np.linalg.norm(org - ends[:, 0], axis=1)) < 0.3  # 3 mm
    for m in layer.muscles[:23]:
        if m.kind == "linear":
            assert 0 < m.start_radius < m.falloff_radius and 0 < m.influence_angle < 90
        else:
            assert m.zone_length > 0 and m.zone_width > 0
