"""One metres-per-unit decision for both outputs, on every loader; the crop of a region; head joints."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pytest

import usd_autorig  # noqa: F401  (registers the schema before pxr.Usd)
from meshes import quad_grid, write_glb, write_obj, write_ply
from usd_autorig.errors import InputError
from usd_autorig.io.crop import crop
from usd_autorig.io.joints import head_joint, is_head_joint
from usd_autorig.io.load import load
from usd_autorig.io.units import UNITS, decide_units, parse_units


def _box_mesh(size=0.2):
    """A closed box (quads) ``size`` wide, standing on y = 0."""
    import trimesh

    box = trimesh.creation.box(extents=(size, 1.5 * size, size))
    pts = np.asarray(box.vertices) + [0, 0.75 * size, 0]
    faces = np.asarray(box.faces)
    return pts, np.full(len(faces), 3, np.int32), faces.ravel().astype(np.int32)


def _usda(path, points, counts, indices, mpu):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    root = UsdGeom.Xform.Define(stage, "/Thing")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/Thing/Box")
    mesh.CreatePointsAttr([tuple(p) for p in points])
    mesh.CreateFaceVertexCountsAttr(list(map(int, counts)))
    mesh.CreateFaceVertexIndicesAttr(list(map(int, indices)))
    stage.Save()
    return path


def _sizes(head, units, tmp_path):
    """Physical bounding-box diagonal (m) of the USD asset and of the glb made from ``head`` with ``units``."""
    import trimesh
    from pxr import Usd, UsdGeom

    from usd_autorig.bake.gltf import bake_gltf
    from usd_autorig.usd.asset import create_asset

    asset = create_asset(head, tmp_path / "out.usda", meters_per_unit=units.meters_per_unit)
    stage = asset.stage
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    box = cache.ComputeWorldBound(stage.GetPrimAtPath(asset.geom_path)).ComputeAlignedRange()
    usd = float(np.linalg.norm(np.asarray(box.GetMax()) - np.asarray(box.GetMin()))) * UsdGeom.GetStageMetersPerUnit(stage)
    field = np.zeros((head.n_vertices, 3))
    field[0] = 1e-3
    glb = bake_gltf(replace(head, meters_per_unit=units.meters_per_unit), {"jawOpen": field}).glb
    (tmp_path / "out.glb").write_bytes(glb)
    scene = trimesh.load(tmp_path / "out.glb", force="scene")
    return usd, float(np.linalg.norm(np.ptp(scene.bounds, axis=0)))


@pytest.mark.parametrize("fmt", ["obj", "ply", "glb", "usda_cm", "usda_m"])
def test_both_outputs_agree_on_physical_size_on_every_loader(fmt, tmp_path):
    points, counts, indices = _box_mesh(0.2)  # 0.2 x 0.3 x 0.2 of whatever the file's unit is
    if fmt == "obj":
        path = write_obj(tmp_path / "box.obj", points, counts, indices)
    elif fmt == "ply":
        path = write_ply(tmp_path / "box.ply", points, counts, indices)
    elif fmt == "glb":
        path = write_glb(tmp_path / "box.glb", [(points, indices.reshape(-1, 3), np.eye(4))])
    else:
        path = _usda(tmp_path / "box.usda", points, counts, indices, 0.01 if fmt == "usda_cm" else 1.0)
    head = load(path)
    # an outer-eye distance of 0.095 file units: a metre-scale face for the guess
    units = decide_units(head, 0.095, None)
    expected = {"obj": 1.0, "ply": 1.0, "glb": 1.0, "usda_cm": 0.01, "usda_m": 1.0}[fmt]
    assert units.meters_per_unit == pytest.approx(expected)
    assert units.source == ("guess" if fmt in ("obj", "ply") else "file")
    usd, glb = _sizes(head, units, tmp_path)
    diag = float(np.linalg.norm(np.ptp(points, axis=0))) * expected
    assert usd == pytest.approx(diag, rel=1e-6)
    assert glb == pytest.approx(diag, rel=1e-6)


@pytest.mark.parametrize("unit", ["m", "cm", "mm", "in", "ft"])
def test_option_sets_both_outputs_when_the_file_does_not_say(unit, tmp_path):
    points, counts, indices = _box_mesh(20.0)
    head = load(write_obj(tmp_path / "box.obj", points, counts, indices))
    units = decide_units(head, None, unit)
    assert (units.meters_per_unit, units.source, units.name) == (UNITS[unit], "option", unit)
    usd, glb = _sizes(head, units, tmp_path)
    assert usd == pytest.approx(glb, rel=1e-6)
    assert usd == pytest.approx(float(np.linalg.norm(np.ptp(points, axis=0))) * UNITS[unit], rel=1e-6)


@pytest.mark.parametrize("scale,unit", [(1.0, "m"), (100.0, "cm"), (1000.0, "mm"), (10.0, "dm"),
                                        (1 / 0.0254, "in")])
def test_guess_from_the_eyes_picks_the_common_unit(scale, unit, caplog):
    head = replace(_grid_head(), meters_per_unit=None)
    with caplog.at_level(logging.WARNING, logger="usd_autorig"):
        units = decide_units(head, 0.095 * scale, None)
    assert (units.name, units.source) == (unit, "guess")
    assert units.eye_distance_m == pytest.approx(0.095, rel=1e-6)
    assert any("guessed" in r.getMessage() for r in caplog.records)


def test_guess_allows_for_the_detector_scatter():
    head = replace(_grid_head(), meters_per_unit=None)
    assert decide_units(head, 0.73, None).name == "dm"  # a MakeHuman head's detected corners: 7.3 cm in dm
    assert decide_units(head, 12.0, None).name == "cm"
    assert decide_units(head, 1.3, None).name is None  # 13 cm in dm: too wide a face, so no unit of ours


def test_guess_outside_every_common_unit_gives_two_figures():
    head = replace(_grid_head(), meters_per_unit=None)
    units = decide_units(head, 1.9, None)  # a scan at about 5 cm per unit
    assert units.name is None and units.source == "guess"
    assert units.meters_per_unit == pytest.approx(0.05)
    assert 0.08 <= units.eye_distance_m <= 0.11


def test_file_units_win_over_the_option(caplog):
    head = replace(_grid_head(), meters_per_unit=0.01)
    with caplog.at_level(logging.WARNING, logger="usd_autorig"):
        units = decide_units(head, 9.0, "mm")
    assert (units.meters_per_unit, units.source) == (0.01, "file")
    assert any("ignored" in r.getMessage() for r in caplog.records)


def test_bad_units_are_refused():
    with pytest.raises(InputError):
        parse_units("furlong")
    with pytest.raises(InputError):
        parse_units("-1")
    assert parse_units("0.05") == 0.05 and parse_units(None) is None


def _grid_head():
    from usd_autorig.head import Head, SourceMesh
    from usd_autorig.io.load import fan_triangulate

    points, counts, indices = quad_grid(4, 3)
    tri, poly = fan_triangulate(counts, indices)
    mesh = SourceMesh("grid", points.astype(float), counts, indices, np.eye(4), 0, 0)
    return Head("grid.obj", "obj", (mesh,), points.astype(float), tri.astype(np.int64),
                np.zeros(len(tri), np.int32), poly)


# ---------------------------------------------------------------------------------------------- crop


def test_crop_keeps_whole_polygons_and_maps_back(tmp_path):
    points, counts, indices = quad_grid(6, 5)
    uv = points[:, :2] / points[:, :2].max()
    a = write_obj(tmp_path / "grid.obj", points, counts, indices, uv=uv, uv_indices=indices)
    head = load(a)
    keep = head.vertices[:, 0] <= np.median(head.vertices[:, 0])
    part = crop(head, keep)
    sub = part.head
    # every region triangle is the original's, corner for corner
    np.testing.assert_array_equal(part.vertices[sub.faces], head.faces[part.faces])
    np.testing.assert_array_equal(sub.vertices, head.vertices[part.vertices])
    np.testing.assert_array_equal(sub.corner_uv, head.corner_uv[part.faces])
    # whole polygons only: both triangles of each kept quad, none with a corner outside
    assert keep[head.faces[part.faces]].all()
    assert len(part.faces) % 2 == 0 and sub.meshes[0].n_faces == len(part.faces) // 2
    assert sub.meshes[0].points.shape == (len(part.vertices), 3)
    values = np.arange(len(part.vertices), dtype=float)[:, None] + 1
    back = part.scatter(values, head.n_vertices)
    assert (back[part.vertices] == values).all() and np.count_nonzero(back) == len(part.vertices)
    with pytest.raises(ValueError):
        crop(head, np.zeros(head.n_vertices, bool))


# -------------------------------------------------------------------------------------------- joints


@pytest.mark.parametrize("name,ok", [("Head", True), ("mixamorig:Head", True), ("J_Bip_C_Head", True),
                                     ("DEF-head", True), ("Root/Spine/Neck/Head", True), ("HeadTop_End", False),
                                     ("forehead", False), ("head_end", False)])
def test_head_joint_names(name, ok):
    assert is_head_joint(name) is ok


def test_head_joint_from_gltf_nodes(tmp_path):
    import pygltflib

    points, counts, indices = _box_mesh(1.0)
    path = write_glb(tmp_path / "body.glb", [(points, indices.reshape(-1, 3), np.eye(4))])
    doc = pygltflib.GLTF2().load(str(path))
    # a chain root -> spine -> head, moved, scaled and rotated on the way
    doc.nodes += [pygltflib.Node(name="Root", translation=[1.0, 0.0, 0.0], children=[len(doc.nodes) + 1]),
                  pygltflib.Node(name="Spine", scale=[2.0, 2.0, 2.0], rotation=[0.0, 0.0, 0.7071068, 0.7071068],
                                 children=[len(doc.nodes) + 2]),
                  pygltflib.Node(name="mixamorig:Head", translation=[0.5, 0.0, 0.0])]
    doc.scenes[0].nodes.append(len(doc.nodes) - 3)
    doc.save(str(path))
    name, where = head_joint(load(path))
    assert name == "mixamorig:Head"
    # spine rotates +x to +y and doubles: 0.5 along x -> 1.0 along y, then the root's +1 in x
    np.testing.assert_allclose(where, [1.0, 1.0, 0.0], atol=1e-6)


def test_head_joint_from_usd_skeleton(tmp_path):
    from pxr import Gf, Usd, UsdSkel

    points, counts, indices = _box_mesh(1.0)
    path = _usda(tmp_path / "body.usda", points, counts, indices, 1.0)
    stage = Usd.Stage.Open(str(path))
    skel = UsdSkel.Skeleton.Define(stage, "/Thing/Skel")
    skel.CreateJointsAttr(["Hips", "Hips/Spine", "Hips/Spine/Head"])
    binds = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, y, 0)) for y in (0.5, 1.0, 1.4)]
    skel.CreateBindTransformsAttr(binds)
    skel.CreateRestTransformsAttr(binds)
    stage.Save()
    name, where = head_joint(load(path))
    assert name == "Head"
    np.testing.assert_allclose(where, [0.0, 1.4, 0.0])


def test_no_head_joint_in_obj_or_plain_files(tmp_path):
    points, counts, indices = _box_mesh(1.0)
    assert head_joint(load(write_obj(tmp_path / "box.obj", points, counts, indices))) is None
    assert head_joint(load(write_glb(tmp_path / "box.glb", [(points, indices.reshape(-1, 3), np.eye(4))]))) is None
