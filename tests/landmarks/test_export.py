"""The landmarks JSON written and read back (usd_autorig.landmarks.export), and landmarks from MediaPipe points alone."""

from __future__ import annotations

import json

import numpy as np
import pytest

from usd_autorig.errors import InputError
from usd_autorig.landmarks.export import landmarks_json, read_landmarks_json
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.scheme import GAO37, NAMES, gao37_from_dense


def _detected(rng) -> Landmarks:
    dense = rng.normal(size=(478, 3))
    dense[5] = np.nan  # a point the cast did not place
    points = gao37_from_dense(dense)
    return Landmarks(
        path="head.obj", names=NAMES, points=points, face_index=np.arange(37), barycentric=np.full((37, 3), 1 / 3),
        confidence=np.ones(37), dense=dense, dense_face_index=np.arange(478), dense_barycentric=np.full((478, 3), 1 / 3),
        dense_confidence=np.ones(478), detector="test detector", view_direction=np.array([0.0, 0.0, 1.0]),
        view_up=np.array([0.0, 1.0, 0.0]), view_method="stored", views_tried=1, score=0.9, blendshapes={},
        face_transform=np.eye(4), face_rotation=np.eye(3), refinement_iterations=1, refinement_moves=(0.0,),
        refinement_shift=np.zeros(37),
    )


def test_json_reads_back_as_landmarks(tmp_path):
    lm = _detected(np.random.default_rng(0))
    path = tmp_path / "lm.json"
    path.write_text(json.dumps(landmarks_json(lm)))
    back = read_landmarks_json(path)
    assert back.names == NAMES and back.detector == "test detector" and back.path == "head.obj"
    assert np.allclose(back.points, lm.points) and np.allclose(back.dense, lm.dense, equal_nan=True)
    assert back.face_index is None and back.view_direction is None  # what the reader does not take


def test_json_without_the_named_points_reads_them_off_the_dense_ones(tmp_path):
    dense = np.random.default_rng(1).normal(size=(478, 3))
    path = tmp_path / "lm.json"
    path.write_text(json.dumps({"dense478": dense.tolist(), "named": {"FP01": [0, 0, 0]}}))
    back = read_landmarks_json(path)
    assert back.names == NAMES
    assert np.allclose(back.points[0], dense[GAO37[0].mediapipe])
    assert np.allclose(back.points, Landmarks.from_dense(dense).points)
    with pytest.raises(ValueError, match="no view direction"):
        back.frame()


def test_bad_json_is_an_input_error_naming_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(InputError, match="bad.json"):
        read_landmarks_json(bad)
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"dense478": [[0, 0, 0]] * 10}))
    with pytest.raises(InputError, match="dense478"):
        read_landmarks_json(short)
