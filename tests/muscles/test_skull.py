"""Tests of usd_autorig.muscles.skull: depth table, offset-skin fit, quality, projection."""

from __future__ import annotations

import numpy as np
import pytest

from meshes import ict_skin_faces
from usd_autorig.errors import InputError
from usd_autorig.muscles import skull as S
from usd_autorig.muscles.model import Skull
from usd_autorig.training.templates import ict_muscles, load_template, template_mediapipe


def _sphere(radius=1.0, subdivisions=4):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def test_depth_table_is_complete_and_sourced():
    names = [row[0] for row in S.DEPTH_TABLE]
    assert len(names) == 19 and len(set(names)) == 19
    anchors = [i for _n, ids, _m, _f in S.DEPTH_TABLE for i in ids]
    assert len(set(anchors)) == len(anchors)
    for _name, ids, male, female in S.DEPTH_TABLE:
        assert all(0 <= i < 468 for i in ids) and len(ids) in (1, 2)
        assert 2.0 <= male <= 30.0 and 2.0 <= female <= 30.0
    assert "Hona & Stephan" in S.DEPTH_SOURCE and "10.1007/s00414-023-03087-x" in S.DEPTH_SOURCE
    # every row names the T-Table pair its value comes from; the T-Table is pooled over sex
    assert set(S.DEPTH_ROW_SOURCE) == set(names)
    for name, _ids, male, female in S.DEPTH_TABLE:
        assert S.DEPTH_ROW_SOURCE[name].startswith("T-Table 2023")
        assert male == female


def test_vertex_normals_point_outward_on_a_sphere():
    v, f = _sphere()
    n = S.vertex_normals(v, f)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", n, v / np.linalg.norm(v, axis=1, keepdims=True)) > 0.99)


def test_self_intersection_count_on_simple_shapes():
    v, f = _sphere(subdivisions=2)
    assert S._self_intersections(v, f) == 0
    # a second sphere overlapping the first crosses it
    v2 = np.concatenate([v, v + [0.5, 0, 0]])
    f2 = np.concatenate([f, f + len(v)])
    assert S._self_intersections(v2, f2) > 0


def test_projection_onto_a_sphere_skull():
    v, f = _sphere(radius=0.8)
    skull = Skull(vertices=v, faces=f, tissue_depth=np.full(len(v), 0.2))
    pts = np.array([[1.0, 0, 0], [0, 1.0, 0], [0.0, 0.0, 0.1]])
    proj, face, bary = S.project_onto_skull(skull, pts, -pts / np.linalg.norm(pts, axis=1, keepdims=True))
    assert np.allclose(np.linalg.norm(proj, axis=1), 0.8, atol=0.01)
    assert np.allclose(np.einsum("ij,ijk->ik", bary, v[f[face]]), proj, atol=1e-9)


def test_units_per_mm_needs_eye_corners():
    p = np.full((478, 3), np.nan)
    with pytest.raises(InputError, match="outer eye corners"):
        S.units_per_mm(p)
    p[33], p[263] = [0, 0, 0], [96.3, 0, 0]
    assert S.units_per_mm(p) == pytest.approx(1.0)


def _ict_head(shared_data, seed, scale=1.0, rotation=None):
    model = np.load(shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz")
    w = np.random.default_rng(seed).standard_normal(100).astype(np.float32)
    v = (model["neutral"] + np.tensordot(w, model["identity_modes"], 1))[:11248].astype(np.float64)
    f = ict_skin_faces(model)
    dense = template_mediapipe(v, load_template("ict"))
    if rotation is not None:
        v = v @ rotation.T
        dense = dense @ rotation.T
    return v * scale, f, dense * scale


@pytest.mark.parametrize("seed", [1, 2])
def test_skull_inside_skin_with_positive_thickness(shared_data, seed):
    v, f, dense = _ict_head(shared_data, seed)
    skull = S.fit_skull_mesh(v, f, dense)
    q = S.skull_quality(skull, v, f)
    assert q.outside == 0
    assert q.self_intersections == 0
    assert q.min_thickness_mm > 0.3
    assert 3.0 < q.mean_thickness / skull.units_per_mm < 15.0
    assert q.max_dihedral_deg < 90.0
    # the face is covered: forehead, cheeks and chin are bone-backed
    region = set(skull.skin_vertex.tolist())
    near = np.linalg.norm(v[:, None, :] - dense[[151, 50, 280, 199]][None], axis=2).argmin(axis=0)
    assert all(int(i) in region for i in near)
    # outward-facing, like the skin
    import trimesh

    sk = trimesh.Trimesh(skull.vertices, skull.faces, process=False)
    skin_n = S.vertex_normals(v, f)[skull.skin_vertex]
    assert np.mean(np.einsum("ij,ij->i", sk.vertex_normals, skin_n) > 0) > 0.95


def test_skull_fit_is_invariant_to_rotation_and_scale(shared_data):
    c, s = np.cos(0.7), np.sin(0.7)
    rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    v, f, dense = _ict_head(shared_data, 3)
    v2, f2, dense2 = _ict_head(shared_data, 3, scale=10.0, rotation=rot)
    a = S.fit_skull_mesh(v, f, dense)
    b = S.fit_skull_mesh(v2, f2, dense2)
    assert np.array_equal(a.skin_vertex, b.skin_vertex)
    err = np.linalg.norm(a.vertices @ rot.T * 10.0 - b.vertices, axis=1)
    # identical up to round-off, except where a borderline point is thinned differently (< 1 mm)
    assert np.median(err) < 1e-6 * 10.0 * np.ptp(v)
    assert err.max() < 10.0 * 0.1 * a.units_per_mm / 0.1


def test_muscle_origins_on_skull_insertions_on_skin(shared_data):
    import trimesh

    from usd_autorig.io.load import load
    from usd_autorig.muscles.layer import build_muscles

    head = load(shared_data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0001.obj")
    dense = template_mediapipe(head.vertices, load_template("ict"))
    layer = build_muscles(head, dense)
    skull = trimesh.Trimesh(layer.skull.vertices, layer.skull.faces, process=False)
    skin = trimesh.Trimesh(head.vertices, head.faces, process=False)
    linear = layer.muscles[:23]
    _c, d_o, _t = trimesh.proximity.closest_point(skull, np.stack([m.origin for m in linear]))
    _c, d_i, _t = trimesh.proximity.closest_point(skin, np.stack([m.insertion for m in linear]))
    assert d_o.max() < 1e-6 and d_i.max() < 1e-6
    for m in linear:
        assert m.origin_face >= 0 and m.insertion_face >= 0
        assert np.allclose(m.origin_barycentric @ layer.skull.vertices[layer.skull.faces[m.origin_face]], m.origin, atol=1e-6)
        assert np.allclose(m.insertion_barycentric @ head.vertices[head.faces[m.insertion_face]], m.insertion, atol=1e-6)
    # the MediaPipe-anchor placement lands near the template ground truth on ICT
    truth = ict_muscles(head.vertices)[:23]
    re = [(np.linalg.norm(m.origin - t.origin) + np.linalg.norm(m.insertion - t.insertion)) / 2 / t.length
          for m, t in zip(linear, truth)]
    assert np.mean(re) < 0.1


def test_signed_distance_with_a_built_tree_matches_libigl():
    import igl
    import trimesh

    from usd_autorig.geometry.surface import ClosestPoints

    box = trimesh.creation.box(extents=(2.0, 1.0, 1.5))  # edges and corners, convex
    bowl = trimesh.creation.icosphere(subdivisions=2)
    bowl.vertices[:, 2] *= np.where(bowl.vertices[:, 2] > 0, -0.3, 1.0)  # a dent: concave edges and saddles
    rng = np.random.default_rng(3)
    for mesh in (box, bowl):
        v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
        pts = np.vstack([rng.uniform(-1.5, 1.5, (3000, 3)), v + 1e-3 * rng.normal(size=v.shape),
                         v * 1.2, v * 0.8])
        want = igl.signed_distance(pts, v, f, igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
        got = ClosestPoints(v, f).signed(pts)
        np.testing.assert_allclose(got[0], want[0], atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(got[3], axis=1), 1.0, atol=1e-12)
