"""Tests of the composed skin model (usd_autorig.simulation.model): whole solves, from a sheet to the shared heads."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from skin_scenes import mirror_map, sheet, sphere_head, waters_muscle
from usd_autorig.expressions.controls import controls_from_multipie68
from usd_autorig.expressions.recipes import Recipe, mirror_recipe
from usd_autorig.geometry.folds import inverted_triangles
from usd_autorig.simulation.model import build_model, simulate_expressions


def test_linear_muscle_solve_pulls_toward_origin_with_falloff():
    v, f = sheet()
    m = waters_muscle()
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
    v, f = sheet(21)
    model = build_model(v, f, [waters_muscle()], None, None)
    (d,) = model.solve([Recipe("rest", "muscle", ("test_linear",), (0.0,))])
    assert np.abs(d).max() < 1e-9


def test_vertices_only_in_degenerate_triangles_stay_put():
    """A vertex that no usable triangle touches is pinned to its rest place, not pulled to the origin."""
    v, f = sheet(21)
    # two extra vertices inside the muscle's reach, used only by a zero-area triangle (collinear with
    # a sheet vertex), as decimated and subdivided scans often have
    a = int(np.argmin(np.linalg.norm(v - [0.3, 0.0, 0.0], axis=1)))
    extra = v[a] + np.array([[0.02, 0.0, 0.0], [0.04, 0.0, 0.0]])
    v2 = np.r_[v, extra]
    n = len(v)
    f2 = np.r_[f, [[a, n, n + 1]]]
    model = build_model(v2, f2, [waters_muscle()], None, None)
    rest, pull = model.solve([Recipe("rest", "muscle", ("test_linear",), (0.0,)),
                              Recipe("pull", "muscle", ("test_linear",), (1.0,))])
    assert np.abs(rest).max() < 1e-9
    assert np.abs(pull[n:]).max() < 1e-9
    assert np.abs(pull[:n]).max() > 1e-3


def test_symmetric_head_mirrored_recipes_give_mirrored_shapes():
    v, f, ms, c = sphere_head()
    j, d = mirror_map(v)
    assert d.max() < 1e-6  # the icosphere is mirror symmetric
    smile = Recipe("smileL", "arkit", ("zyg_major_L",), (1.0,), jaw_sideways=0.05, eyelid_upper=(0.0, 0.7))
    shapes, _ = simulate_expressions(v, f, ms, None, c, [smile, mirror_recipe(smile, "smileR")])
    a, b = shapes["smileL"], shapes["smileR"]
    assert np.abs(a).max() > 0.01
    mirrored = b[j] * [-1, 1, 1]
    assert np.abs(mirrored - a).max() < 1e-3 * np.abs(a).max() + 1e-6


def test_workers_do_not_change_the_shapes():
    v, f, ms, c = sphere_head()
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
    v, f, ms, c = sphere_head()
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


def test_corrective_is_solved_over_its_base(caplog):
    v, f = sheet(31)
    model = build_model(v, f, [waters_muscle()], None, None)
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
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks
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
    mand = model.guard.mandible
    skin = np.flatnonzero(model.parts.skin)
    pieces = [(p.moves_with_jaw, p.faces, p.rim) for p in model.guard.pieces]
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


@pytest.mark.parametrize("seed", [1002, 1003])
def test_jaw_open_parts_separate_lips_on_a_held_out_ict_identity(shared_data, tmp_path, seed):
    """ICT identities calibration never saw, rigged as ``usdautorig rig`` does: the lips are found to be
    separate surfaces and jawOpen opens the inner-lip gap (Multi-PIE 61-67, 62-66, 63-65) by at least
    0.3 eye distances with no folded triangle. Seed 1002 has overlapping lips (the lower lip's edge
    tucked behind the upper one); seed 1003's open mouth used to be shut at its sides by a rigid patch
    of the fold repair spanning both lips round a corner."""
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.expressions.recipes import library
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.training.estimator import MusclePredictor

    data = np.load(shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz")
    w = np.random.default_rng(seed).standard_normal(len(data["identity_names"])).astype(np.float32)
    v = (data["neutral"] + np.tensordot(w, data["identity_modes"], 1))[:11248]
    quads = data["quads"][:11144]
    lines = [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in v]
    lines += ["f " + " ".join(str(int(i) + 1) for i in q[: 4 if q[3] >= 0 else 3]) for q in quads]
    (tmp_path / "head.obj").write_text("\n".join(lines) + "\n")
    head = load(tmp_path / "head.obj")
    marks = detect_landmarks(head)
    layer = build_muscles(head, marks, predictor=MusclePredictor.load_default())
    jaw_open = next(r for r in library([m.name for m in layer.muscles]) if r.name == "jawOpen")
    model = build_model(head.vertices, head.faces, layer.muscles, layer.skull, controls_from_mediapipe(marks.dense))
    assert model.report().lips_separate
    d = model.solve([jaw_open])[0]
    lm, x = data["landmarks_multipie68"], head.vertices
    eyes = np.linalg.norm(x[lm[36:42]].mean(axis=0) - x[lm[42:48]].mean(axis=0))
    gap = np.mean([np.linalg.norm((x + d)[lm[a]] - (x + d)[lm[b]]) for a, b in ((61, 67), (62, 66), (63, 65))])
    assert gap / eyes >= 0.3
    assert model.report().folded["jawOpen"] == 0
