"""The bundled sample, rigged by the ``usdautorig rig`` command: a public clone without ``../shared``
still rigs a real face (``samples/meshmonk_face``), validates it, and its shapes move the right parts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usd_autorig.bake.validate import validate

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "samples" / "meshmonk_face" / "face.ply"


@pytest.fixture(scope="module")
def sample_rig(tmp_path_factory):
    out = tmp_path_factory.mktemp("sample")
    usd, glb, report = out / "face.usda", out / "face.glb", out / "report.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-m", "usd_autorig", "-q", "rig", str(SAMPLE), "-o", str(usd),
                          "--gltf", str(glb), "--report", str(report)],
                         cwd=out, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    written = run.stdout.split()  # the files written, one a line (textures the rig made among them)
    assert {str(usd), str(glb), str(report)} <= set(written) and all(Path(p).is_file() for p in written)
    return usd, glb, json.loads(report.read_text())


def _shapes_and_landmarks(usd: Path):
    """Per shape the (n, 3) offsets over the skin's points, the skin points, and the 37 named landmarks."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(usd))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh) and UsdSkel.BindingAPI(p).GetBlendShapesAttr().Get()]
    # the sample is one mesh (the rig may add a mouth bag behind the lips: the largest mesh is the face)
    mesh = max(meshes, key=lambda p: len(UsdGeom.Mesh(p).GetPointsAttr().Get()))
    points = np.asarray(UsdGeom.Mesh(mesh).GetPointsAttr().Get(), dtype=np.float64)
    binding = UsdSkel.BindingAPI(mesh)
    names = list(binding.GetBlendShapesAttr().Get())
    shapes = {}
    for name, target in zip(names, binding.GetBlendShapeTargetsRel().GetTargets()):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        offsets = np.asarray(shape.GetOffsetsAttr().Get(), dtype=np.float64)
        index = shape.GetPointIndicesAttr().Get()
        full = np.zeros_like(points)
        full[np.arange(len(points)) if index is None or len(index) == 0 else np.asarray(index)] = offsets
        shapes[name] = full
    marks = [p for p in stage.Traverse() if p.GetTypeName() == "AutorigLandmarks"
             and p.GetAttribute("scheme").Get() == "gao37"]
    assert len(marks) == 1
    lm = dict(zip(marks[0].GetAttribute("names").Get(), np.asarray(marks[0].GetAttribute("points").Get(), float)))
    return shapes, points, lm


def _centre_of_motion(field: np.ndarray, points: np.ndarray) -> np.ndarray:
    w = np.linalg.norm(field, axis=1)
    assert w.sum() > 0
    return (w[:, None] * points).sum(axis=0) / w.sum()


def test_the_sample_rig_validates(sample_rig):
    usd, glb, report = sample_rig
    usd_report = validate(usd)
    assert usd_report.ok, usd_report.problems
    gltf_report = validate(glb, khronos=False)  # the Khronos validator runs in tests/bake/test_consumers.py
    assert gltf_report.ok, gltf_report.problems
    assert report["shapes"]["count"] >= 52 + 6 + 23
    assert report["detector"]["confidence"] > 0.5


def test_the_sample_shapes_move_the_face(sample_rig):
    usd, _, _ = sample_rig
    shapes, points, lm = _shapes_and_landmarks(usd)
    eye_distance = np.linalg.norm(lm["FP12_eye_outer_corner_left"] - lm["FP11_eye_outer_corner_right"])
    mouth = 0.5 * (lm["FP05_upper_lip_mid"] + lm["FP06_lower_lip_mid"])
    eyes = 0.5 * (lm["FP01_pupil_right"] + lm["FP02_pupil_left"])
    # the jaw opens by a visible amount, around the mouth and chin, not the eyes
    jaw = shapes["jawOpen"]
    assert np.linalg.norm(jaw, axis=1).max() > 0.05 * eye_distance
    c = _centre_of_motion(jaw, points)
    assert np.linalg.norm(c - mouth) < np.linalg.norm(c - eyes)
    # each blink moves its own eye's lids (Left = the subject's left)
    for name, own, other in (("eyeBlinkLeft", "FP02_pupil_left", "FP01_pupil_right"),
                             ("eyeBlinkRight", "FP01_pupil_right", "FP02_pupil_left")):
        field = shapes[name]
        assert np.linalg.norm(field, axis=1).max() > 0.02 * eye_distance, name
        c = _centre_of_motion(field, points)
        assert np.linalg.norm(c - lm[own]) < np.linalg.norm(c - lm[other]), name
    # a smile pulls its own mouth corner
    for name, own, other in (("mouthSmileLeft", "FP08_mouth_corner_left", "FP07_mouth_corner_right"),
                             ("mouthSmileRight", "FP07_mouth_corner_right", "FP08_mouth_corner_left")):
        c = _centre_of_motion(shapes[name], points)
        assert np.linalg.norm(c - lm[own]) < np.linalg.norm(c - lm[other]), name
