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


def _synthetic_margins(centre, radius, cw, side=1, tilt=0.0):
    """Upper and lower margin points of an eye opening on a sphere of ``radius`` about ``centre``:
    across the eye (lateral offsets in [-0.9, 0.9] of the half width), the upper margin 25 degrees
    above ``forward`` and the lower 15 below, meeting at the corners; ``tilt`` turns the opening."""
    hw = 0.5 * float(np.linalg.norm(cw.eye_corners[side][1] - cw.eye_corners[side][0]))
    t = np.linspace(-0.9, 0.9, 15)
    shape = np.sqrt(1.0 - t * t)
    rows = []
    for angle in (np.radians(25.0) * shape + tilt * t, -np.radians(15.0) * shape + tilt * t):
        x = t * hw
        rho = np.sqrt(np.maximum(radius * radius - x * x, 1e-12))
        rows.append(centre + x[:, None] * cw.left + (rho * np.cos(angle))[:, None] * cw.forward
                    + (rho * np.sin(angle))[:, None] * cw.up)
    return rows, hw


def test_the_lid_axis_is_found_at_the_centre_of_the_sphere_the_margins_lie_on():
    """Margins drawn on a sphere (the eyeball) around a centre off the controls' guess give back that
    centre (up and forward; the lateral position is the opening's middle, the axis runs along it),
    for several radii and tilts; points that fix no sphere (one straight line) give the guess."""
    from usd_autorig.simulation.bones import _lid_centre

    _v, _f, _ms, c = sphere_head()
    mid = 0.5 * (c.eye_corners[1][0] + c.eye_corners[1][1])
    rng = np.random.default_rng(4)
    for _ in range(5):
        truth = c.eye_centres[1] + rng.uniform(-0.05, 0.05) * c.up + rng.uniform(-0.05, 0.05) * c.forward
        truth = truth - ((truth - mid) @ c.left) * c.left
        radius = rng.uniform(0.16, 0.3)
        (upper, lower), hw = _synthetic_margins(truth, radius, c, tilt=rng.uniform(-0.2, 0.2))
        found = _lid_centre(np.concatenate([upper, lower]), c, 1, hw)
        np.testing.assert_allclose(found, truth, atol=1e-9)
    line = mid + np.outer(np.linspace(-0.1, 0.1, 9), c.left)
    np.testing.assert_array_equal(_lid_centre(line, c, 1, 0.15), c.eye_centres[1])


def _margins_on_sphere(c, centre, radius, weight):
    from usd_autorig.simulation.bones import LidMargins, _polar

    (upper, lower), hw = _synthetic_margins(centre, radius, c)
    points = np.concatenate([upper, lower])
    xu, ru, au = _polar(upper, c, 1, centre)
    xl, _, al = _polar(lower, c, 1, centre)
    k = len(upper)
    margins = LidMargins(np.arange(k), np.arange(k, 2 * k), xu, ru, au, np.maximum(au - np.interp(xu, xl, al), 0.0),
                         weight(xu / hw), 0.2 * hw, centre, np.zeros(2 * k), xl, np.zeros(k), np.zeros(2 * k))
    return margins, points, lower, hw


@pytest.mark.parametrize("radius", [0.18, 0.25])
def test_the_contact_puts_each_upper_margin_point_on_the_lower_margin_and_nothing_past_it(radius):
    """On margins drawn on a sphere, every upper-margin point turned by its closing lands on the
    lower margin's curve at its own lateral offset (SEAL of the way, at the same radius), whatever
    the margin's weight profile; random points of the lid above, at any follow, never turn past the
    lower margin at their lateral offset, and turn more the more they follow."""
    from usd_autorig.simulation.bones import SEAL, _polar

    _v, _f, _ms, c = sphere_head()
    centre = c.eye_centres[1] + 0.02 * c.up
    for weight in (lambda t: np.cos(0.5 * np.pi * t), lambda t: np.clip(1.0 - t * t, 0.0, 1.0) ** 2):
        m, _points, lower, hw = _margins_on_sphere(c, centre, radius, weight)
        turn, step = m.closing(lower, c, 1, m.upper_x, np.ones(len(m.upper)), m.upper_angle)
        _, _, al = _polar(lower, c, 1, centre)
        landed = m.upper_angle - turn
        gap = m.upper_angle - np.interp(m.upper_x, m.upper_x, al)
        inner = np.abs(m.upper_x) < 0.6 * hw
        # on the lower curve, SEAL of the way (the curve smoothed along the eye: within 2 % of the gap)
        np.testing.assert_allclose(landed[inner], (m.upper_angle - SEAL * gap)[inner], atol=0.02 * gap.max())
        np.testing.assert_allclose(step, 0.0, atol=1e-9)  # both margins lie on one sphere about the axis
        rng = np.random.default_rng(7)
        x = rng.uniform(-0.9, 0.9, 400) * hw
        angle = np.interp(x, m.upper_x, m.upper_angle) + rng.uniform(-0.3, 0.6, 400)
        follow = rng.uniform(0.0, 1.0, 400)
        t1, _ = m.closing(lower, c, 1, x, follow, angle)
        t2, _ = m.closing(lower, c, 1, x, np.minimum(follow + 0.2, 1.0), angle)
        low = np.interp(x, m.upper_x, al)
        assert (angle - t1 >= np.minimum(angle, low) - 1e-12).all()
        assert (t1 >= 0).all() and (t2 >= t1 - 1e-12).all()
        t0, s0 = m.closing(lower, c, 1, x, np.zeros(400), angle)
        assert not t0.any() and not s0.any()


def test_the_closing_lid_follows_by_its_weight_over_the_margins_and_never_past_the_margin():
    """The follow of a closing lid: in [0, 1], 0 where the lid has no weight; the margin and the skin
    at its level or beyond it on the lid's own side (the lid's thickness) move as the margin does,
    whatever their weight: 1 wherever the opening's gap is above the floor (however small the lid's
    weight there), fading only where the gap closes at the canthi; the skin above takes less the less
    its weight is, never more than the margin below it, and fades toward the corners; a point the lid
    analysis puts half on each lid takes less of each, and nothing at an even split."""
    from usd_autorig.simulation.bones import FOLLOW_FLOOR, _from_polar, _lid_follow

    _v, _f, _ms, c = sphere_head()
    centre = c.eye_centres[1]
    k = 21
    ux = np.linspace(-0.15, 0.15, k)
    uw = np.cos(np.linspace(-1.4, 1.4, k)) ** 2  # the lid's weight tapers to the corners...
    gap = np.cos(np.linspace(-np.pi / 2, np.pi / 2, k))  # ... and its gap stays open further out
    margin = _from_polar(ux, np.full(k, 0.2), np.full(k, 0.3), c, 1, centre)
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.15, 0.15, 400)
    a = 0.3 + rng.uniform(-0.1, 0.5, 400)
    pts = _from_polar(x, np.full(400, 0.2), a, c, 1, centre)
    w = rng.uniform(0.0, 1.0, 400) * (rng.uniform(size=400) > 0.2)
    own = (rng.uniform(size=400) > 0.3).astype(np.float64)
    band = 0.05

    def follow(share, points=pts, weight=w):
        return _lid_follow(np.concatenate([margin, points]), c, 1, np.r_[uw, weight], np.arange(k), centre, band,
                           np.r_[np.ones(k), share], gap)

    f = follow(own)
    fm, fp = f[:k], f[k:]
    assert ((f >= 0) & (f <= 1)).all() and not fp[w == 0].any()
    open_gap = gap >= 1.5 * FOLLOW_FLOOR * gap.max()
    np.testing.assert_allclose(fm[open_gap], 1.0)
    assert (fm[open_gap] > uw[open_gap]).any()  # the margin closes where the lid's weight is small
    assert fm[0] < 0.5 and fm[-1] < 0.5  # where the gap closes, so does the closing
    # the margin below each point: a point at the margin's level at its lateral offset
    below = _from_polar(x, np.full(400, 0.2), np.full(400, 0.3), c, 1, centre)
    taper = follow(np.ones(400), below, np.ones(400))[k:]
    assert (fp <= taper + 1e-9).all()  # never more than the margin at the same lateral offset
    level = (own > 0) & (a < 0.3 + band) & (w > 0)
    np.testing.assert_allclose(fp[level], taper[level], atol=1e-9)
    above = (w > 0) & ~level & (own > 0)
    ratio = np.minimum(w / np.maximum(np.interp(x, ux, uw), 1e-9), 1.0)
    assert (fp[above] <= ratio[above] + 1e-9).all()
    lighter = above & (a > 0.3 + 2 * band)
    assert fp[lighter & (ratio < 0.3)].max() < fp[lighter & (ratio > 0.9)].min()
    corner = lighter & (ratio > 0.9) & (np.abs(x) > 0.14)
    middle = lighter & (ratio > 0.9) & (np.abs(x) < 0.05)
    assert corner.any() and middle.any() and fp[corner].max() < fp[middle].min()
    # half on each lid: less of each, nothing at an even split; the other lid's points: nothing
    np.testing.assert_allclose(follow(np.full(400, 0.5))[k:], 0.0, atol=1e-12)
    part, whole = follow(np.full(400, 0.65))[k:], follow(np.ones(400))[k:]
    assert (part <= whole + 1e-12).all() and (part[above] < whole[above]).all()
    assert not follow(np.zeros(400))[k:].any()


def test_a_blink_on_a_shared_head_closes_the_lids_without_passing_through_the_lower_one(ict_model):
    """ICT-FaceKit identity 3 (shared data): eyeBlink solved through the whole model closes each eye's
    gap at the Multi-PIE lid points by more than 0.85 (the issue's target is 0.9; ICT's own artist
    shape closes 0.79 / 0.85 of it here), folds no triangle, and no upper-margin vertex ends below
    the lower margin at its lateral offset (the contact), measured about the lid axis."""
    from usd_autorig.simulation.bones import _polar
    from usd_autorig.training.calibrate import lid_closure

    h, model = ict_model
    recipes = [Recipe("blinkR", "arkit", eyelid_upper=(1.0, 0.0)), Recipe("blinkL", "arkit", eyelid_upper=(0.0, 1.0))]
    shapes = model.solve(recipes)
    cw = model.bones.controls
    for i, (eye, r, d) in enumerate(zip(("Right", "Left"), recipes, shapes)):
        assert lid_closure(h, d)[eye] > 0.85
        assert model.folded[r.name] == 0
        m = model.bones.margins[i]
        now = model.rest + d / model.frame.scale
        xu, _, au = _polar(now[m.upper], cw, i, m.centre)
        xl, _, al = _polar(now[m.lower], cw, i, m.centre)
        order = np.argsort(xl)
        inner = np.abs(xu - np.median(xu)) < 0.3 * np.ptp(xu)
        assert (au[inner] >= np.interp(xu[inner], xl[order], al[order]) - np.radians(1.0)).all()


def test_a_blink_raises_the_lower_lid_to_meet_the_upper_and_keeps_the_canthi(ict_model):
    """At eyeBlink 1 the lower margin's middle rises by RISE of its gap to the upper margin (about the
    lid axis), its ends (the canthi) do not move, and half a blink leaves the lower lid where it was
    (the rise starts from half closed on)."""
    from usd_autorig.simulation.bones import RISE, _polar

    _h, model = ict_model
    bones, cw = model.bones, model.bones.controls
    for i in range(2):
        m = bones.margins[i]
        shut = Recipe("blink", "arkit", eyelid_upper=(1.0, 0.0) if i == 0 else (0.0, 1.0))
        half = Recipe("half", "arkit", eyelid_upper=(0.5, 0.0) if i == 0 else (0.0, 0.5))
        _, _, a0 = _polar(model.rest[m.lower], cw, i, m.centre)
        _, _, a1 = _polar(bones.targets(shut, m.lower), cw, i, m.centre)
        _, _, au = _polar(model.rest[m.upper], cw, i, m.centre)
        gap = np.interp(m.lower_x, m.upper_x, au) - a0
        x = m.lower_x
        middle = np.abs(x - 0.5 * (x[0] + x[-1])) < 0.2 * (x[-1] - x[0])
        rise = (a1 - a0)[middle] / gap[middle]
        assert (rise > 0.6 * RISE).all() and (rise < 1.4 * RISE).all()
        assert abs(a1[0] - a0[0]) < 1e-9 and abs(a1[-1] - a0[-1]) < 1e-9
        _, _, ah = _polar(bones.targets(half, m.lower), cw, i, m.centre)
        assert (np.abs(ah - a0)[middle] < 0.02 * gap[middle]).all()
