"""The head found on whole characters (usd_autorig.landmarks.character) and refusals that say what was seen."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import usd_autorig  # noqa: F401
from characters import makehuman_character, makehuman_neck, obj_polygons, on_body, read_obj_groups, rotation
from usd_autorig.head import Head, SourceMesh
from usd_autorig.io.crop import crop
from usd_autorig.io.load import load
from usd_autorig.io.units import decide_units
from usd_autorig.landmarks.character import (
    _pieces,
    body_axes,
    detect_character_landmarks,
    head_regions,
    neck_weights,
    skin_only,
)


def _head_of(parts, up_axis=None) -> Head:
    """A Head from [(points, triangles)] as separate meshes."""
    meshes, verts, faces, fm = [], [], [], []
    vo = fo = 0
    for i, (p, f) in enumerate(parts):
        p, f = np.asarray(p, float), np.asarray(f, np.int64)
        meshes.append(SourceMesh(f"m{i}", p, np.full(len(f), 3, np.int32), f.ravel().astype(np.int32), np.eye(4),
                                 vo, fo))
        verts.append(p)
        faces.append(f + vo)
        fm.append(np.full(len(f), i, np.int32))
        vo += len(p)
        fo += len(f)
    f = np.concatenate(faces)
    poly = np.concatenate([np.arange(len(x)) for x in fm])
    return Head("synthetic.obj", "obj", tuple(meshes), np.concatenate(verts), f, np.concatenate(fm), poly,
                up_axis=up_axis)


def _capsule(radius, length, start, direction):
    import trimesh

    m = trimesh.creation.capsule(height=length, radius=radius, count=[12, 12])
    p = np.asarray(m.vertices)
    p[:, 2] -= p[:, 2].min() - radius
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(a, d)
    x /= np.linalg.norm(x)
    return p @ np.stack([x, np.cross(d, x), d]) + start, np.asarray(m.faces)


def _ball(radius, centre):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    return np.asarray(m.vertices) + centre, np.asarray(m.faces)


def _figure(arms="down"):
    """A ball head on a capsule torso with capsule arms: head centre at y = 7."""
    d = {"down": ((-0.3, -1, 0), (0.3, -1, 0)), "t": ((-1, 0, 0), (1, 0, 0)), "up": ((-0.4, 1, 0), (0.4, 1, 0))}[arms]
    return _head_of([_ball(1.0, (0, 7.0, 0)), _capsule(1.4, 4.0, (0, 5.2, 0), (0, -1, 0)),
                     _capsule(0.35, 5.0, (-1.8, 5.0, 0), d[0]), _capsule(0.35, 5.0, (1.8, 5.0, 0), d[1]),
                     _capsule(0.5, 5.0, (-0.7, -1.0, 0), (0, -1, 0)), _capsule(0.5, 5.0, (0.7, -1.0, 0), (0, -1, 0))])


def test_body_axes_tell_bodies_from_heads():
    assert [tuple(a) for a in body_axes(_figure("down"))] == [(0.0, 1.0, 0.0)]
    assert len(body_axes(_figure("t"))) == 2  # arms spread: both long axes
    assert body_axes(_head_of([_ball(1.0, (0, 0, 0))])) == []
    lying = _figure("down")
    turned = _head_of([(lying.vertices[lying.faces].reshape(-1, 3) @ rotation("x", 90).T,
                        np.arange(3 * lying.n_faces).reshape(-1, 3))], up_axis="Z")
    assert [tuple(np.abs(a)) for a in body_axes(turned)] == [(0.0, 0.0, 1.0)]


@pytest.mark.parametrize("arms", ["down", "t", "up"])
def test_first_head_regions_hold_the_head_and_not_the_arms(arms):
    figure = _figure(arms)
    ball = np.arange(figure.meshes[1].vertex_offset)
    face = ball[np.abs(figure.vertices[ball, 1] - 7.0) < 0.6]  # the band a face would be on
    regions = head_regions(figure)
    hits = [k for k, r in enumerate(regions) if r.mask[face].all()]
    assert hits and regions[hits[0]].how.startswith("top of +Y"), [r.how for r in regions]
    first = regions[hits[0]]
    np.testing.assert_allclose(first.up, [0, 1, 0])
    # the head region holds no hand: arms reaching out or up are not part of it
    hands = np.concatenate([np.arange(m.vertex_offset, m.vertex_offset + m.n_points) for m in figure.meshes[2:4]])
    high = hands[figure.vertices[hands, 1] > 6.0]
    assert not first.mask[high].any()


def test_pieces_join_seams_but_not_shells_that_touch():
    # two halves of a square split along a seam (duplicated points): one piece
    left = (np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    right = (left[0] + [1, 0, 0], left[1])
    # a shell over them touching at one corner only: its own piece
    shell = (np.array([[2, 1, 0], [3, 1, 1], [3, 2, 1], [2, 2, 1]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    head = _head_of([left, right, shell])
    labels = _pieces(head.vertices, head.faces)
    assert labels[0] == labels[2] and labels[4] != labels[0]


def test_skin_only_keeps_the_largest_piece():
    figure = _head_of([_ball(1.0, (0, 0, 0)), _capsule(0.1, 1.0, (0, 0, 1.2), (1, 0, 0))])
    part = skin_only(crop(figure, np.ones(figure.n_vertices, bool)))
    assert part is not None
    assert set(part.vertices.tolist()) == set(range(figure.meshes[1].vertex_offset))
    single = _head_of([_ball(1.0, (0, 0, 0))])
    assert skin_only(crop(single, np.ones(single.n_vertices, bool))) is None


# ------------------------------------------------------------------------------------- real characters


@pytest.fixture(scope="module")
def mh_base(shared_data) -> Path:
    return shared_data / "heads" / "makehuman" / "base_hm08.obj"


@pytest.fixture(scope="module")
def mh_head(mh_base, tmp_path_factory):
    path, _ = makehuman_character(mh_base, tmp_path_factory.mktemp("mh") / "head.obj", "head")
    return detect_character_landmarks(load(path)).landmarks


def _same_face(marks, reference, transform=lambda p: p):
    """Mean distance of the 37 landmarks from the reference's (in outer-eye distances)."""
    ref = transform(reference.points)
    return float(np.linalg.norm(marks.points - ref, axis=1).mean()) / marks.frame().scale


@pytest.mark.parametrize("variant", ["body", "eyes", "flat", "clutter", "as_shipped"])
def test_makehuman_body_is_found_where_its_head_alone_is(variant, mh_base, mh_head, tmp_path):
    if variant == "as_shipped":
        path = mh_base  # every helper: hair shell over the face, joint cubes, tights, skirt
        points, _, _ = read_obj_groups(mh_base)
        below = np.flatnonzero(points[:, 1] < makehuman_neck(points))
    else:
        path, below = makehuman_character(mh_base, tmp_path / f"{variant}.obj", variant)
    head = load(path)
    found = detect_character_landmarks(head)
    marks = found.landmarks
    assert found.region is not None and marks.view_method.startswith("character")
    assert marks.score >= 0.8
    assert _same_face(marks, mh_head) < 0.08
    # anchors index the whole character's triangles
    np.testing.assert_allclose(
        np.einsum("nij,ni->nj", head.vertices[head.faces[marks.face_index]], marks.barycentric), marks.points,
        atol=1e-6)
    weights = neck_weights(head, marks)
    assert (weights[below] == 0).all()
    assert (weights[head.faces[marks.face_index]] == 1).all()
    units = decide_units(head, marks.frame().scale)
    assert (units.name, units.source) == ("dm", "guess")


@pytest.fixture(scope="module")
def ict(shared_data):
    path = shared_data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj"
    return path, detect_character_landmarks(load(path)).landmarks


@pytest.mark.parametrize("pose,scale,turn,unit", [
    ("down", 1.0, None, "cm"),
    ("t", 0.01, None, "m"),
    ("up", 10.0, None, "mm"),
    ("down", 0.01, ("x", -90.0), "m"),  # lying on its back, face up
    ("t", 1.0, ("y", 150.0), "cm"),  # turned away from +Z
])
def test_head_on_a_simple_body_in_poses_scales_and_units(pose, scale, turn, unit, ict, tmp_path):
    path, alone = ict
    points, polys = obj_polygons(path)
    r = np.eye(3) if turn is None else rotation(*turn)
    char, below = on_body(points, polys, tmp_path / "character.obj", pose=pose, scale=scale, turn=r)
    head = load(char)
    found = detect_character_landmarks(head)
    marks = found.landmarks
    assert found.region is not None and marks.score >= 0.8
    assert _same_face(marks, alone, lambda p: p * scale @ r.T) < 0.08
    assert (neck_weights(head, marks)[below] == 0).all()
    assert decide_units(head, marks.frame().scale).name == unit


def test_what_was_seen_on_a_head_cut_at_the_nose(ict, tmp_path):
    from usd_autorig.landmarks.refusal import what_was_seen
    from usd_autorig.render.offscreen import Scene

    path, alone = ict
    points, polys = obj_polygons(path)
    import json

    truth = json.loads(path.with_suffix(".json").read_text())
    cut = truth["landmarks_multipie68_xyz"][33][1] + 3.0  # 3 cm above the nose's base: eyes and brows, no mouth
    keep = [p for p in polys if (points[p, 1] > cut).all()]
    from characters import write_objects

    used = np.unique(np.concatenate(keep))
    remap = np.full(len(points), -1)
    remap[used] = np.arange(len(used))
    part = load(write_objects(tmp_path / "cut.obj", [("skin", points[used], [remap[p] for p in keep], None)]))
    full = load(path)
    view = Scene(part).view_around((0, 0, 1), (0, 1, 0), pixels=192)
    said = what_was_seen(part, view)
    assert said.startswith("eyes and brows in view but no") and "mouth" in said and "chin" in said
    assert what_was_seen(full, Scene(full).view_around((0, 0, 1), (0, 1, 0), pixels=192)).startswith("every part")
    assert what_was_seen(part, None) == "nothing face-like in any view"


def test_a_head_joint_frames_the_first_region(tmp_path):
    import pygltflib

    from meshes import write_glb

    figure = _figure("up")  # hands above the head: the joint, not the top, says where it is
    meshes = [(m.points, m.face_vertex_indices.reshape(-1, 3), np.eye(4)) for m in figure.meshes]
    path = write_glb(tmp_path / "figure.glb", meshes)
    doc = pygltflib.GLTF2().load(str(path))
    doc.nodes.append(pygltflib.Node(name="J_Bip_C_Head", translation=[0.0, 6.3, 0.0]))
    doc.scenes[0].nodes.append(len(doc.nodes) - 1)
    doc.save(str(path))
    head = load(path)
    first = head_regions(head)[0]
    assert first.how == "joint 'J_Bip_C_Head'"
    np.testing.assert_allclose(first.up, [0, 1, 0])
    ball = np.abs(head.vertices - [0, 7.0, 0]).max(axis=1) <= 1.0 + 1e-9
    assert first.mask[ball].all()
    # the hands, far above, are not in it
    assert not first.mask[head.vertices[:, 1] > 9.0].any()
