"""Tests of the solved region and its local numbering (usd_autorig.simulation.region)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from skin_scenes import sheet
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
