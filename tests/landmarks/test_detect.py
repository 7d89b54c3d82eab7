"""Tests of usd_autorig.landmarks.detect: the shipped model, its checksum, detections on renders."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import usd_autorig  # noqa: F401
from usd_autorig.errors import StageError
from usd_autorig.landmarks.detect import MODEL_SHA256, MODEL_SIZE, N_DENSE, detector, model_bytes, model_path


def test_model_is_shipped_with_licence_and_notice():
    path = model_path()
    assert path.is_file() and path.stat().st_size == MODEL_SIZE
    assert hashlib.sha256(path.read_bytes()).hexdigest() == MODEL_SHA256
    folder = path.parent
    assert "Apache License" in (folder / "face_landmarker.LICENSE.txt").read_text()
    notice = (folder / "face_landmarker.NOTICE.md").read_text()
    assert MODEL_SHA256 in notice and "3,758,596" in notice and "MediaPipe" in notice


def test_checksum_mismatch_is_a_clear_error(tmp_path):
    bad = tmp_path / "face_landmarker.task"
    data = bytearray(model_path().read_bytes())
    data[1000] ^= 0xFF
    bad.write_bytes(bytes(data))
    with pytest.raises(StageError) as info:
        model_bytes(bad)
    assert "checksum" in str(info.value) and str(bad) in str(info.value)
    with pytest.raises(StageError):
        model_bytes(tmp_path / "missing.task")


def test_blank_image_has_no_face():
    det = detector()
    image = np.full((256, 256, 3), 40, dtype=np.uint8)
    assert det.detect(image) is None
    assert det.faces(image)[0] < 0.3  # BlazeFace runs with a low threshold: faint scores are kept


@pytest.fixture(scope="module")
def head_render(heads):
    from usd_autorig.io.load import load
    from usd_autorig.render.offscreen import Scene, render

    scene = Scene(load(heads["ict_facekit"]))
    view = scene.view_around((0, 0, 1), (0, 1, 0), pixels=384)
    return render(scene, view)


def test_detection_on_a_render(head_render):
    det = detector()
    d = det.detect(head_render.color)
    assert d is not None
    assert d.points.shape == (N_DENSE, 3) and d.points.dtype == np.float64
    px = d.pixels
    assert (px >= 0).all() and (px <= 384).all()
    assert head_render.mask[px[:, 1].astype(int).clip(0, 383), px[:, 0].astype(int).clip(0, 383)].mean() > 0.95
    assert 0.5 < d.score <= 1.0
    assert len(d.blendshapes) == 52 and all(0.0 <= v <= 1.0 for v in d.blendshapes.values())
    assert d.transform.shape == (4, 4)
    # an upright frontal face: MediaPipe's face rotation is near identity
    r = d.transform[:3, :3] / np.cbrt(np.linalg.det(d.transform[:3, :3]))
    assert r[0, 0] > 0.9 and r[1, 1] > 0.9 and r[2, 2] > 0.9
    # subject's right eye corner (33) is on the image left
    assert px[33, 0] < px[263, 0]
    # detection is deterministic
    again = det.detect(head_render.color)
    assert np.array_equal(again.points, d.points)


def test_detector_is_shared():
    assert detector() is detector()


def test_mediapipe_imports_as_itself():
    """MediaPipe is imported plainly: its tasks API is there, and nothing in ``sys.modules`` is a
    stand-in (every entry the import added is a real module object)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from usd_autorig.landmarks.detect import import_mediapipe\n"
            "mp = import_mediapipe()\n"
            "from mediapipe.tasks.python import vision\n"
            "assert hasattr(vision, 'FaceLandmarker')\n"
            "names = ('matplotlib', 'matplotlib.pyplot', 'cv2')\n"
            "print(*[n for n in names if n in sys.modules and not getattr(sys.modules[n], '__file__', None)])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [], out.stdout
