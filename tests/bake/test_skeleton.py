"""The skeleton drives: influences, shapes rebased on the skinned pose, joint clip, and Blender turning the bones."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from _synth import _sphere, head_stage, make_head, require_tool
from usd_autorig.bake.gltf import bake_gltf
from usd_autorig.bake.skeleton import EYE_LEFT, EYE_RIGHT, HEAD, JAW, Skinning, rebase_shapes, skinning
from usd_autorig.bake.usd import Joints, bake_usd
from usd_autorig.bake.validate import validate_usd

ROOT = Path(__file__).resolve().parents[2]
BPY = ROOT / ".tools" / "bpy-venv" / "bin" / "python"
PROBE = Path(__file__).resolve().parent / "consumers" / "blender_pose_probe.py"
EYE_R, EYE_L = np.array([-0.35, 0.85, 0.2]), np.array([0.35, 0.85, 0.2])  # +Z up, -Y... faces +Y


def _eye(centre):
    pts, counts, idx, uv, uvi = _sphere(6, 8, radius=0.12)
    xf = np.eye(4)
    xf[:3, 3] = centre
    return pts, counts, idx, uv, uvi, xf


@pytest.fixture(scope="module")
def character():
    """A Z-up, metre head (so Blender's world is our file space): skin sphere and two eyeballs."""
    skin = _sphere(12, 16)
    parts = [("Skin", skin[0], skin[1], skin[2], skin[3], skin[4], np.eye(4), None)]
    for name, c in (("EyeR", EYE_R), ("EyeL", EYE_L)):
        p, counts, idx, uv, uvi, xf = _eye(c)
        parts.append((name, p, counts, idx, uv, uvi, xf, None))
    head = make_head(parts, up_axis="Z", meters_per_unit=1.0)
    n = head.n_vertices
    vm = head.vertex_mesh
    eyes = (vm == 1, vm == 2)
    # jaw weights: 1 on the lower front, fading to 0 at the equator
    v = head.vertices
    jaw_w = np.where(vm == 0, np.clip(-v[:, 2] / 0.5, 0.0, 1.0) * (v[:, 1] > -0.2), 0.0)
    joints = Joints(head=np.array([0.0, 0.0, -1.0]), jaw=np.array([0.0, -0.2, -0.1]), eye_left=EYE_L, eye_right=EYE_R)
    return head, skinning(n, eyes=eyes, jaw_weights=jaw_w, jaw="joint"), joints, jaw_w


def test_influences(character):
    head, skin, _, jaw_w = character
    vm = head.vertex_mesh
    assert np.allclose(skin.weights.sum(axis=1), 1.0)
    assert skin.rigid_joint(head.meshes[1].vertex_offset, head.meshes[2].vertex_offset) == EYE_RIGHT
    assert skin.rigid_joint(head.meshes[2].vertex_offset, head.n_vertices) == EYE_LEFT
    assert skin.rigid_joint(0, head.meshes[0].n_points) is None
    assert np.array_equal(skin.moving(JAW), jaw_w > 1e-3)
    assert skin.moving(HEAD)[vm == 0].sum() == np.count_nonzero(jaw_w[vm == 0] < 1 - 1e-3)
    plain = skinning(head.n_vertices, eyes=(vm == 1, vm == 2))
    assert not plain.moving(JAW).any() and plain.jaw == "blendshape"


def test_written_influences_are_normalised_with_unused_joints_at_zero(character):
    _, skin, _, _ = character
    idx, w = skin.influences(slice(None))  # skinning() makes them so already: written as they are
    assert np.array_equal(idx, skin.indices) and np.array_equal(w, skin.weights)
    odd = Skinning(indices=np.array([[HEAD, JAW], [JAW, EYE_LEFT], [HEAD, JAW]], np.int32),
                   weights=np.array([[0.7, 0.25], [1.0, -0.5], [0.0, 0.4]], np.float32), jaw="joint")
    idx, w = odd.influences([2, 0, 1])
    assert idx.tolist() == [[HEAD, JAW], [HEAD, JAW], [JAW, 0]]
    assert w.dtype == np.float32 and np.array_equal(w, np.array([[0.6, 0.4], [0.75, 0.25], [1.0, 0.0]], np.float32))
    assert np.all(w.sum(axis=1, dtype=np.float32) == 1.0)


def test_rebased_shape_lands_on_the_solve_when_skinned(character):
    # a gaze turning the eyeball and lifting a lid: after linear blend skinning of rest + stored delta
    # with the joint's motion, every point is where the solve put it; the eyeball's delta is ~0
    head, skin, _, _ = character
    v = head.vertices
    angle = np.radians(20)
    rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    motion = np.tile(np.eye(4), (4, 1, 1))
    motion[EYE_LEFT, :3, :3] = rot
    motion[EYE_LEFT, :3, 3] = EYE_L - rot @ EYE_L
    solved = np.zeros_like(v)
    left = head.vertex_mesh == 2
    solved[left] = (v[left] - EYE_L) @ rot.T + EYE_L - v[left]
    lid = (head.vertex_mesh == 0) & (np.linalg.norm(v - EYE_L, axis=1) < 0.5)
    solved[lid] = (0.0, 0.0, -0.02)
    out = rebase_shapes(v, {"eyeLookOutLeft": solved}, skin, {"eyeLookOutLeft": motion})["eyeLookOutLeft"]
    assert np.abs(out[left]).max() < 1e-12 and np.allclose(out[lid], solved[lid])
    blend = np.einsum("kc,kcij->kij", skin.weights.astype(float), motion[skin.indices])
    skinned = np.einsum("kij,kj->ki", blend[:, :3, :3], v + out) + blend[:, :3, 3]
    assert np.abs(skinned - (v + solved)).max() < 1e-6  # float32 weights


@pytest.fixture(scope="module")
def baked(character, tmp_path_factory):
    from pxr import UsdGeom

    head, skin, joints, _ = character
    folder = tmp_path_factory.mktemp("skel")
    shapes = {"jawOpen": np.zeros((head.n_vertices, 3))}
    shapes["jawOpen"][head.vertices[:, 2] < -0.6] = (0.0, 0.0, -0.05)
    stage, paths = head_stage(head)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    bake_usd(stage, head, paths, shapes, joints=joints, skin=skin)
    stage.GetRootLayer().Export(str(folder / "skel.usda"))
    bake_gltf(head, shapes, folder / "skel.glb", skin=skin, joints=joints.positions())
    return folder


def test_usd_binding_is_valid_and_skins(baked, character):
    from pxr import Usd, UsdGeom, UsdSkel

    head, skin, joints, _ = character
    report = validate_usd(baked / "skel.usda")
    assert report.ok, report.problems
    stage = Usd.Stage.Open(str(baked / "skel.usda"))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Head"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    eye = cache.GetSkinningQuery(stage.GetPrimAtPath("/Head/Geo/EyeL"))
    assert eye.IsRigidlyDeformed() and list(eye.GetJointIndicesPrimvar().Get()) == [EYE_LEFT]
    face = cache.GetSkinningQuery(stage.GetPrimAtPath("/Head/Geo/Skin"))
    assert not face.IsRigidlyDeformed() and face.GetNumInfluencesPerComponent() == 2
    pts = UsdGeom.Mesh(stage.GetPrimAtPath("/Head/Geo/Skin")).GetPointsAttr().Get()
    assert len(face.GetJointIndicesPrimvar().Get()) == 2 * len(pts)


def _turn(path: Path, bone: str, out: Path) -> dict:
    require_tool(BPY, "Blender (bpy venv)")
    run = subprocess.run([str(BPY), str(PROBE), str(path), str(out), bone, "25"], capture_output=True, text=True,
                         timeout=600, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(out.read_text())


@pytest.mark.consumer
@pytest.mark.parametrize("kind", ["usda", "glb"])
def test_blender_bones_move_the_expected_vertices(baked, character, kind, tmp_path):
    head, skin, _, jaw_w = character
    tree = cKDTree(head.vertices)

    def moved(result):
        """Our vertex index -> how far Blender moved it, over every mesh object."""
        out = np.full(head.n_vertices, np.nan)
        for obj in result["objects"].values():
            rest, posed = np.asarray(obj["rest"]), np.asarray(obj["posed"])
            dist, index = tree.query(rest)
            assert dist.max() < 1e-5  # Blender's world is our file space (Z up, metres)
            out[index] = np.linalg.norm(posed - rest, axis=1)
        assert not np.isnan(out).any()
        return out

    vm = head.vertex_mesh
    tol = 1e-5
    eye = moved(_turn(baked / f"skel.{kind}", "eye_L", tmp_path / "eye.json"))
    # the left eyeball and only it (a turn leaves the points on its axis in place)
    assert eye[vm == 2].max() > 0.02 and np.mean(eye[vm == 2] > 1e-3) > 0.8 and np.all(eye[vm != 2] < tol)
    jaw = moved(_turn(baked / f"skel.{kind}", "jaw", tmp_path / "jaw.json"))
    bound = skin.moving(JAW)
    assert np.all(jaw[~bound] < tol) and np.mean(jaw[jaw_w > 0.05] > 1e-4) > 0.95
    # linear blend skinning: the farther down the chin (the larger the weight), the larger the move
    full, half = jaw_w >= 0.99, (jaw_w >= 0.4) & (jaw_w <= 0.6)
    assert full.sum() > 10 and half.sum() >= 4
    assert np.median(jaw[full]) > 1.5 * np.median(jaw[half])
    assert np.all(jaw[vm != 0] < tol)  # eyeballs stay with the head
    whole = moved(_turn(baked / f"skel.{kind}", "head", tmp_path / "head.json"))
    assert np.mean(whole[vm == 0] > 1e-4) > 0.95
    assert np.all(whole[vm != 0] > 1e-4)  # the head joint carries the whole character, eyeballs too
