"""The rig's one writer and one reader (usd_autorig.usd.rig) and the file -> skin-local mapping (usd.anchors)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import usd_autorig  # noqa: F401  (schema first)
from _synth import _grid, _rotation, _sphere, make_head
from usd_autorig.errors import InputError
from usd_autorig.expressions.recipes import library
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.scheme import NAMES
from usd_autorig.muscles.model import Muscle
from usd_autorig.usd.anchors import SkinSpace, skin_space
from usd_autorig.usd.asset import create_asset, save_asset
from usd_autorig.usd.rig import author_rig, find_rig_prim, read_rig


def _head():
    """A small patch first, then the skin (a sphere, scaled, turned and moved): the skin's triangles
    and points do not start at 0 in Head.faces / Head.vertices."""
    xf = np.eye(4)
    xf[:3, :3] = 1.7 * _rotation((0.2, 1.0, 0.3), 0.6)
    xf[:3, 3] = (0.4, -1.0, 2.5)
    head = make_head([("Patch", *_grid(), np.eye(4), None), ("Skin", *_sphere(), xf, None)], path="two_meshes.obj")
    return replace(head, format="obj")  # converted, not referenced: no source file needed


def test_skin_space_renumbers_anchors_and_moves_points():
    m = np.eye(4)
    m[:3, :3] = 2.0 * _rotation((1, 0, 0), 0.3)
    m[:3, 3] = (1.0, 2.0, 3.0)
    space = SkinSpace(m, face_offset=10, face_count=5, vertex_offset=7)
    faces, bary = space.anchors([-1, 9, 10, 14, 15], np.full((5, 3), 1 / 3))
    assert faces.tolist() == [-1, -1, 0, 4, -1]
    assert np.allclose(bary[[0, 1, 4]], 0.0) and np.allclose(bary[[2, 3]], 1 / 3)
    assert space.vertices([7, 12]).tolist() == [0, 5]
    p = np.random.default_rng(0).normal(size=(6, 3))
    assert np.allclose(space.points(p), (np.c_[p, np.ones(6)] @ m.T)[:, :3])


def test_author_and_read_rig_round_trip(tmp_path):
    from pxr import Usd

    head = _head()
    out = tmp_path / "rig.usda"
    asset = create_asset(head, out)
    skin = asset.skin_index
    assert skin == 1
    space = skin_space(asset)
    rng = np.random.default_rng(3)
    skin_tris = np.flatnonzero(head.face_mesh == skin)
    faces = rng.choice(skin_tris, 37)
    faces[0] = 0  # a landmark on the patch: no anchor on the skin
    bary = rng.dirichlet(np.ones(3), 37)
    pts = np.einsum("ij,ijk->ik", bary, head.vertices[head.faces[faces]])
    lm = Landmarks(path=head.path, names=NAMES, points=pts, face_index=faces, barycentric=bary,
                   confidence=np.linspace(0.5, 1.0, 37), detector="test")
    muscle = Muscle("zyg_major_L", "linear", "left", (12,), pts[3] * 0.9, pts[1], insertion_face=int(faces[1]),
                    insertion_barycentric=bary[1], influence_angle=30.0, start_radius=0.1, falloff_radius=0.3)
    recipes = [r for r in library(["zyg_major_L"]) if r.name in ("jawOpen", "zyg_major_L")]
    paths = author_rig(asset, lm, muscles=[muscle], recipes=recipes, predictor="test placement")
    assert len(paths["landmarks"]) == 1 and paths["skull"] is None  # no dense points, no skull
    save_asset(asset, out)

    stage = Usd.Stage.Open(str(out))
    rig = read_rig(stage)
    assert rig.prim_path == str(asset.skin_path) and rig.skin_paths == (str(asset.skin_path),)
    assert rig.predictor == "test placement"
    # the skin read back is the skin mesh of the head, in file space (= the stage's world)
    mesh = head.meshes[skin]
    assert rig.point_counts == (mesh.n_points,)
    assert np.allclose(rig.points, head.vertices[mesh.vertex_offset:mesh.vertex_offset + mesh.n_points], atol=1e-5)
    assert np.array_equal(rig.faces, head.faces[skin_tris] - mesh.vertex_offset)
    # landmarks: world positions back; anchors renumbered into the skin's own triangles
    back = rig.landmarks
    assert back.names == NAMES and back.detector == "test" and back.dense is None
    assert np.allclose(back.points, pts, atol=1e-5)
    assert back.face_index[0] == -1 and np.allclose(back.barycentric[0], 0.0)
    assert np.array_equal(back.face_index[1:], space.faces(faces[1:]))
    rebuilt = np.einsum("ij,ijk->ik", back.barycentric[1:], rig.points[rig.faces[back.face_index[1:]]])
    assert np.allclose(rebuilt, pts[1:], atol=1e-5)
    assert np.allclose(back.confidence, lm.confidence, atol=1e-6)
    # muscles and expressions
    (m,) = rig.muscles
    assert m.name == "zyg_major_L" and m.insertion_face == space.faces([faces[1]])[0]
    assert np.allclose(m.insertion, pts[1], atol=1e-5) and np.allclose(m.origin, pts[3] * 0.9, atol=1e-5)
    assert [r.name for r in rig.expressions] == [r.name for r in recipes]
    # as stored: the skin mesh's local space
    local = read_rig(stage, local=True)
    assert np.allclose(local.landmarks.points, space.points(pts), atol=1e-5)


def test_read_rig_without_a_rig_names_the_file(tmp_path):
    from pxr import Usd

    path = tmp_path / "plain.usda"
    path.write_text('#usda 1.0\ndef Xform "X" {}\n')
    stage = Usd.Stage.Open(str(path))
    assert find_rig_prim(stage) is None
    with pytest.raises(InputError, match="plain.usda: no prim with AutorigRigAPI"):
        read_rig(stage)
