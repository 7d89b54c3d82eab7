"""Tests of the actuator fields the solve uses (usd_autorig.simulation.fields, expressions.actuators)."""

from __future__ import annotations

import numpy as np

from skin_scenes import sheet, waters_muscle
from usd_autorig.expressions.actuators import muscle_field
from usd_autorig.expressions.lips import falloff
from usd_autorig.geometry.surface import vertex_normals


def test_the_fall_off_meets_zero_with_zero_slope_and_keeps_the_cosines_strength():
    """The fields' fall-off: 1 at the centre, 0 from the edge on, falling all the way, with a slope
    that goes to zero at the edge (no kink where a field's reach ends; a plain cosine's slope there
    is pi/2), and nearly the plain cosine's integral (the calibrated recipes keep their strength)."""
    r = np.linspace(0.0, 1.2, 120001)
    f = falloff(r)
    assert f[0] == 1.0 and np.all(f[r >= 1.0] == 0.0) and np.all(np.diff(f) <= 1e-15)
    slope = -np.gradient(f, r)
    near_edge = (r > 0.999) & (r < 1.0)
    assert slope[near_edge].max() < 0.02  # a plain cosine: pi/2
    assert slope.max() < 2.0  # no steep step inside either
    inside = r <= 1.0
    cosine = np.cos(np.pi / 2 * r[inside])
    assert np.trapezoid(f[inside], r[inside]) > 0.95 * np.trapezoid(cosine, r[inside])


def test_waters_field_profile_on_flat_sheet():
    v, f = sheet()
    m = waters_muscle()
    fld = muscle_field(m, v, vertex_normals(v, f), faces=f)
    o = m.origin
    rel = v[fld.index] - o
    dist = np.linalg.norm(rel, axis=1)
    axis = (m.insertion - o) / m.length
    mu = np.arccos(np.clip(rel @ axis / dist, -1, 1))
    omega = np.radians(m.influence_angle)
    ang = falloff(mu / omega)
    rs, rf = m.start_radius, m.falloff_radius
    rad = np.where(dist <= rs, falloff(1 - dist / rs), falloff((dist - rs) / (rf - rs)))
    np.testing.assert_allclose(fld.weight, ang * rad, atol=1e-9)
    # every moved vertex is inside the cone and the fall-off radius; it moves toward the origin in the sheet
    assert np.all(mu <= omega + 1e-9) and np.all(dist <= rf + 1e-9)
    to_origin = (o - v[fld.index])[:, :2]
    cos = np.sum(fld.displacement[:, :2] * to_origin, axis=1) / (
        np.linalg.norm(fld.displacement[:, :2], axis=1) * np.linalg.norm(to_origin, axis=1) + 1e-30)
    assert np.all(cos[fld.weight > 1e-3] > 0.999)
    assert np.allclose(fld.displacement[:, 2], 0.0)


def _frontalis(name="frontalis_med_R", width=0.3):
    """A frontalis-like sheet on the flat sheet: insertion (brow) at y = -0.5, origin 0.5 above."""
    from usd_autorig.muscles.model import Muscle

    return Muscle(name, "sheet", "right", (1,), origin=np.array([0.0, 0.0, -0.02]), insertion=np.array([0.0, -0.5, 0.0]),
                  contraction_limit=0.2, zone_length=0.5, zone_width=width, zone_margin=0.1)


def test_frontalis_lifts_the_brow_and_draws_the_galea_forward_with_no_step():
    from usd_autorig.expressions.actuators import GALEA_DRAW, GALEA_LENGTH

    v, f = sheet(61, size=3.0)
    m = _frontalis()
    fld = muscle_field(m, v, vertex_normals(v, f), faces=f)
    p, dy = v[fld.index], fld.displacement[:, 1]
    u = p[:, 1] + 0.5  # distance from the insertion along the fibres
    column = np.abs(p[:, 0]) < 1e-9
    # along the fibres: the brow rises toward the origin, most at the insertion, none at the origin line
    fibres = column & (u >= 0) & (u < 0.5)
    assert (dy[fibres] > 0).all() and dy[column & (np.abs(u) < 1e-9)].item() > 0.99 * dy[column].max()
    # over the galea (beyond the origin line) the skin is drawn back toward the brow ...
    galea = column & (u > 0.5 + 1e-6) & (u < 0.5 + GALEA_LENGTH * 0.5 - 1e-6)
    assert galea.sum() > 5 and (dy[galea] < 0).all()
    np.testing.assert_allclose(-dy[galea].min() / dy[column].max(), GALEA_DRAW, rtol=0.05)
    # ... and nothing moves past its end: the reach is the fibres plus the galea
    assert u.max() <= 0.5 * (1 + GALEA_LENGTH) + 1e-9
    # no step where the fibres meet the galea or where the galea ends: along the column (grid step
    # 0.1 zone lengths) neighbours differ by at most what the fibres' fall-off changes over one step
    # (its largest step over a tenth of its reach), and the last vertices of the galea move almost nothing
    dense = fld.dense(len(v))[:, 1]
    up = np.flatnonzero((np.abs(v[:, 0]) < 1e-9) & (v[:, 1] >= -0.5 - 1e-9))
    along = dense[up[np.argsort(v[up, 1])]]
    assert np.abs(np.diff(along)).max() <= 1.02 * np.abs(np.diff(falloff(np.linspace(0, 1, 11)))).max() * along.max()
    # across the fibres: full weight over the zone's width (0.3), fading to nothing at twice its half
    # width (the bellies meet their neighbours), with no step at the edge
    brow = np.abs(p[:, 1] + 0.5) < 1e-9
    assert fld.weight[brow & (np.abs(p[:, 0]) < 0.15 + 1e-9)].min() > 0.99
    assert np.abs(p[:, 0]).max() < 0.3
    np.testing.assert_allclose(fld.weight[brow & (np.abs(p[:, 0]) > 0.25 - 1e-9)], falloff(2 / 3), atol=1e-6)


def test_a_sheet_that_is_not_the_frontalis_keeps_its_zone():
    v, f = sheet(61, size=3.0)
    fld = muscle_field(_frontalis(name="dli_R"), v, vertex_normals(v, f), faces=f)
    u = v[fld.index, 1] + 0.5
    assert u.max() <= 0.5 + 1e-9 and (fld.displacement[:, 1] >= -1e-12).all()
