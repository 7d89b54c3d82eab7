"""
render_take.py
--------------

Render a rig playing a clip to a video, with the project's offscreen renderer.

The round trip of ``usdautorig animate`` uses it (and ``benchmarks/animate.py``):
a clip of known weights is played on the rig, rendered frontally, written as
a video, read back by :func:`usd_autorig.performance.video.read_video_take`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import OutputError
from usd_autorig.head import Head

__all__ = ["render_clip", "write_video"]

#: a texture whose luminance varies less than this (std) shows nothing unlit
_FLAT = 0.03


def render_clip(head: Head, shapes: Mapping[str, NDArray], names: Sequence[str], weights: NDArray, *,
                direction: NDArray, up: NDArray, pixels: int = 384, margin: float = 1.15) -> list[NDArray[np.uint8]]:
    """Frontal renders of ``head`` posed by each row of ``weights``.

    Parameters
    ----------
    head : Head
    shapes : mapping str -> (n, 3) float
        File-space displacements of ``head.vertices``.
    names : sequence of str
        The shapes ``weights``' columns drive.
    weights : (frames, len(names)) float
    direction, up : (3,) float
        File space: from the face toward the camera, and image up.
    pixels : int
        Image side.
    margin : float
        Half the image side over half the head's extent.

    Returns
    -------
    list of (pixels, pixels, 3) uint8 RGB
    """
    from usd_autorig.render.offscreen import Scene, render

    w = np.asarray(weights, dtype=np.float64)
    basis = np.stack([np.asarray(shapes[n], dtype=np.float64) for n in names])  # (k, n, 3)
    head = _without_flat_textures(head)
    rest = Scene(head)
    view = rest.view_around(direction, up, pixels=pixels)
    view = dataclasses.replace(view, half_size=view.half_size * margin / 1.05)
    frames = []
    for row in w:
        posed = dataclasses.replace(head, vertices=head.vertices + np.tensordot(row, basis, axes=1))
        frames.append(render(Scene(posed), view).color)
    return frames


def _without_flat_textures(head: Head) -> Head:
    """``head`` without the textures too uniform to show features (e.g. an all-grey scan's colours baked to a
    texture by the rig), so the renderer shades those meshes instead of drawing a flat colour."""
    meshes = []
    for m in head.meshes:
        if m.texture is not None:
            luminance = np.asarray(m.texture[..., :3], dtype=np.float64) @ np.array([0.3, 0.59, 0.11]) / 255.0
            if float(luminance.std()) < _FLAT:
                m = dataclasses.replace(m, texture=None, texture_path=None)
        meshes.append(m)
    return dataclasses.replace(head, meshes=tuple(meshes))


def write_video(path: str | Path, frames: Sequence[NDArray[np.uint8]], fps: float) -> Path:
    """Write RGB frames as an ``.mp4`` (MPEG-4 part 2) or ``.avi`` (MJPEG) with OpenCV."""
    import cv2

    path = Path(path)
    codec = {".mp4": "mp4v", ".avi": "MJPG"}.get(path.suffix.lower())
    if codec is None:
        raise OutputError("must end in .mp4 or .avi", path)
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), float(fps), (w, h))
    if not writer.isOpened():
        raise OutputError("cannot be written as a video", path)
    try:
        for f in frames:
            writer.write(cv2.cvtColor(np.ascontiguousarray(f), cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    return path
