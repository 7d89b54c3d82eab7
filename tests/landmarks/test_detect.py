"""Tests of usd_autorig.landmarks.detect: the shipped model, its checksum, detections on renders, and the
child process MediaPipe runs in (the caller left untouched, errors, shutdown)."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import usd_autorig  # noqa: F401
from usd_autorig.errors import StageError
from usd_autorig.landmarks.detect import (
    MODEL_SHA256,
    MODEL_SIZE,
    N_DENSE,
    PYTHON_VARIABLE,
    Detector,
    child_environment,
    detector,
    model_bytes,
    model_path,
    python_interpreter,
    start_detector,
)

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "samples" / "meshmonk_face" / "face.ply"


def test_model_is_shipped_with_licence_and_notice():
    path = model_path()
    assert path.is_file() and path.stat().st_size == MODEL_SIZE
    assert hashlib.sha256(path.read_bytes()).hexdigest() == MODEL_SHA256
    folder = path.parent
    assert "Apache License" in (folder / "face_landmarker.LICENSE.txt").read_text()
    notice = (folder / "face_landmarker.NOTICE.md").read_text()
    assert MODEL_SHA256 in notice and "3,758,596" in notice and "MediaPipe" in notice


def _corrupted_model(folder, at: int):
    """A copy of the shipped model bundle in ``folder`` with the byte at ``at`` flipped."""
    bad = folder / "face_landmarker.task"
    data = bytearray(model_path().read_bytes())
    data[at] ^= 0xFF
    bad.write_bytes(bytes(data))
    return bad


def test_checksum_mismatch_is_a_clear_error(tmp_path):
    bad = _corrupted_model(tmp_path, 1000)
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


def test_checksum_mismatch_in_the_process_is_a_clear_error(tmp_path):
    bad = _corrupted_model(tmp_path, 2000)
    with pytest.raises(StageError) as info:
        Detector(bad)
    message = str(info.value)
    assert "checksum mismatch" in message and str(bad) in message and "\n" not in message


def test_mediapipe_runs_in_a_child_that_keeps_the_caller_untouched():
    """A real ``landmarks`` command, then a detection through the API, in a fresh interpreter: that
    interpreter never imports MediaPipe, OpenCV or matplotlib, its proxy variables are what they
    were, no import finder of ours is left in ``sys.meta_path`` (PyOpenGL adds one of its own), and
    the detector runs in a child process of its own."""
    code = textwrap.dedent(f"""
        import json, os, sys
        import numpy as np
        os.environ["HTTPS_PROXY"] = "http://proxy.example:3128"
        os.environ["NO_PROXY"] = "studio.example"
        os.environ.pop("https_proxy", None)
        os.environ.pop("ALL_PROXY", None)
        finders = list(sys.meta_path)
        names = ("https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY", "no_proxy", "NO_PROXY")
        before = {{k: os.environ.get(k) for k in names}}
        from usd_autorig.cli import main
        code = main(["-q", "landmarks", {str(SAMPLE)!r}, "-o", {str(Path("OUT"))!r}])
        from usd_autorig.landmarks.detect import detector
        found = detector().detect(np.full((128, 128, 3), 40, dtype=np.uint8))
        print(json.dumps({{"code": code, "found": found is not None,
                          "modules": sorted(m for m in ("mediapipe", "cv2", "matplotlib", "sounddevice")
                                            if m in sys.modules),
                          "environment_kept": {{k: os.environ.get(k) for k in names}} == before,
                          "finders_kept": not [f for f in sys.meta_path if f not in finders
                                               and type(f).__module__.startswith("usd_autorig")],
                          "child": detector()._process.pid != os.getpid() and detector()._process.alive}}))
        """)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        out = subprocess.run([sys.executable, "-c", code.replace("OUT", str(Path(tmp) / "l.json"))],
                             capture_output=True, text=True, env=env, cwd=tmp, timeout=600, check=False)
        assert out.returncode == 0, out.stderr[-2000:]
        report = json.loads(out.stdout.strip().splitlines()[-1])
        assert report == {"code": 0, "found": False, "modules": [], "environment_kept": True,
                          "finders_kept": True, "child": True}, report
        assert json.loads((Path(tmp) / "l.json").read_text())["dense478"], "the command wrote no landmarks"


def test_the_child_exits_when_its_parent_is_killed():
    """SIGKILL on the parent leaves no orphan: the child sees end of file on its stdin and exits."""
    code = ("import sys, time\n"
            "from usd_autorig.landmarks.detect import detector\n"
            "print(detector()._process.pid, flush=True)\n"
            "time.sleep(600)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        child = int(parent.stdout.readline())
        assert Path(f"/proc/{child}").exists()
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 60
    while _running(child) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _running(child), f"the detector process {child} outlived its parent"


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"  # a zombie has exited; only its reaper is late


def test_errors_in_the_child_are_one_line_stage_errors():
    det = Detector()
    try:
        with pytest.raises(StageError) as info:
            det.detect(np.zeros((0, 0, 3), dtype=np.uint8))  # MediaPipe refuses an empty image
        assert str(info.value).startswith("MediaPipe failed:") and "\n" not in str(info.value)
        # a MediaPipe graph that failed stays failed: its process ends, and the next one is new
        assert det.closed
        with pytest.raises(StageError, match="MediaPipe failed"):
            det.faces(np.full((64, 64, 3), 40, dtype=np.uint8))
    finally:
        det.close()
    det = Detector()
    try:
        assert det.detect(np.full((64, 64, 3), 40, dtype=np.uint8)) is None
        os.kill(det._process.pid, signal.SIGKILL)
        with pytest.raises(StageError) as info:
            det.detect(np.full((64, 64, 3), 40, dtype=np.uint8))
        assert str(info.value) == "the face detector process was killed by SIGKILL", str(info.value)
        assert det.closed
    finally:
        det.close()
    with pytest.raises(StageError, match="closed"):
        det.faces(np.full((64, 64, 3), 40, dtype=np.uint8))


def test_the_shared_detector_is_restarted_after_its_process_died():
    first = detector()
    os.kill(first._process.pid, signal.SIGKILL)
    first._process._proc.wait(timeout=30)
    second = detector()
    assert second is not first and not second.closed
    assert second.detect(np.full((64, 64, 3), 40, dtype=np.uint8)) is None


def test_the_interpreter_is_sys_executable_or_the_variable(monkeypatch):
    monkeypatch.delenv(PYTHON_VARIABLE, raising=False)
    assert python_interpreter() == sys.executable
    monkeypatch.setattr(sys, "executable", "/opt/dcc/bin/maya.bin")
    with pytest.raises(StageError, match=PYTHON_VARIABLE):
        python_interpreter()
    monkeypatch.setenv(PYTHON_VARIABLE, "/nonexistent/python3")
    assert python_interpreter() == "/nonexistent/python3"
    with pytest.raises(StageError) as info:
        Detector()
    assert "cannot start the face detector process with /nonexistent/python3" in str(info.value)


def test_native_output_cannot_enter_the_reply_stream():
    """After :func:`protocol_streams`, writes to fd 1 (what native code does) and ``print`` go to
    stderr; the reply stream carries only what is pickled on it."""
    code = ("import os, pickle\n"
            "from usd_autorig.landmarks.detector_process import protocol_streams\n"
            "requests, replies = protocol_streams()\n"
            "os.write(1, b'native noise\\n')\n"
            "print('python noise', flush=True)\n"
            "pickle.dump(('ok', pickle.load(requests)), replies)\n"
            "replies.flush()\n")
    out = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(("ping", 1)), capture_output=True,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=120, check=True)
    assert pickle.loads(out.stdout) == ("ok", ("ping", 1))
    assert pickle.dumps(("ok", ("ping", 1)), protocol=pickle.DEFAULT_PROTOCOL) == out.stdout
    assert b"native noise" in out.stderr and b"python noise" in out.stderr


def test_mediapipe_imports_as_itself_in_the_child():
    """The child imports MediaPipe plainly: its tasks API is there, nothing in ``sys.modules`` is a
    stand-in, and only ``sounddevice`` (its unused audio recorder's PortAudio probe) is declined."""
    code = ("import sys\n"
            "from usd_autorig.landmarks.detector_process import _import_mediapipe\n"
            "mp, BaseOptions, vision = _import_mediapipe()\n"
            "assert hasattr(vision, 'FaceLandmarker') and hasattr(mp, 'Image')\n"
            "names = ('matplotlib', 'matplotlib.pyplot', 'cv2')\n"
            "print(*[n for n in names if n in sys.modules and not getattr(sys.modules[n], '__file__', None)])\n"
            "print('sounddevice' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=child_environment(dict(os.environ, PYTHONPATH=str(ROOT))))
    assert out.stdout.split("\n")[:2] == ["", "False"], out.stdout


def test_start_detector_starts_the_shared_process_without_waiting():
    first = detector()
    first.close()
    start_detector()  # returns at once; the next detector() call waits for the load
    shared = detector()
    assert shared is not first and not shared.closed
    assert shared.detect(np.full((64, 64, 3), 40, dtype=np.uint8)) is None
