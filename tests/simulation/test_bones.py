"""Tests of the bone targets and the skull backing (usd_autorig.simulation.bones, expressions.controls)."""

from __future__ import annotations

import numpy as np
from skin_scenes import sphere_head

from usd_autorig.expressions.recipes import Recipe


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
