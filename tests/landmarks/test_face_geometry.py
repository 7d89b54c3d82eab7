"""The 3D checks a candidate face must pass (``search.FACE_CHECKS``), on cast points built by hand:
the measures are what their definitions say, a face-shaped set passes, and each way of not being a
face (flat, a ball's smooth bump, rays through a hole, mouth and eyes crossed, the nose below the
mouth) fails the check that names it. Real heads and real non-faces: ``tests/hostile`` and
``benchmarks/face_geometry.py``."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from usd_autorig.landmarks.search import CONF_HIT, CONF_SNAPPED, FACE_CHECKS, face_geometry, implausible, plausible

TOWARD = np.array([0.0, 0.0, 1.0])  # the view direction, toward the camera


def _face() -> np.ndarray:
    """A face-shaped set of the MediaPipe points the checks read (outer eye distance 1), others NaN."""
    d = np.full((478, 3), np.nan)
    d[33], d[263] = (-0.5, 0.0, 0.0), (0.5, 0.0, 0.0)  # outer eye corners
    d[133], d[362] = (-0.2, 0.0, 0.0), (0.2, 0.0, 0.0)  # inner eye corners
    d[61], d[291] = (-0.27, -0.85, 0.0), (0.27, -0.85, 0.0)  # mouth corners
    d[0], d[17] = (0.0, -0.8, 0.05), (0.0, -0.9, 0.03)  # lips' outer midline
    d[4], d[1] = (0.0, -0.45, 0.4), (0.0, -0.42, 0.38)  # nose tip
    d[98], d[327] = (-0.15, -0.5, 0.1), (0.15, -0.5, 0.1)  # nose wings
    d[168], d[6] = (0.0, 0.0, 0.1), (0.0, -0.15, 0.2)  # bridge
    d[152] = (0.0, -1.35, -0.05)  # chin
    d[234], d[454] = (-0.8, -0.4, -0.6), (0.8, -0.4, -0.6)  # the face's sides
    return d


def _shot(dense, conf=None):
    conf = np.full(len(dense), CONF_HIT) if conf is None else conf
    return SimpleNamespace(dense=dense, dense_conf=conf, view=SimpleNamespace(direction=TOWARD))


def test_measures_follow_their_definitions():
    m = face_geometry(_face(), np.full(478, CONF_HIT), TOWARD)
    expected = {"hits": 1.0, "sides": 1.0, "drop": 0.85, "mouth": 0.54, "nose_level": 0.4 / 0.85, "chin": 0.5,
                "nose": 0.4, "wings": 0.3, "cheeks": 1.0}
    assert set(m) == set(FACE_CHECKS)
    for name, value in expected.items():
        assert m[name] == pytest.approx(value, abs=1e-9), name


def test_a_face_shaped_set_passes_and_is_scale_and_rotation_free():
    assert implausible(_shot(_face())) is None and plausible(_shot(_face()))
    rotation = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    moved = 37.0 * _face() @ rotation.T + np.array([5.0, -2.0, 9.0])
    shot = SimpleNamespace(dense=moved, dense_conf=np.full(478, CONF_HIT),
                           view=SimpleNamespace(direction=rotation @ TOWARD))
    assert implausible(shot) is None


def _flat(d):
    d[:, 2] = 0.0  # a picture of a face on a plane
    return d


def _ball(d):
    # a smooth bump: the tip barely stands out of the wings or of the sides
    d[:, 2] = np.where(np.isfinite(d[:, 2]), 0.3 * (1.0 - d[:, 0] ** 2 - d[:, 1] ** 2), np.nan)
    return d


def _crossed(d):
    d[[61, 291]] = d[[291, 61]]  # mouth corners in the other order than the eyes
    return d


def _nose_below_mouth(d):
    d[4, 1] = d[98, 1] = d[327, 1] = -1.0
    return d


@pytest.mark.parametrize("spoil, checks", [
    (_flat, {"nose"}), (_ball, {"nose", "wings", "cheeks"}), (_crossed, {"sides"}),
    (_nose_below_mouth, {"nose_level"}),
])
def test_each_way_of_not_being_a_face_fails_its_check(spoil, checks):
    spoilt = spoil(_face())
    measures = face_geometry(spoilt, np.full(478, CONF_HIT), TOWARD)
    failed = {k for k, (lo, hi, _) in FACE_CHECKS.items() if not lo <= measures[k] <= hi}
    assert failed & checks, failed  # (a flat face fails the wings and cheeks checks too)
    reason = implausible(_shot(spoilt))  # the first failed check, in words, with its value and bounds
    first = next(k for k in FACE_CHECKS if k in failed)
    assert reason == (f"{FACE_CHECKS[first][2]} {measures[first]:.2f}, outside "
                      f"{FACE_CHECKS[first][0]:g}..{FACE_CHECKS[first][1]:g}")


def test_rays_through_a_hole_fail_the_hits_check():
    conf = np.full(478, CONF_HIT)
    conf[[4, 1, 98, 327, 168, 6, 61, 291, 0, 17]] = CONF_SNAPPED  # nose and mouth over a hole
    reason = implausible(_shot(_face(), conf))
    assert reason is not None and reason.startswith(FACE_CHECKS["hits"][2]), reason


def test_missing_points_fail():
    d = _face()
    d[4] = np.nan
    assert implausible(_shot(d)) is not None
    d = _face()
    d[263] = d[33]  # eyes coincide: no unit length
    assert implausible(_shot(d)) is not None
