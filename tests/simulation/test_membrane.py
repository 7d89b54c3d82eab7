"""Tests of the skin membrane's local step (usd_autorig.simulation.membrane)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from usd_autorig.simulation.membrane import project_gradients

K1, K2, LO, HI = 1.0, 6.0, 0.88, 1.12


def _columns(f):
    """(m, 3, 2) gradients as the solver's layout: two columns of three (m, 1) component arrays."""
    return [f[:, k, 0][:, None] for k in range(3)], [f[:, k, 1][:, None] for k in range(3)]


def _stacked(pa, pb):
    return np.stack([np.concatenate(pa, axis=1), np.concatenate(pb, axis=1)], axis=2)  # (m, 3, 2)


def _project(f, nref):
    fa, fb = _columns(f)
    ncur = np.cross(f[:, :, 0], f[:, :, 1])
    pa, pb = project_gradients(fa, fb, K1, K2, LO, HI, [nref[:, k][:, None] for k in range(3)],
                               [ncur[:, k][:, None] for k in range(3)])
    return _stacked(pa, pb)


def test_a_rotation_is_its_own_projection():
    rot = Rotation.random(50, random_state=1).as_matrix()[:, :, :2]  # (m, 3, 2) orthonormal columns
    normal = np.cross(rot[:, :, 0], rot[:, :, 1])
    np.testing.assert_allclose(_project(rot, normal), rot, atol=1e-12)


def test_a_stretch_past_the_limit_is_pulled_back_to_the_blend():
    """F = R diag(s) V^T: each stretch becomes (k1 + k2 clip(s, lo, hi)) / (k1 + k2), the axes are kept."""
    rng = np.random.default_rng(2)
    m = 40
    rot = Rotation.random(m, random_state=3).as_matrix()[:, :, :2]
    angle = rng.uniform(0, np.pi, m)
    v = np.stack([np.stack([np.cos(angle), -np.sin(angle)], -1), np.stack([np.sin(angle), np.cos(angle)], -1)], -2)
    s = np.c_[rng.uniform(1.3, 2.0, m), rng.uniform(0.5, 0.8, m)]  # one stretched, one compressed
    f = rot @ (s[:, :, None] * np.swapaxes(v, 1, 2))
    t = (K1 + K2 * np.clip(s, LO, HI)) / (K1 + K2)
    want = rot @ (t[:, :, None] * np.swapaxes(v, 1, 2))
    np.testing.assert_allclose(_project(f, np.cross(rot[:, :, 0], rot[:, :, 1])), want, atol=1e-12)


def test_an_inverted_triangle_is_turned_back_to_the_expected_side():
    f = np.zeros((1, 3, 2))
    f[0, :, 0] = [1.0, 0.0, 0.0]
    f[0, :, 1] = [0.0, -1.0, 0.0]  # mirrored: its normal is -z
    p = _project(f, np.array([[0.0, 0.0, 1.0]]))
    n = np.cross(p[0, :, 0], p[0, :, 1])
    assert n[2] > 0.5 and np.abs(n[:2]).max() < 1e-12


def test_a_crease_folded_at_rest_is_not_pushed_back_and_the_rest_stays_put():
    from usd_autorig.simulation.membrane import Membrane
    from usd_autorig.simulation.region import LocalVertices
    from usd_autorig.simulation.settings import SolverSettings

    # a flat strip, and one triangle folded back over it at rest (a pleat, as inside an ear)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 0, 0], [2, 1, 0], [1.6, 0.4, 0.05]], float)
    f = np.array([[0, 1, 2], [1, 3, 2], [1, 4, 3], [4, 5, 3], [4, 6, 5]])
    f[4] = [4, 5, 6] if np.cross(v[5] - v[4], v[6] - v[4])[2] < 0 else [4, 6, 5]  # wound against the strip
    local = LocalVertices.around(np.ones(len(v), bool), f)
    mem = Membrane.build(v, f, local, SolverSettings())
    assert mem.folded_at_rest.tolist() == [False, False, False, False, True]
    rest = v[local.vertices].T[:, :, None]  # (3, nl, 1)
    projected = mem.local_step(rest, SolverSettings())
    for k in range(3):  # at rest every gradient, the folded one's too, projects onto itself
        np.testing.assert_allclose(projected[k][:, 0], (mem.gradient @ rest[k])[:, 0], atol=1e-9)
