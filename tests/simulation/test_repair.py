"""Tests of the fold repair (usd_autorig.simulation.repair): relaxation and rigid patches."""

from __future__ import annotations

import numpy as np

from skin_scenes import sheet, waters_muscle
from usd_autorig.geometry.folds import inverted_triangles
from usd_autorig.simulation.model import build_model


def test_fold_repair_unfolds_a_crafted_fold_and_leaves_the_rest():
    v, f = sheet(41)
    model = build_model(v, f, [waters_muscle()], None, None)
    loc = model.local.vertices
    rest = model.rest[loc].T[:, :, None].copy()
    # fold the sheet locally: one free vertex dragged three edge lengths across its neighbours
    centre = int(np.argmin(np.linalg.norm(model.rest[loc] - model.rest[loc].mean(axis=0), axis=1)))
    assert model.local.is_free[centre]
    edge = np.linalg.norm(v[1] - v[0]) / model.frame.scale
    x = rest.copy()
    x[0, centre, 0] += 3.0 * edge
    def folded(pos):
        disp = np.zeros((len(v), 3))
        disp[loc] = (pos[:, :, 0].T - model.rest[loc]) * model.frame.scale
        return inverted_triangles(v, f, disp)[0]
    assert folded(x) > 0
    fixed, relaxed, left = model.repair.relax(x.copy())
    assert folded(fixed) == 0 and left[0] == 0 and relaxed[0] > 0
    moved = np.abs(fixed - rest)[:, :, 0].max(axis=0) > 1e-12
    far = np.linalg.norm(model.rest[loc] - model.rest[loc][centre], axis=1) > 20 * edge
    assert moved[centre] and not moved[far].any()


def test_rigid_patches_settle_a_fold_and_keep_the_motion_around_it():
    """A rotated sheet with one vertex dragged across its neighbours: the settled sheet has no fold,
    the fold's patch moves rigidly with the rest of the sheet, and far vertices keep their motion."""
    from usd_autorig.geometry.folds import FoldPatches

    v, f = sheet(31)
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


def test_the_relaxation_holds_the_held_vertices_away_from_the_folds():
    """A fold by a row of held vertices (a lid margin): the relaxation unfolds it moving the held
    ones only at the fold and the ring around it, so held vertices a few rings away keep their
    solved motion."""
    from usd_autorig.simulation.repair import FoldRepair

    v, f = sheet(41)
    model = build_model(v, f, [waters_muscle()], None, None)
    loc = model.local.vertices
    rest = model.rest[loc].T[:, :, None].copy()
    p = model.rest[loc]
    centre = int(np.argmin(np.linalg.norm(p - p.mean(axis=0), axis=1)))
    edge = np.linalg.norm(v[1] - v[0]) / model.frame.scale
    # the row through the fold, moved up as a whole (the margin's motion), then the fold
    row = (np.abs(p[:, 1] - p[centre, 1]) < 0.1 * edge) & model.local.is_free
    x = rest.copy()
    x[2, row, 0] += 0.5 * edge
    x[0, centre, 0] += 3.0 * edge
    held = np.zeros(model.n, bool)
    held[loc[row]] = True
    skin = f[np.isin(f, loc).all(axis=1)]
    held_repair = FoldRepair.build(model.rest, skin, model.local, model.settings, held)
    out, relaxed, left = held_repair.relax(x.copy())
    assert left[0] == 0 and relaxed[0] > 0
    far = row & (np.linalg.norm(p - p[centre], axis=1) > 4 * edge)
    assert far.sum() > 10
    np.testing.assert_array_equal(out[:, far, 0], x[:, far, 0])
    assert row[centre] and np.abs(out[:, centre, 0] - x[:, centre, 0]).max() > 0.5 * edge  # the fold itself moves
