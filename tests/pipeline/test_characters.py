"""``usdautorig rig`` on a whole character: only the head moves, the body is kept, both outputs agree on size; refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from characters import makehuman_character, makehuman_neck, read_obj_groups, usd_moved_points, write_objects
from usd_autorig.cli import main


def _accessor(g, blob, index):
    """(count, 3) float32 of a VEC3 accessor, dense or sparse (zeros where a sparse one says nothing)."""
    acc = g.accessors[index]
    out = np.zeros((acc.count, 3), np.float32)
    if acc.bufferView is not None:
        view = g.bufferViews[acc.bufferView]
        out[:] = np.frombuffer(blob, np.float32, acc.count * 3, (view.byteOffset or 0) + (acc.byteOffset or 0)).reshape(-1, 3)
    if acc.sparse is not None:
        iv, vv = g.bufferViews[acc.sparse.indices.bufferView], g.bufferViews[acc.sparse.values.bufferView]
        dtype = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[acc.sparse.indices.componentType]
        idx = np.frombuffer(blob, dtype, acc.sparse.count, (iv.byteOffset or 0) + (acc.sparse.indices.byteOffset or 0))
        val = np.frombuffer(blob, np.float32, acc.sparse.count * 3,
                            (vv.byteOffset or 0) + (acc.sparse.values.byteOffset or 0)).reshape(-1, 3)
        out[idx] = val
    return out


def _glb_lowest_moved(path):
    """The lowest height (+Y, metres) of any glb vertex a morph target moves, and the glb's size in metres."""
    import pygltflib
    import trimesh

    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    lowest = np.inf
    for mesh in g.meshes:
        for prim in mesh.primitives:
            pos = _accessor(g, blob, prim.attributes.POSITION)
            for target in prim.targets or []:
                moved = np.linalg.norm(_accessor(g, blob, target["POSITION"]), axis=1) > 0
                lowest = min(lowest, float(pos[moved, 1].min(initial=np.inf)))
    scene = trimesh.load(path, force="scene")
    return lowest, float(np.linalg.norm(np.ptp(scene.bounds, axis=0)))


def test_makehuman_body_rigs_whole_and_only_its_head_moves(shared_data, tmp_path):
    base = shared_data / "heads" / "makehuman" / "base_hm08.obj"
    src, below = makehuman_character(base, tmp_path / "character.obj", "eyes")
    usd, glb, rep = tmp_path / "rig.usdc", tmp_path / "rig.glb", tmp_path / "report.json"
    assert main(["-q", "rig", str(src), "-o", str(usd), "--gltf", str(glb), "--report", str(rep)]) == 0
    report = json.loads(rep.read_text())
    assert report["character"]["head_found_by"].startswith("top of +Y")
    assert report["units"] == {"meters_per_unit": 0.1, "source": "guess", "name": "dm",
                               "eye_distance_m": pytest.approx(0.082, abs=0.01)}
    assert any("guessed dm" in w for w in report["warnings"])
    moved, counts, usd_size = usd_moved_points(usd)
    # the body and every other mesh kept: all points, in the source's order and count
    assert sum(counts) == report["head"]["points"] == 14136 and len(counts) == report["head"]["meshes"]
    assert moved, "no shape moves anything"
    assert not moved & set(below.tolist())
    # the glb: same physical size, and its morph targets move nothing below the neck either
    lowest, glb_size = _glb_lowest_moved(glb)
    assert usd_size == pytest.approx(glb_size, rel=1e-6)
    assert 1.5 < usd_size < 2.5  # a 1.7 m tall adult in decimetres, read as such
    assert lowest > makehuman_neck(read_obj_groups(base)[0]) * report["units"]["meters_per_unit"]  # glb: metres


def test_faceless_long_object_exits_3_saying_the_score_and_views(tmp_path, capsys):
    import trimesh

    pole = trimesh.creation.capsule(height=8.0, radius=0.5, count=[16, 16])
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.9)
    src = write_objects(tmp_path / "pole.obj", [
        ("pole", np.asarray(pole.vertices)[:, [0, 2, 1]], [list(f[::-1]) for f in pole.faces], None),
        ("knob", np.asarray(ball.vertices) + [0, 5.0, 0], [list(f) for f in ball.faces], None)])
    out = tmp_path / "out"
    out.mkdir()
    code = main(["-q", "rig", str(src), "-o", str(out / "r.usda"), "--gltf", str(out / "r.glb"),
                 "--report", str(out / "r.json")])
    err = capsys.readouterr().err
    assert code == 3
    assert "no face found" in err and "best face score" in err and "views" in err and "head regions" in err
    # no rig written; the report, asked for, holds the failure
    assert [p.name for p in out.iterdir()] == ["r.json"]
    failure = json.loads((out / "r.json").read_text())
    assert failure["ok"] is False and failure["exit_code"] == 3 and "best face score" in failure["error"]


def test_bad_units_option_is_a_usage_error(tmp_path, capsys):
    src = write_objects(tmp_path / "tri.obj", [("t", np.eye(3), [[0, 1, 2]], None)])
    with pytest.raises(SystemExit) as exited:
        main(["-q", "rig", str(src), "-o", str(tmp_path / "r.usda"), "--units", "furlong"])
    assert exited.value.code == 2
    assert not (tmp_path / "r.usda").exists()
