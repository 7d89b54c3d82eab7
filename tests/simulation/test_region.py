"""Tests of the solved region and its local numbering (usd_autorig.simulation.region)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from skin_scenes import sheet, sphere_head
from usd_autorig.geometry.surface import edge_lengths
from usd_autorig.simulation.region import LocalVertices, face_region


def test_local_vertices_are_the_region_and_the_rim_of_its_triangles():
    v, f = sheet(11)
    region = np.linalg.norm(v[:, :2], axis=1) < 0.45
    touching = f[region[f].any(axis=1)]
    local = LocalVertices.around(region, touching)
    head_free, head_fixed = local.vertices[local.free], local.vertices[local.fixed]
    np.testing.assert_array_equal(head_free, np.flatnonzero(region))
    assert not region[head_fixed].any() and len(head_fixed) > 0
    np.testing.assert_array_equal(np.union1d(head_free, head_fixed), np.unique(touching))
    np.testing.assert_array_equal(local.position[local.vertices], np.arange(len(local.vertices)))
    assert (local.position[np.setdiff1d(np.arange(len(v)), local.vertices)] == -1).all()
    np.testing.assert_array_equal(np.flatnonzero(local.is_free), local.free)


def test_a_surface_no_actuator_reaches_has_no_region():
    n = 5
    zero = np.zeros(n)
    with pytest.raises(ValueError, match="no skin vertex"):
        face_region(zero, zero, ((zero, zero), (zero, zero)), np.ones(n, bool), csr_matrix((n, n)), 0.1)


def test_the_brow_muscles_grow_the_region_farther_than_the_other_muscles():
    v, f = sheet(41)
    graph = edge_lengths(v, f)
    n = len(v)
    zero = np.zeros(n)
    support = np.where(np.linalg.norm(v[:, :2] - [0.5, 0.0], axis=1) < 0.1, 1.0, 0.0)
    brows = np.where(np.linalg.norm(v[:, :2] - [-0.5, 0.0], axis=1) < 0.1, 1.0, 0.0)
    lids = ((zero, zero), (zero, zero))
    skin = np.ones(n, bool)
    plain = face_region(np.maximum(support, brows), zero, lids, skin, graph, 0.1)
    grown = face_region(np.maximum(support, brows), zero, lids, skin, graph, 0.1, brows, 0.3)
    assert (grown >= plain).all()
    # around the plain muscle the region is the same; around the brow muscle it reaches 0.3 along the surface
    right, left = v[:, 0] > 0, v[:, 0] < 0
    np.testing.assert_array_equal(grown[right], plain[right])
    reach = lambda r: np.linalg.norm(v[r & left, :2] - [-0.5, 0.0], axis=1).max()  # noqa: E731
    assert reach(plain) < 0.2 + 1e-9 and 0.35 < reach(grown) < 0.4 + 1e-9


def _brow_head():
    """The sphere head with a frontalis pair: insertion at the brow, origin line a third of the way
    up the forehead (under the skin), and the zygomatics."""
    from usd_autorig.muscles.model import Muscle

    v, f, ms, c = sphere_head()
    on = lambda p: np.asarray(p, float) / np.linalg.norm(p)  # noqa: E731
    for sfx, sx in (("_R", -1.0), ("_L", 1.0)):
        ins, org = on([0.15 * sx, 0.45, 0.88]), on([0.17 * sx, 0.75, 0.64]) * 0.97
        ms.append(Muscle("frontalis_med" + sfx, "sheet", "left" if sx > 0 else "right", (1,), org, ins,
                         contraction_limit=0.2, zone_length=float(np.linalg.norm(org - ins)), zone_width=0.2,
                         zone_margin=0.08))
    return v, f, ms, c


def test_the_region_reaches_the_forehead_above_the_frontalis_and_fades_to_its_rim():
    from dataclasses import replace

    from usd_autorig.expressions.recipes import Recipe
    from usd_autorig.simulation.model import build_model
    from usd_autorig.simulation.settings import SolverSettings

    v, f, ms, c = _brow_head()
    raise_brows = Recipe("raise", "custom", ("frontalis_med_R", "frontalis_med_L"), (1.0, 1.0))
    model = build_model(v, f, ms, None, c)
    old = build_model(v, f, ms, None, c, settings=replace(SolverSettings(), brow_margin=0.0, galea_slide=0.0))
    region = model.local.region
    # the forehead above the origin line (the galea, y > 0.75 on the front) is solved now
    galea = (v[:, 1] > 0.8) & (v[:, 2] > 0.3) & (np.abs(v[:, 0]) < 0.2)
    assert galea.sum() > 10 and region[galea].mean() > 0.9
    assert region.sum() > old.local.region.sum()
    (d,) = model.solve([raise_brows])
    lift = d[:, 1]
    brow = (np.abs(v[:, 1] - 0.45) < 0.05) & (np.abs(v[:, 0]) < 0.2) & (v[:, 2] > 0)
    assert lift[brow].mean() > 0
    # the galea is drawn toward the brow: the skin over it moves down (and forward) along the surface
    top = galea & (v[:, 1] > 0.85) & (v[:, 1] < 0.95)
    assert lift[top].mean() < -0.05 * lift[brow].mean()
    # the motion fades out before the region's fixed rim: the last free ring moves a small part of the peak
    rim = model.local.vertices[model.local.fixed]
    ring = np.unique(f[np.isin(f, rim).any(axis=1)].ravel())
    ring = ring[region[ring]]
    peak = np.linalg.norm(d, axis=1).max()
    assert np.linalg.norm(d[ring], axis=1).max() < 0.1 * peak


def test_the_region_holds_icts_artist_brow_shapes_on_a_held_out_identity(shared_data):
    """ICT-FaceKit's artist brow shapes move the forehead up to the top of their face mask: on an
    identity calibration never used, at most a fifth of each shape's norm lies outside the solved
    region (before the forehead was reached: 30-50 %)."""
    from usd_autorig.expressions.recipes import library
    from usd_autorig.simulation.model import build_model
    from usd_autorig.training.calibrate import ict_heads

    (h,) = ict_heads(str(shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz"), [1003])
    tokens = sorted({t for r in library([m.name for m in h.muscles]) for t in r.muscles})
    model = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls, tokens=tokens)
    region = model.local.region
    for name in ("browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight"):
        d2 = np.sum(h.references[name] ** 2, axis=1)
        outside = np.sqrt(d2[~region].sum() / d2.sum())
        assert outside < 0.2, (name, outside)


@pytest.mark.parametrize("source", ["lee_perry_smith", "ict_facekit", "makehuman", "meshmonk_template"])
def test_the_region_reaches_the_forehead_above_the_frontalis_on_a_shared_head(heads, source):
    """On the rig's own stages, the solved skin reaches up the forehead past the frontalis' origin
    line, over the galea (or to the mesh's edge, on a face mask that ends there)."""
    from usd_autorig.expressions.actuators import GALEA_LENGTH
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.simulation.model import build_model
    from usd_autorig.training.estimator import MusclePredictor

    head = load(heads[source])
    marks = detect_landmarks(head)
    layer = build_muscles(head, marks, predictor=MusclePredictor.load_default())
    model = build_model(head.vertices, head.faces, layer.muscles, layer.skull, controls_from_mediapipe(marks.dense))
    region = model.local.region
    edge = np.zeros(len(head.vertices), bool)  # vertices on the mesh's open boundary
    tri = np.sort(head.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    pairs, count = np.unique(tri, axis=0, return_counts=True)
    edge[pairs[count == 1].ravel()] = True
    for m in layer.muscles:
        if not m.name.startswith("frontalis_med"):
            continue
        up = (m.origin - m.insertion) / m.length
        lz = m.zone_length if m.zone_length > 0 else m.length
        u = (head.vertices - m.insertion) @ up
        column = np.linalg.norm(np.cross(head.vertices - m.insertion, up), axis=1) < 0.5 * m.zone_width
        ahead = column & (u > 0) & model.parts.skin
        assert ahead.any()
        reach = u[ahead & region].max()
        # the solve reaches past the origin line onto the galea, or to where the forehead ends
        top = u[ahead].max()
        assert reach > min(lz * (1.0 + 0.5 * GALEA_LENGTH), 0.95 * top), (m.name, reach / lz, top / lz)
        if reach < lz * (1.0 + 0.5 * GALEA_LENGTH):
            assert edge[ahead & region & (u > 0.9 * top)].any()


def test_eyebrow_and_hairline_meshes_ride_with_the_forehead_skin():
    """Separate eyebrow and hairline strips hovering over the brow and the galea move with the skin
    under them when the brows rise: they are neither left behind nor pulled apart."""
    from usd_autorig.expressions.recipes import Recipe
    from usd_autorig.simulation.model import build_model

    v, f, ms, c = _brow_head()
    strips, faces = [], []
    for y0 in (0.45, 0.88):  # an eyebrow over the brow, a hairline strip over the galea
        xs = np.linspace(-0.25, 0.25, 11)
        s = np.concatenate([np.c_[xs, np.full(11, y0), np.zeros(11)], np.c_[xs, np.full(11, y0 + 0.03), np.zeros(11)]])
        s[:, 2] = np.sqrt(1.0 - s[:, 0] ** 2 - s[:, 1] ** 2) * 1.01
        k = np.arange(10)
        base = len(v) + sum(len(x) for x in strips)
        faces.append(np.r_[np.c_[k, k + 1, k + 12], np.c_[k, k + 12, k + 11]] + base)
        strips.append(s)
    v2, f2 = np.r_[v, *strips], np.r_[f, *faces]
    model = build_model(v2, f2, ms, None, c)
    fol = np.flatnonzero(model.parts.parts.follow >= 0)
    assert set(fol) == set(range(len(v), len(v2)))
    (d,) = model.solve([Recipe("raise", "custom", ("frontalis_med_R", "frontalis_med_L"), (1.0, 1.0))])
    w, corners = model.parts.parts.follow_weights[fol], model.parts.parts.follow_corners[fol]
    np.testing.assert_allclose(d[fol], np.einsum("kc,kcj->kj", w, d[corners]), atol=1e-12)
    brow, hair = fol[:22], fol[22:]
    assert d[brow, 1].mean() > 0 and d[hair, 1].mean() < 0  # the brow rises, the galea is drawn down
    # each strip keeps its shape: neighbouring strip points move alike (no tearing)
    for part in (brow, hair):
        spread = np.linalg.norm(d[part] - d[part].mean(axis=0), axis=1).max()
        assert spread < 0.5 * np.linalg.norm(d[part], axis=1).max() + 1e-9
