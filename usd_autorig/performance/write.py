"""
write.py
--------

Write a take onto a rig: a USD layer with a ``SkelAnimation``, and a glb.

The USD output is a small layer that sublayers the rig (by a path relative to
the output) and adds, under the rig's Skeleton, a ``SkelAnimation`` named
``Performance`` with:

* ``blendShapes`` (the rig's shapes the take drives) and ``blendShapeWeights``
  time samples, one per frame, at time codes ``start .. start + frames - 1``;
* when the take has head or eye rotations and the Skeleton has the joints
  ``head``, ``head/eye_L``, ``head/eye_R``: ``joints``, ``translations``
  (the rest pose), ``scales`` (1) and ``rotations`` time samples. The angles
  turn about the face's own axes, read from the rest joints (x: eye_R -> eye_L,
  the subject's left; y: neck -> jaw, up; z = x × y, out of the face): yaw
  about y, pitch about x, roll about z, applied as yaw · pitch · roll;
* ``skel:animationSource`` on the Skeleton and the SkelRoot retargeted to it.

The stage's ``timeCodesPerSecond``/``framesPerSecond`` are the take's rate and
its start/end time codes the take's. The glb (:func:`performance_glb`) is the
rig re-baked with both clips, ``emotions`` and ``performance``, and the rig's
overlays for the viewer.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.performance.rig_file import RigFile, rig_overlays_of, rig_shapes
from usd_autorig.performance.take import Take

__all__ = ["ANIMATION_NAME", "Animation", "face_axes", "performance_glb", "retarget", "write_animation_layer"]

log = logging.getLogger(__name__)

ANIMATION_NAME = "Performance"
_HEAD, _EYE_L, _EYE_R, _JAW = "head", "head/eye_L", "head/eye_R", "head/jaw"


@dataclass(frozen=True, slots=True, eq=False)
class Animation:
    """A take mapped onto a rig's shapes.

    Attributes
    ----------
    names : tuple of str
        The rig's shapes the take drives, in the rig's order.
    weights : (frames, len(names)) float32
    fps, start : float
    rotations : dict of str -> (frames, 4) float64
        Joint path -> unit quaternions (w, x, y, z), for the joints the take turns.
    ignored : tuple of str
        The take's channels the rig has no shape for.
    """

    names: tuple[str, ...]
    weights: NDArray[np.float32]
    fps: float
    start: float
    rotations: dict
    ignored: tuple[str, ...]

    @property
    def n_frames(self) -> int:
        return int(self.weights.shape[0])


def face_axes(rig: RigFile) -> NDArray[np.float64] | None:
    """(3, 3) rows x (subject-left), y (up), z (out of the face) in skeleton space, from the rest joints."""
    if not {_HEAD, _EYE_L, _EYE_R, _JAW} <= set(rig.joints) or len(rig.rest) != len(rig.joints):
        return None
    world = {}
    for j, name in enumerate(rig.joints):
        parent = name.rsplit("/", 1)[0] if "/" in name else None
        t = rig.rest[j][3, :3]
        world[name] = t + (world[parent] if parent in world else 0.0)
    x = world[_EYE_L] - world[_EYE_R]
    up = world[_JAW] - world[_HEAD]
    if np.linalg.norm(x) < 1e-12 or np.linalg.norm(up) < 1e-12:
        return None
    x = x / np.linalg.norm(x)
    up = up - x * float(up @ x)
    if np.linalg.norm(up) < 1e-12:
        return None
    y = up / np.linalg.norm(up)
    return np.stack([x, y, np.cross(x, y)])


def _quaternions(angles: NDArray[np.float64], axes: NDArray[np.float64]) -> NDArray[np.float64]:
    """(frames, 3) yaw, pitch, roll (radians) -> (frames, 4) w, x, y, z about ``axes``' y, x, z."""
    from scipy.spatial.transform import Rotation

    local = Rotation.from_euler("YXZ", np.asarray(angles, dtype=np.float64)[:, [0, 1, 2]])
    frame = Rotation.from_matrix(axes.T)  # face axes -> skeleton space
    q = (frame * local * frame.inv()).as_quat()  # x, y, z, w
    q = q[:, [3, 0, 1, 2]]
    q[q[:, 0] < 0] *= -1.0
    return q


def retarget(take: Take, rig: RigFile) -> Animation:
    """Map a take's channels onto the rig's shapes (and joints)."""
    drive = tuple(n for n in rig.names if n in take.names)
    ignored = tuple(n for n in take.names if n not in rig.names)
    if not drive:
        from usd_autorig.errors import InputError

        raise InputError(f"drives none of the rig's shapes (it has {', '.join(take.names[:5])}...)", take.source)
    weights = np.stack([take.column(n) for n in drive], axis=1).astype(np.float32)
    rotations = {}
    axes = face_axes(rig)
    parts = ((_HEAD, take.head), (_EYE_L, take.eye_left), (_EYE_R, take.eye_right))
    if axes is not None:
        for joint, angles in parts:
            if angles is not None:
                rotations[joint] = _quaternions(angles, axes)
        if rotations and not rig.skinned:
            log.info("the rig's meshes carry no joint weights: the joint rotations are written but move no points")
    elif any(a is not None for _, a in parts):
        log.warning("warning: the rig's skeleton has no head/eye joints: the take's rotations are left out")
    return Animation(names=drive, weights=weights, fps=take.fps, start=take.start, rotations=rotations,
                     ignored=ignored)


def write_animation_layer(anim: Animation, rig: RigFile, output: str | Path, *,
                          relative_to: str | Path | None = None) -> None:
    """Author the animation layer at ``output`` (a path to write; the caller makes it atomic).

    The sublayer path to the rig is taken relative to ``relative_to`` (default:
    ``output``'s folder; the final file's folder when ``output`` is a temporary name).
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

    output = Path(output)
    stage = Usd.Stage.CreateNew(str(output))
    base = Path(relative_to) if relative_to is not None else output.absolute().parent
    rel = os.path.relpath(rig.path.absolute(), base.absolute()).replace(os.sep, "/")
    stage.GetRootLayer().subLayerPaths.append(rel if rel.startswith(".") else f"./{rel}")
    skel_path = Sdf.Path(rig.skeleton)
    anim_path = skel_path.AppendChild(ANIMATION_NAME)
    usd_anim = UsdSkel.Animation.Define(stage, anim_path)
    usd_anim.CreateBlendShapesAttr(Vt.TokenArray(list(anim.names)))
    attr = usd_anim.CreateBlendShapeWeightsAttr()
    for f in range(anim.n_frames):
        attr.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(anim.weights[f])), Usd.TimeCode(anim.start + f))
    if anim.rotations:
        joints = [j for j in rig.joints if j in anim.rotations]
        index = [rig.joints.index(j) for j in joints]
        usd_anim.CreateJointsAttr(Vt.TokenArray(joints))
        usd_anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, rig.rest[i][3, :3])) for i in index]))
        usd_anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(joints)))
        rot = usd_anim.CreateRotationsAttr()
        for f in range(anim.n_frames):
            rot.Set(Vt.QuatfArray([Gf.Quatf(*map(float, anim.rotations[j][f])) for j in joints]),
                    Usd.TimeCode(anim.start + f))
    for path in (skel_path, Sdf.Path(rig.skel_root)):
        prim = stage.OverridePrim(path)
        UsdSkel.BindingAPI.Apply(prim).CreateAnimationSourceRel().SetTargets([anim_path])
    stage.SetStartTimeCode(anim.start)
    stage.SetEndTimeCode(anim.start + max(anim.n_frames - 1, 0))
    stage.SetTimeCodesPerSecond(anim.fps)
    stage.SetFramesPerSecond(anim.fps)
    src = rig.stage.GetRootLayer()
    for key, value in (("upAxis", UsdGeom.GetStageUpAxis(rig.stage)),
                       ("metersPerUnit", UsdGeom.GetStageMetersPerUnit(rig.stage))):
        if rig.stage.HasAuthoredMetadata(key):
            stage.SetMetadata(key, value)
    if src.HasDefaultPrim():
        stage.GetRootLayer().defaultPrim = src.defaultPrim
    stage.GetRootLayer().customLayerData = {"usdAutorig": {"animation": str(anim_path), "frames": anim.n_frames}}
    stage.GetRootLayer().Save()


def performance_glb(anim: Animation, rig: RigFile) -> bytes:
    """The rig as a glb with its emotion clip and the ``performance`` clip, and its overlays."""
    from usd_autorig.bake.emotion_clip import Clip
    from usd_autorig.bake.gltf import bake_gltf
    from usd_autorig.io.load import load

    head = load(rig.path)
    shapes = rig_shapes(rig, head)
    clip = Clip(names=anim.names, fps=anim.fps, weights=np.clip(anim.weights, 0.0, 1.0), labels=())
    overlays = rig_overlays_of(rig, head)
    axes = face_axes(rig)
    if overlays is not None and axes is not None:
        overlays["view"] = {"direction": [float(v) for v in axes[2]], "up": [float(v) for v in axes[1]]}
    return bake_gltf(head, shapes, more_clips={"performance": clip}, overlays=overlays).glb

