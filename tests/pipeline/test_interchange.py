"""Production interchange on the bundled sample: profiles (ARKit checker), a skeleton that drives, names, mouth bag, UVs."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from _synth import require_tool
from usd_autorig.bake.emotion_clip import emotion_clip
from usd_autorig.bake.gltf import read_accessor
from usd_autorig.bake.validate import validate
from usd_autorig.cli import main
from usd_autorig.expressions.shape_names import EMOTIONS

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "samples" / "meshmonk_face" / "face.ply"
CHECKER = ROOT / ".tools" / "usdcheck-venv" / "bin" / "python"
PROBE = ROOT / "tests" / "bake" / "consumers" / "arkit_probe.py"
SHAPES = "jawOpen,eyeBlinkLeft,emotions"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The sample rigged three ways: ARKit package (+ glb), game profile with the jaw joint, full profile."""
    folder = tmp_path_factory.mktemp("interchange")
    out = {}
    for name, ext, extra in (("arkit", ".usdz", ["--profile", "arkit"]),
                             ("game", ".usdc", ["--profile", "game", "--jaw", "joint"]),
                             ("full", ".usdc", [])):
        usd, glb, rep = folder / f"{name}{ext}", folder / f"{name}.glb", folder / f"{name}.json"
        assert main(["-q", "rig", str(SAMPLE), "-o", str(usd), "--gltf", str(glb), "--report", str(rep),
                     "--shapes", SHAPES, *extra]) == 0, name
        out[name] = (usd, glb, json.loads(rep.read_text()))
    return folder, out


def test_arkit_package_passes_the_compliance_checker(runs):
    folder, out = runs
    usd, glb, report = out["arkit"]
    require_tool(CHECKER, "usd-core with UsdUtils.ComplianceChecker (.tools/usdcheck-venv)")
    run = subprocess.run([str(CHECKER), str(PROBE), str(usd)], capture_output=True, text=True, timeout=600, check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(run.stdout)
    assert result["failed"] == [] and result["errors"] == [], result
    # the rig prims are beside it, and the sidecar composes the whole rig again
    sidecar = folder / "arkit_rig.usda"
    assert report["outputs"]["rig_layer"] == str(sidecar) and sidecar.is_file()
    for path in (usd, sidecar, glb):
        r = validate(path)
        assert r.ok, (path, r.problems)
    from pxr import Usd, UsdSkel

    import usd_autorig  # noqa: F401

    alone = Usd.Stage.Open(str(usd))
    assert not [p for p in alone.Traverse() if p.GetTypeName().startswith("Autorig")]
    assert [p for p in alone.Traverse() if p.IsA(UsdSkel.Animation)]  # the emotion clip is kept
    whole = Usd.Stage.Open(str(sidecar))
    kinds = {p.GetTypeName() for p in whole.Traverse()}
    assert {"AutorigLandmarks", "AutorigSkull", "AutorigExpression"} <= kinds
    assert any(p.HasAPI("AutorigRigAPI") for p in whole.Traverse())


def test_checker_finds_the_rig_prims_of_a_full_package(runs, tmp_path):
    # the checker is not blind: the same head packaged with the full profile fails it, one failure per rig prim
    require_tool(CHECKER, "usd-core with UsdUtils.ComplianceChecker (.tools/usdcheck-venv)")
    usd = tmp_path / "full.usdz"
    assert main(["-q", "rig", str(SAMPLE), "-o", str(usd), "--shapes", "jawOpen"]) == 0
    run = subprocess.run([str(CHECKER), str(PROBE), str(usd)], capture_output=True, text=True, timeout=600, check=False)
    failed = json.loads(run.stdout)["failed"]
    assert failed and all("Autorig" in f for f in failed)


def test_game_profile_has_no_rig_prims_and_binds_the_jaw(runs):
    from pxr import Usd

    import usd_autorig  # noqa: F401

    folder, out = runs
    usd, glb, report = out["game"]
    assert validate(usd).ok and validate(glb).ok
    assert report["outputs"]["rig_layer"] is None and not (folder / "game_rig.usda").exists()
    stage = Usd.Stage.Open(str(usd))
    assert not [p for p in stage.Traverse() if p.GetTypeName().startswith("Autorig")]
    assert report["skeleton"]["jaw"] == "joint" and report["skeleton"]["jaw_bound_vertices"] > 100
    assert out["full"][2]["skeleton"]["jaw"] == "blendshape" and out["full"][2]["skeleton"]["jaw_bound_vertices"] == 0
    assert "blendshape-only" in out["full"][2]["skeleton"]["note"]


def _skinned_points(stage, mesh_path, frame):
    """Points of a mesh as UsdSkel poses them at ``frame``: blendshapes, then skinning (skeleton space)."""
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    root = next(UsdSkel.Root(p) for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    (binding,) = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    skel_q = cache.GetSkelQuery(binding.GetSkeleton())
    time = Usd.TimeCode(frame)
    query = next(q for q in binding.GetSkinningTargets() if q.GetPrim().GetPath() == mesh_path)
    prim = query.GetPrim()
    points = Vt.Vec3fArray(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    weights = skel_q.GetAnimQuery().ComputeBlendShapeWeights(time)
    mesh_weights = query.GetBlendShapeMapper().Remap(weights)
    bsq = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim))
    sub_w, bs_idx, sub_idx = bsq.ComputeSubShapeWeights(mesh_weights)
    bsq.ComputeDeformedPoints(sub_w, bs_idx, sub_idx, bsq.ComputeBlendShapePointIndices(),
                              bsq.ComputeSubShapePointOffsets(), points)
    query.ComputeSkinnedPoints(skel_q.ComputeSkinningTransforms(time), points, time)
    return np.asarray(points, np.float64)


def test_jaw_joint_pose_plus_rebased_shape_is_the_solved_shape(runs):
    # UsdSkel's own evaluation at the surprise peak (surprise opens the jaw 6 degrees): in joint mode the jaw
    # joint turns and the rebased shape plays on top; the result is the blendshape-only rig's surprise
    from pxr import Usd

    import usd_autorig  # noqa: F401

    _, out = runs
    names = ["jawOpen", "eyeBlinkLeft", *EMOTIONS]
    (label,) = [lab for lab in emotion_clip(names, gaze=True).labels if lab[0] == "surprise"]
    peak = (label[1] + label[2]) // 2
    game = Usd.Stage.Open(str(out["game"][0]))
    full = Usd.Stage.Open(str(out["full"][0]))
    mesh = "/face/Geom/face"
    want = _skinned_points(full, mesh, peak)
    got = _skinned_points(game, mesh, peak)
    rest = _skinned_points(full, mesh, 0)
    moved = np.linalg.norm(want - rest, axis=1)
    size = float(np.ptp(rest, axis=0).max())
    assert moved.max() > 1e-3 * size  # surprise does move the face
    assert np.abs(got - want).max() < 1e-4 * size
    # and the joint really carries the jaw: the stored surprise offsets on the chin are smaller in joint mode
    from pxr import UsdSkel

    def offsets(stage):
        bs = UsdSkel.BlendShape(stage.GetPrimAtPath(f"{mesh}/surprise"))
        return np.abs(np.asarray(bs.GetOffsetsAttr().Get())).sum()

    assert offsets(game) < 0.8 * offsets(full)


def test_glb_names_skin_texture_and_mouth_bag(runs):
    _, out = runs
    usd, glb, report = out["full"]
    g = pygltflib.GLTF2().load(str(glb))
    assert [m.name for m in g.meshes] == ["face", "MouthBag"]
    assert {n.name for n in g.nodes if n.mesh is not None} == {"face", "MouthBag"}
    assert [n.name for n in g.nodes if n.mesh is None][1:] == ["head", "jaw", "eye_L", "eye_R"]
    (skin,) = g.skins
    face = g.meshes[0].primitives[0]
    assert face.attributes.JOINTS_0 is not None and face.attributes.WEIGHTS_0 is not None
    weights = read_accessor(g, face.attributes.WEIGHTS_0)
    assert np.allclose(weights.sum(axis=1), 1.0, atol=1e-6)
    # the grey scan reaches the viewer as a texture (UV atlas), not as vertex colours alone
    assert face.attributes.TEXCOORD_0 is not None and face.attributes.COLOR_0 is None
    assert g.materials[face.material].pbrMetallicRoughness.baseColorTexture is not None
    assert report["head"]["textures_from_vertex_colors"] == ["face"]
    # the mouth bag: dark, behind the lips, its lower half moved by jawOpen
    bag = g.meshes[1].primitives[0]
    colors = read_accessor(g, bag.attributes.COLOR_0)
    assert colors[:, :3].max() < 0.1
    names = g.meshes[1].extras["targetNames"]
    jaw = read_accessor(g, bag.targets[names.index("jawOpen")]["POSITION"])
    assert np.linalg.norm(jaw, axis=1).max() > 0
    assert report["skeleton"]["mouth_bag"].startswith("added")


def test_no_mouth_bag_switch(tmp_path):
    glb = tmp_path / "r.glb"
    assert main(["-q", "rig", str(SAMPLE), "-o", str(tmp_path / "r.usdc"), "--gltf", str(glb), "--shapes", "jawOpen",
                 "--no-mouth-bag"]) == 0
    assert [m.name for m in pygltflib.GLTF2().load(str(glb)).meshes] == ["face"]
