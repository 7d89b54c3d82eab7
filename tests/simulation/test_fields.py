"""Tests of the actuator fields the solve uses (usd_autorig.simulation.fields, expressions.actuators)."""

from __future__ import annotations

import numpy as np

from skin_scenes import sheet, waters_muscle
from usd_autorig.expressions.actuators import muscle_field
from usd_autorig.geometry.surface import vertex_normals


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
    ang = np.cos(mu / omega * np.pi / 2)
    rs, rf = m.start_radius, m.falloff_radius
    rad = np.where(dist <= rs, np.cos((1 - dist / rs) * np.pi / 2), np.cos((dist - rs) / (rf - rs) * np.pi / 2))
    np.testing.assert_allclose(fld.weight, ang * rad, atol=1e-9)
    # every moved vertex is inside the cone and the fall-off radius; it moves toward the origin in the sheet
    assert np.all(mu <= omega + 1e-9) and np.all(dist <= rf + 1e-9)
    to_origin = (o - v[fld.index])[:, :2]
    cos = np.sum(fld.displacement[:, :2] * to_origin, axis=1) / (
        np.linalg.norm(fld.displacement[:, :2], axis=1) * np.linalg.norm(to_origin, axis=1) + 1e-30)
    assert np.all(cos[fld.weight > 1e-3] > 0.999)
    assert np.allclose(fld.displacement[:, 2], 0.0)
