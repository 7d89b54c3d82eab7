"""Tests of the bone targets and the skull backing (usd_autorig.simulation.bones, expressions.controls)."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_a_head_without_an_eye_opening_has_no_lid_margins():
    """The sphere head's lids are one fused surface: nothing to close, the lids only turn."""
    v, f, ms, c = sphere_head()
    bones = build_model(v, f, ms, None, c).bones
    assert bones.margins == (None, None)
    assert not bones.contact.any()


@pytest.fixture(scope="module")
def ict_model(shared_data):
    from usd_autorig.training.calibrate import ict_heads

    h = ict_heads(str(shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz"), [3])[0]
    return h, build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls)


def test_a_blink_puts_the_upper_lid_margin_on_the_lower_one(ict_model):
    """On an ICT-FaceKit head (lids around an opening, modelled with thickness) the blink's targets
    bring the upper margin onto the lower margin's targets (the middle of the opening within a fifth
    of its gap at rest), close the Multi-PIE lid points' gap, half a blink goes part way, and the
    other eye stays."""
    from usd_autorig.training.calibrate import lid_closure

    h, model = ict_model
    bones = model.bones
    every = np.arange(model.n)
    for i, eye in enumerate(("Right", "Left")):
        m = bones.margins[i]
        assert m is not None and len(m.upper) >= 10 and len(m.lower) >= 10
        assert bones.contact[m.upper].all() and bones.contact[m.lower].all()

        def gap(points, lower):  # per upper-margin vertex, the distance to the lower margin
            return np.linalg.norm(points[:, None] - lower[None], axis=2).min(axis=1)

        rest_gap = gap(model.rest[m.upper], model.rest[m.lower])
        shut = Recipe("blink", "arkit", eyelid_upper=(1.0, 0.0) if i == 0 else (0.0, 1.0))
        half = Recipe("half", "arkit", eyelid_upper=(0.5, 0.0) if i == 0 else (0.0, 0.5))
        t_shut, t_half = bones.targets(shut, every), bones.targets(half, every)
        # the middle half of the opening meets; toward the corners the lid fades out with its weight
        x = m.upper_x
        middle = np.abs(x - 0.5 * (x[0] + x[-1])) < 0.25 * (x[-1] - x[0])
        assert (gap(t_shut[m.upper], t_shut[m.lower])[middle] < 0.2 * rest_gap[middle]).all()
        assert gap(t_shut[m.upper], t_shut[m.lower]).mean() < 0.45 * rest_gap.mean()
        assert 0.3 < (gap(t_half[m.upper], t_half[m.lower]) / rest_gap)[middle].mean() < 0.8
        closure = lid_closure(h, (t_shut - model.rest) * model.frame.scale)
        assert closure[eye] > 0.7
        other = bones.margins[1 - i]
        np.testing.assert_array_equal(t_shut[other.upper], model.rest[other.upper])


def test_lids_that_open_or_squint_turn_as_without_margins(ict_model):
    """The contact acts only on a closing upper lid: eyeWide, a squint and a look down give the same
    targets as the turning-only lid."""
    from dataclasses import replace

    _h, model = ict_model
    bones = model.bones
    plain = replace(bones, margins=(None, None))
    every = np.arange(model.n)
    for r in (Recipe("wide", "arkit", eyelid_upper=(-1.0, -1.0)), Recipe("squint", "arkit", eyelid_lower=(1.0, 1.0)),
              Recipe("down", "arkit", eye_pitch=(-20.0, -20.0))):
        np.testing.assert_allclose(bones.targets(r, every), plain.targets(r, every), atol=1e-12)
