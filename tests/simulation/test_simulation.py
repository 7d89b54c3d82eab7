"""Tests of the muscle-driven skin model (usd_autorig.simulation.model, actuators, controls)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from usd_autorig.expressions.actuators import muscle_field, vertex_normals
from usd_autorig.expressions.controls import controls_from_multipie68, face_controls
from usd_autorig.expressions.recipes import Recipe, mirror_recipe
from usd_autorig.geometry.folds import inverted_triangles
from usd_autorig.muscles.model import Muscle
from usd_autorig.simulation.model import build_model, simulate_expressions


def _sheet(n: int = 41, size: float = 2.0):
    """A flat square sheet in z = 0, normals +z, n x n vertices."""
    xs = np.linspace(-size / 2, size / 2, n)
    gx, gy = np.meshgrid(xs, xs, indexing="xy")
    v = np.c_[gx.ravel(), gy.ravel(), np.zeros(n * n)]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    return v, f


def _waters_muscle():
    return Muscle(
        "test_linear", "linear", "midline", (12,), origin=np.array([-0.6, 0.0, -0.05]),
        insertion=np.array([0.2, 0.0, 0.0]), contraction_limit=0.1, influence_angle=40.0,
        start_radius=0.72, falloff_radius=1.12,
    )


def test_waters_field_profile_on_flat_sheet():
    v, f = _sheet()
    m = _waters_muscle()
    fld = muscle_field(m, v, vertex_normals(v, f), faces=f)
    o = m.origin
    rel = v[fld.index] - o
    dist = np.linalg.norm(rel, axis=1)
    axis = (m.insertion - o) / m.length
    mu = np.arccos(np.clip(rel @ axis / dist, -1, 1))
    omega = np.radians(m.influence_angle)
    ang = np.cos(mu / omega * np.pi / 2)
    rs, rf = m.start_radius, m.falloff_radius
    rad = np.where(dist <= rs, np.cos((1 - dist / rs) * np.pi / 2), np.cos((dist - rs) / (rf - rs) * np.pi / 2))
    np.testing.assert_allclose(fld.weight, ang * rad, atol=1e-9)
    # every moved vertex is inside the cone and the fall-off radius; it moves toward the origin in the sheet
    assert np.all(mu <= omega + 1e-9) and np.all(dist <= rf + 1e-9)
    to_origin = (o - v[fld.index])[:, :2]
    cos = np.sum(fld.displacement[:, :2] * to_origin, axis=1) / (
        np.linalg.norm(fld.displacement[:, :2], axis=1) * np.linalg.norm(to_origin, axis=1) + 1e-30)
    assert np.all(cos[fld.weight > 1e-3] > 0.999)
    assert np.allclose(fld.displacement[:, 2], 0.0)


def test_linear_muscle_solve_pulls_toward_origin_with_falloff():
    v, f = _sheet()
    m = _waters_muscle()
    model = build_model(v, f, [m], None, None)
    (d,) = model.solve([Recipe("pull", "muscle", ("test_linear",), (1.0,))])
    # along the muscle axis: motion toward the origin (-x), largest near Rs, nothing past Rf or behind the origin
    on_axis = np.flatnonzero(np.abs(v[:, 1]) < 1e-9)
    x = v[on_axis, 0]
    dx = d[on_axis, 0]
    dist = x - m.origin[0]
    core = (dist > 0.3) & (dist < 0.9)
    assert np.all(dx[core] < 0)
    peak = dist[np.argmin(dx)]
    assert 0.45 < peak < 0.95
    assert np.abs(d[on_axis][dist > 1.35]).max() < 0.1 * np.abs(dx).max()
    assert np.abs(d[on_axis][dist < -0.2]).max() < 0.1 * np.abs(dx).max()
    # far from the muscle nothing moves at all
    far = np.linalg.norm(v - m.origin, axis=1) > 1.5
    assert np.abs(d[far]).max() == 0.0


def test_zero_activation_gives_zero_motion():
    v, f = _sheet(21)
    model = build_model(v, f, [_waters_muscle()], None, None)
    (d,) = model.solve([Recipe("rest", "muscle", ("test_linear",), (0.0,))])
    assert np.abs(d).max() < 1e-9



def test_vertices_only_in_degenerate_triangles_stay_put():
    """A vertex that no usable triangle touches is pinned to its rest place, not pulled to the origin."""
    v, f = _sheet(21)
    # two extra vertices inside the muscle's reach, used only by a zero-area triangle (collinear with
    # a sheet vertex), as decimated and subdivided scans often have
    a = int(np.argmin(np.linalg.norm(v - [0.3, 0.0, 0.0], axis=1)))
    extra = v[a] + np.array([[0.02, 0.0, 0.0], [0.04, 0.0, 0.0]])
    v2 = np.r_[v, extra]
    n = len(v)
    f2 = np.r_[f, [[a, n, n + 1]]]
    model = build_model(v2, f2, [_waters_muscle()], None, None)
    rest, pull = model.solve([Recipe("rest", "muscle", ("test_linear",), (0.0,)),
                              Recipe("pull", "muscle", ("test_linear",), (1.0,))])
    assert np.abs(rest).max() < 1e-9
    assert np.abs(pull[n:]).max() < 1e-9
    assert np.abs(pull[:n]).max() > 1e-3

def _sphere_head():
    """A symmetric sphere 'head' (radius 1, face toward +z) with mirrored face points and muscles."""
    s = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    v = np.asarray(s.vertices, float)
    f = np.asarray(s.faces, np.int64)
    # make it exactly mirror-symmetric in x: snap to the mirror of a KD partner
    def on(p):
        p = np.asarray(p, float)
        return p / np.linalg.norm(p)
    def pair(p):
        p = np.asarray(p, float)
        return [on(p * [-1, 1, 1]), on(p)]
    c = face_controls(
        eye_corners=[pair([0.12, 0.3, 0.95])[::-1][::-1], pair([0.45, 0.3, 0.85])][0:1] * 0 + [
            [on([-0.12, 0.3, 0.95]), on([-0.45, 0.3, 0.85])], [on([0.12, 0.3, 0.95]), on([0.45, 0.3, 0.85])]],
        lid_upper=[on([-0.28, 0.36, 0.9]), on([0.28, 0.36, 0.9])],
        lid_lower=[on([-0.28, 0.25, 0.92]), on([0.28, 0.25, 0.92])],
        mouth_corners=[on([-0.25, -0.45, 0.86]), on([0.25, -0.45, 0.86])],
        lip_upper=on([0.0, -0.42, 0.9]), lip_lower=on([0.0, -0.48, 0.88]), chin=on([0.0, -0.85, 0.5]),
        jaw_joints=[on([-0.95, 0.1, 0.2]), on([0.95, 0.1, 0.2])],
    )
    ms = []
    for sfx, sx in (("_R", -1.0), ("_L", 1.0)):
        o = on([0.6 * sx, 0.05, 0.8]) * 0.9
        i = on([0.3 * sx, -0.45, 0.86])
        ms.append(Muscle("zyg_major" + sfx, "linear", "left" if sx > 0 else "right", (12,), o, i,
                         contraction_limit=0.3, influence_angle=40, start_radius=0.9 * np.linalg.norm(i - o),
                         falloff_radius=1.4 * np.linalg.norm(i - o)))
    return v, f, ms, c


def _mirror_map(v):
    from scipy.spatial import cKDTree

    d, j = cKDTree(v).query(v * [-1, 1, 1])
    return j, d


def test_symmetric_head_mirrored_recipes_give_mirrored_shapes():
    v, f, ms, c = _sphere_head()
    j, d = _mirror_map(v)
    assert d.max() < 1e-6  # the icosphere is mirror symmetric
    smile = Recipe("smileL", "arkit", ("zyg_major_L",), (1.0,), jaw_sideways=0.05, eyelid_upper=(0.0, 0.7))
    shapes, _ = simulate_expressions(v, f, ms, None, c, [smile, mirror_recipe(smile, "smileR")])
    a, b = shapes["smileL"], shapes["smileR"]
    assert np.abs(a).max() > 0.01
    mirrored = b[j] * [-1, 1, 1]
    assert np.abs(mirrored - a).max() < 1e-3 * np.abs(a).max() + 1e-6



def test_workers_do_not_change_the_shapes():
    v, f, ms, c = _sphere_head()
    model = build_model(v, f, ms, None, c)
    recipes = [Recipe(f"r{k}", "muscle", (m.name,), (0.5 + 0.1 * k,), jaw_open=2.0 * k)
               for k, m in enumerate(ms)] * 2
    one = model.solve(recipes, chunk=2, workers=1)
    report = model.report()
    two = model.solve(recipes, chunk=2, workers=3)
    assert model.report().folded == report.folded and model.report().settled == report.settled
    assert len(one) == len(two) == len(recipes)
    assert max(np.abs(a).max() for a in one) > 1e-3
    for a, b in zip(one, two):
        assert np.array_equal(a, b)

def test_jaw_rotation_keeps_upper_face_still():
    v, f, ms, c = _sphere_head()
    shapes, rep = simulate_expressions(v, f, ms, None, c, [Recipe("jawOpen", "arkit", jaw_open=20.0)])
    d = shapes["jawOpen"]
    upper_face = (v - c.eye_centres.mean(axis=0)) @ c.up > -0.1 * c.face_size
    chin = ((v - c.chin) @ c.up < 0.05) & (v @ c.forward > 0.3)
    size = np.linalg.norm(d, axis=1)
    assert size[upper_face].max() < 0.02 * size.max()
    assert size[chin].min() > 0.05


def _ict_head(path):
    mesh = trimesh.load(path, process=False)
    meta = json.loads(path.with_suffix(".json").read_text())
    v = np.asarray(mesh.vertices, float)
    return v, np.asarray(mesh.faces, np.int64), np.asarray(meta["landmarks_multipie68_xyz"], float)


def test_no_inverted_triangles_on_shared_ict_head(heads):
    v, f, lm = _ict_head(heads["ict_facekit"])
    c = controls_from_multipie68(lm)
    recipes = [
        Recipe("jawOpen", "arkit", jaw_open=20.0),
        Recipe("wide", "arkit", eyelid_upper=(-1.0, -1.0)),
        Recipe("squint", "arkit", eyelid_lower=(0.8, 0.8)),
        Recipe("puff", "arkit", ("pseudo:puff_L", "pseudo:puff_R"), (1.0, 1.0)),
    ]
    shapes, rep = simulate_expressions(v, f, [], None, c, recipes)
    assert rep.lips_separate  # ICT's lips are separate surfaces
    for name, d in shapes.items():
        assert np.isfinite(d).all()
        folded, _turned = inverted_triangles(v, f, d)
        assert folded == 0, name
        assert np.abs(d).max() > 0.05, name


def test_fold_repair_unfolds_a_crafted_fold_and_leaves_the_rest():
    v, f = _sheet(41)
    model = build_model(v, f, [_waters_muscle()], None, None)
    loc = model.loc
    rest = model.v0[loc].T[:, :, None].copy()
    # fold the sheet locally: one free vertex dragged three edge lengths across its neighbours
    centre = int(np.argmin(np.linalg.norm(model.v0[loc] - model.v0[loc].mean(axis=0), axis=1)))
    assert model.loc_is_free[centre]
    edge = np.linalg.norm(v[1] - v[0]) / model.scale
    x = rest.copy()
    x[0, centre, 0] += 3.0 * edge
    def folded(pos):
        disp = np.zeros((len(v), 3))
        disp[loc] = (pos[:, :, 0].T - model.v0[loc]) * model.scale
        return inverted_triangles(v, f, disp)[0]
    assert folded(x) > 0
    fixed, relaxed, left = model._untangle(x.copy())
    assert folded(fixed) == 0 and left[0] == 0 and relaxed[0] > 0
    moved = np.abs(fixed - rest)[:, :, 0].max(axis=0) > 1e-12
    far = np.linalg.norm(model.v0[loc] - model.v0[loc][centre], axis=1) > 20 * edge
    assert moved[centre] and not moved[far].any()


def _mouth_sheet(kind: str):
    """A 41 x 21 grid (x across the mouth, y up) with a closed slit, an open hole, or fused, at the centre row."""
    v, f = _sheet(41)
    v = v[v[:, 1] <= 0.5 + 1e-9]
    v = v[v[:, 1] >= -0.5 - 1e-9]
    nx = 41
    xs = np.linspace(-1, 1, nx)
    ny = len(v) // nx
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    mid = ny // 2
    if kind == "slit":  # the centre row is split between x = -0.5 and 0.5: upper faces get copies
        inner = np.flatnonzero(np.abs(xs) < 0.5 - 1e-9)
        copies = len(v) + np.arange(len(inner))
        v = np.r_[v, v[idx[mid, inner]]]
        remap = np.arange(len(v))
        remap[idx[mid, inner]] = copies
        above = v[f].mean(axis=1)[:, 1] > v[idx[mid, 0], 1]
        f[above] = remap[f[above]]
    elif kind == "hole":  # an elliptical opening
        cen = v[f].mean(axis=1)
        f = f[(cen[:, 0] / 0.5) ** 2 + (cen[:, 1] / 0.12) ** 2 > 1.0]
    return v, f, v[idx[mid, nx // 2]]


def test_lip_analysis_tells_separate_from_fused():
    from usd_autorig.expressions.actuators import edge_graph
    from usd_autorig.expressions.controls import analyse_lips

    up = np.array([0.0, 1.0, 0.0])
    for kind, expect in (("slit", True), ("hole", True), ("fused", False)):
        v, f, centre = _mouth_sheet(kind)
        gap = np.array([0.0, 0.12 if kind == "hole" else 0.0, 0.0])
        lips = analyse_lips(v, f, edge_graph(v, f), centre + gap, centre - gap, 1.0, 0.8, up=up)
        assert lips.separate is expect, kind
        assert np.isscalar(lips.geodesic_ratio)
        if kind == "slit":
            # the two lips carry opposite side labels right at the slit
            near = np.flatnonzero(np.linalg.norm(v - centre, axis=1) < 0.12)
            above, below = near[v[near, 1] > centre[1] + 1e-9], near[v[near, 1] < centre[1] - 1e-9]
            assert lips.lower[above].max() < 0.5 < lips.lower[below].min()


def test_follower_parts_move_with_the_closest_skin_point():
    from usd_autorig.expressions.controls import find_parts

    v, f, ms, c = _sphere_head()
    # a small strip (a lash line) hovering just off the forehead: a follower part
    xs = np.linspace(-0.2, 0.2, 9)
    strip = np.concatenate([np.c_[xs, np.full(9, 0.6), np.full(9, 0.0)], np.c_[xs, np.full(9, 0.62), np.full(9, 0.0)]])
    strip[:, 2] = np.sqrt(1.0 - strip[:, 0] ** 2 - strip[:, 1] ** 2) * 1.01
    k = np.arange(8)
    sf = np.r_[np.c_[k, k + 1, k + 10], np.c_[k, k + 10, k + 9]] + len(v)
    v2, f2 = np.r_[v, strip], np.r_[f, sf]
    parts = find_parts(v2, f2, c)
    fol = np.flatnonzero(parts.follow >= 0)
    assert set(fol) == set(range(len(v), len(v2)))
    w, corners = parts.follow_weights[fol], parts.follow_corners[fol]
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    assert (w >= 0).all() and parts.skin[corners].all()
    # the weights give the closest skin point: just under the strip, on the (faceted) unit sphere
    foot = np.einsum("kc,kcj->kj", w, v2[corners])
    assert np.abs(np.linalg.norm(foot, axis=1) - 1.0).max() < 5e-3
    assert np.linalg.norm(foot - v2[fol] / 1.01, axis=1).max() < 5e-3
    # a shape moves the strip as the skin under it moves: a smooth skin field gives a smooth strip
    model = build_model(v2, f2, ms, None, c)
    (d,) = model.solve([Recipe("smile", "arkit", ("zyg_major_L", "zyg_major_R"), (1.0, 1.0), jaw_open=8.0)])
    np.testing.assert_allclose(d[fol], np.einsum("kc,kcj->kj", w, d[corners]), atol=1e-12)


def test_rigid_patches_settle_a_fold_and_keep_the_motion_around_it():
    """A rotated sheet with one vertex dragged across its neighbours: the settled sheet has no fold,
    the fold's patch moves rigidly with the rest of the sheet, and far vertices keep their motion."""
    from usd_autorig.geometry.folds import FoldPatches

    v, f = _sheet(31)
    angle = np.radians(20.0)
    rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    moved = v @ rot.T + [0.1, 0.0, 0.3]
    centre = int(np.argmin(np.linalg.norm(v, axis=1)))
    edge = np.linalg.norm(v[1] - v[0])
    moved[centre] += 3.0 * edge * rot[:, 0]
    border = (np.abs(v[:, :2]).max(axis=1) > 0.999)
    patches = FoldPatches(v, f, np.ones(len(f), bool), ~border, unit=2.0)  # the sheet: 2 x 2 face sizes
    x = moved.T[:, :, None].copy()
    assert patches.count(x)[0] > 0
    out, touched, left = patches.settle(x.copy())
    assert left[0] == 0 and 0 < touched[0] < len(v) // 4
    assert (patches.folded(out)[:, 0] & patches.counted).sum() == 0
    rigid = v @ rot.T + [0.1, 0.0, 0.3]
    far = np.linalg.norm(v - v[centre], axis=1) > 12 * edge
    np.testing.assert_allclose(out[:, far, 0].T, rigid[far], atol=1e-12)
    assert np.linalg.norm(out[:, centre, 0] - rigid[centre]) < 0.5 * edge  # was 3 edges off: back with the sheet


def test_skull_guard_keeps_the_skin_outside_the_skull():
    """A sheet over a flat skull plate: points pushed through the plate come back out with the clearance,
    their neighbours lift with them (never inward), and a slide along the plate is left alone."""
    v, f = _sheet(21)
    plate_v, plate_f = _sheet(5, size=3.0)
    plate_v[:, 2] = -0.1
    from usd_autorig.muscles.model import Skull

    skull = Skull(plate_v, plate_f, np.full(len(plate_v), 0.1))
    model = build_model(v, f, [_waters_muscle()], skull, None)
    ((jaw, _cp, _rim, guarded, _clear, _reach),) = model.guard_pieces  # no controls: one piece, the cranium
    assert not jaw and len(guarded) > 0
    rest = model.v0[model.loc].T[:, :, None]
    x = np.repeat(rest, 2, axis=2).copy()
    inner = guarded[np.abs(v[model.loc[guarded], :2]).max(axis=1) < 0.7]  # over the plate, off its rim
    g = inner[: len(inner) // 2]
    x[2, g, 0] -= 0.3 / model.scale  # through the plate
    x[0, g, 1] += 0.05 / model.scale  # a slide along it: untouched
    recipes = [Recipe("a"), Recipe("b")]
    out, moved = model._guard(x.copy(), rest.repeat(2, axis=2), recipes)
    assert moved[0] >= len(g) and moved[1] == 0
    depth_w = 0.1 / model.scale
    np.testing.assert_allclose(out[2, g, 0], rest[2, g, 0] - depth_w + model.settings.skull_clearance * depth_w,
                               atol=1e-9)
    lift = out[:, :, 0] - x[:, :, 0]
    assert np.abs(lift[:2]).max() < 1e-12 and lift[2].min() >= 0.0  # only ever outward, along the plate normal
    others = np.setdiff1d(np.arange(len(model.loc)), g)
    assert lift[2, others].max() > 0  # the neighbours lift too
    assert (out[2, :, 0] >= -depth_w).all()
    np.testing.assert_array_equal(out[:, :, 1], x[:, :, 1])


def test_corrective_is_solved_over_its_base(caplog):
    v, f = _sheet(31)
    model = build_model(v, f, [_waters_muscle()], None, None)
    base = Recipe("base", "custom", ("test_linear",), (0.6,))
    corr = Recipe("fix", "custom", ("test_linear",), (0.4,), corrective_of="base")
    d_base, d_fix = model.solve([base, corr])
    (together,) = model.solve([base.plus(corr, "both")])
    np.testing.assert_allclose(d_base + d_fix, together, atol=1e-12)
    (alone_direct,) = model.solve([Recipe("fix", "custom", ("test_linear",), (0.4,))])
    assert np.abs(d_fix - alone_direct).max() > 1e-6  # the nonlinear solve makes the two differ
    with caplog.at_level("WARNING"):
        (alone,) = model.solve([corr])
    assert "fix corrects base" in caplog.text
    np.testing.assert_allclose(alone, alone_direct, atol=1e-12)


@pytest.mark.parametrize("source", ["lee_perry_smith", "ict_facekit", "makehuman", "meshmonk_template"])
def test_every_library_shape_on_a_shared_head_has_no_fold_and_keeps_the_skin_off_the_skull(heads, source):
    """The rig's own stages on a shared head: no triangle folds in any library shape (a corrective
    checked on top of its base), and no skin point in front of the skull at rest ends behind it
    (the two-piece skull the guard uses, checked with libigl's own signed distance)."""
    import igl

    from usd_autorig.expressions.controls import controls_from_mediapipe, move_with_jaw
    from usd_autorig.expressions.recipes import library
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.io.load import load
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.training.estimator import MusclePredictor

    head = load(heads[source])
    marks = detect_landmarks(head)
    layer = build_muscles(head, marks, predictor=MusclePredictor.load_default())
    c = controls_from_mediapipe(marks.dense)
    v, f = head.vertices, head.faces
    recipes = library([m.name for m in layer.muscles])
    model = build_model(v, f, layer.muscles, layer.skull, c)
    shapes = dict(zip([r.name for r in recipes], model.solve(recipes)))
    by = {r.name: r for r in recipes}
    sv = np.ascontiguousarray(layer.skull.vertices, dtype=np.float64)
    mand = model.skull_mandible
    skin = np.flatnonzero(model.parts.skin)
    pieces = model.skull_pieces  # (moves with the jaw, faces, rim)
    assert [jaw for jaw, _f, _r in pieces] == [False, True]
    pseudo = igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    front = [igl.signed_distance(np.ascontiguousarray(v[skin]), sv, faces, pseudo)[0] > 0 for _j, faces, _r in pieces]
    assert sum(model.report().folded.values()) == 0
    for name, d in shapes.items():
        r = by[name]
        if r.corrective_of:
            r, d = by[r.corrective_of].plus(r), d + shapes[r.corrective_of]
        assert inverted_triangles(v, f, d)[0] == 0, name
        moved = sv.copy()
        moved[mand] = move_with_jaw(moved[mand], c, r)
        for (jaw, faces, rim), was_front in zip(pieces, front):
            s, tri, _c, _n = igl.signed_distance(np.ascontiguousarray((v + d)[skin]), moved if jaw else sv, faces,
                                                 pseudo)
            assert not np.any((s < 0) & ~rim[tri] & was_front), (name, "jaw" if jaw else "cranium")


def test_cholesky_factor_solves_many_right_hand_sides_and_refuses_an_indefinite_matrix():
    """The solve's factor (CHOLMOD through cholespy) against a dense solve; a matrix that is not
    positive definite (a free patch with nothing holding it) is refused with a clear error."""
    import scipy.sparse as sp

    from usd_autorig.simulation.model import _Cholesky

    rng = np.random.default_rng(3)
    n = 300
    g = sp.random(n, n, density=0.02, random_state=4, format="csr")
    a = (g @ g.T + sp.identity(n) * 0.5).tocsr()
    b = rng.normal(size=(n, 24))
    x = _Cholesky(a).solve(b)
    np.testing.assert_allclose(x, np.linalg.solve(a.toarray(), b), rtol=1e-9, atol=1e-12)
    lap = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tolil()
    lap[0, 0] = lap[n - 1, n - 1] = 1.0  # a free chain: translation is in the null space
    with pytest.raises(ValueError, match="cannot be factored"):
        _Cholesky(lap.tocsr())


def test_move_with_jaw_turns_shifts_and_undoes():
    from usd_autorig.expressions.controls import move_with_jaw

    _v, _f, _ms, c = _sphere_head()
    pts = np.random.default_rng(1).normal(size=(20, 3))
    r = Recipe("j", "arkit", jaw_open=25.0, jaw_forward=0.05, jaw_sideways=-0.02)
    moved = move_with_jaw(pts, c, r)
    # a rigid motion: distances kept; undone by the inverse; no weight, no motion
    d0 = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    np.testing.assert_allclose(np.linalg.norm(moved[:, None] - moved[None], axis=2), d0, atol=1e-12)
    np.testing.assert_allclose(move_with_jaw(moved, c, r, inverse=True), pts, atol=1e-12)
    np.testing.assert_allclose(move_with_jaw(pts, c, r, weight=np.zeros(20)), pts, atol=1e-15)
    # the jaw-joint axis itself only shifts
    on_axis = c.jaw_pivot + np.outer([0.0, 1.0], c.left)
    shift = (0.05 * c.forward - 0.02 * c.left) * c.face_width
    np.testing.assert_allclose(move_with_jaw(on_axis, c, r), on_axis + shift, atol=1e-12)
