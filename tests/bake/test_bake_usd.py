"""Tests for usd_autorig.bake.usd (and the shared deltas / clip)."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, Vt

import usd_autorig  # noqa: F401
from _synth import bump_shapes, head_stage, two_part_head
from usd_autorig.bake.deltas import shape_deltas, vertex_normals
from usd_autorig.bake.emotion_clip import emotion_clip
from usd_autorig.bake.usd import JOINT_NAMES, Joints, bake_usd
from usd_autorig.bake.validate import validate_usd
from usd_autorig.errors import StageError
from usd_autorig.expressions.shape_names import EMOTIONS

SHAPES = ("jawOpen", "eyeBlinkLeft") + EMOTIONS


@pytest.fixture(scope="module")
def head():
    return two_part_head()


@pytest.fixture(scope="module")
def shapes(head):
    s = bump_shapes(head, SHAPES)
    s["tongueOut"] = np.zeros_like(s["jawOpen"])  # moves nothing
    s["everywhere"] = np.tile([0.0, 0.01, 0.0], (head.n_vertices, 1))  # dense
    return s


@pytest.fixture(scope="module")
def baked(head, shapes):
    stage, paths = head_stage(head)
    result = bake_usd(stage, head, paths, shapes)
    return stage, paths, result


def test_vertex_normals_of_a_sphere_are_radial(head):
    m = head.meshes[0]
    n = vertex_normals(m.points, m.face_vertex_counts, m.face_vertex_indices)
    radial = m.points / np.linalg.norm(m.points, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.min(np.sum(n * radial, axis=1)) > 0.99


def test_rig_structure(baked, shapes):
    stage, paths, r = baked
    root = stage.GetPrimAtPath(r.skel_root)
    assert root.IsA(UsdSkel.Root) and r.skel_root == "/Head"
    assert Usd.ModelAPI(root).GetKind() == "component"
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(r.skeleton))
    assert list(skel.GetJointsAttr().Get()) == list(JOINT_NAMES)
    assert len(skel.GetBindTransformsAttr().Get()) == 4 and len(skel.GetRestTransformsAttr().Get()) == 4
    assert UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSourceRel().GetTargets() == [r.animation]
    assert r.names == tuple(shapes)
    for path in paths:
        prim = stage.GetPrimAtPath(path)
        binding = UsdSkel.BindingAPI(prim)
        assert prim.HasAPI(UsdSkel.BindingAPI)
        assert list(binding.GetBlendShapesAttr().Get()) == list(shapes)
        targets = binding.GetBlendShapeTargetsRel().GetTargets()
        assert [t.name for t in targets] == list(shapes)
        assert all(stage.GetPrimAtPath(t).IsA(UsdSkel.BlendShape) for t in targets)
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and stage.GetEndTimeCode() > 0


def test_offsets_are_local_and_in_point_order(baked, head, shapes):
    stage, paths, r = baked
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath(r.skel_root)), Usd.PrimDefaultPredicate)
    diag = np.linalg.norm(np.ptp(head.vertices, axis=0))
    for name, field in shapes.items():
        local = head.split_offsets(field)
        for i, path in enumerate(paths):
            binding = UsdSkel.BindingAPI(stage.GetPrimAtPath(path))
            q = UsdSkel.BlendShapeQuery(binding)
            w = np.zeros(len(shapes), np.float32)
            w[list(shapes).index(name)] = 1
            sw, bi, si = q.ComputeSubShapeWeights(Vt.FloatArray.FromNumpy(w))
            pts = Vt.Vec3fArray.FromNumpy(head.meshes[i].points.astype(np.float32))
            q.ComputeDeformedPoints(sw, bi, si, q.ComputeBlendShapePointIndices(), q.ComputeSubShapePointOffsets(), pts)
            got = np.array(pts) - head.meshes[i].points.astype(np.float32)
            assert np.abs(got - local[i]).max() < 1e-5 * diag, (name, path)


def test_sparse_when_smaller_dense_otherwise(baked, head, shapes):
    stage, paths, r = baked
    skin = paths[0]
    bump = UsdSkel.BlendShape(stage.GetPrimAtPath(f"{skin}/jawOpen"))
    idx = bump.GetPointIndicesAttr().Get()
    assert bump.GetPointIndicesAttr().HasAuthoredValue() and 0 < len(idx) < len(shapes["jawOpen"])
    assert list(idx) == sorted(idx) and len(bump.GetOffsetsAttr().Get()) == len(idx)
    dense = UsdSkel.BlendShape(stage.GetPrimAtPath(f"{skin}/everywhere"))
    assert not dense.GetPointIndicesAttr().HasAuthoredValue()
    assert len(dense.GetOffsetsAttr().Get()) == len(dense.GetNormalOffsetsAttr().Get()) == head.meshes[0].n_points
    empty = UsdSkel.BlendShape(stage.GetPrimAtPath(f"{skin}/tongueOut"))
    assert np.allclose(np.array(empty.GetOffsetsAttr().Get()), 0)
    assert r.sparse_bytes < r.dense_bytes


def test_normal_offsets_turn_rest_normals_into_deformed(baked, head, shapes):
    stage, paths, r = baked
    m = head.meshes[0]
    rest = vertex_normals(m.points, m.face_vertex_counts, m.face_vertex_indices)
    local = head.split_offsets(shapes["joy"])[0]
    want = vertex_normals(m.points + local, m.face_vertex_counts, m.face_vertex_indices)
    bs = UsdSkel.BlendShape(stage.GetPrimAtPath(f"{paths[0]}/joy"))
    idx = np.array(bs.GetPointIndicesAttr().Get())
    got = rest.copy()
    got[idx] += np.array(bs.GetNormalOffsetsAttr().Get())
    assert np.abs(got - want).max() < 1e-4
    assert np.abs(want - rest).max() > 1e-2  # the bump really turns normals


def test_tiny_offsets_are_dropped(head):
    field = np.zeros((head.n_vertices, 3))
    field[5] = (1e-9, 0, 0)  # far below 1e-6 of the head's size
    field[7] = (0, 0.05, 0)
    d = shape_deltas(head, {"jawOpen": field})
    kept = d.meshes[0][0].indices
    assert 7 in kept and 5 not in kept


def test_emotion_clip_eases_and_plays_each():
    clip = emotion_clip(("jawOpen",) + EMOTIONS)
    assert clip.names == EMOTIONS and [lab[0] for lab in clip.labels] == list(EMOTIONS)
    assert np.all(clip.weights[0] == 0) and np.all(clip.weights[-1] == 0)
    for k, (_name, a, b) in enumerate(clip.labels):
        seg = clip.weights[a : b + 1, k]
        assert seg.max() == pytest.approx(1.0) and np.all(np.diff(seg[: len(seg) // 2]) >= 0)
    recipe = emotion_clip(("mouthSmileLeft", "mouthSmileRight"), {"joy": {"mouthSmileLeft": 1, "mouthSmileRight": 1}})
    assert recipe.names == ("mouthSmileLeft", "mouthSmileRight") and recipe.labels[0][0] == "joy"


def test_animation_matches_clip(baked):
    stage, _, r = baked
    anim = UsdSkel.Animation(stage.GetPrimAtPath(r.animation))
    assert tuple(anim.GetBlendShapesAttr().Get()) == r.clip.names == EMOTIONS
    attr = anim.GetBlendShapeWeightsAttr()
    assert len(attr.GetTimeSamples()) == r.clip.n_frames
    mid = r.clip.labels[4][1] + (r.clip.labels[4][2] - r.clip.labels[4][1]) // 2
    assert np.allclose(np.array(attr.Get(mid)), r.clip.weights[mid])


def test_joints_in_skeleton_space(head, shapes):
    stage, paths = head_stage(head)
    UsdGeom.Xformable(stage.GetPrimAtPath("/Head")).AddTranslateOp().Set((10.0, 0.0, 0.0))
    j = Joints(np.array([0.0, -1, 0]), np.array([0.0, -0.5, 0.2]), np.array([0.3, 0.2, 0.8]), np.array([-0.3, 0.2, 0.8]))
    r = bake_usd(stage, head, paths, {"jawOpen": shapes["jawOpen"]}, joints=j)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(r.skeleton))
    bind = [np.array(m.ExtractTranslation()) for m in skel.GetBindTransformsAttr().Get()]
    assert np.allclose(bind[0], [-10, -1, 0]) and np.allclose(bind[2], [-9.7, 0.2, 0.8])
    rest = [np.array(m.ExtractTranslation()) for m in skel.GetRestTransformsAttr().Get()]
    assert np.allclose(rest[1], [0, 0.5, 0.2])


def test_validates_clean_and_is_deterministic(head, shapes, tmp_path):
    blobs = []
    for k in range(2):
        stage, paths = head_stage(head)
        bake_usd(stage, head, paths, shapes)
        for ext in ("usda", "usdc"):
            out = tmp_path / f"rig{k}.{ext}"
            stage.GetRootLayer().Export(str(out))
            blobs.append(out.read_bytes())
    assert blobs[0] == blobs[2] and blobs[1] == blobs[3]
    report = validate_usd(tmp_path / "rig0.usdc")
    assert report.ok, report.problems


def test_bad_stage_inputs(head, shapes):
    stage, paths = head_stage(head)
    with pytest.raises(StageError, match="mesh paths"):
        bake_usd(stage, head, paths[:1], shapes)
    with pytest.raises(StageError, match="points"):
        bake_usd(stage, head, paths[::-1], shapes)
    with pytest.raises(StageError, match="not a Mesh"):
        bake_usd(stage, head, ["/Head", paths[1]], shapes)
    with pytest.raises(ValueError, match="offsets must be"):
        bake_usd(stage, head, paths, {"jawOpen": np.zeros((3, 3))})


def test_bake_onto_lead_asset_of_a_shared_head(heads, tmp_path):
    from usd_autorig.io.load import load
    from usd_autorig.usd.asset import create_asset, save_asset

    head = load(heads["meshmonk_template"])
    asset = create_asset(head, tmp_path / "rig.usda")
    shapes = bump_shapes(head, ("jawOpen",) + EMOTIONS, radius=0.2 * np.ptp(head.vertices[:, 0]), amplitude=0.05)
    r = bake_usd(asset.stage, head, [str(p) for p in asset.mesh_paths], shapes)
    assert r.skel_root == str(asset.root_path)
    save_asset(asset, tmp_path / "rig.usda")
    report = validate_usd(tmp_path / "rig.usda")
    assert report.ok, report.problems


def test_left_handed_meshes_get_flipped_normal_offsets(head, shapes):
    right_stage, paths = head_stage(head)
    bake_usd(right_stage, head, paths, {"joy": shapes["joy"]})
    left_stage, paths = head_stage(head)
    UsdGeom.Mesh(left_stage.GetPrimAtPath(paths[0])).CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    bake_usd(left_stage, head, paths, {"joy": shapes["joy"]})
    get = lambda st: np.array(st.GetPrimAtPath(f"{paths[0]}/joy").GetAttribute("normalOffsets").Get())  # noqa: E731
    right, left = get(right_stage), get(left_stage)
    assert np.abs(right).max() > 1e-3 and np.allclose(left, -right)


def test_skel_root_may_be_given_and_must_hold_the_meshes(head, shapes):
    stage, paths = head_stage(head)
    r = bake_usd(stage, head, paths, {"joy": shapes["joy"]}, skel_root="/Head/Geo")
    assert r.skel_root == "/Head/Geo" and stage.GetPrimAtPath("/Head/Geo").IsA(UsdSkel.Root)
    stage, paths = head_stage(head)
    with pytest.raises(StageError, match="not inside"):
        bake_usd(stage, head, paths, {"joy": shapes["joy"]}, skel_root="/Other")
    stage, paths = head_stage(head)
    stage.GetPrimAtPath("/Head/Geo").SetTypeName("Cube")
    with pytest.raises(StageError, match="cannot become a SkelRoot"):
        bake_usd(stage, head, paths, {"joy": shapes["joy"]}, skel_root="/Head/Geo")


def test_still_meshes_get_no_binding_but_glb_primitives_keep_all_targets(head, tmp_path):
    import pygltflib

    from usd_autorig.bake.gltf import bake_gltf

    field = np.zeros((head.n_vertices, 3))
    skin = head.meshes[0]
    field[skin.vertex_offset : skin.vertex_offset + 10] = (0, 0.05, 0)  # only the sphere moves
    stage, paths = head_stage(head)
    r = bake_usd(stage, head, paths, {"jawOpen": field, "joy": 2 * field})
    assert list(r.blend_shapes) == [paths[0]]
    assert not stage.GetPrimAtPath(paths[1]).HasAPI(UsdSkel.BindingAPI)
    out = tmp_path / "still.usda"
    stage.GetRootLayer().Export(str(out))
    assert validate_usd(out).ok
    g = pygltflib.GLTF2().load_from_bytes(bake_gltf(head, {"jawOpen": field, "joy": 2 * field}).glb)
    still = g.meshes[1].primitives[0]
    assert len(still.targets) == 2
    assert all(g.accessors[t["POSITION"]].bufferView is None and g.accessors[t["POSITION"]].sparse is None
               for t in still.targets)
