"""Tests of the factored system (usd_autorig.simulation.system)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from skin_scenes import sheet, waters_muscle
from usd_autorig.simulation.model import build_model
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
