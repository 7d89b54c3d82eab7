"""
detector_process.py
-------------------

The program that runs MediaPipe on behalf of :mod:`usd_autorig.landmarks.detect`, in a child
process of its own (``python -m usd_autorig.landmarks.detector_process``).

MediaPipe's C library posts usage logs to ``play.googleapis.com`` from a thread of its own, a
minute after a task is created, periodically after that and once more while it is closed; no
option turns it off. Its HTTP client honours the standard proxy variables, so the parent starts
this process with HTTPS pointed at the loopback's discard port
(:data:`usd_autorig.landmarks.detect.NO_NETWORK_PROXY`) in **this process's environment only**.
Importing MediaPipe's package also imports its audio recorder, whose ``sounddevice`` import runs
``ctypes.util.find_library("portaudio")`` (it spawns ldconfig, gcc and ld); this process declines
that one import. The process that imports ``usd_autorig`` keeps its environment, its import
system and its modules as they were: MediaPipe, OpenCV and matplotlib are loaded here only.

Protocol
    The parent writes pickled request tuples on this process's stdin and reads one pickled reply
    per request on its stdout: ``("ok", value)`` or ``("error", message, path)``; after an error the
    process exits (a MediaPipe graph that failed stays failed), so the parent starts a new one. The first
    request opens the graphs, ``("open", PROTOCOL, mode, model_path, min_confidence)``, with
    ``mode`` ``"image"`` (the Face Landmarker and BlazeFace in IMAGE mode) or ``"video"`` (the
    Face Landmarker in VIDEO mode). Then, in image mode, ``("detect", rgb, score)`` and
    ``("faces", rgb)``; in video mode ``("frame", rgb, timestamp_ms)``; in both ``("close",)``.
    ``rgb`` is an (h, w, 3) C-contiguous uint8 array. Replies hold plain Python and numpy values
    only (no MediaPipe object crosses the pipe).

    The replies go to a private duplicate of file descriptor 1, and fd 1 itself is pointed at
    stderr, so nothing that native code prints can land inside the protocol stream. stderr is the
    parent's to read (it logs it at debug level). End of file on stdin (the parent closed the pipe,
    exited or was killed) closes the graphs and ends the process; SIGINT is ignored (a Ctrl-C in
    a terminal reaches the whole process group: the parent decides).
"""

from __future__ import annotations

import importlib.abc
import io
import os
import pickle
import signal
import sys
import zipfile

import numpy as np

from usd_autorig.landmarks.detect import PROTOCOL, model_bytes

__all__ = ["main", "protocol_streams", "serve"]


class _NoAudioDevices(importlib.abc.MetaPathFinder):
    """Declines ``sounddevice`` (MediaPipe's unused audio recorder imports it, and that import
    spawns ldconfig, gcc and ld to look for PortAudio). Installed in this process only."""

    def find_spec(self, name, path, target=None):
        if name == "sounddevice":
            raise ImportError("sounddevice is not imported by usd_autorig (no audio is recorded)")


def _import_mediapipe():
    sys.meta_path.insert(0, _NoAudioDevices())
    import mediapipe
    from mediapipe.tasks.python import BaseOptions, vision

    return mediapipe, BaseOptions, vision


class _Graphs:
    """The MediaPipe tasks of one mode, built from the checked model bundle."""

    def __init__(self, mode: str, model_path: str | None, min_confidence: float):
        self.mp, BaseOptions, vision = _import_mediapipe()
        data = model_bytes(model_path)
        self.mode = mode
        self.tasks = []
        if mode not in ("image", "video"):
            raise ValueError(f"unknown detector mode {mode!r}")
        # the same landmarker in both modes; a video also tracks, an image also gives the face transform
        per_mode = ({"running_mode": vision.RunningMode.IMAGE, "output_facial_transformation_matrixes": True}
                    if mode == "image" else
                    {"running_mode": vision.RunningMode.VIDEO, "min_tracking_confidence": min_confidence})
        self.landmarker = vision.FaceLandmarker.create_from_options(vision.FaceLandmarkerOptions(
            base_options=BaseOptions(model_asset_buffer=data),
            num_faces=1,
            min_face_detection_confidence=min_confidence,
            min_face_presence_confidence=min_confidence,
            output_face_blendshapes=True,
            **per_mode,
        ))
        self.tasks.append(self.landmarker)
        if mode == "image":
            with zipfile.ZipFile(io.BytesIO(data)) as bundle:
                face_detector = bundle.read("face_detector.tflite")
            self.blazeface = vision.FaceDetector.create_from_options(vision.FaceDetectorOptions(
                base_options=BaseOptions(model_asset_buffer=face_detector),
                running_mode=vision.RunningMode.IMAGE,
                min_detection_confidence=0.05,
            ))
            self.tasks.append(self.blazeface)

    def close(self) -> None:
        while self.tasks:
            self.tasks.pop().close()

    def _image(self, rgb):
        return self.mp.Image(image_format=self.mp.ImageFormat.SRGB, data=rgb)

    def faces(self, rgb):
        """BlazeFace's best score and its pixel box ``(x0, y0, x1, y1)`` float64, or None."""
        result = self.blazeface.detect(self._image(rgb))
        best, box = 0.0, None
        for d in result.detections:
            score = max((c.score for c in d.categories), default=0.0)
            if score > best:
                b = d.bounding_box
                best = float(score)
                box = np.array([b.origin_x, b.origin_y, b.origin_x + b.width, b.origin_y + b.height], dtype=np.float64)
        return best, box

    def detect(self, rgb, score: bool):
        """``(points (n, 3) float64, face score, blendshapes, transform (4, 4) float64, (w, h))`` or None."""
        image = self._image(rgb)
        result = self.landmarker.detect(image)
        if not result.face_landmarks:
            return None
        points = np.array([(p.x, p.y, p.z) for p in result.face_landmarks[0]], dtype=np.float64)
        blend = {}
        if result.face_blendshapes:
            blend = {c.category_name: float(c.score) for c in result.face_blendshapes[0]}
        transform = np.eye(4)
        if result.facial_transformation_matrixes:
            transform = np.asarray(result.facial_transformation_matrixes[0], dtype=np.float64).reshape(4, 4)
        face_score = self.faces(rgb)[0] if score else 0.0
        return points, face_score, blend, transform, (int(image.width), int(image.height))

    def frame(self, rgb, timestamp_ms: int):
        """The blendshape categories ``[(name, score), ...]`` of one video frame, or None."""
        result = self.landmarker.detect_for_video(self._image(rgb), int(timestamp_ms))
        if not result.face_blendshapes:
            return None
        return [(c.category_name, c.score) for c in result.face_blendshapes[0]]


def _handle(graphs: _Graphs, request: tuple):
    op, *args = request
    if op == "detect" and graphs.mode == "image":
        return graphs.detect(*args)
    if op == "faces" and graphs.mode == "image":
        return graphs.faces(*args)
    if op == "frame" and graphs.mode == "video":
        return graphs.frame(*args)
    raise ValueError(f"request {op!r} is not served in {graphs.mode} mode")


def _error(error: BaseException) -> tuple:
    from usd_autorig.errors import AutorigError

    if isinstance(error, AutorigError):
        return ("error", error.message, error.path)
    return ("error", f"MediaPipe failed: {type(error).__name__}: {error}", None)


def serve(requests, replies) -> int:
    """Answer the requests read from the binary stream ``requests`` on ``replies`` until ``close``
    or end of file; returns the exit status."""

    def reply(message) -> None:
        pickle.dump(message, replies, protocol=pickle.HIGHEST_PROTOCOL)
        replies.flush()

    graphs = None
    try:
        try:
            request = pickle.load(requests)
        except EOFError:
            return 0
        op, *args = request
        if op != "open" or not args or args[0] != PROTOCOL:
            reply(("error", f"the face detector process speaks protocol {PROTOCOL}, was asked {request[:2]!r}", None))
            return 2
        try:
            graphs = _Graphs(*args[1:])
        except Exception as error:  # noqa: BLE001 - reported to the parent, which raises it
            reply(_error(error))
            return 1
        reply(("ok", None))
        while True:
            try:
                request = pickle.load(requests)
            except EOFError:
                return 0
            if request[0] == "close":
                graphs.close()
                reply(("ok", None))
                return 0
            try:
                result = ("ok", _handle(graphs, request))
            except Exception as error:  # noqa: BLE001 - reported to the parent, which raises it
                reply(_error(error))
                return 1
            reply(result)
    except BrokenPipeError:  # the parent is gone
        return 0
    finally:
        if graphs is not None:
            graphs.close()


def protocol_streams():
    """Move the protocol to private copies of file descriptors 0 and 1 and return them as binary
    streams ``(requests, replies)``; fd 0 then reads ``/dev/null`` and fd 1 writes to stderr, so
    whatever native code or a stray ``print`` writes never enters the reply stream."""
    requests = os.fdopen(os.dup(0), "rb")
    replies = os.fdopen(os.dup(1), "wb")
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    sys.stdout.flush()
    os.dup2(2, 1)
    return requests, replies


def main() -> int:
    """Ignore SIGINT, move the protocol off fds 0 and 1 (:func:`protocol_streams`) and serve."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return serve(*protocol_streams())


if __name__ == "__main__":
    sys.exit(main())
