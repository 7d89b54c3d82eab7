"""The lip lift moves the lower lip, the sulcus and the chin up and forward together."""

from __future__ import annotations

import numpy as np

from skin_scenes import mouth_on_a_sheet
from usd_autorig.expressions.actuators import LIP_LIFT, LIP_LIFT_DISTANCE, ON_DEMAND, pseudo_field


def test_the_lift_moves_lip_and_chin_together_up_and_forward():
    v, _f, c = mouth_on_a_sheet()
    assert LIP_LIFT in ON_DEMAND
    normals = np.tile([0.0, 0.0, 1.0], (len(v), 1))
    idx, w, d = pseudo_field(LIP_LIFT, v, normals, c, None)
    assert len(idx) and np.isfinite(d).all() and np.all((w >= 0) & (w <= 1))
    assert np.all(v[idx, 1] < 1e-9)  # the lower lip's side only
    # up and forward equally, by LIP_LIFT_DISTANCE mouth widths at full weight
    np.testing.assert_allclose(d[:, 1], d[:, 2], atol=1e-12)
    assert np.all(d[:, 1] >= 0)
    full = w > 1 - 1e-9
    np.testing.assert_allclose(np.linalg.norm(d[full], axis=1), LIP_LIFT_DISTANCE * c.mouth_width, rtol=1e-9)
    # the lip just below the seam and the chin above the menton move alike (no sulcus fold between)
    mid = np.abs(v[idx, 0]) < 0.05
    lip = mid & (v[idx, 1] > -0.1)
    chin = mid & (v[idx, 1] < -0.5) & (v[idx, 1] > -0.8)
    assert lip.any() and chin.any()
    np.testing.assert_allclose(w[lip], 1.0, atol=1e-9)
    np.testing.assert_allclose(w[chin], 1.0, atol=1e-9)
    # it fades out toward the corners and under the chin
    assert w[np.abs(v[idx, 0]) > 1.1 * 0.4 + 1e-9].max(initial=0.0) < 1e-9  # 1.1 half mouth widths
    assert w[v[idx, 1] < -1.1].max(initial=0.0) < 1e-3

