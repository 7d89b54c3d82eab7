"""
video.py
--------

Read a take from a video (``.mp4``, ``.mov``, ``.webm``, ...) or a folder of images.

Frames are decoded with OpenCV and run, in order, through the Face
Landmarker's blendshape head (the ``face_landmarker.task`` bundle shipped with
the package, :mod:`usd_autorig.landmarks.detect`) in MediaPipe's VIDEO mode,
which tracks the face from frame to frame. A frame without a face keeps the
previous frame's weights (and is marked in :attr:`Take.detected`). The raw
scores are returned: smoothing and neutral calibration are
:mod:`usd_autorig.performance.filters`' job.

An image folder is read in file-name order (``.png``, ``.jpg``, ``.jpeg``,
``.bmp``, ``.webp`` directly inside it; nothing outside it), at ``fps``
(default 30).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError, NoFaceError
from usd_autorig.expressions.shape_names import NEUTRAL, canonical_name
from usd_autorig.performance.readers import MAX_FRAMES
from usd_autorig.performance.take import Take

__all__ = ["IMAGE_SUFFIXES", "VIDEO_SUFFIXES", "read_video_take"]

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".mov", ".webm", ".mkv", ".avi", ".m4v")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp")
#: the largest frame decoded, pixels
MAX_PIXELS = 8192 * 8192


def _video_frames(path: Path, fps: float | None) -> tuple[float, Iterator[np.ndarray]]:
    import cv2

    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise InputError("cannot be opened as a video", path)
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    w, h = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH) or 0), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)
    if count > MAX_FRAMES:
        capture.release()
        raise InputError(f"declares {count} frames, more than {MAX_FRAMES}", path)
    if w * h > MAX_PIXELS:
        capture.release()
        raise InputError(f"frames of {w}x{h} pixels are larger than {MAX_PIXELS}", path)
    rate = fps or float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
    if not 0 < rate <= 1000:
        capture.release()
        raise InputError("has no frame rate: give --fps", path)

    def frames():
        try:
            n = 0
            while True:
                ok, bgr = capture.read()
                if not ok:
                    break
                n += 1
                if n > MAX_FRAMES:
                    raise InputError(f"has more than {MAX_FRAMES} frames", path)
                yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        finally:
            capture.release()

    return rate, frames()


def _folder_frames(path: Path, fps: float | None) -> tuple[float, Iterator[np.ndarray]]:
    import cv2

    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError("holds no images (.png, .jpg, ...)", path)
    if len(files) > MAX_FRAMES:
        raise InputError(f"holds {len(files)} images, more than {MAX_FRAMES}", path)

    def frames():
        size = None
        for f in files:
            bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if bgr is None:
                raise InputError("cannot be read as an image", f)
            if size is not None and bgr.shape[:2] != size:
                raise InputError(f"is {bgr.shape[1]}x{bgr.shape[0]}, the first image {size[1]}x{size[0]}", f)
            size = bgr.shape[:2]
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    return float(fps or 30.0), frames()


def read_video_take(path: str | Path, *, fps: float | None = None, min_confidence: float = 0.3) -> Take:
    """Per-frame ARKit weights of the face in a video or an image folder.

    Parameters
    ----------
    path : str or Path
        A video file or a folder of images.
    fps : float, optional
        The frame rate (default: the video's own; 30 for a folder).
    min_confidence : float
        MediaPipe's face detection / presence / tracking threshold.

    Returns
    -------
    Take
        ``names``: MediaPipe's 52 ARKit categories (canonical names, ``_neutral`` dropped).

    Raises
    ------
    InputError
        The file cannot be decoded.
    NoFaceError
        No frame shows a face.
    """
    from usd_autorig.landmarks.detect import DetectorProcess

    path = Path(path)
    if path.is_dir():
        rate, frames = _folder_frames(path, fps)
    elif path.is_file():
        rate, frames = _video_frames(path, fps)
    else:
        raise InputError("does not exist", path)
    names: tuple[str, ...] | None = None
    rows: list[np.ndarray] = []
    found: list[bool] = []
    process = DetectorProcess("video", min_confidence=min_confidence)  # MediaPipe runs there
    try:
        for f, rgb in enumerate(frames):
            categories = process.call("frame", np.ascontiguousarray(rgb), int(round(f * 1000.0 / rate)))
            if categories:
                cats = [(name, score) for name, score in categories if name != NEUTRAL]
                if names is None:
                    names = tuple(canonical_name(name) for name, _ in cats)
                rows.append(np.array([score for _, score in cats], dtype=np.float32))
                found.append(True)
            else:
                rows.append(None)
                found.append(False)
    finally:
        process.close()
    if names is None:
        raise NoFaceError(f"no face in any of its {len(rows)} frames", path)
    first = next(r for r in rows if r is not None)
    last = first
    weights = np.empty((len(rows), len(names)), dtype=np.float32)
    for f, r in enumerate(rows):
        last = r if r is not None else last
        weights[f] = last
    missing = len(rows) - sum(found)
    if missing:
        log.warning("warning: %s: no face in %d of %d frames (they hold the previous weights)", path, missing, len(rows))
    log.info("%s: %d frames at %g fps read", path, len(rows), rate)
    return Take(names=names, weights=weights, fps=rate, start=0.0, source=f"{path} (video)",
                detected=np.array(found, dtype=bool))
