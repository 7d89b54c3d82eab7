"""Loading heads: every format, shared heads, round-trips and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import usd_autorig
from meshes import quad_grid, write_glb, write_obj, write_ply
from usd_autorig.errors import InputError
from usd_autorig.io.load import fan_triangulate, load
from usd_autorig.usd.asset import create_asset, save_asset


def test_fan_triangulate_mixed_arity():
    counts = np.array([3, 4, 5])
    indices = np.arange(12)
    tri, poly = fan_triangulate(counts, indices)
    assert tri.tolist() == [[0, 1, 2], [3, 4, 5], [3, 5, 6], [7, 8, 9], [7, 9, 10], [7, 10, 11]]
    assert poly.tolist() == [0, 1, 1, 2, 2, 2]


def test_obj_keeps_quads_order_uvs_and_texture(tmp_path):
    from PIL import Image

    points, counts, indices = quad_grid()
    uv = points[:, :2] * 0.5 + 0.5
    Image.new("RGB", (4, 2), (200, 10, 10)).save(tmp_path / "skin.png")
    path = write_obj(tmp_path / "grid.obj", points, counts, indices, uv=uv, uv_indices=indices,
                     mtl="grid.mtl", texture="skin.png")
    before = path.read_bytes()
    head = load(path)
    assert path.read_bytes() == before  # never modified
    (mesh,) = head.meshes
    np.testing.assert_array_equal(mesh.points, points)
    assert mesh.face_vertex_counts.tolist() == counts.tolist()
    assert mesh.face_vertex_indices.tolist() == indices.tolist()
    assert head.n_faces == 2 * len(counts)
    np.testing.assert_allclose(mesh.uv[mesh.uv_indices], uv[indices])
    assert mesh.texture.shape == (2, 4, 3) and mesh.texture[0, 0].tolist() == [200, 10, 10]
    assert head.meters_per_unit is None and head.up_axis is None
    # corner_uv follows the triangulation
    np.testing.assert_allclose(head.corner_uv, uv[head.faces])


def test_obj_negative_indices_and_ngons(tmp_path):
    path = tmp_path / "ngon.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1.5 1 0\nv 0.5 1.5 0\nv -0.5 1 0\nf -5 -4 -3 -2 -1\n")
    head = load(path)
    assert head.meshes[0].face_vertex_counts.tolist() == [5]
    assert head.n_faces == 3


def test_ply_vertex_colours_and_polygons(tmp_path):
    points, counts, indices = quad_grid(3, 2)
    colors = np.linspace(0, 1, len(points) * 3).reshape(-1, 3)
    head = load(write_ply(tmp_path / "grid.ply", points, counts, indices, colors=colors))
    (mesh,) = head.meshes
    assert mesh.face_vertex_counts.tolist() == counts.tolist()
    np.testing.assert_allclose(mesh.colors[:, :3], np.round(colors * 255) / 255, atol=1e-6)
    assert head.has_colors and not head.has_texture


def test_glb_node_transforms_and_several_meshes(tmp_path):
    points, counts, indices = quad_grid(2, 2)
    tri, _ = fan_triangulate(counts, indices)
    t1 = np.eye(4)
    t1[:3, 3] = [5, 0, 0]
    t2 = np.diag([2.0, 2.0, 2.0, 1.0])
    head = load(write_glb(tmp_path / "two.glb", [(points, tri, t1), (points, tri, t2)], with_texture=True))
    assert len(head.meshes) == 2
    assert head.meters_per_unit == 1.0 and head.up_axis == "Y"
    by_name = {m.name.split("/")[0]: m for m in head.meshes}
    m1, m2 = by_name["node0"], by_name["node1"]
    np.testing.assert_allclose(head.vertices[m1.vertex_offset : m1.vertex_offset + m1.n_points], m1.points + [5, 0, 0])
    np.testing.assert_allclose(head.vertices[m2.vertex_offset : m2.vertex_offset + m2.n_points], 2 * m2.points)
    assert all(m.texture is not None for m in head.meshes)
    # offsets given in file space come back in each mesh's local space
    local = head.split_offsets(np.ones((head.n_vertices, 3)))
    np.testing.assert_allclose(local[[m.name for m in head.meshes].index(m2.name)], 0.5)


def _round_trip(tmp_path, source, suffix):
    head = load(source)
    out = tmp_path / f"converted{suffix}"
    save_asset(create_asset(head, out), out)
    back = load(out)
    assert len(back.meshes) == len(head.meshes)
    scale = float(np.linalg.norm(np.ptp(head.vertices, axis=0)))
    for a, b in zip(head.meshes, back.meshes):
        assert b.n_points == a.n_points
        assert np.abs(a.points - b.points).max() <= 1e-6 * scale
        assert b.face_vertex_counts.tolist() == a.face_vertex_counts.tolist()
        assert b.face_vertex_indices.tolist() == a.face_vertex_indices.tolist()
        assert (a.uv is None) == (b.uv is None)
        if a.uv is not None:
            assert np.abs(a.uv[a.uv_indices] - b.uv[b.uv_indices]).max() <= 1e-6
        assert (a.texture is None) == (b.texture is None)
        assert (a.colors is None) == (b.colors is None)
    np.testing.assert_allclose(back.vertices, head.vertices, atol=1e-6 * scale)
    return head, back


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_generated_round_trip_through_usd(tmp_path, suffix):
    from PIL import Image

    points, counts, indices = quad_grid()
    Image.new("RGB", (4, 4), (10, 200, 10)).save(tmp_path / "tex.png")
    src = write_obj(tmp_path / "grid.obj", points, counts, indices, uv=points[:, :2] * 0.5 + 0.5,
                    uv_indices=indices, mtl="grid.mtl", texture="tex.png")
    head, back = _round_trip(tmp_path, src, suffix)
    assert back.meters_per_unit is None  # unknown stays unknown through our own files
    assert back.meshes[0].texture[0, 0].tolist() == [10, 200, 10]


@pytest.mark.parametrize("source", ["lee_perry_smith", "ict_facekit", "makehuman", "meshmonk_template"])
def test_shared_heads_load_and_round_trip(tmp_path, heads, source):
    head, back = _round_trip(tmp_path, heads[source], ".usdc")
    assert head.n_vertices > 4000 and head.n_faces > 8000
    if source == "lee_perry_smith":
        assert head.has_texture and head.meters_per_unit == 1.0
    if source == "meshmonk_template":
        assert head.has_colors
    if source in ("ict_facekit", "makehuman"):
        assert set(head.meshes[0].face_vertex_counts.tolist()) == {4}


def test_lee_perry_smith_obj_and_glb_agree(shared_data):
    base = shared_data / "heads" / "lee_perry_smith"
    a, b = load(base / "LeePerrySmith_textured.glb"), load(base / "obj" / "LeePerrySmith.obj")
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(b.vertices).query(a.vertices)
    assert dist.max() < 1e-6
    uv_a = np.zeros((a.n_vertices, 2))
    uv_a[a.faces.ravel()] = a.corner_uv.reshape(-1, 2)
    uv_b = np.zeros((b.n_vertices, 2))
    uv_b[b.faces.ravel()] = b.corner_uv.reshape(-1, 2)
    # both in the v-up convention (co-located seam vertices may pair with either copy)
    assert np.percentile(np.abs(uv_a - uv_b[idx]).max(axis=1), 95) < 1e-5


def test_usd_input_world_transform_and_metadata(tmp_path):
    from pxr import Gf, Usd, UsdGeom

    points, counts, indices = quad_grid(2, 2)
    path = tmp_path / "zup.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.001)
    root = UsdGeom.Xform.Define(stage, "/Root")
    root.AddTranslateOp().Set(Gf.Vec3d(0, 0, 10))
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Face")
    mesh.CreatePointsAttr(points.tolist())
    mesh.CreateFaceVertexCountsAttr(counts.tolist())
    mesh.CreateFaceVertexIndicesAttr(indices.tolist())
    UsdGeom.Mesh.Define(stage, "/Other")  # outside the default prim: ignored
    stage.Save()
    head = load(path)
    assert head.up_axis == "Z" and head.meters_per_unit == pytest.approx(0.001)
    assert [m.name for m in head.meshes] == ["/Root/Face"]
    np.testing.assert_allclose(head.vertices, points + [0, 0, 10], atol=1e-6)


# --- bad input -------------------------------------------------------------


def _expect_error(path, *words):
    with pytest.raises(InputError) as info:
        load(path)
    text = str(info.value)
    assert str(path) in text
    for w in words:
        assert w in text
    return text


def test_missing_file(tmp_path):
    _expect_error(tmp_path / "nope.obj", "no such file")


def test_empty_file(tmp_path):
    (tmp_path / "empty.obj").write_bytes(b"")
    _expect_error(tmp_path / "empty.obj", "empty")


@pytest.mark.parametrize("name", ["head.stl", "head"])
def test_wrong_or_missing_extension(tmp_path, name):
    (tmp_path / name).write_text("v 0 0 0\n")
    _expect_error(tmp_path / name, "unsupported")


def test_truncated_glb(tmp_path):
    points, counts, indices = quad_grid(2, 2)
    tri, _ = fan_triangulate(counts, indices)
    good = write_glb(tmp_path / "good.glb", [(points, tri, np.eye(4))]).read_bytes()
    (tmp_path / "cut.glb").write_bytes(good[: len(good) // 2])
    _expect_error(tmp_path / "cut.glb", "truncated")


def test_no_mesh(tmp_path):
    (tmp_path / "text.obj").write_text("# just a comment\n")
    _expect_error(tmp_path / "text.obj", "no mesh")
    from pxr import Usd

    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    stage.DefinePrim("/Nothing", "Xform")
    stage.Save()
    _expect_error(tmp_path / "empty.usda", "no mesh")


def test_nan_coordinates(tmp_path):
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    _expect_error(tmp_path / "nan.obj", "NaN")
    (tmp_path / "inf.obj").write_text("v 0 0 0\nv 1 0 inf\nv 0 1 0\nf 1 2 3\n")
    _expect_error(tmp_path / "inf.obj", "infinite")


def test_faces_index_missing_points(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
    _expect_error(tmp_path / "bad.obj", "missing points")


def test_zero_faces(tmp_path):
    (tmp_path / "cloud.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    _expect_error(tmp_path / "cloud.obj", "zero faces")


def test_missing_texture_is_a_warning(tmp_path):
    points, counts, indices = quad_grid(2, 2)
    src = write_obj(tmp_path / "grid.obj", points, counts, indices, uv=points[:, :2], uv_indices=indices,
                    mtl="grid.mtl", texture="gone.png")
    head = load(src)
    assert head.meshes[0].texture is None
    assert any("gone.png" in w and "missing" in w for w in head.warnings)
    (tmp_path / "broken.png").write_bytes(b"not a png")
    src = write_obj(tmp_path / "grid2.obj", points, counts, indices, uv=points[:, :2], uv_indices=indices,
                    mtl="grid2.mtl", texture="broken.png")
    head = load(src)
    assert head.meshes[0].texture is None and any("cannot be read" in w for w in head.warnings)


def test_garbage_usd(tmp_path):
    (tmp_path / "junk.usdc").write_bytes(b"\x00\x01garbage" * 10)
    _expect_error(tmp_path / "junk.usdc")
    (tmp_path / "junk.usdz").write_bytes(b"garbage")
    _expect_error(tmp_path / "junk.usdz", "zip")


def test_package_exports():
    import usd_autorig.io.load as module

    assert module.load is load and usd_autorig.__version__ and usd_autorig.plugin_path().is_dir()


def test_two_million_triangle_head_loads(tmp_path):
    """A 2M-triangle binary PLY loads through the memory-mapped fast path (time: benchmarks/load.py)."""
    n = 1000
    xs, ys = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1))
    verts = np.stack([xs.ravel(), ys.ravel(), 0.2 * np.cos(xs.ravel() * ys.ravel())], axis=1).astype("<f4")
    a = (np.arange(n)[None, :] + (n + 1) * np.arange(n)[:, None]).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)])
    records = np.zeros(len(tris), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    records["n"], records["i"] = 3, tris
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(verts)}\nproperty float x\n"
              f"property float y\nproperty float z\nelement face {len(tris)}\n"
              "property list uchar int vertex_indices\nend_header\n").encode()
    path = tmp_path / "big.ply"
    path.write_bytes(header + verts.tobytes() + records.tobytes())
    head = load(path)
    assert head.n_faces == 2_000_000 and head.n_vertices == (n + 1) ** 2
    np.testing.assert_array_equal(head.faces[:3], tris[:3])


@pytest.mark.parametrize("corners", ["positive", "negative"])
def test_obj_corner_layouts_and_extra_vertex_numbers_read_alike(tmp_path, corners):
    """The one-conversion reading of uniformly written corners and the corner-by-corner reading of
    mixed ones (``v//vn`` beside ``v/vt/vn``) give the same faces; vertex lines with colours keep
    their first three numbers."""
    v = "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nv 0 1 0 1 1 1\n"
    vt = "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    vn = "vn 0 0 1\n"
    faces = {"positive": "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n",
             "negative": "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 -1/-1/-1\n"}[corners]
    path = tmp_path / "corners.obj"
    path.write_text(v + vt + vn + faces)
    head = load(path)
    m = head.meshes[0]
    np.testing.assert_array_equal(head.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert m.face_vertex_indices.tolist() == [0, 1, 2, 0, 2, 3]
    np.testing.assert_allclose(m.normals, np.tile([0.0, 0.0, 1.0], (4, 1)))
    assert m.uv is not None and len(m.uv) >= 4
    # a corner without texture coordinates: UVs are dropped with a warning, the faces still read
    path.write_text(v + vt + vn + "f 1/1/1 2/2/1 3/3/1\nf 1//1 3//1 4//1\n")
    head = load(path)
    assert head.meshes[0].uv is None and any("texture coordinates" in w for w in head.warnings)
    assert head.meshes[0].face_vertex_indices.tolist() == [0, 1, 2, 0, 2, 3]
    path.write_text(v + "f 1 2 x\n")
    with pytest.raises(InputError, match="malformed face line"):
        load(path)
