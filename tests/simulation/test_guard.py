"""Tests of the skull guard (usd_autorig.simulation.guard)."""

from __future__ import annotations

import numpy as np

from skin_scenes import sheet, waters_muscle
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.muscles.model import Skull
from usd_autorig.simulation.model import build_model


def test_skull_guard_keeps_the_skin_outside_the_skull():
    """A sheet over a flat skull plate: points pushed through the plate come back out with the clearance,
    their neighbours lift with them (never inward), and a slide along the plate is left alone."""
    v, f = sheet(21)
    plate_v, plate_f = sheet(5, size=3.0)
    plate_v[:, 2] = -0.1
    skull = Skull(plate_v, plate_f, np.full(len(plate_v), 0.1))
    model = build_model(v, f, [waters_muscle()], skull, None)
    (piece,) = model.guard.pieces  # no controls: one piece, the cranium
    guarded = piece.points
    assert not piece.moves_with_jaw and len(guarded) > 0
    rest = model.rest[model.local.vertices].T[:, :, None]
    x = np.repeat(rest, 2, axis=2).copy()
    inner = guarded[np.abs(v[model.local.vertices[guarded], :2]).max(axis=1) < 0.7]  # over the plate, off its rim
    g = inner[: len(inner) // 2]
    x[2, g, 0] -= 0.3 / model.frame.scale  # through the plate
    x[0, g, 1] += 0.05 / model.frame.scale  # a slide along it: untouched
    recipes = [Recipe("a"), Recipe("b")]
    out, moved = model.guard.apply(x.copy(), rest.repeat(2, axis=2), recipes)
    assert moved[0] >= len(g) and moved[1] == 0
    depth_w = 0.1 / model.frame.scale
    np.testing.assert_allclose(out[2, g, 0], rest[2, g, 0] - depth_w + model.settings.skull_clearance * depth_w,
                               atol=1e-9)
    lift = out[:, :, 0] - x[:, :, 0]
    assert np.abs(lift[:2]).max() < 1e-12 and lift[2].min() >= 0.0  # only ever outward, along the plate normal
    others = np.setdiff1d(np.arange(len(model.local.vertices)), g)
    assert lift[2, others].max() > 0  # the neighbours lift too
    assert (out[2, :, 0] >= -depth_w).all()
    np.testing.assert_array_equal(out[:, :, 1], x[:, :, 1])
