"""Tests of usd_autorig.landmarks.stage: 37 + 478 landmarks on real heads, any orientation, no-face errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import usd_autorig  # noqa: F401  (registers the schema)
from usd_autorig.errors import NoFaceError
from usd_autorig.head import Head
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.scheme import GAO37, GROUPS, NAMES, landmark_index
from usd_autorig.landmarks.stage import detect_landmarks


def transformed(head: Head, matrix: np.ndarray) -> Head:
    """A copy of ``head`` whose file space is moved by a 4x4 similarity ``matrix``."""
    verts = head.vertices @ matrix[:3, :3].T + matrix[:3, 3]
    meshes = tuple(dataclasses.replace(m, transform=matrix @ m.transform) for m in head.meshes)
    return dataclasses.replace(head, vertices=verts, meshes=meshes)


def similarity(yaw=0.0, pitch=0.0, roll=0.0, scale=1.0, shift=(0.0, 0.0, 0.0)) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("yxz", [yaw, pitch, roll], degrees=True).as_matrix() * scale
    m[:3, 3] = shift
    return m


@pytest.fixture(scope="module")
def loaded(heads):
    from usd_autorig.io.load import load

    return {name: load(path) for name, path in heads.items()}


@pytest.fixture(scope="module")
def found(loaded) -> dict[str, Landmarks]:
    return {name: detect_landmarks(head) for name, head in loaded.items()}


def test_table_is_consistent():
    assert len(GAO37) == 37 and len(set(NAMES)) == 37
    assert sum(d.name.startswith("FP") for d in GAO37) == 22
    assert {d.group for d in GAO37} == set(GROUPS)
    for d in GAO37:
        mirror = GAO37[landmark_index(d.mirror)]
        assert mirror.mirror == d.name
        assert mirror.curvature == d.curvature and mirror.group == d.group
        assert 0 <= d.mediapipe < 478
    assert NAMES[landmark_index("FP07_mouth_corner_right")] == "FP07_mouth_corner_right"
    assert GAO37[landmark_index("CP08_menton")].mediapipe == 152


@pytest.mark.parametrize("name", ["ict_facekit", "lee_perry_smith", "makehuman", "meshmonk_template"])
def test_plausible_on_every_source(found, loaded, name):
    lm = found[name]
    head = loaded[name]
    assert lm.names == NAMES
    assert lm.points.shape == (37, 3) and lm.points.dtype == np.float64
    assert np.isfinite(lm.points).all()
    assert lm.dense.shape == (478, 3)
    assert np.isfinite(lm.dense).all(axis=1).sum() >= 470
    # anchors reproduce the points on Head.faces
    tri = head.vertices[head.faces[lm.face_index]]
    assert np.allclose(np.einsum("nij,ni->nj", tri, lm.barycentric), lm.points, atol=1e-9 * lm.frame().scale + 1e-12)
    assert np.allclose(lm.barycentric.sum(axis=1), 1.0)
    ok = lm.dense_face_index >= 0
    dtri = head.vertices[head.faces[lm.dense_face_index[ok]]]
    assert np.allclose(np.einsum("nij,ni->nj", dtri, lm.dense_barycentric[ok]), lm.dense[ok])
    frame = lm.frame()
    assert np.allclose(frame.axes @ frame.axes.T, np.eye(3), atol=1e-9)
    # no ray slipped through an eye socket, the mouth or a neck cut onto the far side of the head
    depth = frame.to_face(lm.dense[ok])[:, 2]
    assert depth.min() > -1.0, depth.min()
    assert (lm.dense_confidence[ok] > 0).all()
    local = frame.to_face(lm.points)
    p = dict(zip(NAMES, local))
    # eye corners above mouth corners, nose tip frontmost of the inner face
    for eye, mouth in (("FP11_eye_outer_corner_right", "FP07_mouth_corner_right"),
                       ("FP12_eye_outer_corner_left", "FP08_mouth_corner_left")):
        assert p[eye][1] > p[mouth][1] + 0.3
    inner = [n for n in NAMES if n.startswith("FP") and n != "FP04_nose_tip"]
    assert p["FP04_nose_tip"][2] > max(p[n][2] for n in inner)
    # subject's left is +x
    for d in GAO37:
        if d.mirror != d.name and "_left" in d.name:
            assert p[d.name][0] > p[d.mirror][0]
    # mirror consistency: reflecting x maps each point near its mirror
    mirrored = local * np.array([-1.0, 1.0, 1.0])
    err = [np.linalg.norm(mirrored[i] - local[landmark_index(d.mirror)]) for i, d in enumerate(GAO37)]
    err = np.array(err)
    feature = np.array([d.name.startswith("FP") for d in GAO37])
    assert np.median(err) < 0.12 and err[feature].max() < 0.3 and err.max() < 0.7, err
    assert 0.0 < lm.score <= 1.0
    assert lm.view_method in ("stored", "axes", "sphere")
    assert np.isclose(np.linalg.norm(lm.view_direction), 1.0)
    assert len(lm.blendshapes) == 52
    assert lm.face_transform.shape == (4, 4)


def _ict_truth(path):
    data = json.loads(path.with_suffix(".json").read_text())
    return np.asarray(data["landmarks_multipie68_xyz"], dtype=np.float64)


#: Multi-PIE 68 index of the matching paper landmarks (eye corners, nose tip, mouth corners, chin)
MATCHING = {
    "FP11_eye_outer_corner_right": 36,
    "FP09_eye_inner_corner_right": 39,
    "FP10_eye_inner_corner_left": 42,
    "FP12_eye_outer_corner_left": 45,
    "FP04_nose_tip": 30,
    "FP07_mouth_corner_right": 48,
    "FP08_mouth_corner_left": 54,
    "CP08_menton": 8,
}


def test_ict_close_to_ground_truth(found, heads):
    lm = found["ict_facekit"]
    truth = _ict_truth(heads["ict_facekit"])
    iod = np.linalg.norm(truth[36] - truth[45])
    err = np.array([np.linalg.norm(lm[n] - truth[k]) for n, k in MATCHING.items()]) / iod
    assert err.mean() < 0.05, err
    assert err.max() < 0.12, err


def test_rotated_rescaled_copy_gives_the_same_landmarks(found, loaded):
    head = loaded["ict_facekit"]
    m = similarity(yaw=140.0, pitch=20.0, roll=-10.0, scale=0.013, shift=(3.0, -1.0, 0.5))
    moved = detect_landmarks(transformed(head, m))
    back = (moved.points - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
    ref = found["ict_facekit"]
    scale = ref.frame().scale
    err = np.linalg.norm(back - ref.points, axis=1) / scale
    assert np.median(err) < 0.04, err
    assert moved.view_method != "stored"


def test_z_up_copy(loaded, found):
    head = loaded["makehuman"]
    m = np.eye(4)
    m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # +Y up, +Z forward -> +Z up, -Y forward
    moved = detect_landmarks(dataclasses.replace(transformed(head, m), up_axis="Z"))
    assert moved.view_method == "stored"
    back = moved.points @ m[:3, :3]
    err = np.linalg.norm(back - found["makehuman"].points, axis=1) / found["makehuman"].frame().scale
    assert np.median(err) < 0.04


def _sphere_head(path="sphere.obj") -> Head:
    import trimesh

    from usd_autorig.head import SourceMesh

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    source = SourceMesh("mesh", v, np.full(len(f), 3, np.int32), f.ravel().astype(np.int32), np.eye(4), 0, 0)
    return Head(path, "obj", (source,), v, f, np.zeros(len(f), np.int32), np.arange(len(f), dtype=np.int64))


@pytest.mark.slow
def test_no_face_on_a_sphere():
    with pytest.raises(NoFaceError) as info:
        detect_landmarks(_sphere_head())
    text = str(info.value)
    assert "sphere.obj" in text and "no face found" in text and "views" in text
    assert info.value.exit_code == 3


def test_face_frame_round_trip(found):
    lm = found["makehuman"]
    f = lm.frame()
    pts = lm.points
    assert np.allclose(f.from_face(f.to_face(pts)), pts)
    m = f.matrix()
    local = f.to_face(pts)
    assert np.allclose((np.c_[local, np.ones(len(local))] @ m.T)[:, :3], pts)
    assert np.isclose(np.linalg.norm(lm["FP12_eye_outer_corner_left"] - lm["FP11_eye_outer_corner_right"]), f.scale)


def test_deterministic(loaded, found):
    again = detect_landmarks(loaded["makehuman"])
    ref = found["makehuman"]
    assert np.array_equal(again.points, ref.points)
    assert np.array_equal(again.face_index, ref.face_index)
    assert np.array_equal(np.nan_to_num(again.dense), np.nan_to_num(ref.dense))


def test_refinement_reports_and_stays_local(found):
    lm = found["ict_facekit"]
    assert 1 <= lm.refinement_iterations <= 3
    assert len(lm.refinement_moves) == lm.refinement_iterations
    scale = lm.frame().scale
    # outline points are never refined, and nothing jumps across the face
    assert lm.refinement_shift.max() < 0.25 * scale
    for key in ("scene", "search", "render", "detect", "cast", "curvature", "refine", "total"):
        assert key in lm.seconds


def test_author_usd_prims(found, loaded, tmp_path):
    from pxr import Usd, UsdGeom

    from usd_autorig.usd.anchors import SkinSpace
    from usd_autorig.usd.landmarks import author_landmarks

    lm = found["meshmonk_template"]
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Xform.Define(stage, "/Head")
    m = similarity(yaw=30.0, scale=2.0, shift=(1.0, 2.0, 3.0))
    gao, dense = author_landmarks(lm, stage, "/Head/Rig", SkinSpace(m))
    a, b = stage.GetPrimAtPath(gao), stage.GetPrimAtPath(dense)
    assert a.GetTypeName() == "AutorigLandmarks" and b.GetTypeName() == "AutorigLandmarks"
    assert a.GetAttribute("scheme").Get() == "gao37" and b.GetAttribute("scheme").Get() == "mediapipe478"
    assert list(a.GetAttribute("names").Get()) == list(NAMES)
    pts = np.array(a.GetAttribute("points").Get())
    assert np.allclose(pts, lm.points @ m[:3, :3].T + m[:3, 3], atol=1e-4 * np.abs(pts).max())
    assert list(a.GetAttribute("faceIndices").Get()) == [int(x) for x in lm.face_index]
    for prim, n in ((a, 37), (b, 478)):
        for attr in ("names", "points", "faceIndices", "barycentrics", "confidences"):
            assert len(prim.GetAttribute(attr).Get()) == n, attr
    conf = np.array(b.GetAttribute("confidences").Get())
    assert ((conf >= 0) & (conf <= 1)).all()


def _run_cli(argv):
    from usd_autorig.cli import main

    return main(argv)


def test_cli_outputs(heads, tmp_path):
    out_json, out_png, out_usd = tmp_path / "lm.json", tmp_path / "lm.png", tmp_path / "lm.usda"
    code = _run_cli(["landmarks", str(heads["makehuman"]), "-o", str(out_json), "--overlay", str(out_png),
                     "-o", str(out_usd), "--overlay-pixels", "512"])
    assert code == 0
    doc = json.loads(out_json.read_text())
    for key in ("named", "dense478", "face_index", "barycentric", "view", "refinement", "seconds"):
        assert key in doc
    assert list(doc["named"]) == list(NAMES) and all(len(v) == 3 for v in doc["named"].values())
    assert len(doc["dense478"]) == 478
    assert set(doc["view"]) >= {"direction", "up", "method"}
    assert {"iterations", "moves"} <= set(doc["refinement"])
    from PIL import Image

    with Image.open(out_png) as im:
        assert im.format == "PNG" and im.size == (512, 512)
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out_usd))
    assert stage.GetDefaultPrim()
    assert UsdGeom.GetStageUpAxis(stage) in ("Y", "Z") and UsdGeom.GetStageMetersPerUnit(stage) > 0
    prims = [p for p in stage.Traverse() if p.GetTypeName() == "AutorigLandmarks"]
    assert sorted(p.GetAttribute("scheme").Get() for p in prims) == ["gao37", "mediapipe478"]
    rigged = [p for p in stage.Traverse() if p.HasAPI("AutorigRigAPI")] if hasattr(Usd.Prim, "HasAPI") else []
    assert rigged and len(rigged[0].GetRelationship("autorig:landmarks").GetTargets()) == 2


def test_cli_no_face_exit_code_and_no_output(tmp_path):
    import trimesh

    obj = tmp_path / "ball.obj"
    trimesh.creation.icosphere(subdivisions=3).export(obj)
    out = tmp_path / "ball.json"
    code = _run_cli(["landmarks", str(obj), "-o", str(out), "--overlay", str(tmp_path / "b.png"), "--no-search"])
    assert code == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.obj"]


def test_no_face_on_a_cube_without_search():
    import trimesh

    from usd_autorig.head import SourceMesh

    m = trimesh.creation.box((1.0, 2.0, 0.5))
    v, f = np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
    src = SourceMesh("mesh", v, np.full(len(f), 3, np.int32), f.ravel().astype(np.int32), np.eye(4), 0, 0)
    head = Head("box.ply", "ply", (src,), v, f, np.zeros(len(f), np.int32), np.arange(len(f), dtype=np.int64))
    with pytest.raises(NoFaceError, match=r"box\.ply: no face found \(best face score [0-9.]+ over 1 views"):
        detect_landmarks(head, search=False)


def test_clutter_scene_lands_on_the_face(loaded):
    import trimesh

    from usd_autorig.head import SourceMesh

    head = loaded["ict_facekit"]
    size = float(np.linalg.norm(np.ptp(head.vertices, axis=0)))
    centre = head.vertices.mean(axis=0)
    ball = trimesh.creation.icosphere(3, radius=0.35 * size)
    ball.apply_translation(centre + [0.9 * size, 0.0, 0.2 * size])
    box = trimesh.creation.box([0.5 * size] * 3)
    box.apply_translation(centre + [-0.9 * size, -0.3 * size, 0.0])
    extra = trimesh.util.concatenate([ball, box])
    v = np.vstack([head.vertices, extra.vertices])
    f = np.vstack([head.faces, extra.faces + head.n_vertices])
    src = SourceMesh("scene", v, np.full(len(f), 3, np.int32), f.ravel().astype(np.int32), np.eye(4), 0, 0)
    scene = Head("scene.obj", "obj", (src,), v, f, np.zeros(len(f), np.int32), np.arange(len(f), dtype=np.int64))
    lm = detect_landmarks(scene)
    assert (lm.face_index < head.n_faces).all()
    ok = lm.dense_face_index >= 0
    assert (lm.dense_face_index[ok] < head.n_faces).mean() > 0.99
