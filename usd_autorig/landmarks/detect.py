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

MediaPipe itself runs in a child process that this module starts and owns
(:mod:`usd_autorig.landmarks.detector_process`): only that process's
environment points HTTPS at the loopback's discard port (MediaPipe's native
usage logging has no off switch), and only that process imports MediaPipe,
OpenCV and matplotlib. The calling process (the command line, or a host
application that imports the package) keeps its environment, its import
system and its modules. The child's interpreter is ``$USD_AUTORIG_PYTHON``
when set, else this process's ``sys.executable``.
"""

from __future__ import annotations

import atexit
import collections
import hashlib
import logging
import os
import pickle
import signal
import subprocess
import sys
import threading
import weakref
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import StageError, excerpt

__all__ = [
    "MODEL_SHA256",
    "MODEL_SIZE",
    "NO_NETWORK_PROXY",
    "PYTHON_VARIABLE",
    "Detection",
    "Detector",
    "DetectorProcess",
    "cache_folder",
    "child_environment",
    "detector",
    "model_bytes",
    "model_path",
    "python_interpreter",
    "start_detector",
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


#: where the child's HTTPS is pointed: the loopback's discard port (nothing listens there)
NO_NETWORK_PROXY = "http://127.0.0.1:9"
#: the proxy variables set to :data:`NO_NETWORK_PROXY` in the child's environment
PROXY_VARIABLES = ("https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY")
#: the proxy exemptions removed from the child's environment
NO_PROXY_VARIABLES = ("no_proxy", "NO_PROXY")
#: the environment variable naming the child's Python interpreter (for hosts whose
#: ``sys.executable`` is not one: a DCC's main binary)
PYTHON_VARIABLE = "USD_AUTORIG_PYTHON"
#: version of the request/reply protocol spoken with :mod:`usd_autorig.landmarks.detector_process`
PROTOCOL = 1
#: seconds the child is given to close its graphs and exit before it is killed
CLOSE_TIMEOUT = 20.0


def cache_folder() -> Path:
    """The one folder the tool's dependencies may cache in: ``$USD_AUTORIG_CACHE``, else
    ``$XDG_CACHE_HOME/usd_autorig``, else ``~/.cache/usd_autorig``. Only matplotlib's font list
    lives there (MediaPipe's drawing helpers import pyplot, in the detector's process); the
    renderer keeps no shader cache."""
    if os.environ.get("USD_AUTORIG_CACHE"):
        return Path(os.environ["USD_AUTORIG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "usd_autorig"


def child_environment(environ: dict[str, str] | None = None) -> dict[str, str]:
    """The detector process's environment: ``environ`` (default: this process's) with HTTPS
    pointed at :data:`NO_NETWORK_PROXY`, the proxy exemptions removed, and matplotlib caching under
    :func:`cache_folder` unless ``MPLCONFIGDIR`` says otherwise. ``environ`` is not modified.

    MediaPipe's C library posts usage logs from a thread of its own, periodically while a task
    lives and once while it is closed, and offers no switch to turn that off; its HTTP client
    honours these variables, so the log is never resolved nor sent
    (``tests/hostile/test_network.py`` traces the sockets).
    """
    env = dict(os.environ if environ is None else environ)
    for name in PROXY_VARIABLES:
        env[name] = NO_NETWORK_PROXY
    for name in NO_PROXY_VARIABLES:
        env.pop(name, None)
    env.setdefault("MPLCONFIGDIR", str(cache_folder() / "matplotlib"))
    return env


def python_interpreter() -> str:
    """The interpreter the detector process runs: ``$USD_AUTORIG_PYTHON`` when set, else
    ``sys.executable`` when that is a Python (a DCC's ``sys.executable`` may be the application).

    Raises
    ------
    StageError
        When neither names a Python interpreter.
    """
    chosen = os.environ.get(PYTHON_VARIABLE, "").strip()
    if chosen:
        return chosen
    exe = sys.executable or ""
    if not os.path.basename(exe).lower().startswith("python"):
        raise StageError(f"cannot start the face detector: this process's interpreter ({exe or 'unknown'}) "
                         f"is not a Python; set {PYTHON_VARIABLE} to a Python that has usd_autorig installed")
    return exe


def _exit_status(code: int | None) -> str:
    if code is None:
        return "stopped answering"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


class DetectorProcess:
    """A child process running MediaPipe's tasks in one mode, spoken to over its pipes.

    The process is started at construction and opens its graphs while the caller goes on;
    :meth:`ready` waits for that, and the first :meth:`call` does too. Requests are serialised by a
    lock. See :mod:`usd_autorig.landmarks.detector_process` for the protocol.

    Parameters
    ----------
    mode : {"image", "video"}
        ``image``: the Face Landmarker and BlazeFace in IMAGE mode; ``video``: the Face
        Landmarker in VIDEO mode (timestamps in ms).
    path : str or Path, optional
        The model bundle (default: the shipped one); checked by size and SHA-256 in the child.
    min_confidence : float
        MediaPipe's face detection / presence (and, in video mode, tracking) threshold.

    Raises
    ------
    StageError
        When the process cannot be started.
    """

    def __init__(self, mode: str, path: str | Path | None = None, min_confidence: float = 0.3):
        python = python_interpreter()
        root = Path(__file__).resolve().parents[2]  # the folder holding the usd_autorig package
        self.mode = mode
        self._lock = threading.Lock()
        self._tail: collections.deque[str] = collections.deque(maxlen=20)
        try:
            # cwd: the package's own folder, so `-m` resolves this package's copy (and never a
            # module lying in the caller's working folder)
            self._proc = subprocess.Popen([python, "-m", "usd_autorig.landmarks.detector_process"],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                          cwd=str(root), env=child_environment(), close_fds=True)
        except OSError as error:
            raise StageError(f"cannot start the face detector process with {python}: "
                             f"{error.strerror or error}") from error
        self._drain = threading.Thread(target=_read_stderr, args=(self._proc.stderr, self._tail),
                                       name="usd_autorig-detector-stderr", daemon=True)
        self._drain.start()
        self._finalizer = weakref.finalize(self, _shut_down, self._proc, self._drain)
        model = None if path is None else str(Path(path).absolute())
        self._opened = False
        self._broken: str | None = None
        with self._lock:
            self._send(("open", PROTOCOL, mode, model, float(min_confidence)))

    @property
    def alive(self) -> bool:
        """Whether the process is running and answering."""
        return self._broken is None and self._proc.poll() is None

    @property
    def pid(self) -> int:
        """The child's process id."""
        return self._proc.pid

    def _died(self) -> StageError:
        try:
            code = self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            code = None
        self._drain.join(timeout=2)
        # an exit with a status (a Python error) ends with its last line; a signal leaves only chatter
        last = self._tail[-1] if code is not None and code > 0 and self._tail else ""
        self._broken = f"the face detector process {_exit_status(code)}" + (f": {excerpt(last, 200)}" if last else "")
        self._finalizer()  # its pipes are closed (and a process that stopped answering is ended)
        return StageError(self._broken)

    def _send(self, request: tuple) -> None:
        try:
            pickle.dump(request, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            raise self._died() from None

    def _receive(self):
        try:
            reply = pickle.load(self._proc.stdout)
        except (EOFError, OSError, ValueError, pickle.UnpicklingError):
            raise self._died() from None
        if reply[0] == "error":  # the child exits after an error: this process is done
            error = StageError(reply[1], reply[2])
            self._broken = str(error)
            self._finalizer()
            raise error
        return reply[1]

    def _await_open(self) -> None:
        if self._broken is not None:
            raise StageError(self._broken)
        if not self._opened:
            self._receive()
            self._opened = True

    def ready(self) -> None:
        """Wait until the process has loaded MediaPipe and built its graphs.

        Raises
        ------
        StageError
            The model failed its check, MediaPipe failed, or the process died.
        """
        with self._lock:
            self._await_open()

    def call(self, op: str, *args):
        """Send one request and return its reply's value (see the protocol).

        Raises
        ------
        StageError
            MediaPipe raised (the message names it; the process then ends) or the process died.
        """
        with self._lock:
            self._await_open()
            self._send((op, *args))
            return self._receive()

    def close(self) -> None:
        """End the process: its stdin is closed, it closes its graphs and exits (killed after
        :data:`CLOSE_TIMEOUT` seconds)."""
        with self._lock:
            self._finalizer()


def _read_stderr(stream, tail: collections.deque) -> None:
    """The child's stderr, line by line, to the debug log (its last lines kept in ``tail`` for an
    error message)."""
    for raw in iter(stream.readline, b""):
        line = raw.decode("utf-8", errors="replace").rstrip()
        if line:
            tail.append(line)
            log.debug("mediapipe: %s", line)
    stream.close()


def _shut_down(proc: subprocess.Popen, drain: threading.Thread) -> None:
    for stream in (proc.stdin,):
        try:
            stream.close()
        except OSError:
            pass
    try:
        proc.wait(timeout=CLOSE_TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    proc.stdout.close()
    drain.join(timeout=2)


def _rgb(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return np.ascontiguousarray(np.asarray(rgb, dtype=np.uint8)[..., :3])


class Detector:
    """The Face Landmarker and BlazeFace, loaded once in a :class:`DetectorProcess`.

    Use :func:`detector` for the process-wide instance. Calls are serialised (MediaPipe graphs
    are not re-entrant).

    Parameters
    ----------
    path : str or Path, optional
        The model bundle (default: the shipped one); checked by checksum.
    min_confidence : float
        Face detection / presence threshold passed to MediaPipe.
    wait : bool
        Wait for the model to load (errors are raised here); False returns at once and the first
        call waits (and raises).

    Raises
    ------
    StageError
        The process cannot start, the model fails its check, or MediaPipe fails to load it.
    """

    def __init__(self, path: str | Path | None = None, min_confidence: float = 0.3, *, wait: bool = True):
        self.min_confidence = float(min_confidence)
        self._closed = False
        self._owner = os.getpid()
        self._process = DetectorProcess("image", path, self.min_confidence)
        if wait:
            self._process.ready()

    @property
    def closed(self) -> bool:
        """Whether the detector is closed, or its process is gone (a new one is needed)."""
        return self._closed or self._owner != os.getpid() or not self._process.alive

    def close(self) -> None:
        """End the detector's process (MediaPipe's graphs are released there)."""
        if not self._closed:
            self._closed = True
            if self._owner == os.getpid():
                self._process.close()

    def __enter__(self) -> Detector:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, op: str, *args):
        if self._closed or self._owner != os.getpid():
            raise StageError("the face detector is closed")
        return self._process.call(op, *args)

    def faces(self, rgb: NDArray[np.uint8]) -> tuple[float, NDArray[np.float64] | None]:
        """BlazeFace's best face on an (h, w, 3) uint8 RGB image.

        Returns
        -------
        score : float
            In [0, 1], 0 when no face.
        box : (4,) float64 or None
            The face's pixel box ``(x0, y0, x1, y1)`` (x right, y down).
        """
        return self._call("faces", _rgb(rgb))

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
        found = self._call("detect", _rgb(rgb), bool(score))
        if found is None:
            return None
        points, face_score, blend, transform, size = found
        if len(points) != N_DENSE:
            raise StageError(f"the face landmarker returned {len(points)} points, expected {N_DENSE}")
        return Detection(points, face_score, blend, transform, size)


_DETECTOR: Detector | None = None
_DETECTOR_LOCK = threading.Lock()


def _shared(wait: bool) -> Detector:
    global _DETECTOR
    with _DETECTOR_LOCK:
        if _DETECTOR is None or _DETECTOR.closed:
            log.debug("loading %s from %s", MODEL_NAME, model_path())
            _DETECTOR = Detector(wait=False)
            atexit.register(_DETECTOR.close)
        shared = _DETECTOR
    if wait:
        shared._process.ready()
    return shared


def detector() -> Detector:
    """The process-wide :class:`Detector` (the model is loaded and checked once), loaded.

    Raises
    ------
    StageError
        As :class:`Detector`.
    """
    return _shared(wait=True)


def start_detector() -> None:
    """Start the process-wide detector's process without waiting for it, for a host that wants
    MediaPipe loaded before its first detection (e.g. when its plug-in loads); errors are raised
    by the first :func:`detector` call."""
    _shared(wait=False)
