"""
take.py
-------

A performance take: ARKit weights per frame, with optional head and eye rotations.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

__all__ = ["Take"]


@dataclass(frozen=True, slots=True, eq=False)
class Take:
    """Weights sampled at a fixed frame rate.

    Attributes
    ----------
    names : tuple of str
        Canonical shape names (columns of ``weights``).
    weights : (frames, len(names)) float32
        Weight of each shape at each frame (as read: ARKit's [0, 1]).
    fps : float
        Frames per second.
    start : float
        Time code of the first frame, in frames (a Live Link Face take keeps
        its time of day: ``hh:mm:ss:ff`` -> frames).
    head : (frames, 3) float64 or None
        Head yaw, pitch, roll in radians, when the take has them.
    eye_left, eye_right : (frames, 3) float64 or None
        Eye yaw, pitch, roll in radians (the subject's own left and right).
    source : str
        The file read, and how (``"csv"``, ``"json"``, ``"video"``).
    detected : (frames,) bool or None
        Video: frames where a face was found (the others hold the previous weights).
    """

    names: tuple[str, ...]
    weights: NDArray[np.float32]
    fps: float
    start: float = 0.0
    head: NDArray[np.float64] | None = None
    eye_left: NDArray[np.float64] | None = None
    eye_right: NDArray[np.float64] | None = None
    source: str = ""
    detected: NDArray[np.bool_] | None = None

    @property
    def n_frames(self) -> int:
        return int(self.weights.shape[0])

    def column(self, name: str) -> NDArray[np.float32]:
        """(frames,) the weights of one shape (zeros when the take does not have it)."""
        if name in self.names:
            return self.weights[:, self.names.index(name)]
        return np.zeros(self.n_frames, np.float32)

    def with_weights(self, weights: NDArray) -> Take:
        """The same take with other weights (same shape)."""
        w = np.asarray(weights, dtype=np.float32)
        if w.shape != self.weights.shape:
            raise ValueError(f"weights of shape {w.shape}, the take has {self.weights.shape}")
        return replace(self, weights=w)
