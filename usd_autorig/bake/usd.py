"""
usd.py
------

Author the UsdSkel face rig (SkelRoot, Skeleton, BlendShapes, emotion clip) onto a stage.

What :func:`bake_usd` writes, into the stage's current edit target:

* the **SkelRoot**: the given prim (by default the stage's ``defaultPrim``, or
  the meshes' nearest common ancestor) retyped to ``SkelRoot`` when it is an
  ``Xform``, ``Scope`` or typeless prim, with ``SkelBindingAPI``,
  ``skel:skeleton`` and ``skel:animationSource``;
* ``<root>/Skel``, a **Skeleton** with the joints ``head``, ``head/jaw``,
  ``head/eye_L`` and ``head/eye_R`` (subject's left/right), bind transforms
  (skeleton space) and rest transforms (parent space), translation only, at
  the positions given by :class:`Joints`;
* with a :class:`~usd_autorig.bake.skeleton.Skinning`, on **every** mesh:
  ``SkelBindingAPI``, ``skel:skeleton``, ``skel:geomBindTransform`` (the mesh's
  local-to-world transform) and ``primvars:skel:jointIndices`` /
  ``primvars:skel:jointWeights``: ``constant`` with one influence for a mesh
  that follows one joint rigidly (an eyeball), ``vertex`` with two influences
  per point otherwise;
* ``<root>/Skel/Emotions``, a **SkelAnimation** with the six-emotion clip
  (:mod:`usd_autorig.bake.emotion_clip`) and, with a
  :class:`~usd_autorig.bake.skeleton.JointClip`, the joints' translations,
  rotations and scales per frame; bound by ``skel:animationSource`` on the
  Skeleton and the SkelRoot;
* on every mesh that a shape moves: ``SkelBindingAPI``, ``skel:skeleton``,
  ``skel:blendShapes`` (the shape names, in bake order) and
  ``skel:blendShapeTargets`` (the same order), and one child **BlendShape** per
  shape with ``offsets``, ``normalOffsets`` in the mesh's own local space and
  point order, plus ``pointIndices`` whenever the sparse form is smaller than
  the dense one (see :mod:`usd_autorig.bake.deltas` for what counts as moved);
* stage metadata: time codes and frame rate of the clip; ``upAxis``,
  ``metersPerUnit`` and ``defaultPrim`` when the stage has none yet.

The stage's world space is taken to be the head's file space (the meshes
authored with their source transforms), which is how :mod:`usd_autorig.usd.asset`
builds the stage.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from usd_autorig import __version__
from usd_autorig.bake.deltas import DEFAULT_NORMAL_TOLERANCE, DEFAULT_POINT_TOLERANCE, ShapeDeltas, shape_deltas
from usd_autorig.bake.emotion_clip import Clip, emotion_clip
from usd_autorig.bake.skeleton import JOINT_NAMES, JointClip, Skinning
from usd_autorig.errors import StageError
from usd_autorig.head import Head

__all__ = ["JOINT_NAMES", "Joints", "UsdBake", "bake_usd", "default_joints"]

log = logging.getLogger(__name__)

_RETYPABLE = ("", "Xform", "Scope", "SkelRoot")


@dataclass(frozen=True, slots=True, eq=False)
class Joints:
    """Joint pivots in **file** space.

    Attributes
    ----------
    head : (3,) float64
        Head pivot (top of the neck).
    jaw : (3,) float64
        Jaw hinge (midpoint of the two temporomandibular joints).
    eye_left, eye_right : (3,) float64
        Eyeball centres, the subject's own left and right.
    """

    head: NDArray[np.float64]
    jaw: NDArray[np.float64]
    eye_left: NDArray[np.float64]
    eye_right: NDArray[np.float64]

    def positions(self) -> NDArray[np.float64]:
        """(4, 3) float64 in :data:`JOINT_NAMES` order."""
        return np.array([self.head, self.jaw, self.eye_left, self.eye_right], dtype=np.float64).reshape(4, 3)


def default_joints(head: Head) -> Joints:
    """Every joint at the centre of the head's bounding box (file space).

    A neutral placeholder for rigs whose joints carry no skinning: the
    pipeline passes the real pivots from the landmark and skull stages.
    """
    c = 0.5 * (head.vertices.min(axis=0) + head.vertices.max(axis=0))
    return Joints(c.copy(), c.copy(), c.copy(), c.copy())


@dataclass(frozen=True, slots=True, eq=False)
class UsdBake:
    """What :func:`bake_usd` authored.

    Attributes
    ----------
    skel_root, skeleton, animation : str
        Prim paths.
    blend_shapes : dict of str -> tuple of str
        Mesh prim path -> its BlendShape prim paths, in ``skel:blendShapes`` order.
    names : tuple of str
        Shape names (the ``skel:blendShapes`` tokens).
    sparse_bytes, dense_bytes : int
        Payload of all BlendShapes as written (float32 offsets + normal offsets,
        int32 indices) and as it would be with every shape dense.
    deltas : ShapeDeltas
        The local-space deltas that were written.
    clip : Clip
    """

    skel_root: str
    skeleton: str
    animation: str
    blend_shapes: dict[str, tuple[str, ...]]
    names: tuple[str, ...]
    sparse_bytes: int
    dense_bytes: int
    deltas: ShapeDeltas = field(repr=False)
    clip: Clip = field(repr=False)


def _common_ancestor(paths):
    from pxr import Sdf

    common = paths[0]
    for p in paths[1:]:
        common = common.GetCommonPrefix(p)
    while common != Sdf.Path.absoluteRootPath and not common.IsPrimPath():
        common = common.GetParentPath()
    return common


def _choose_root(stage, mesh_paths, skel_root):
    from pxr import Sdf

    if skel_root is not None:
        root = Sdf.Path(skel_root)
    else:
        default = stage.GetDefaultPrim()
        if default and all(p.HasPrefix(default.GetPath()) for p in mesh_paths):
            root = default.GetPath()
        else:
            root = _common_ancestor(mesh_paths)
            if root in mesh_paths:
                root = root.GetParentPath()
    if root == Sdf.Path.absoluteRootPath:
        raise StageError("the head meshes share no parent prim to become the SkelRoot", stage.GetRootLayer().identifier)
    for p in mesh_paths:
        if not p.HasPrefix(root) or p == root:
            raise StageError(f"mesh {p} is not inside the SkelRoot {root}", stage.GetRootLayer().identifier)
    return root


def _vec3f(a):
    from pxr import Vt

    return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(a, dtype=np.float32).reshape(-1, 3))


def _translate(p):
    from pxr import Gf

    m = Gf.Matrix4d(1.0)
    m.SetTranslateOnly(Gf.Vec3d(*map(float, p)))
    return m


def _identifier(name: str, taken: set[str]) -> str:
    from pxr import Tf

    base = Tf.MakeValidIdentifier(name)
    out, k = base, 1
    while out in taken:
        out = f"{base}_{k}"
        k += 1
    taken.add(out)
    return out


def bake_usd(
    stage,
    head: Head,
    mesh_paths: Sequence[str],
    shapes: Mapping[str, NDArray],
    *,
    skel_root: str | None = None,
    joints: Joints | None = None,
    clip: Clip | None = None,
    recipes: Mapping[str, Mapping[str, float]] | None = None,
    point_tolerance: float = DEFAULT_POINT_TOLERANCE,
    normal_tolerance: float = DEFAULT_NORMAL_TOLERANCE,
    deltas: ShapeDeltas | None = None,
    skin: Skinning | None = None,
    joint_clip: JointClip | None = None,
) -> UsdBake:
    """Author the UsdSkel blendshape rig for ``head`` onto ``stage``.

    Parameters
    ----------
    stage : pxr.Usd.Stage
        Holds the head meshes; authoring goes to its current edit target.
    head : Head
        The loaded head; ``head.meshes[i]`` is the mesh at ``mesh_paths[i]``
        (same point count and order).
    mesh_paths : sequence of str
        Prim path of each ``head.meshes`` entry.
    shapes : mapping str -> (n, 3) float
        Shape name -> displacement of ``head.vertices``, **file space**, in
        bake order. Names are used as given (canonical ARKit / emotion /
        muscle names by the pipeline).
    skel_root : str, optional
        Prim to make the SkelRoot (see the module docstring for the default).
    joints : Joints, optional
        Joint pivots; default :func:`default_joints`.
    clip : Clip, optional
        The animation; default :func:`usd_autorig.bake.emotion_clip.emotion_clip` over the
        shape names with ``recipes``.
    recipes : mapping, optional
        Passed to :func:`~usd_autorig.bake.emotion_clip.emotion_clip`.
    point_tolerance, normal_tolerance : float
        Sparsity thresholds, see :mod:`usd_autorig.bake.deltas`.
    deltas : ShapeDeltas, optional
        ``shape_deltas(head, shapes, space="local")`` computed already (e.g. shared
        between the USD and glTF bakes through :meth:`ShapeDeltas.in_space`).
    skin : Skinning, optional
        Joint influences of ``head.vertices``; without it the meshes carry
        blendshapes only (no joint binds any point).
    joint_clip : JointClip, optional
        Joint poses per clip frame (same frames as ``clip``).

    Returns
    -------
    UsdBake
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

    where = stage.GetRootLayer().identifier
    if len(mesh_paths) != len(head.meshes):
        raise StageError(f"{len(mesh_paths)} mesh paths for {len(head.meshes)} head meshes", where)
    paths = [Sdf.Path(str(p)) for p in mesh_paths]
    meshes = []
    for path, m in zip(paths, head.meshes):
        prim = stage.GetPrimAtPath(path)
        if not prim or not prim.IsA(UsdGeom.Mesh):
            raise StageError(f"{path} is not a Mesh prim", where)
        n = len(UsdGeom.Mesh(prim).GetPointsAttr().Get() or [])
        if n != m.n_points:
            raise StageError(f"{path} has {n} points, head mesh {m.name!r} has {m.n_points}", where)
        meshes.append(UsdGeom.Mesh(prim))

    deltas = shape_deltas(head, shapes, space="local", point_tolerance=point_tolerance,
                          normal_tolerance=normal_tolerance, reuse=deltas)
    names = deltas.names
    if clip is None:
        clip = emotion_clip(names, recipes)
    joints = joints or default_joints(head)

    root_path = _choose_root(stage, paths, skel_root)
    root_prim = stage.GetPrimAtPath(root_path)
    if root_prim and root_prim.GetTypeName() not in _RETYPABLE:
        raise StageError(f"{root_path} is a {root_prim.GetTypeName()}, it cannot become a SkelRoot", where)
    for anc in root_path.GetParentPath().GetAncestorsRange():
        p = stage.GetPrimAtPath(anc)
        if p and p.IsA(UsdSkel.Root):
            raise StageError(f"{anc} is already a SkelRoot above {root_path}", where)
    root = UsdSkel.Root.Define(stage, root_path)

    # --- Skeleton, in the SkelRoot's space -----------------------------------
    skel_path = root_path.AppendChild("Skel")
    skel = UsdSkel.Skeleton.Define(stage, skel_path)
    to_root = UsdGeom.Xformable(root.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default()).GetInverse()
    pos = [np.array(to_root.Transform(tuple(map(float, p)))) for p in joints.positions()]
    parent = {1: 0, 2: 0, 3: 0}
    skel.CreateJointsAttr(Vt.TokenArray(list(JOINT_NAMES)))
    skel.CreateJointNamesAttr(Vt.TokenArray([j.rsplit("/", 1)[-1] for j in JOINT_NAMES]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_translate(p) for p in pos]))
    rest = [_translate(pos[0])] + [_translate(pos[i] - pos[parent[i]]) for i in (1, 2, 3)]
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray(rest))

    # --- Animation -------------------------------------------------------------
    anim_path = skel_path.AppendChild("Emotions")
    anim = UsdSkel.Animation.Define(stage, anim_path)
    anim.CreateBlendShapesAttr(Vt.TokenArray(list(clip.names)))
    weights_attr = anim.CreateBlendShapeWeightsAttr()
    for f in range(clip.n_frames):
        weights_attr.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(clip.weights[f])), Usd.TimeCode(f))
    if joint_clip is not None:
        anim.CreateJointsAttr(Vt.TokenArray(list(JOINT_NAMES)))
        t_attr, r_attr, s_attr = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr(), anim.CreateScalesAttr()
        frames = range(joint_clip.translations.shape[0]) if joint_clip.moves else [0]
        for f in frames:
            t = Usd.TimeCode(f) if joint_clip.moves else Usd.TimeCode.Default()
            t_attr.Set(_vec3f(joint_clip.translations[f]), t)
            r_attr.Set(Vt.QuatfArray([Gf.Quatf(float(q[0]), Gf.Vec3f(*map(float, q[1:])))
                                      for q in joint_clip.rotations[f]]), t)
            s_attr.Set(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * len(JOINT_NAMES)), t)
    for prim in (skel.GetPrim(), root.GetPrim()):
        binding = UsdSkel.BindingAPI.Apply(prim)
        binding.CreateAnimationSourceRel().SetTargets([anim_path])
    UsdSkel.BindingAPI(root.GetPrim()).CreateSkeletonRel().SetTargets([skel_path])

    # --- joint influences ---------------------------------------------------------
    if skin is not None:
        for mesh, m in zip(meshes, head.meshes):
            binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
            binding.CreateSkeletonRel().SetTargets([skel_path])
            xf = UsdGeom.Xformable(mesh.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
            binding.CreateGeomBindTransformAttr(xf)
            start, stop = m.vertex_offset, m.vertex_offset + m.n_points
            rigid = skin.rigid_joint(start, stop)
            if rigid is not None:
                binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([rigid]))
                binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
            else:
                indices, weights = skin.influences(slice(start, stop))
                binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray.FromNumpy(indices.reshape(-1)))
                binding.CreateJointWeightsPrimvar(False, 2).Set(Vt.FloatArray.FromNumpy(weights.reshape(-1)))

    # --- BlendShapes -----------------------------------------------------------
    blend_paths: dict[str, tuple[str, ...]] = {}
    sparse_bytes = dense_bytes = 0
    moving = set(deltas.moving_meshes())
    for i, (mesh, m) in enumerate(zip(meshes, head.meshes)):
        if i not in moving:
            continue
        orient = mesh.GetOrientationAttr().Get()
        sign = -1.0 if orient == UsdGeom.Tokens.leftHanded else 1.0
        prim = mesh.GetPrim()
        binding = UsdSkel.BindingAPI.Apply(prim)
        binding.CreateSkeletonRel().SetTargets([skel_path])
        taken = {c.GetName() for c in prim.GetChildren()}
        targets = []
        for j, name in enumerate(names):
            d = deltas.meshes[i][j]
            bpath = prim.GetPath().AppendChild(_identifier(name, taken))
            shape = UsdSkel.BlendShape.Define(stage, bpath)
            dense_size = m.n_points * 24
            sparse_size = d.count * 28
            if d.count == 0:
                # an empty shape: one zero offset on point 0 (empty arrays would read as dense)
                idx, off, noff = np.zeros(1, np.int32), np.zeros((1, 3)), np.zeros((1, 3))
                sparse_size = 28
            else:
                idx, off, noff = d.indices, d.offsets, sign * d.normal_offsets
            if sparse_size < dense_size:
                shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(idx, dtype=np.int32)))
                shape.CreateOffsetsAttr(_vec3f(off))
                shape.CreateNormalOffsetsAttr(_vec3f(noff))
                sparse_bytes += sparse_size
            else:
                full_off, full_noff = d.dense(m.n_points)
                shape.CreateOffsetsAttr(_vec3f(full_off))
                shape.CreateNormalOffsetsAttr(_vec3f(sign * full_noff))
                sparse_bytes += dense_size
            dense_bytes += dense_size
            targets.append(bpath)
        binding.CreateBlendShapesAttr(Vt.TokenArray(list(names)))
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)
        blend_paths[str(prim.GetPath())] = tuple(str(t) for t in targets)

    # --- stage metadata ----------------------------------------------------------
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(max(clip.n_frames - 1, 0))
    stage.SetTimeCodesPerSecond(clip.fps)
    stage.SetFramesPerSecond(clip.fps)
    layer = stage.GetRootLayer()
    if not layer.HasDefaultPrim():
        top = root_path
        while top.GetParentPath() != Sdf.Path.absoluteRootPath:
            top = top.GetParentPath()
        stage.SetDefaultPrim(stage.GetPrimAtPath(top))
    if not stage.HasAuthoredMetadata("upAxis"):
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if head.up_axis == "Z" else UsdGeom.Tokens.y)
    if not stage.HasAuthoredMetadata("metersPerUnit"):
        if head.meters_per_unit is None:
            log.warning("%s: units unknown, writing metersPerUnit = 1", head.path)
        UsdGeom.SetStageMetersPerUnit(stage, float(head.meters_per_unit or 1.0))
    data = dict(layer.customLayerData)
    data["usdAutorig"] = {"version": __version__, "shapes": len(names), "clipFrames": clip.n_frames,
                          "jaw": skin.jaw if skin is not None else "unbound"}
    layer.customLayerData = data
    log.info("USD rig: %d shapes on %d meshes, %d frames", len(names), len(blend_paths), clip.n_frames)
    return UsdBake(
        skel_root=str(root_path),
        skeleton=str(skel_path),
        animation=str(anim_path),
        blend_shapes=blend_paths,
        names=names,
        sparse_bytes=sparse_bytes,
        dense_bytes=dense_bytes,
        deltas=deltas,
        clip=clip,
    )
