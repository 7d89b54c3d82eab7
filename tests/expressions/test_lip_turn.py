"""The lip turn turns the lip's cross-section rigidly about its long axis, into the mouth or out of it."""

from __future__ import annotations

import numpy as np

from skin_scenes import mouth_on_a_sheet
from usd_autorig.expressions.actuators import LIP_ROOT_ACROSS, LIP_TURN_DEGREES, pseudo_field


def test_the_roll_turns_each_cross_section_rigidly_in_or_out():
    v, _f, c = mouth_on_a_sheet()
    normals = np.tile([0.0, 0.0, 1.0], (len(v), 1))
    for token, below, inward in (("pseudo:lip_turn_lower", True, True), ("pseudo:lip_turn_upper", False, True),
                                 ("pseudo:lip_turn_out_lower", True, False), ("pseudo:lip_turn_out_upper", False, False)):
        idx, w, d = pseudo_field(token, v, normals, c, None)
        assert len(idx) and np.isfinite(d).all()
        on_lip = (v[idx, 1] < 1e-9) if below else (v[idx, 1] > -1e-9)
        assert on_lip.all()  # one lip only
        # the lip hinges at its root (LIP_ROOT_ACROSS mouth widths across it, behind the seam): turned
        # into the mouth the lip between the seam and the root moves back (-z) and toward the other
        # lip while the skin beyond the root comes forward; turned out, the other way round
        across = np.abs(v[idx, 1])
        root = LIP_ROOT_ACROSS * 0.8
        lip, beyond = (w > 0.5) & (across < 0.8 * root), (w > 0.5) & (across > 1.5 * root)
        toward = d[:, 1] * (1.0 if below else -1.0)  # toward the other lip
        sign = 1.0 if inward else -1.0
        assert lip.any() and beyond.any()
        assert np.all(sign * d[lip, 2] < 0) and np.all(sign * toward[lip] > 0)
        assert np.all(sign * d[beyond, 2] > 0)
        # the lip's middle (weight 1): points of one cross-section (the same x) keep their distances,
        # and the chord between two of them turns by the roll angle about the lip's axis (x)
        full = w > 1 - 1e-9
        cols = {}
        for k in np.flatnonzero(full):
            cols.setdefault(round(float(v[idx[k], 0]), 6), []).append(k)
        pairs = [(ks[0], ks[-1]) for x, ks in cols.items() if len(ks) >= 2 and abs(x) < 0.1]
        assert pairs
        for a, b in pairs:
            before = v[idx[b]] - v[idx[a]]
            after = before + d[b] - d[a]
            assert np.isclose(np.linalg.norm(after), np.linalg.norm(before), rtol=1e-9)
            assert abs(after[0] - before[0]) < 1e-9  # nothing moves along the lip's axis at the middle
            angle = np.degrees(np.arccos(np.clip(before @ after / (before @ before), -1.0, 1.0)))
            assert np.isclose(angle, LIP_TURN_DEGREES, atol=1e-6)
        # it fades out smoothly toward the corners and away from the lip
        assert w.min() < 0.05 and np.all((w >= 0) & (w <= 1))


def test_a_library_using_the_turns_leaves_the_other_shapes_as_they_were():
    """The turns' fields are cut to the region the other actuators make (as calibration fitted
    them): a model prepared for a recipe that turns a lip solves every other recipe as before."""
    from usd_autorig.expressions.actuators import LIP_TURNS, PSEUDO_ACTUATORS
    from usd_autorig.expressions.recipes import Recipe
    from usd_autorig.simulation.model import build_model

    v, f, c = mouth_on_a_sheet()
    roll = Recipe("roll", "custom", ("pseudo:lip_roll_lower",), (1.0,))
    turn = Recipe("turn", "custom", ("pseudo:lip_turn_lower",), (1.0,))
    plain = build_model(v, f, [], None, c, tokens=list(PSEUDO_ACTUATORS))
    with_turns = build_model(v, f, [], None, c, tokens=list(PSEUDO_ACTUATORS) + list(LIP_TURNS))
    (a,), (b, t) = plain.solve([roll]), with_turns.solve([roll, turn])
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert np.abs(t).max() > 1e-3  # the turn itself moves the lip
