"""
readers.py
----------

Read a take: a Live Link Face CSV, or a JSON of per-frame ARKit weights.

**Live Link Face CSV** (the iPhone app's take file): a header row, then one
row per frame. Columns: ``Timecode`` (``hh:mm:ss:ff`` with an optional
``.subframe``, ``;`` for drop-frame), ``BlendShapeCount``, the 52 ARKit curves
(their PascalCase names; every alias of ``docs/names.md`` is accepted),
``HeadYaw``/``HeadPitch``/``HeadRoll`` and ``LeftEyeYaw`` ... ``RightEyeRoll``
(radians). A row's frame is its time code's whole frame. The frame rate is ``fps=`` when given, else the smallest common
rate above the largest frame field. Rows are placed by their time code; a
gap (dropped frames) is filled linearly.

**JSON weights**: an object with ``fps`` (optional, default ``fps=`` or 30),
``start`` (optional, frames) and either ``names`` + ``weights`` (rows of
numbers) or ``frames``: one entry per frame, a ``{name: weight}`` object or
MediaPipe's category list (``[{"categoryName": ..., "score": ...}]``, snake
case too). A bare list is read as ``frames``. ``head`` / ``eyeLeft`` /
``eyeRight`` (rows of yaw, pitch, roll in radians) are optional. MediaPipe's
``_neutral`` is dropped.

Errors name the file and the problem (:class:`usd_autorig.errors.InputError`).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import re
from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError
from usd_autorig.expressions.shape_names import NEUTRAL, UnknownNameError, canonical_name
from usd_autorig.performance.take import Take

__all__ = ["MAX_FRAMES", "MAX_TAKE_BYTES", "read_csv_take", "read_json_take", "parse_timecode"]

log = logging.getLogger(__name__)

#: the largest take file read, bytes (a 10-minute 60 fps CSV is about 25 MB)
MAX_TAKE_BYTES = 512 * 1024 * 1024
#: the most frames a take may hold (an hour at 120 fps)
MAX_FRAMES = 432_000

_RATES = (24.0, 25.0, 30.0, 48.0, 50.0, 60.0, 120.0)
_TIMECODE = re.compile(r"^\s*(\d+):(\d{1,2}):(\d{1,2})[:;](\d+)(?:\.(\d+))?\s*$")
_COUNT_COLUMNS = {"blendshapecount"}
_ROTATIONS = {
    "headyaw": ("head", 0), "headpitch": ("head", 1), "headroll": ("head", 2),
    "lefteyeyaw": ("eye_left", 0), "lefteyepitch": ("eye_left", 1), "lefteyeroll": ("eye_left", 2),
    "righteyeyaw": ("eye_right", 0), "righteyepitch": ("eye_right", 1), "righteyeroll": ("eye_right", 2),
}


def _read_text(path: Path) -> str:
    try:
        size = path.stat().st_size
    except OSError as error:
        raise InputError(f"cannot be read: {error.strerror}", path) from None
    if size > MAX_TAKE_BYTES:
        raise InputError(f"is {size} bytes, more than the {MAX_TAKE_BYTES} a take may have", path)
    try:
        return path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot be read as UTF-8 text: {error}", path) from None


def parse_timecode(text: str) -> tuple[int, int, int, float]:
    """``hh:mm:ss:ff[.sub]`` -> (hours, minutes, seconds, frame + fraction).

    Raises
    ------
    ValueError
        When the text is not a time code.
    """
    m = _TIMECODE.match(text)
    if m is None:
        raise ValueError(f"not a time code: {text!r}")
    h, mi, s, f = (int(m.group(i)) for i in range(1, 5))
    sub = float("0." + m.group(5)) if m.group(5) else 0.0
    return h, mi, s, f + sub


def _shape_column(name: str, path: Path) -> str:
    try:
        return canonical_name(name)
    except UnknownNameError:
        raise InputError(f"column {name!r} is not an ARKit shape, a rotation or a time code", path) from None


def _fill_gaps(frames: np.ndarray, values: np.ndarray, path: Path) -> tuple[float, np.ndarray]:
    """Rows at (rounded) frame numbers -> a uniform grid from the first to the last frame."""
    if np.any(np.diff(frames) <= 0):
        raise InputError("time codes do not increase row by row", path)
    start, end = float(frames[0]), float(frames[-1])
    n = int(round(end - start)) + 1
    if n > MAX_FRAMES:
        raise InputError(f"spans {n} frames, more than {MAX_FRAMES}", path)
    if n == len(frames):
        return start, values
    log.warning("warning: %s: %d frames missing between the time codes, filled linearly", path, n - len(frames))
    grid = start + np.arange(n, dtype=np.float64)
    return start, np.stack([np.interp(grid, frames, values[:, j]) for j in range(values.shape[1])], axis=1)


def read_csv_take(path: str | Path, *, fps: float | None = None) -> Take:
    """Read a Live Link Face CSV take (see the module docstring)."""
    path = Path(path)
    text = _read_text(path)
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if len(rows) < 2:
        raise InputError("has no frames (a header row and at least one data row are needed)", path)
    header = [h.strip() for h in rows[0]]
    if len(rows) - 1 > MAX_FRAMES:
        raise InputError(f"has {len(rows) - 1} rows, more than {MAX_FRAMES}", path)
    time_col = None
    shape_cols: list[tuple[int, str]] = []
    rot_cols: list[tuple[int, str, int]] = []
    skip = set()
    for i, name in enumerate(header):
        key = name.lower()
        if key == "timecode":
            time_col = i
        elif key in _COUNT_COLUMNS:
            skip.add(i)
        elif key in _ROTATIONS:
            rot_cols.append((i, *_ROTATIONS[key]))
        else:
            canon = _shape_column(name, path)
            if canon == NEUTRAL:
                skip.add(i)
                continue
            if canon in {c for _, c in shape_cols}:
                raise InputError(f"has two columns for {canon} ({name!r} is the second)", path)
            shape_cols.append((i, canon))
    if time_col is None:
        raise InputError("has no Timecode column", path)
    if not shape_cols:
        raise InputError("has no blendshape columns", path)
    stamps, data = [], np.empty((len(rows) - 1, len(header)), dtype=np.float64)
    numeric = [i for i in range(len(header)) if i != time_col and i not in skip]
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"row {r} has {len(row)} fields, the header {len(header)}", path)
        try:
            stamps.append(parse_timecode(row[time_col]))
        except ValueError as error:
            raise InputError(f"row {r}: {error}", path) from None
        for i in numeric:
            try:
                v = float(row[i])
            except ValueError:
                raise InputError(f"row {r}, column {header[i]!r}: {row[i]!r} is not a number", path) from None
            if not math.isfinite(v):
                raise InputError(f"row {r}, column {header[i]!r}: {row[i]!r} is not finite", path)
            data[r - 2, i] = v
    if fps is None:
        top = max(s[3] for s in stamps)
        fps = next((rate for rate in _RATES if rate > top), None)
        if fps is None:
            raise InputError(f"frame fields reach {top:g}: give the frame rate (--fps)", path)
        log.info("%s: %g fps (from the time codes' frame fields)", path, fps)
    # a row's frame is its time code's whole frame (the subframe is where in the frame the capture fell)
    frames = np.array([((h * 60 + m) * 60 + s) * fps + math.floor(f) for h, m, s, f in stamps], dtype=np.float64)
    cols = [i for i, _ in shape_cols] + [i for i, _, _ in rot_cols]
    start, values = _fill_gaps(frames, data[:, cols], path)
    k = len(shape_cols)
    rot = {"head": None, "eye_left": None, "eye_right": None}
    for j, (_, part, axis) in enumerate(rot_cols):
        if rot[part] is None:
            rot[part] = np.zeros((len(values), 3))
        rot[part][:, axis] = values[:, k + j]
    return Take(names=tuple(c for _, c in shape_cols), weights=values[:, :k].astype(np.float32), fps=float(fps),
                start=start, source=f"{path} (csv)", **rot)


def _frame_weights(entry, index: int, path: Path) -> dict[str, float]:
    if isinstance(entry, dict) and "weights" in entry and isinstance(entry["weights"], (dict, list)):
        entry = entry["weights"]
    if isinstance(entry, dict):
        items = list(entry.items())
    elif isinstance(entry, list):
        items = []
        for c in entry:
            if not isinstance(c, dict):
                raise InputError(f"frame {index}: a category must be an object", path)
            name = c.get("categoryName", c.get("category_name"))
            if name is None or "score" not in c:
                raise InputError(f"frame {index}: a category needs categoryName and score", path)
            items.append((name, c["score"]))
    else:
        raise InputError(f"frame {index} is neither an object of weights nor a category list", path)
    out = {}
    for name, value in items:
        if name in ("time", "timecode"):
            continue
        if not isinstance(name, str):
            raise InputError(f"frame {index}: a shape name must be a string", path)
        canon = _shape_column(name, path)
        if canon == NEUTRAL:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"frame {index}, {name!r}: {value!r} is not a finite number", path)
        out[canon] = float(value)
    return out


def _rows(value, n: int, key: str, path: Path):
    if value is None:
        return None
    a = np.asarray(value, dtype=object)
    if a.shape != (n, 3):
        raise InputError(f"{key} must hold {n} rows of yaw, pitch, roll", path)
    try:
        out = a.astype(np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{key} holds something that is not a number", path) from None
    if not np.isfinite(out).all():
        raise InputError(f"{key} holds a value that is not finite", path)
    return out


def read_json_take(path: str | Path, *, fps: float | None = None) -> Take:
    """Read a JSON take of per-frame weights (see the module docstring)."""
    path = Path(path)
    try:
        doc = json.loads(_read_text(path))
    except json.JSONDecodeError as error:
        raise InputError(f"is not JSON: {error}", path) from None
    if isinstance(doc, list):
        doc = {"frames": doc}
    if not isinstance(doc, dict):
        raise InputError("must hold an object or a list of frames", path)
    rate = doc.get("fps", fps if fps is not None else 30.0)
    if fps is not None:
        rate = fps
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0 < rate <= 1000:
        raise InputError(f"fps {rate!r} must be a number in (0, 1000]", path)
    start = doc.get("start", 0.0)
    if isinstance(start, bool) or not isinstance(start, (int, float)) or not math.isfinite(start):
        raise InputError(f"start {start!r} must be a number of frames", path)
    if "weights" in doc:
        names = doc.get("names")
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise InputError("weights need a names list of strings", path)
        rows = doc["weights"]
        if not isinstance(rows, list) or len(rows) > MAX_FRAMES:
            raise InputError(f"weights must be a list of at most {MAX_FRAMES} rows", path)
        frames = []
        for f, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != len(names):
                raise InputError(f"weights row {f} must hold {len(names)} numbers", path)
            frames.append(dict(zip(names, row)))
    else:
        frames = doc.get("frames")
        if not isinstance(frames, list):
            raise InputError("has neither frames nor names + weights", path)
        if len(frames) > MAX_FRAMES:
            raise InputError(f"has {len(frames)} frames, more than {MAX_FRAMES}", path)
    if not frames:
        raise InputError("has no frames", path)
    per_frame = [_frame_weights(e, f, path) for f, e in enumerate(frames)]
    names = tuple(dict.fromkeys(n for w in per_frame for n in w))
    if not names:
        raise InputError("has no shape weights", path)
    col = {n: j for j, n in enumerate(names)}
    weights = np.zeros((len(per_frame), len(names)), dtype=np.float32)
    for f, w in enumerate(per_frame):
        for n, v in w.items():
            weights[f, col[n]] = v
    n = len(per_frame)
    return Take(names=names, weights=weights, fps=float(rate), start=float(start),
                head=_rows(doc.get("head"), n, "head", path), eye_left=_rows(doc.get("eyeLeft"), n, "eyeLeft", path),
                eye_right=_rows(doc.get("eyeRight"), n, "eyeRight", path), source=f"{path} (json)")
