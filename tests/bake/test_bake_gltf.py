"""Tests for usd_autorig.bake.gltf."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest

from _synth import bump_shapes, two_part_head
from usd_autorig.bake.gltf import bake_gltf, gltf_vertices, read_accessor
from usd_autorig.expressions.shape_names import EMOTIONS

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


def _primitives(g):
    return [p for mesh in g.meshes for p in mesh.primitives]


def test_targets_names_weights(baked, shapes):
    _, r, g = baked
    # one glTF mesh per source mesh, named as in the source, each in its own node
    assert [m.name for m in g.meshes] == ["Skin", "Patch"]
    assert [n.name for n in g.nodes if n.mesh is not None] == ["Skin", "Patch"]
    for mesh in g.meshes:
        assert mesh.extras["targetNames"] == list(shapes) == list(r.names)
        assert mesh.weights == [0.0] * len(shapes)
        assert len(mesh.primitives) == 1
        for prim in mesh.primitives:
            assert len(prim.targets) == len(shapes)
            assert all(set(t) == {"POSITION", "NORMAL"} for t in prim.targets)


def test_deltas_round_trip(baked, head, shapes):
    _, r, g = baked
    diag = np.linalg.norm(np.ptp(head.vertices, axis=0))
    for i, (prim, m) in enumerate(zip(_primitives(g), head.meshes)):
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
    assert [(ch.target.path, g.nodes[ch.target.node].mesh) for ch in anim.channels] == [("weights", 0), ("weights", 1)]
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


def _single(points, counts, idx, xf, uv=None, uvi=None, colors=None):
    from _synth import make_head

    head = make_head([("Part", points, counts, idx, uv if uv is not None else np.zeros((1, 2)),
                       uvi if uvi is not None else np.zeros(len(idx), np.int32), xf, None)])
    if uv is None or colors is not None:
        import dataclasses

        m = dataclasses.replace(head.meshes[0], uv=None if uv is None else head.meshes[0].uv,
                                uv_indices=None if uv is None else head.meshes[0].uv_indices, colors=colors)
        head = dataclasses.replace(head, meshes=(m,))
    return head


def test_mirrored_transform_keeps_normals_outward_and_validates(tmp_path):
    from _synth import _sphere, require_gltf_validator
    from usd_autorig.bake.validate import validate_gltf

    pts, counts, idx, uv, uvi = _sphere(8, 10)
    xf = np.diag([-1.0, 1.0, 1.0, 1.0])  # a mirror
    head = _single(pts, counts, idx, xf, uv, uvi)
    field = np.zeros((head.n_vertices, 3))
    field[:5] = (0, 0.1, 0)
    out = tmp_path / "mirror.glb"
    r = bake_gltf(head, {"jawOpen": field}, out)
    g = pygltflib.GLTF2().load(str(out))
    prim = g.meshes[0].primitives[0]
    pos = read_accessor(g, prim.attributes.POSITION)
    nrm = read_accessor(g, prim.attributes.NORMAL)
    assert np.min(np.sum(pos * nrm, axis=1)) > 0.9  # outward on the mirrored sphere
    tri = read_accessor(g, prim.indices).reshape(-1, 3)
    a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    face_n = np.cross(b - a, c - a)
    assert np.all(np.sum(face_n * (a + b + c), axis=1) > 0)  # counter-clockwise from outside
    require_gltf_validator()
    report = validate_gltf(out)
    assert report.ok, report.problems
    assert r.names == ("jawOpen",)


def test_mesh_without_uvs_with_colors(tmp_path):
    from _synth import _grid

    pts, counts, idx, _, _ = _grid(5, 4)
    colors = np.tile(np.array([[1.0, 0.5, 0.25, 1.0]], np.float32), (len(pts), 1))
    head = _single(pts, counts, idx, np.eye(4), colors=colors)
    field = np.zeros((head.n_vertices, 3))
    field[3] = (0, 0, 0.2)
    r = bake_gltf(head, {"jawOpen": field})
    g = pygltflib.GLTF2().load_from_bytes(r.glb)
    prim = g.meshes[0].primitives[0]
    assert prim.attributes.TEXCOORD_0 is None and prim.attributes.COLOR_0 is not None
    assert np.allclose(read_accessor(g, prim.attributes.COLOR_0), colors)
    assert np.array_equal(r.source_points[0], np.arange(len(pts)))


def test_large_mesh_uses_32_bit_indices(tmp_path):
    from _synth import _grid

    pts, counts, idx, uv, uvi = _grid(300, 240)  # 72,000 points
    head = _single(pts, counts, idx, np.eye(4), uv, uvi)
    field = np.zeros((head.n_vertices, 3))
    field[70_000:70_050] = (0, 0, 0.01)
    r = bake_gltf(head, {"jawOpen": field})
    g = pygltflib.GLTF2().load_from_bytes(r.glb)
    prim = g.meshes[0].primitives[0]
    assert g.accessors[prim.indices].componentType == 5125
    jaw = g.accessors[prim.targets[0]["POSITION"]]
    assert jaw.sparse.indices.componentType == 5125
    assert np.allclose(read_accessor(g, prim.targets[0]["POSITION"])[70_000:70_050], (0, 0, 0.01))


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 29), min_size=1, max_size=12, unique=True),
       st.floats(-1.0, 1.0, allow_nan=False).filter(lambda x: abs(x) > 1e-3))
def test_any_sparse_field_round_trips(points, amount):
    from _synth import _grid, make_head

    pts, counts, idx, uv, uvi = _grid(6, 5)
    head = make_head([("G", pts, counts, idx, uv, uvi, np.eye(4), None)])
    field = np.zeros((head.n_vertices, 3))
    field[points] = (amount, -amount, 0.5 * amount)
    g = pygltflib.GLTF2().load_from_bytes(bake_gltf(head, {"jawOpen": field}).glb)
    prim = g.meshes[0].primitives[0]
    got = read_accessor(g, prim.targets[0]["POSITION"])
    assert np.allclose(got, field, atol=1e-6)


def test_deltas_shared_from_the_usd_bake_only_when_transforms_allow(head, shapes):
    from _synth import make_head
    from usd_autorig.bake.deltas import shape_deltas

    # two_part_head's patch is rotated and scaled: local deltas cannot serve the glTF bake
    local = shape_deltas(head, shapes, space="local")
    assert local.in_space(head, "local") is local
    assert local.in_space(head, "file") is None
    with pytest.raises(ValueError, match="file space"):
        bake_gltf(head, shapes, deltas=local)
    # a head whose meshes are only translated: the local deltas equal the file-space ones (to rounding:
    # file-space points carry the translation) and bake to a glb with the same targets
    parts = [(m.name, m.points, m.face_vertex_counts, m.face_vertex_indices, m.uv, m.uv_indices,
              np.eye(4), m.texture) for m in head.meshes]
    parts[1] = parts[1][:6] + (np.array([[1, 0, 0, 0.3], [0, 1, 0, -0.2], [0, 0, 1, 1.4], [0, 0, 0, 1.0]]),) + parts[1][7:]
    moved = make_head(parts)
    field = {k: v for k, v in shapes.items()}
    shared = shape_deltas(moved, field, space="local").in_space(moved, "file")
    assert shared is not None and shared.space == "file"
    fresh = shape_deltas(moved, field, space="file")
    for ours, theirs in zip(shared.meshes, fresh.meshes):
        for a, b in zip(ours, theirs):
            assert np.array_equal(a.indices, b.indices)
            np.testing.assert_allclose(a.offsets, b.offsets, atol=1e-12)
            np.testing.assert_allclose(a.normal_offsets, b.normal_offsets, atol=1e-9)
    baked = pygltflib.GLTF2.load_from_bytes(bake_gltf(moved, field, deltas=shared).glb)
    names = baked.meshes[0].extras["targetNames"]
    assert names == list(field)
