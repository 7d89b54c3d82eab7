"""Tests of the bone targets and the skull backing (usd_autorig.simulation.bones, expressions.controls)."""

from __future__ import annotations

import numpy as np

from skin_scenes import sheet, sphere_head, waters_muscle
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.muscles.model import Skull
from usd_autorig.simulation.model import build_model


def test_move_with_jaw_turns_shifts_and_undoes():
    from usd_autorig.expressions.controls import move_with_jaw

    _v, _f, _ms, c = sphere_head()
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


def test_jaw_targets_move_the_jaw_skin_by_its_weight_and_leave_the_rest():
    from usd_autorig.expressions.controls import move_with_jaw

    v, f, ms, c = sphere_head()
    model = build_model(v, f, ms, None, c)
    bones, loc = model.bones, model.local.vertices
    r = Recipe("j", "arkit", jaw_open=20.0, jaw_forward=0.03)
    out = bones.targets(r, loc)
    rest = model.rest[loc]
    w = bones.jaw[loc]
    on = w > 0
    assert (~on).any() and (w > 0.9).any()
    np.testing.assert_array_equal(out[~on], rest[~on])
    np.testing.assert_allclose(out[on], move_with_jaw(rest[on], bones.controls, r, w[on]), atol=1e-12)
    step = np.linalg.norm(out - rest, axis=1)
    assert step[w > 0.9].min() > 0.1 > step[(w > 0) & (w < 0.01)].max()  # working frame: face sizes
    np.testing.assert_array_equal(bones.targets(Recipe("still"), loc), rest)


def test_skull_backing_holds_thin_tissue_harder():
    """A sheet over a tilted plate: the bone-backed points' depth is their height over the plate, and
    their stiffness is the median depth over theirs (clipped to [0.3, 3])."""
    v, f = sheet(21)
    plate_v, plate_f = sheet(5, size=3.0)
    plate_v[:, 2] = -0.1 - 0.03 * plate_v[:, 0]  # tissue thicker toward +x
    model = build_model(v, f, [waters_muscle()], Skull(plate_v, plate_f, np.full(len(plate_v), 0.1)), None)
    backing = model.backing
    assert backing.present and len(backing.index) > 0
    assert model.local.region[backing.index].all()
    tilt = np.array([0.03, 0.0, 1.0]) / np.hypot(0.03, 1.0)
    np.testing.assert_allclose(np.abs(backing.normal @ tilt), 1.0, atol=1e-9)
    p = v[backing.index]
    height = (p[:, 2] + 0.1 + 0.03 * p[:, 0]) / np.hypot(0.03, 1.0) / model.frame.scale
    np.testing.assert_allclose(backing.depth, height, atol=1e-9)
    stiff = backing.stiffness[backing.index]
    np.testing.assert_allclose(stiff, np.clip(np.median(backing.depth) / backing.depth, 0.3, 3.0))
    assert stiff[np.argmin(p[:, 0])] > 1.0 > stiff[np.argmax(p[:, 0])]
    others = np.setdiff1d(np.arange(len(v)), backing.index)
    assert (backing.stiffness[others] == 1.0).all()
