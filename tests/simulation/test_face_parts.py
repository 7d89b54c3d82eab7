"""Tests of the parts around the skin (usd_autorig.simulation.face_parts, expressions.controls): lips, followers."""

from __future__ import annotations

import numpy as np
import pytest

from skin_scenes import sheet, sphere_head
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.simulation.model import build_model


def _mouth_sheet(kind: str):
    """A 41 x 21 grid (x across the mouth, y up) with a closed slit, an open hole, or fused, at the centre row."""
    v, f = sheet(41)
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
    from usd_autorig.expressions.lips import analyse_lips
    from usd_autorig.geometry.surface import edge_lengths

    up = np.array([0.0, 1.0, 0.0])
    for kind, expect in (("slit", True), ("hole", True), ("fused", False)):
        v, f, centre = _mouth_sheet(kind)
        gap = np.array([0.0, 0.12 if kind == "hole" else 0.0, 0.0])
        lips = analyse_lips(v, f, edge_lengths(v, f), centre + gap, centre - gap, 1.0, 0.8, up=up)
        assert lips.separate is expect, kind
        assert np.isscalar(lips.geodesic_ratio)
        if kind == "slit":
            # the two lips carry opposite side labels right at the slit
            near = np.flatnonzero(np.linalg.norm(v - centre, axis=1) < 0.12)
            above, below = near[v[near, 1] > centre[1] + 1e-9], near[v[near, 1] < centre[1] - 1e-9]
            assert lips.lower[above].max() < 0.5 < lips.lower[below].min()


def test_follower_parts_move_with_the_closest_skin_point():
    from usd_autorig.expressions.parts import find_parts

    v, f, ms, c = sphere_head()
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


@pytest.mark.parametrize(("rel", "separate"), [
    ("makehuman/samples_public/mh_head_seed0001.obj", (True, True)),
    ("lee_perry_smith/LeePerrySmith_textured.glb", (False, False)),
])
def test_an_eye_with_an_opening_has_separate_lids_and_a_fused_one_does_not(shared_data, rel, separate):
    """MakeHuman identity 1 has real lids around an opening on both eyes (its right eye was taken for
    fused lids: its socket skin lies near the middle of the opening); Lee Perry-Smith's scan has none.
    Both eyes of the first get lid margins to close on, the second's lids only turn."""
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.simulation.face_parts import EYE_OPENING_RATIO

    head = load(shared_data / "heads" / rel)
    c = controls_from_mediapipe(detect_landmarks(head).dense)
    model = build_model(head.vertices, head.faces, [], None, c)
    lids = model.parts.lids
    assert tuple(a.separate for a in lids) == separate
    assert tuple(m is not None for m in model.bones.margins) == separate
    for a, s in zip(lids, separate):
        assert (a.geodesic_ratio > EYE_OPENING_RATIO) == s
