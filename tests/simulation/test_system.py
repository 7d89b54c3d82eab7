"""Tests of the factored system (usd_autorig.simulation.system)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from skin_scenes import sheet, waters_muscle
from usd_autorig.geometry.folds import bent_edges
from usd_autorig.simulation.model import SolverSettings, build_model
from usd_autorig.simulation.system import Cholesky


def test_cholesky_factor_solves_many_right_hand_sides_and_refuses_an_indefinite_matrix():
    """The solve's factor (CHOLMOD through cholespy) against a dense solve; a matrix that is not
    positive definite (a free patch with nothing holding it) is refused with a clear error."""
    rng = np.random.default_rng(3)
    n = 300
    g = sp.random(n, n, density=0.02, random_state=4, format="csr")
    a = (g @ g.T + sp.identity(n) * 0.5).tocsr()
    b = rng.normal(size=(n, 24))
    x = Cholesky(a).solve(b)
    np.testing.assert_allclose(x, np.linalg.solve(a.toarray(), b), rtol=1e-9, atol=1e-12)
    lap = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tolil()
    lap[0, 0] = lap[n - 1, n - 1] = 1.0  # a free chain: translation is in the null space
    with pytest.raises(ValueError, match="cannot be factored"):
        Cholesky(lap.tocsr())


def test_the_rest_shape_is_the_solution_of_rest_targets():
    """Targets at rest and no muscle offset: the membrane is unstrained, so the system returns the rest
    positions, and its matrix is symmetric."""
    v, f = sheet(21)
    model = build_model(v, f, [waters_muscle()], None, None)
    a = model.system.matrix
    assert abs(a - a.T).max() < 1e-12 * abs(a).max()
    rest = model.rest[model.local.vertices].T[:, :, None]
    x = model.system.iterate(rest.copy(), np.zeros_like(rest))
    np.testing.assert_allclose(x, rest, atol=1e-9)


def test_the_smoothness_term_follows_the_controls_and_spreads_what_the_muscles_crumple():
    """The smoothness term acts on what the skin moves beyond its control targets: a rigid motion of
    the targets (what the jaw does) comes back exact with it, while muscle targets that turn
    neighbouring triangles against each other (noise in the offsets) bend far fewer edges by more
    than 20 degrees than without it (element-scale noise: the hardest case for a smoothness term)."""
    v, f = sheet(21)
    smooth = build_model(v, f, [waters_muscle()], None, None)
    plain = build_model(v, f, [waters_muscle()], None, None, settings=SolverSettings(smoothness=0.0))
    assert smooth.settings.smoothness > 0 and smooth.system.smooth_rows is not None
    assert plain.system.smooth_rows is None
    rest = smooth.rest[smooth.local.vertices]
    turn = np.radians(20.0)
    rot = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]])
    moved = (rest @ rot.T + np.array([0.05, -0.02, 0.03])).T[:, :, None]
    x = smooth.system.iterate(moved.copy(), np.zeros_like(moved))
    np.testing.assert_allclose(x, moved, atol=1e-8)
    # offsets that crumple the sheet where the muscle reaches it
    rng = np.random.default_rng(7)
    offsets = np.zeros_like(moved)
    offsets[2] = rng.normal(scale=0.02, size=(len(rest), 1))
    still = rest.T[:, :, None]
    counts = []
    for model in (plain, smooth):
        x = model.system.iterate(still.copy(), offsets)
        d = np.zeros_like(model.rest)
        d[model.local.vertices] = x[:, :, 0].T - rest
        counts.append(bent_edges(model.rest, f, d, 20.0))
    assert counts[0] > 100 and counts[1] < 0.6 * counts[0], counts
