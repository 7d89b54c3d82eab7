"""The working frame: exact inverse, axes, scale."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usd_autorig.geometry.normalize import rotation_from_axes, working_frame

finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite), min_size=2, max_size=30),
       st.tuples(finite, finite, finite), st.tuples(finite, finite, finite))
def test_round_trip_is_exact(points, up, forward):
    points = np.array(points)
    up, forward = np.array(up), np.array(forward)
    if np.ptp(points, axis=0).max() < 1e-6 or np.linalg.norm(up) < 1e-3:
        return
    if np.linalg.norm(np.cross(up / np.linalg.norm(up), forward)) < 1e-3:
        return
    frame = working_frame(points, up=up, forward=forward)
    w = frame.to_working(points)
    back = frame.to_file(w)
    np.testing.assert_allclose(back, points, atol=1e-9 * max(1.0, np.abs(points).max()))
    m, inv = frame.matrix, frame.inverse_matrix
    np.testing.assert_allclose(m @ inv, np.eye(4), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(frame.rotation), 1.0, atol=1e-9)
    # unit scale: bounding-box diagonal becomes 1 and centred
    assert np.linalg.norm(np.ptp(points, axis=0)) * frame.scale == pytest.approx(1.0)


def test_axes_map_to_working_axes():
    r = rotation_from_axes([0, 0, 1], [0, -1, 0])  # a Z-up file looking along -Y
    np.testing.assert_allclose(r @ [0, 0, 1], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [0, -1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(r @ np.cross([0, 0, 1], [0, -1, 0]), [1, 0, 0], atol=1e-12)


def test_string_up_axis_and_vectors():
    pts = np.array([[0, 0, 0], [1, 2, 3.0]])
    frame = working_frame(pts, up="Z")
    np.testing.assert_allclose(frame.to_working(pts[1]) - frame.to_working(pts[0]),
                               frame.vectors_to_working(pts[1] - pts[0]))
    np.testing.assert_allclose(frame.vectors_to_file(frame.vectors_to_working([1, 2, 3])), [1, 2, 3])


def test_degenerate_inputs_raise():
    with pytest.raises(ValueError):
        working_frame(np.zeros((4, 3)))
    with pytest.raises(ValueError):
        rotation_from_axes([0, 1, 0], [0, 2, 0])
