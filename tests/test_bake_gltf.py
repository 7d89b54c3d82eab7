"""Tests for usd_autorig.bake_gltf."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest
from _synth import bump_shapes, two_part_head

from usd_autorig.bake_gltf import bake_gltf, gltf_vertices, read_accessor
from usd_autorig.names import EMOTIONS

SHAPES = ("jawOpen", "eyeBlinkLeft") + EMOTIONS


@pytest.fixture(scope="module")
def head():
    return two_part_head()


@pytest.fixture(scope="module")
def shapes(head):
    s = bump_shapes(head, SHAPES)
    s["tongueOut"] = np.zeros_like(s["jawOpen"])
    s["everywhere"] = np.tile([0.0, 0.01, 0.0], (head.n_vertices, 1))
    return s


@pytest.fixture(scope="module")
def baked(head, shapes, tmp_path_factory):
    path = tmp_path_factory.mktemp("glb") / "head.glb"
    result = bake_gltf(head, shapes, path)
    return path, result, pygltflib.GLTF2().load(str(path))


def test_seams_split_and_map_back(head):
    m = head.meshes[0]
    src, uv_index, corner_vertex = gltf_vertices(m)
    assert len(src) > m.n_points  # the sphere's seam column and poles are split
    assert set(src) == set(range(m.n_points)) and np.all(np.diff(src) >= 0)
    # every corner's glTF vertex is its point with its UV
    assert np.array_equal(src[corner_vertex], m.face_vertex_indices)
    assert np.array_equal(uv_index[corner_vertex], m.uv_indices)
    grid = head.meshes[1]  # no seams: source order kept
    src, _, _ = gltf_vertices(grid)
    assert np.array_equal(src, np.arange(grid.n_points))


def test_targets_names_weights(baked, shapes):
    _, r, g = baked
    mesh = g.meshes[0]
    assert mesh.extras["targetNames"] == list(shapes) == list(r.names)
    assert mesh.weights == [0.0] * len(shapes)
    assert len(mesh.primitives) == 2
    for prim in mesh.primitives:
        assert len(prim.targets) == len(shapes)
        assert all(set(t) == {"POSITION", "NORMAL"} for t in prim.targets)


def test_deltas_round_trip(baked, head, shapes):
    _, r, g = baked
    diag = np.linalg.norm(np.ptp(head.vertices, axis=0))
    for i, (prim, m) in enumerate(zip(g.meshes[0].primitives, head.meshes)):
        src = r.source_points[i]
        base = read_accessor(g, prim.attributes.POSITION)
        assert np.allclose(base, head.vertices[m.vertex_offset + src], atol=1e-6 * diag)
        normals = read_accessor(g, prim.attributes.NORMAL)
        assert np.allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-5)
        for j, name in enumerate(shapes):
            got = read_accessor(g, prim.targets[j]["POSITION"])
            want = shapes[name][m.vertex_offset + src]
            assert np.abs(got - want).max() < 1e-5 * diag, (i, name)
            acc = g.accessors[prim.targets[j]["POSITION"]]
            assert acc.min == [float(x) for x in got.min(axis=0)] and acc.max == [float(x) for x in got.max(axis=0)]


def test_sparse_empty_and_dense_targets(baked, shapes):
    _, r, g = baked
    prim = g.meshes[0].primitives[0]
    names = list(shapes)
    jaw = g.accessors[prim.targets[names.index("jawOpen")]["POSITION"]]
    assert jaw.sparse is not None and jaw.bufferView is None and 0 < jaw.sparse.count < jaw.count
    normal = g.accessors[prim.targets[names.index("jawOpen")]["NORMAL"]]
    assert normal.sparse.indices.bufferView == jaw.sparse.indices.bufferView  # shared indices
    empty = g.accessors[prim.targets[names.index("tongueOut")]["POSITION"]]
    assert empty.bufferView is None and empty.sparse is None and empty.min == [0.0, 0.0, 0.0]
    dense = g.accessors[prim.targets[names.index("everywhere")]["POSITION"]]
    assert dense.bufferView is not None and dense.sparse is None
    assert r.sparse_bytes < r.dense_bytes


def test_material_texture_uv(baked, head):
    _, _, g = baked
    prim = g.meshes[0].primitives[0]
    mat = g.materials[prim.material]
    assert mat.pbrMetallicRoughness.baseColorTexture is not None
    assert len(g.images) == 1 and g.images[0].mimeType == "image/png"
    uv = read_accessor(g, prim.attributes.TEXCOORD_0)
    assert uv.min() >= 0 and uv.max() <= 1
    # glTF v runs down the image: the north pole row (USD v = 1) has glTF v = 0
    assert np.isclose(uv[:, 1].min(), 0.0)


def test_animation_plays_emotions(baked, shapes):
    _, r, g = baked
    (anim,) = g.animations
    ch = anim.channels[0]
    assert ch.target.path == "weights" and g.nodes[ch.target.node].mesh == 0
    times = read_accessor(g, anim.samplers[0].input)[:, 0]
    values = read_accessor(g, anim.samplers[0].output).reshape(len(times), len(shapes))
    assert np.all(np.diff(times) > 0)
    names = list(shapes)
    for emotion, a, b in r.clip.labels:
        col = values[a : b + 1, names.index(emotion)]
        assert col.max() == pytest.approx(1.0)
    assert np.all(values[:, names.index("jawOpen")] == 0)


def test_deterministic_bytes(head, shapes):
    assert bake_gltf(head, shapes).glb == bake_gltf(head, shapes).glb


def test_root_node_converts_units_and_up_axis(head, shapes):
    from _synth import make_head

    parts = [(m.name, m.points, m.face_vertex_counts, m.face_vertex_indices, m.uv, m.uv_indices, m.transform, None)
             for m in head.meshes]
    zup = make_head(parts, up_axis="Z", meters_per_unit=0.01)
    g = pygltflib.GLTF2().load_from_bytes(bake_gltf(zup, {"jawOpen": shapes["jawOpen"]}).glb)
    root = g.nodes[g.scenes[0].nodes[0]]
    assert np.allclose(root.rotation, [-np.sqrt(0.5), 0, 0, np.sqrt(0.5)]) and root.scale == [0.01] * 3
