"""
animate.py
----------

The ``usdautorig animate`` job: read a take, clean it, write it onto a rig.

Which reader runs is chosen by the take's suffix: ``.csv`` (Live Link Face),
``.json`` (per-frame weights), a video suffix or a folder (video, through the
Face Landmarker). A video's raw scores are smoothed with a one-euro filter
and calibrated to the actor's neutral (the median of the first frames, or
``neutral_frame``); a CSV or JSON take is used as recorded unless
``neutral_frame`` is given (then calibrated to that frame, not smoothed).
Outputs are checked before any work and written together, atomically.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from usd_autorig.errors import InputError, OutputError
from usd_autorig.io.atomic import check_writable, staged_many
from usd_autorig.performance.filters import calibrate_neutral, neutral_of, one_euro
from usd_autorig.performance.readers import read_csv_take, read_json_take
from usd_autorig.performance.take import Take
from usd_autorig.performance.video import IMAGE_SUFFIXES, VIDEO_SUFFIXES, read_video_take
from usd_autorig.performance.write import Animation, performance_glb, retarget, write_animation_layer

__all__ = ["AnimateResult", "animate", "clean_take", "read_take"]

log = logging.getLogger(__name__)

_USD = (".usda", ".usdc", ".usd")


@dataclass(frozen=True, slots=True, eq=False)
class AnimateResult:
    """What :func:`animate` wrote.

    Attributes
    ----------
    files : tuple of Path
    animation : Animation
        The weights (and rotations) written.
    take : Take
        The take as read, before cleaning.
    seconds : dict of str -> float
        ``read``, ``clean``, ``write``.
    """

    files: tuple[Path, ...]
    animation: Animation = field(repr=False)
    take: Take = field(repr=False)
    seconds: dict = field(default_factory=dict)


def read_take(path: str | Path, *, fps: float | None = None) -> Take:
    """Read a take by its kind (see the module docstring)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if path.is_dir():
        return read_video_take(path, fps=fps)
    if not path.is_file():
        raise InputError("does not exist", path)
    if suffix == ".csv":
        return read_csv_take(path, fps=fps)
    if suffix == ".json":
        return read_json_take(path, fps=fps)
    if suffix in VIDEO_SUFFIXES or suffix in IMAGE_SUFFIXES:
        return read_video_take(path, fps=fps)
    raise InputError(f"is not a take: expected .csv, .json, a video ({', '.join(VIDEO_SUFFIXES)}) or an image "
                     "folder", path)


def clean_take(take: Take, *, neutral_frame: int | None = None, smooth: bool | None = None,
               neutral_frames: int = 10) -> Take:
    """Smooth and calibrate a take (the defaults depend on its kind, see the module docstring)."""
    video = take.source.endswith("(video)")
    weights = take.weights
    if smooth if smooth is not None else video:
        weights = one_euro(weights, take.fps)
    if video or neutral_frame is not None:
        try:
            neutral = neutral_of(weights, frame=neutral_frame, first=neutral_frames)
        except IndexError as error:
            raise InputError(f"--neutral-frame: {error}", take.source) from None
        weights = calibrate_neutral(weights, neutral)
    return take.with_weights(weights)


def animate(rig_path: str | Path, take_path: str | Path, output: str | Path, *, gltf: str | Path | None = None,
            fps: float | None = None, neutral_frame: int | None = None, smooth: bool | None = None) -> AnimateResult:
    """Read ``take_path``, clean it and write it onto the rig at ``rig_path``.

    Parameters
    ----------
    rig_path : str or Path
        A rig from ``usdautorig rig`` (``.usda``, ``.usdc``).
    take_path : str or Path
        ``.csv``, ``.json``, a video or an image folder.
    output : str or Path
        ``.usda`` / ``.usdc``: the animation layer (sublayers the rig).
    gltf : str or Path, optional
        ``.glb``: the rig with the ``performance`` clip.
    fps : float, optional
        The take's frame rate, over what the take says.
    neutral_frame : int, optional
        The frame (0-based) of the take that shows the neutral face.
    smooth : bool, optional
        One-euro smoothing (default: for videos only).

    Returns
    -------
    AnimateResult
    """
    from usd_autorig.performance.rig_file import open_rig

    output = Path(output)
    if output.suffix.lower() not in _USD:
        raise OutputError("the animation must be .usda, .usdc or .usd", output)
    if gltf is not None and Path(gltf).suffix.lower() != ".glb":
        raise OutputError("must end in .glb", gltf)
    if fps is not None and not 0 < fps <= 1000:
        raise InputError(f"--fps {fps} must be in (0, 1000]", take_path)
    finals = [Path(p).absolute() for p in (output, gltf) if p is not None]
    inputs = {Path(rig_path).absolute(), Path(take_path).absolute()}
    for p in finals:
        if p in inputs:
            raise OutputError("would replace an input", p)
        check_writable(p)
    if len(set(finals)) != len(finals):
        raise OutputError("two outputs share one path", output)
    seconds = {}
    t0 = time.perf_counter()
    rig = open_rig(rig_path)
    take = read_take(take_path, fps=fps)
    seconds["read"] = round(time.perf_counter() - t0, 4)
    t0 = time.perf_counter()
    anim = retarget(clean_take(take, neutral_frame=neutral_frame, smooth=smooth), rig)
    if anim.ignored:
        log.info("the rig has no shape for %s", ", ".join(anim.ignored))
    seconds["clean"] = round(time.perf_counter() - t0, 4)
    t0 = time.perf_counter()
    glb = performance_glb(anim, rig) if gltf is not None else None
    with staged_many([output, gltf]) as (tmp_usd, tmp_glb):
        write_animation_layer(anim, rig, tmp_usd, relative_to=output.absolute().parent)
        if tmp_glb is not None:
            tmp_glb.write_bytes(glb)
    seconds["write"] = round(time.perf_counter() - t0, 4)
    log.info("animation: %d frames at %g fps, %d shapes%s", anim.n_frames, anim.fps, len(anim.names),
             f", joints {', '.join(anim.rotations)}" if anim.rotations else "")
    return AnimateResult(files=tuple(finals), animation=anim, take=take, seconds=seconds)
