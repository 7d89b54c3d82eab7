"""
filters.py
----------

Temporal smoothing (the one-euro filter) and neutral calibration of weight curves.

The one-euro filter (Casiez, Roussel & Vogel, CHI 2012) is a low-pass filter
whose cut-off rises with the signal's speed: still curves are smoothed hard
(jitter goes), fast moves pass with little lag. Calibration removes what a
reader reports on the actor's neutral face: each channel's neutral value ``n``
maps to 0 and 1 stays 1, ``w' = clip((w - n) / (1 - n), 0, 1)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["calibrate_neutral", "neutral_of", "one_euro"]


def _alpha(cutoff, dt: float):
    tau = 1.0 / (2.0 * np.pi * cutoff)
    return 1.0 / (1.0 + tau / dt)


def one_euro(values: NDArray, fps: float, *, min_cutoff: float = 1.0, beta: float = 0.3,
             d_cutoff: float = 1.0) -> NDArray[np.float64]:
    """One-euro filter along the first axis.

    Parameters
    ----------
    values : (frames, k) float
        Curves sampled at ``fps``.
    fps : float
        Frames per second (> 0).
    min_cutoff : float
        Cut-off frequency of a still signal, Hz (lower: smoother, more lag).
    beta : float
        How fast the cut-off rises with speed (per unit of value per second).
    d_cutoff : float
        Cut-off for the speed estimate, Hz.

    Returns
    -------
    (frames, k) float64
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim == 1:
        return one_euro(x[:, None], fps, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff)[:, 0]
    out = np.empty_like(x)
    if len(x) == 0:
        return out
    dt = 1.0 / float(fps)
    a_d = _alpha(d_cutoff, dt)
    prev = x[0].copy()
    speed = np.zeros(x.shape[1])
    out[0] = prev
    for f in range(1, len(x)):
        raw_speed = (x[f] - prev) / dt
        speed = speed + a_d * (raw_speed - speed)
        a = _alpha(min_cutoff + beta * np.abs(speed), dt)
        prev = prev + a * (x[f] - prev)
        out[f] = prev
    return out


def neutral_of(values: NDArray, *, frame: int | None = None, first: int = 10) -> NDArray[np.float64]:
    """The neutral value of each channel.

    Parameters
    ----------
    values : (frames, k) float
    frame : int, optional
        The frame showing the neutral face; default: the median of the first ``first`` frames.

    Returns
    -------
    (k,) float64
    """
    x = np.asarray(values, dtype=np.float64)
    if frame is not None:
        if not 0 <= frame < len(x):
            raise IndexError(f"neutral frame {frame} is outside the take's {len(x)} frames")
        return x[frame].copy()
    return np.median(x[: max(1, min(first, len(x)))], axis=0)


def calibrate_neutral(values: NDArray, neutral: NDArray) -> NDArray[np.float64]:
    """``clip((w - n) / (1 - n), 0, 1)`` per channel (channels with ``n`` near 1 become 0)."""
    x = np.asarray(values, dtype=np.float64)
    n = np.asarray(neutral, dtype=np.float64)
    span = 1.0 - n
    ok = span > 1e-3
    out = np.zeros_like(x)
    out[:, ok] = (x[:, ok] - n[ok]) / span[ok]
    return np.clip(out, 0.0, 1.0)
