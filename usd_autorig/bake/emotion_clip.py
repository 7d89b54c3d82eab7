"""
emotion_clip.py
---------------

The preview animation both bakes carry: the six basic emotions, one after another.

Each emotion eases in (smoothstep), holds, and eases out before the next one
starts, from and back to the neutral face. With ``gaze``, four gaze segments
follow (look to the subject's left, right, up, down, played by the ``eyeLook*``
shapes), which a skinned rig also plays as eye-joint rotations
(:func:`usd_autorig.bake.skeleton.joint_clip`). An emotion is played by its own
shape when the rig has one (``joy`` ...), otherwise by a recipe of other shapes'
weights (e.g. ARKit weights for a rig baked with ``--shapes arkit``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from usd_autorig.expressions.shape_names import EMOTIONS

__all__ = ["Clip", "GAZE", "emotion_clip"]

#: the gaze segments: label -> shapes at full weight (Left/Right = the subject's own eyes)
GAZE = (
    ("gaze left", ("eyeLookOutLeft", "eyeLookInRight")),
    ("gaze right", ("eyeLookInLeft", "eyeLookOutRight")),
    ("gaze up", ("eyeLookUpLeft", "eyeLookUpRight")),
    ("gaze down", ("eyeLookDownLeft", "eyeLookDownRight")),
)


@dataclass(frozen=True, slots=True, eq=False)
class Clip:
    """Shape weights sampled at a fixed frame rate.

    Attributes
    ----------
    names : tuple of str
        The shapes the clip animates (columns of ``weights``).
    fps : float
        Frames per second; frame ``f`` is at time ``f / fps`` seconds.
    weights : (frames, len(names)) float32
        Weight of each shape at each frame, in [0, 1].
    labels : tuple of (str, int, int)
        ``(emotion, first_frame, last_frame)`` of each segment.
    """

    names: tuple[str, ...]
    fps: float
    weights: NDArray[np.float32]
    labels: tuple[tuple[str, int, int], ...]

    @property
    def n_frames(self) -> int:
        return int(self.weights.shape[0])

    @property
    def times(self) -> NDArray[np.float32]:
        """(frames,) float32 seconds."""
        return (np.arange(self.n_frames, dtype=np.float64) / self.fps).astype(np.float32)

    def weights_for(self, names: Sequence[str]) -> NDArray[np.float32]:
        """(frames, len(names)) weights in the order of ``names`` (zero for shapes the clip does not drive)."""
        col = {n: i for i, n in enumerate(self.names)}
        out = np.zeros((self.n_frames, len(names)), dtype=np.float32)
        for j, n in enumerate(names):
            if n in col:
                out[:, j] = self.weights[:, col[n]]
        return out


def _envelope(n: int, ease: int) -> NDArray[np.float64]:
    """0 -> 1 (smoothstep over ``ease`` frames), hold, 1 -> 0, over ``n`` frames, ending at 0."""
    t = np.arange(n, dtype=np.float64)
    up = np.clip(t / ease, 0.0, 1.0)
    down = np.clip((n - 1 - t) / ease, 0.0, 1.0)
    x = np.minimum(up, down)
    return x * x * (3.0 - 2.0 * x)


def emotion_clip(
    shape_names: Sequence[str],
    recipes: Mapping[str, Mapping[str, float]] | None = None,
    *,
    fps: float = 24.0,
    seconds_per_emotion: float = 1.5,
    ease_seconds: float = 0.5,
    gaze: bool = False,
) -> Clip:
    """The six-emotion preview clip for a rig with ``shape_names``.

    Parameters
    ----------
    shape_names : sequence of str
        Canonical names of the baked shapes.
    recipes : mapping emotion -> {shape: weight}, optional
        How to play an emotion that has no shape of its own. Shapes that the
        rig lacks are ignored.
    fps, seconds_per_emotion, ease_seconds : float
        Timing: each emotion's segment lasts ``seconds_per_emotion`` and
        ramps in and out over ``ease_seconds``.
    gaze : bool
        Append the :data:`GAZE` segments the rig has both shapes of.

    Returns
    -------
    Clip
        Animates only shapes in ``shape_names``; emotions that can be played
        neither way are left out (and absent from ``labels``). The clip
        starts and ends on the neutral face. With nothing to play it is a
        single neutral frame.
    """
    names = tuple(shape_names)
    have = set(names)
    plays: list[tuple[str, dict[str, float]]] = []
    for emotion in EMOTIONS:
        if emotion in have:
            plays.append((emotion, {emotion: 1.0}))
        elif recipes and emotion in recipes:
            mix = {s: float(w) for s, w in sorted(recipes[emotion].items()) if s in have and w != 0}
            if mix:
                plays.append((emotion, mix))
    if gaze:
        plays += [(label, {s: 1.0 for s in pair}) for label, pair in GAZE if all(s in have for s in pair)]
    driven = tuple(n for n in names if any(n in mix for _, mix in plays))
    if not plays:
        return Clip(names=(), fps=float(fps), weights=np.zeros((1, 0), np.float32), labels=())
    seg = max(3, int(round(seconds_per_emotion * fps)))
    ease = max(1, int(round(ease_seconds * fps)))
    env = _envelope(seg, min(ease, (seg - 1) // 2))
    # frame 0 neutral, then one segment per emotion sharing its boundary frames at 0
    frames = 1 + len(plays) * (seg - 1)
    w = np.zeros((frames, len(driven)), dtype=np.float64)
    col = {n: i for i, n in enumerate(driven)}
    labels = []
    for k, (emotion, mix) in enumerate(plays):
        a = k * (seg - 1)
        for s, weight in mix.items():
            w[a : a + seg, col[s]] += weight * env
        labels.append((emotion, a, a + seg - 1))
    return Clip(names=driven, fps=float(fps), weights=np.clip(w, 0.0, 1.0).astype(np.float32), labels=tuple(labels))
