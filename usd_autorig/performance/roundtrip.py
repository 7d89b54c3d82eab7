"""
roundtrip.py
------------

Round-trip truth for the video reader: play known curves on our own rig, render
them to a video, read the video back, and measure how well the curves return.

:func:`synthetic_curves` makes a take where each channel has its own bumps
(apart in time, so one channel's correlation is not another's);
:func:`round_trip` renders a rig playing any curves
(:mod:`usd_autorig.performance.render_take`), writes the video, runs the
reader and cleaning of ``usdautorig animate`` on it, and returns per channel
the Pearson correlation of the recovered curve with the one that made it,
plus, for every driven curve, the recovered channel that follows it best
(an emotion is seen through ARKit channels, not by its own name).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["RoundTrip", "correlation", "round_trip", "synthetic_curves"]


@dataclass(frozen=True, slots=True, eq=False)
class RoundTrip:
    """What came back.

    Attributes
    ----------
    names : tuple of str
        The driven curves.
    correlations : dict of str -> float
        Driven curve -> correlation with the recovered channel of the same name (NaN when the reader has none).
    best : dict of str -> (str, float)
        Driven curve -> the recovered channel that correlates best, and that correlation.
    seconds : dict of str -> float
        ``render`` (the rig's frames), ``read`` (decode + face landmarker), ``clean``.
    video_seconds : float
        Length of the video.
    recovered : (frames, k) float32
        The cleaned take's weights (columns ``recovered_names``).
    recovered_names : tuple of str
    """

    names: tuple[str, ...]
    correlations: dict
    best: dict
    seconds: dict
    video_seconds: float
    recovered: NDArray[np.float32] = field(repr=False)
    recovered_names: tuple[str, ...] = ()


def correlation(a: NDArray, b: NDArray) -> float:
    """Pearson correlation of two curves; 0 when either is constant."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.std() < 1e-9 or b.std() < 1e-9:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def synthetic_curves(names: Sequence[str], fps: float, *, hold: float = 0.9,
                     lead: float = 0.6) -> NDArray[np.float64]:
    """(frames, len(names)) curves: channel ``j`` rises to 1 and back, then to 0.6 and back, on its own.

    Each channel gets a window of ``2 * hold`` seconds per bump; all start after
    ``lead`` seconds of neutral (the reader's calibration frames).
    """
    k = len(names)
    window = 2.0 * hold
    seconds = lead + 2 * k * window + lead
    t = np.arange(int(round(seconds * fps))) / fps
    out = np.zeros((len(t), k))
    for j in range(k):
        for bump, height in enumerate((1.0, 0.6)):
            c = lead + (bump * k + j) * window + window / 2
            x = np.clip(1.0 - np.abs(t - c) / hold, 0.0, 1.0)
            out[:, j] += height * x * x * (3.0 - 2.0 * x)
    return out


def round_trip(rig_path: str | Path, names: Sequence[str], weights: NDArray, fps: float, video: str | Path, *,
               pixels: int = 384) -> RoundTrip:
    """Render the rig at ``rig_path`` playing ``weights``, write ``video``, read it back, compare.

    Parameters
    ----------
    rig_path : str or Path
        A rig from ``usdautorig rig`` (USD).
    names : sequence of str
        The rig's shapes ``weights``' columns drive.
    weights : (frames, len(names)) float
    fps : float
    video : str or Path
        Where to write the ``.mp4`` (or ``.avi``).
    pixels : int
        Frame side.
    """
    from usd_autorig.io.load import load
    from usd_autorig.performance.animate import clean_take, read_take
    from usd_autorig.performance.render_take import render_clip, write_video
    from usd_autorig.performance.rig_file import open_rig, rig_shapes
    from usd_autorig.performance.write import face_axes

    rig = open_rig(rig_path)
    head = load(rig.path)
    shapes = rig_shapes(rig, head)
    axes = face_axes(rig)
    if axes is None:
        raise ValueError(f"{rig_path}: the skeleton has no head/eye joints to find the face's front")
    w = np.asarray(weights, dtype=np.float64)
    seconds = {}
    t0 = time.perf_counter()
    frames = render_clip(head, shapes, names, w, direction=axes[2], up=axes[1], pixels=pixels)
    write_video(video, frames, fps)
    seconds["render"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    take = read_take(video, fps=fps)
    seconds["read"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    clean = clean_take(take)
    seconds["clean"] = time.perf_counter() - t0
    n = min(len(w), clean.n_frames)
    got = clean.weights[:n]
    corr, best = {}, {}
    for j, name in enumerate(names):
        truth = w[:n, j]
        corr[name] = correlation(truth, clean.column(name)[:n]) if name in clean.names else float("nan")
        scores = [(correlation(truth, got[:, i]), clean.names[i]) for i in range(len(clean.names))]
        score, channel = max(scores)
        best[name] = (channel, score)
    return RoundTrip(names=tuple(names), correlations=corr, best=best, seconds=seconds,
                     video_seconds=len(w) / fps, recovered=got, recovered_names=clean.names)
