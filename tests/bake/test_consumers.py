"""Real consumers read our files: Blender (glb and USD) and tinygltf (glb).

Blender runs from its own venv (``.tools/bpy-venv``, bpy needs numpy < 2) on
``tests/bake/consumers/blender_probe.py``; tinygltf is a small C++ program
(``tests/bake/consumers/tinygltf_probe.cpp``) compiled here. Install both with
``bash .ci/consumers.sh``; without them these tests skip, except under CI=true.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from _synth import bump_shapes, head_stage, require_tool, two_part_head
from usd_autorig.bake.gltf import bake_gltf, mesh_groups
from usd_autorig.bake.usd import bake_usd
from usd_autorig.expressions.shape_names import EMOTIONS

pytestmark = pytest.mark.consumer

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent / "consumers"
BPY = ROOT / ".tools" / "bpy-venv" / "bin" / "python"
SHAPES = ("jawOpen", "eyeBlinkLeft", "mouthSmileLeft") + EMOTIONS


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    head = two_part_head()
    shapes = bump_shapes(head, SHAPES)
    shapes["tongueOut"] = np.zeros_like(shapes["jawOpen"])
    folder = tmp_path_factory.mktemp("consumers")
    glb = bake_gltf(head, shapes, folder / "head.glb")
    stage, paths = head_stage(head)
    usd = bake_usd(stage, head, paths, shapes)
    stage.GetRootLayer().Export(str(folder / "head.usda"))
    return head, shapes, folder, glb, usd, paths


def glb_node_name(head) -> str:
    """The node name our glb gives a one-mesh head: its source node's last name."""
    ((source, _),) = mesh_groups(head)
    return [p for p in source.split("/") if p][-1]


def _blender(path: Path, out: Path) -> dict:
    require_tool(BPY, "Blender (bpy venv)")
    run = subprocess.run([str(BPY), str(HERE / "blender_probe.py"), str(path), str(out)],
                         capture_output=True, text=True, timeout=600, check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(out.read_text())


def _compare(basis, keys, expected_points, expected_deltas, tol):
    """Match Blender's vertices to ours by rest position; compare every key's deltas."""
    basis = np.asarray(basis)
    dist, index = cKDTree(expected_points).query(basis)
    assert dist.max() < tol
    for name, want in expected_deltas.items():
        got = np.asarray(keys[name]) - basis
        assert np.abs(got - want[index]).max() < tol, name


def test_blender_imports_glb(rig, tmp_path):
    head, shapes, folder, glb, _, _ = rig
    result = _blender(folder / "head.glb", tmp_path / "glb.json")
    # one object per source mesh, under its source name
    assert sorted(result["objects"]) == sorted(m.name for m in head.meshes)
    # glTF (+Y up) -> Blender (+Z up): (x, y, z) -> (x, -z, y), on the mesh data
    swap = lambda a: np.stack([a[:, 0], -a[:, 2], a[:, 1]], axis=1)  # noqa: E731
    diag = np.linalg.norm(np.ptp(head.vertices, axis=0))
    for m, s in zip(head.meshes, glb.source_points):
        obj = result["objects"][m.name]
        assert list(obj["keys"]) == list(shapes)
        assert obj["animated"]
        deltas = {n: swap(f[m.vertex_offset + s]) for n, f in shapes.items()}
        _compare(obj["basis"], obj["keys"], swap(head.vertices[m.vertex_offset + s]), deltas, 1e-5 * diag)
    assert any(a.startswith("emotions") for a in result["actions"])


def test_blender_imports_usd(rig, tmp_path):
    head, shapes, folder, _, usd, paths = rig
    result = _blender(folder / "head.usda", tmp_path / "usd.json")
    diag = np.linalg.norm(np.ptp(head.vertices, axis=0))
    for i, m in enumerate(head.meshes):
        obj = result["objects"][m.name]
        assert list(obj["keys"]) == list(shapes) and obj["animated"]
        local = {n: head.split_offsets(f)[i] for n, f in shapes.items()}
        _compare(obj["basis"], obj["keys"], m.points, local, 1e-5 * diag)


def test_tinygltf_reads_every_target(rig, tmp_path):
    head, shapes, folder, glb, _, _ = rig
    gxx = shutil.which("g++")
    require_tool(gxx, "g++")
    require_tool("/usr/include/tiny_gltf.h", "tinygltf (Debian libtinygltf-dev)")
    require_tool("/usr/include/nlohmann/json.hpp", "nlohmann-json3-dev (needed by tiny_gltf.h)")
    exe = tmp_path / "probe"
    build = subprocess.run([gxx, "-std=c++17", "-O1", str(HERE / "tinygltf_probe.cpp"), "-o", str(exe), "-ltinygltf"],
                           capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr[-2000:]
    run = subprocess.run([str(exe), str(folder / "head.glb")], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert len(report["meshes"]) == len(head.meshes)
    for mesh in report["meshes"]:
        assert mesh["names"] == list(shapes) and mesh["weights"] == len(shapes)
    assert report["animations"] == 1 and report["warnings"] == 0
    diag = np.linalg.norm(np.ptp(head.vertices, axis=0))
    prims = [p for mesh in report["meshes"] for p in mesh["primitives"]]
    for i, (m, prim) in enumerate(zip(head.meshes, prims)):
        assert len(prim["targets"]) == len(shapes)
        for name, got in zip(shapes, prim["targets"]):
            want = shapes[name][m.vertex_offset + glb.source_points[i]]
            assert np.abs(np.asarray(got).reshape(-1, 3) - want).max() < 1e-5 * diag, (i, name)


def test_blender_reads_a_real_textured_head(heads, tmp_path):
    from usd_autorig.io.load import load
    from usd_autorig.usd.asset import create_asset, save_asset

    head = load(heads["lee_perry_smith"])
    size = float(np.ptp(head.vertices[:, 0]))
    shapes = bump_shapes(head, ("jawOpen",) + EMOTIONS, radius=0.1 * size, amplitude=0.03 * size)
    glb = bake_gltf(head, shapes, tmp_path / "lps.glb")
    out = tmp_path / "lps.usda"
    asset = create_asset(head, out)
    bake_usd(asset.stage, head, [str(p) for p in asset.mesh_paths], shapes)
    save_asset(asset, out)
    diag = np.linalg.norm(np.ptp(head.vertices, axis=0))

    result = _blender(tmp_path / "lps.glb", tmp_path / "glb.json")
    (obj,) = result["objects"].values()
    assert [n for n in result["objects"]] == [glb_node_name(head)]
    assert list(obj["keys"]) == list(shapes) and obj["animated"]
    swap = lambda a: np.stack([a[:, 0], -a[:, 2], a[:, 1]], axis=1)  # noqa: E731
    pts = np.concatenate([head.vertices[m.vertex_offset + s] for m, s in zip(head.meshes, glb.source_points)])
    deltas = {n: swap(np.concatenate([f[m.vertex_offset + s] for m, s in zip(head.meshes, glb.source_points)]))
              for n, f in shapes.items()}
    _compare(obj["basis"], obj["keys"], swap(pts), deltas, 1e-5 * diag)

    result = _blender(out, tmp_path / "usd.json")
    for i, (m, path) in enumerate(zip(head.meshes, asset.mesh_paths)):
        obj = result["objects"][str(path).rsplit("/", 1)[-1]]
        assert list(obj["keys"]) == list(shapes) and obj["animated"]
        local = {n: head.split_offsets(f)[i] for n, f in shapes.items()}
        _compare(obj["basis"], obj["keys"], m.points, local, 1e-5 * diag)
