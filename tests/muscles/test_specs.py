"""Tests of usd_autorig.muscles.specs and .sphincters: the muscle set and the sphincter ellipses."""

from __future__ import annotations

import numpy as np
import pytest

from usd_autorig.muscles.specs import MUSCLE_NAMES, SPHINCTER_NAMES, mirror_name
from usd_autorig.muscles.sphincters import orbicularis_oculi, orbicularis_oris


def test_muscle_set_is_23_plus_three_sphincters():
    assert len(MUSCLE_NAMES) == 23
    assert len(set(MUSCLE_NAMES)) == 23
    assert SPHINCTER_NAMES == ("orb_oris", "orb_oculi_R", "orb_oculi_L")
    for name in MUSCLE_NAMES:
        assert mirror_name(name) in MUSCLE_NAMES
    assert mirror_name("mentalis") == "mentalis"



def test_orbicularis_oris_matches_equation_6():
    # a constructed mouth in a tilted plane
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    x, y = q[:, 0], q[:, 1]
    centre = np.array([1.0, 2.0, 3.0])
    a, b = 2.5, 1.0
    local = np.array([[-a, 0], [a, 0], [0, b], [0, -b], [-0.7, 0.9], [0.7, 0.9], [-0.7, -0.9], [0.7, -0.9]])
    mouth = centre + local[:, :1] * x + local[:, 1:] * y
    up = y + 0.3 * x  # not orthogonal on purpose
    m = orbicularis_oris(mouth, up)
    c = mouth.mean(axis=0)
    a_eq = 0.5 * (np.linalg.norm(c - mouth[0]) + np.linalg.norm(c - mouth[1]))
    b_eq = 0.5 * (np.linalg.norm(c - mouth[2]) + np.linalg.norm(c - mouth[3]))
    assert np.allclose(m.center, c)
    assert np.allclose(m.semi_axes, [a_eq, b_eq])
    assert np.allclose(m.major_axis, x)
    assert np.allclose(m.minor_axis, y)
    assert np.allclose(np.cross(m.major_axis, m.minor_axis), np.cross(x, y))
    assert np.allclose(m.origin, c - a_eq * x) and np.allclose(m.insertion, c + a_eq * x)
    assert m.kind == "sphincter" and m.depth == pytest.approx(b_eq)


def test_orbicularis_oculi_per_eye():
    up = np.array([0.0, 1.0, 0.0])
    right = np.array([[-4.4, 3.3, 8.7], [-1.8, 3.2, 9.2], [-3.2, 4.0, 9.6], [-3.2, 3.0, 9.5]])
    left = right * np.array([-1, 1, 1])
    r = orbicularis_oculi(right, up, "R")
    lt = orbicularis_oculi(left, up, "L")
    assert r.major_axis[0] > 0 and lt.major_axis[0] > 0  # both run toward the subject's left
    assert np.allclose(r.semi_axes, lt.semi_axes)
    x = (right[1] - right[0]) / np.linalg.norm(right[1] - right[0])
    y = up - x * (up @ x)
    y /= np.linalg.norm(y)
    assert np.allclose(r.major_axis, x) and np.allclose(r.minor_axis, y)
    assert r.semi_axes[0] == pytest.approx(0.5 * np.linalg.norm(right[0] - right[1]) * 1.6)
    assert r.semi_axes[1] == pytest.approx(0.5 * abs((right[2] - right[3]) @ y) * 2.2)
    # a lid landmark sunk behind the lid margin (an open socket) does not change the ellipse
    sunk = right.copy()
    sunk[2] = sunk[2] - 0.5 * np.cross(x, y)
    assert np.allclose(orbicularis_oculi(sunk, up, "R").semi_axes, r.semi_axes)
    with pytest.raises(ValueError):
        orbicularis_oculi(right, right[0] - right[1], "R")  # up parallel to the major axis
