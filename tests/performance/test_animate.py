"""``usdautorig animate``: a take onto the rig as a SkelAnimation and a glb, read back by USD and Blender."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_takes import ROTATIONS, pascal, timecodes, write_csv

from _synth import require_tool
from usd_autorig.cli import main
from usd_autorig.expressions.shape_names import ARKIT_52
from usd_autorig.performance.animate import animate

ROOT = Path(__file__).resolve().parents[2]
BPY = ROOT / ".tools" / "bpy-venv" / "bin" / "python"
PROBE = Path(__file__).resolve().parent / "consumers" / "blender_anim_probe.py"


@pytest.fixture(scope="module")
def take_csv(tmp_path_factory):
    rng = np.random.default_rng(3)
    n, fps = 48, 30
    w = np.round(rng.random((n, 52)), 6)
    r = np.round(rng.normal(0, 0.15, (n, 9)), 6)
    folder = tmp_path_factory.mktemp("take")
    path = write_csv(folder / "take.csv", [pascal(a) for a in ARKIT_52] + list(ROTATIONS), np.c_[w, r],
                     timecodes(n, fps, first=95, hours=9))
    return path, w, r, fps


def _anim_query(path: Path):
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(path))
    root = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
    binding = cache.ComputeSkelBindings(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
    skel_query = cache.GetSkelQuery(binding[0].GetSkeleton())
    return stage, skel_query, skel_query.GetAnimQuery()


def test_csv_take_round_trips_exactly(sample_rig, take_csv, tmp_path):
    path, w, r, fps = take_csv
    out = tmp_path / "anim.usdc"
    result = animate(sample_rig["usd"], path, out)
    stage, skel_query, query = _anim_query(out)
    start = 9 * 3600 * fps + 95
    assert stage.GetTimeCodesPerSecond() == fps and stage.GetFramesPerSecond() == fps
    assert stage.GetStartTimeCode() == start and stage.GetEndTimeCode() == start + len(w) - 1
    assert str(query.GetPrim().GetPath()).endswith("/Skel/Performance")
    order = [str(n) for n in query.GetBlendShapeOrder()]
    rig_names = set(result.animation.names)
    assert set(order) == rig_names and rig_names < set(ARKIT_52)
    cols = [ARKIT_52.index(n) for n in order]
    for f in range(len(w)):
        got = np.asarray(query.ComputeBlendShapeWeights(start + f))
        np.testing.assert_array_equal(got, w[f, cols].astype(np.float32))
    # the meshes' own shapes are driven through the binding
    assert "jawOpen" in order and result.animation.ignored  # the take has shapes the rig lacks


def test_head_and_eye_rotations_become_joint_rotations(sample_rig, take_csv, tmp_path):
    from scipy.spatial.transform import Rotation

    path, w, r, fps = take_csv
    out = tmp_path / "anim.usda"
    animate(sample_rig["usd"], path, out)
    stage, skel_query, query = _anim_query(out)
    joints = [str(j) for j in query.GetJointOrder()]
    assert joints == ["head", "head/eye_L", "head/eye_R"]
    start = stage.GetStartTimeCode()
    rest = np.array([np.array(m) for m in skel_query.GetSkeleton().GetRestTransformsAttr().Get()])
    for f in (0, 7, len(w) - 1):
        local = np.array([np.array(m) for m in query.ComputeJointLocalTransforms(start + f)])
        head = local[0]
        # translations stay the rest pose; the rotation angle is the take's
        np.testing.assert_allclose(head[3, :3], rest[0][3, :3], atol=1e-4)
        angle = Rotation.from_matrix(head[:3, :3].T).magnitude()
        want = Rotation.from_euler("YXZ", r[f, 0:3]).magnitude()
        assert abs(angle - want) < 1e-4
        eye = Rotation.from_matrix(local[1][:3, :3].T).magnitude()
        assert abs(eye - Rotation.from_euler("YXZ", r[f, 3:6]).magnitude()) < 1e-4


def test_same_take_same_bytes_and_outputs_checked_first(sample_rig, take_csv, tmp_path, capsys):
    path, *_ = take_csv
    a, b = tmp_path / "a.usdc", tmp_path / "b.usdc"
    assert main(["animate", str(sample_rig["usd"]), str(path), "-o", str(a)]) == 0
    assert main(["animate", str(sample_rig["usd"]), str(path), "-o", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    # an output that would replace an input, a bad suffix, an unwritable folder: exit 4, nothing written
    assert main(["animate", str(sample_rig["usd"]), str(path), "-o", str(sample_rig["usd"])]) == 4
    assert main(["animate", str(sample_rig["usd"]), str(path), "-o", str(tmp_path / "x.txt")]) == 4
    assert main(["animate", str(sample_rig["usd"]), str(path), "-o", str(tmp_path / "no" / "x.usdc")]) == 4
    # a bad take or rig: exit 2, one line naming the file
    bad = tmp_path / "bad.csv"
    bad.write_text("Timecode,JawOpen\nnoon,0.1\n")
    capsys.readouterr()
    assert main(["animate", str(sample_rig["usd"]), str(bad), "-o", str(tmp_path / "c.usdc"), "--gltf",
                 str(tmp_path / "c.glb")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]
    assert main(["animate", str(path), str(path), "-o", str(tmp_path / "d.usdc")]) == 2
    assert not any((tmp_path / n).exists() for n in ("c.usdc", "c.glb", "d.usdc", "x.txt"))


def test_gltf_has_the_performance_clip_and_the_overlays(sample_rig, take_csv, tmp_path):
    import pygltflib

    from usd_autorig.bake.gltf import read_accessor

    path, w, r, fps = take_csv
    glb = tmp_path / "anim.glb"
    result = animate(sample_rig["usd"], path, tmp_path / "anim.usdc", gltf=glb)
    gltf = pygltflib.GLTF2.load_binary(str(glb))
    names = gltf.meshes[0].extras["targetNames"]
    assert [a.name for a in gltf.animations] == ["emotions", "performance"]
    perf = gltf.animations[1]
    times = read_accessor(gltf, perf.samplers[0].input)[:, 0]
    values = read_accessor(gltf, perf.samplers[0].output).reshape(len(times), len(names))
    np.testing.assert_allclose(times, np.arange(len(w)) / fps, atol=1e-6)
    col = names.index("jawOpen")
    np.testing.assert_allclose(values[:, col], w[:, ARKIT_52.index("jawOpen")], atol=1e-6)
    emotion = names.index("joy")
    assert np.all(values[:, emotion] == 0)  # the take does not drive emotions
    overlays = gltf.nodes[0].extras["autorig"]
    assert len(overlays["landmarks"]["names"]) == 37 and overlays["muscles"] and overlays["sphincters"]
    assert len(overlays["skull"]["faces"]) % 3 == 0 and overlays["view"]
    assert result.animation.n_frames == len(w)


def test_blender_plays_the_performance_on_the_shape_keys(sample_rig, take_csv, tmp_path):
    require_tool(BPY, "Blender (bpy venv)")
    path, w, r, fps = take_csv
    glb = tmp_path / "anim.glb"
    animate(sample_rig["usd"], path, tmp_path / "anim.usdc", gltf=glb)
    out = tmp_path / "blender.json"
    run = subprocess.run([str(BPY), str(PROBE), str(glb), str(out)], capture_output=True, text=True, timeout=900,
                         check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads(out.read_text())
    perf = next(v for k, v in report["actions"].items() if k.startswith("performance"))
    jaw = np.asarray(perf["values"]["jawOpen"])
    # Blender samples at its scene rate (its importer puts time 0 at frame 0); the take's frames are at 30 fps
    times = (np.arange(len(jaw)) + perf["frame_range"][0]) / report["fps"]
    want = np.interp(times, np.arange(len(w)) / fps, w[:, ARKIT_52.index("jawOpen")])
    assert len(jaw) > 10 and np.ptp(jaw) > 0.5
    np.testing.assert_allclose(jaw, want, atol=0.02)
    assert any(k.startswith("emotions") for k in report["actions"])
