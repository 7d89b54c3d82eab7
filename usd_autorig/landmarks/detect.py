"""
detect.py
---------

2D face landmarks on a rendered image with MediaPipe's Face Landmarker.

The model bundle ``_data/face_landmarker.task`` (Google, Apache-2.0) ships
inside the package; its size and SHA-256 are checked every time it is loaded,
and nothing is ever fetched from a network. The bundle also holds BlazeFace
(``face_detector.tflite``), which is run on its own to give each image a face
score, so a view search can compare views and a failure can say how close it
came.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import importlib.abc
import io
import logging
import os
import sys
import tempfile
import threading
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import StageError

__all__ = [
    "MODEL_SHA256",
    "MODEL_SIZE",
    "Detection",
    "Detector",
    "detector",
    "model_bytes",
    "model_path",
]

log = logging.getLogger(__name__)

#: the shipped model bundle: Google MediaPipe Face Landmarker, float16 v1
MODEL_SIZE = 3_758_596
MODEL_SHA256 = "64184e229b263107bc2b804c6625db1341ff2bb731874b0bcc2fe6544e0bc9ff"
MODEL_NAME = "mediapipe-face-landmarker-v1 (float16)"

#: number of points the Face Landmarker returns (468 face mesh + 10 iris)
N_DENSE = 478


def model_path() -> Path:
    """Path of the shipped ``face_landmarker.task``."""
    return Path(str(resources.files("usd_autorig") / "_data" / "face_landmarker.task"))


def model_bytes(path: str | Path | None = None) -> bytes:
    """The model bundle's bytes, after checking its size and SHA-256.

    Parameters
    ----------
    path : str or Path, optional
        Another copy of the bundle to use; default: the shipped one.

    Raises
    ------
    StageError
        When the file is missing or its checksum is not the expected one.
    """
    path = Path(path) if path is not None else model_path()
    try:
        data = path.read_bytes()
    except OSError as error:
        raise StageError(f"cannot read the face landmarker model: {error.strerror}", path) from error
    digest = hashlib.sha256(data).hexdigest()
    if len(data) != MODEL_SIZE or digest != MODEL_SHA256:
        raise StageError(
            f"face landmarker model checksum mismatch: {len(data)} bytes, sha256 {digest}; "
            f"expected {MODEL_SIZE} bytes, sha256 {MODEL_SHA256} (reinstall usd_autorig)",
            path,
        )
    return data


@dataclass(frozen=True, slots=True, eq=False)
class Detection:
    """One face found on one image.

    Attributes
    ----------
    points : (478, 3) float64
        MediaPipe's normalised landmarks: x, y in [0, 1] of the image width and
        height (y down), z a relative depth in units of the image width
        (negative toward the camera).
    score : float
        BlazeFace's face score for the image in [0, 1] (0 when BlazeFace found
        nothing but the landmarker still did).
    blendshapes : dict of str to float
        The 52 blendshape scores (ARKit-style names, ``_neutral`` included).
    transform : (4, 4) float64
        MediaPipe's facial transformation matrix: canonical face model space
        (cm, +x the subject's left, +y up, +z out of the face) to MediaPipe's
        camera space (+y up, camera looking along -z).
    size : (2,) int
        Image width and height in pixels.
    """

    points: NDArray[np.float64]
    score: float
    blendshapes: dict[str, float]
    transform: NDArray[np.float64]
    size: tuple[int, int]

    @property
    def pixels(self) -> NDArray[np.float64]:
        """(478, 2) float64 pixel coordinates (x right, y down, pixel centres at +0.5)."""
        return self.points[:, :2] * np.array(self.size, dtype=np.float64)


@contextlib.contextmanager
def _native_stderr_to_log():
    """Send what MediaPipe's C++ layers print on file descriptor 2 to our debug log.

    MediaPipe writes TensorFlow Lite and glog chatter straight to fd 2 while it
    builds and first runs its graphs; no option silences it, and a pipeline
    step's stderr must stay readable. ``-v`` shows it again.
    """
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (e.g. captured): nothing to hide
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            sink.seek(0)
            text = sink.read().decode("utf-8", errors="replace").strip()
            if text:
                log.debug("mediapipe: %s", text)


class Detector:
    """The Face Landmarker and BlazeFace, loaded once.

    Use :func:`detector` for the process-wide instance. Calls are serialised by
    a lock (MediaPipe graphs are not re-entrant).

    Parameters
    ----------
    path : str or Path, optional
        The model bundle (default: the shipped one); checked by checksum.
    min_confidence : float
        Face detection / presence threshold passed to MediaPipe.
    """

    def __init__(self, path: str | Path | None = None, min_confidence: float = 0.3):
        mp = import_mediapipe()
        from mediapipe.tasks.python import BaseOptions, vision

        data = model_bytes(path)
        with zipfile.ZipFile(io.BytesIO(data)) as bundle:
            face_detector = bundle.read("face_detector.tflite")
        self._mp = mp
        self._lock = threading.Lock()
        self.min_confidence = float(min_confidence)
        with _native_stderr_to_log():
            self._build(vision, BaseOptions, data, face_detector)
        self.closed = False

    def _build(self, vision, BaseOptions, data: bytes, face_detector: bytes) -> None:
        self._landmarker = vision.FaceLandmarker.create_from_options(
            vision.FaceLandmarkerOptions(
                base_options=BaseOptions(model_asset_buffer=data),
                running_mode=vision.RunningMode.IMAGE,
                num_faces=1,
                min_face_detection_confidence=self.min_confidence,
                min_face_presence_confidence=self.min_confidence,
                output_face_blendshapes=True,
                output_facial_transformation_matrixes=True,
            )
        )
        self._blazeface = vision.FaceDetector.create_from_options(
            vision.FaceDetectorOptions(
                base_options=BaseOptions(model_asset_buffer=face_detector),
                running_mode=vision.RunningMode.IMAGE,
                min_detection_confidence=0.05,
            )
        )

    def close(self) -> None:
        """Release MediaPipe's graphs."""
        if not self.closed:
            with _native_stderr_to_log():
                self._landmarker.close()
                self._blazeface.close()
            self.closed = True

    def __enter__(self) -> Detector:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _image(self, rgb: NDArray[np.uint8]):
        rgb = np.ascontiguousarray(np.asarray(rgb, dtype=np.uint8)[..., :3])
        return self._mp.Image(image_format=self._mp.ImageFormat.SRGB, data=rgb)

    def faces(self, rgb: NDArray[np.uint8]) -> tuple[float, NDArray[np.float64] | None]:
        """BlazeFace's best face on an (h, w, 3) uint8 RGB image.

        Returns
        -------
        score : float
            In [0, 1], 0 when no face.
        box : (4,) float64 or None
            The face's pixel box ``(x0, y0, x1, y1)`` (x right, y down).
        """
        if self.closed:
            raise StageError("the face detector is closed")
        with self._lock, _native_stderr_to_log():
            result = self._blazeface.detect(self._image(rgb))
        best, box = 0.0, None
        for d in result.detections:
            score = max((c.score for c in d.categories), default=0.0)
            if score > best:
                b = d.bounding_box
                best = float(score)
                box = np.array([b.origin_x, b.origin_y, b.origin_x + b.width, b.origin_y + b.height], dtype=np.float64)
        return best, box

    def face_score(self, rgb: NDArray[np.uint8]) -> float:
        """BlazeFace's best face score on an (h, w, 3) uint8 RGB image, 0 if none."""
        return self.faces(rgb)[0]

    def detect(self, rgb: NDArray[np.uint8], score: bool = True) -> Detection | None:
        """Landmarks of the most prominent face on an image.

        Parameters
        ----------
        rgb : (h, w, 3) uint8
            An RGB image (an alpha channel is dropped).
        score : bool
            Also run BlazeFace to fill :attr:`Detection.score`.

        Returns
        -------
        Detection or None
            None when MediaPipe finds no face.
        """
        if self.closed:
            raise StageError("the face detector is closed")
        image = self._image(rgb)
        with self._lock, _native_stderr_to_log():
            result = self._landmarker.detect(image)
        if not result.face_landmarks:
            return None
        marks = result.face_landmarks[0]
        points = np.array([(p.x, p.y, p.z) for p in marks], dtype=np.float64)
        if len(points) != N_DENSE:
            raise StageError(f"the face landmarker returned {len(points)} points, expected {N_DENSE}")
        blend = {}
        if result.face_blendshapes:
            blend = {c.category_name: float(c.score) for c in result.face_blendshapes[0]}
        transform = np.eye(4)
        if result.facial_transformation_matrixes:
            transform = np.asarray(result.facial_transformation_matrixes[0], dtype=np.float64).reshape(4, 4)
        h, w = image.height, image.width
        face_score = self.face_score(rgb) if score else 0.0
        return Detection(points, face_score, blend, transform, (int(w), int(h)))


#: where HTTPS is pointed while MediaPipe runs: the loopback's discard port (nothing listens)
NO_NETWORK_PROXY = "http://127.0.0.1:9"


class _NoAudioDevices(importlib.abc.MetaPathFinder):
    """Declines ``sounddevice`` while MediaPipe's package imports its (unused) audio recorder:
    importing it runs ``ctypes.util.find_library("portaudio")``, which spawns ldconfig, gcc and ld."""

    def find_spec(self, name, path, target=None):
        if name == "sounddevice":
            raise ImportError("sounddevice is not imported by usd_autorig (no audio is recorded)")


def block_usage_logging() -> None:
    """Keep MediaPipe's native usage logging off the network.

    MediaPipe's C library posts usage logs to ``play.googleapis.com`` from a thread of its own
    and offers no switch to turn that off (no option of ``BaseOptions``, no environment
    variable). Its HTTP client honours the standard proxy variables, so HTTPS is pointed at
    :data:`NO_NETWORK_PROXY` and ``NO_PROXY`` is cleared: the log is never resolved nor sent
    (``tests/hostile/test_network.py`` traces the sockets). This sets those variables for the
    whole process; the tool itself never uses the network.
    """
    for name in ("https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY"):
        os.environ[name] = NO_NETWORK_PROXY
    for name in ("no_proxy", "NO_PROXY"):
        os.environ.pop(name, None)


def cache_folder() -> Path:
    """The one folder the tool's dependencies may cache in: ``$USD_AUTORIG_CACHE``, else
    ``$XDG_CACHE_HOME/usd_autorig``, else ``~/.cache/usd_autorig``. Only matplotlib's font list
    lives there (MediaPipe's drawing helpers import pyplot); the renderer keeps no shader cache."""
    if os.environ.get("USD_AUTORIG_CACHE"):
        return Path(os.environ["USD_AUTORIG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "usd_autorig"


def import_mediapipe():
    """Import MediaPipe with its tasks API (the face landmarker) and return the package, with its
    usage logging blocked (:func:`block_usage_logging`), without its audio device library, and
    matplotlib (which its drawing helpers import) caching under :func:`cache_folder`."""
    block_usage_logging()
    if "matplotlib" not in sys.modules and "MPLCONFIGDIR" not in os.environ:
        os.environ["MPLCONFIGDIR"] = str(cache_folder() / "matplotlib")
    blocker = _NoAudioDevices()
    sys.meta_path.insert(0, blocker)
    try:
        import mediapipe
        import mediapipe.tasks.python.vision  # noqa: F401 - the face landmarker
    finally:
        sys.meta_path.remove(blocker)
    return mediapipe


_DETECTOR: Detector | None = None
_DETECTOR_LOCK = threading.Lock()


def detector() -> Detector:
    """The process-wide :class:`Detector` (the model is loaded and checked once)."""
    global _DETECTOR
    with _DETECTOR_LOCK:
        if _DETECTOR is None or _DETECTOR.closed:
            log.debug("loading %s from %s", MODEL_NAME, model_path())
            _DETECTOR = Detector()
            atexit.register(_DETECTOR.close)
        return _DETECTOR
