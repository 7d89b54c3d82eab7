"""The shared surface routines: vertex normals, barycentric weights, Laplacian smoothing."""

from __future__ import annotations

import numpy as np

from _synth import _sphere
from meshes import quad_grid
from usd_autorig.geometry import polygons
from usd_autorig.geometry.surface import (
    barycentric,
    edge_adjacency,
    laplacian_smooth,
    neighbour_mean,
    vertex_components,
    vertex_normals,
)


def _triangles(counts, indices):
    corners, _ = polygons.fan_triangles(counts, indices)
    return np.asarray(indices, dtype=np.int64)[corners]


def test_triangle_normals_are_the_polygon_formula_on_triangles():
    pts, counts, idx, _uv, _uidx = _sphere()
    tris = _triangles(counts, idx)
    n = vertex_normals(pts, tris)
    assert np.array_equal(n, polygons.vertex_normals(pts, np.full(len(tris), 3), tris.ravel()))
    # a unit sphere: normals point out, along the position
    assert np.allclose(np.einsum("ij,ij->i", n, pts), 1.0, atol=0.05)


def test_polygon_normals_of_a_flat_grid_and_the_fallbacks():
    pts, counts, idx = quad_grid()
    flat = pts * np.array([1.0, 1.0, 0.0])
    assert np.allclose(polygons.vertex_normals(flat, counts, idx), (0.0, 0.0, 1.0))
    lone = np.vstack([flat, [[5.0, 5.0, 5.0]]])  # a point no polygon uses
    assert np.allclose(polygons.vertex_normals(lone, counts, idx)[-1], (0.0, 0.0, 1.0))
    assert np.allclose(vertex_normals(lone, _triangles(counts, idx))[-1], 0.0)


def test_barycentric_weights_rebuild_the_points():
    rng = np.random.default_rng(1)
    tri = rng.normal(size=(50, 3, 3))
    w = rng.dirichlet(np.ones(3), 50)
    p = np.einsum("ij,ijk->ik", w, tri)
    assert np.allclose(barycentric(p, tri), w)
    # off the triangle: clipping moves the point onto it, weights in [0, 1] summing to 1
    outside = tri[:, 0] + 2.0 * (tri[:, 0] - tri[:, 1])
    c = barycentric(outside, tri, clip=True)
    assert (c >= 0).all() and (c <= 1).all() and np.allclose(c.sum(axis=1), 1.0)
    assert np.allclose(c, (1.0, 0.0, 0.0))
    # a degenerate triangle has no frame: the first corner
    flat = np.array([[[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]])
    assert np.array_equal(barycentric(np.array([[0.5, 0, 0]]), flat), [[1.0, 0.0, 0.0]])


def test_laplacian_smoothing_keeps_constants_and_fixed_points():
    pts, counts, idx, _uv, _uidx = _sphere()
    tris = _triangles(counts, idx)
    n = len(pts) + 1  # one isolated point
    adj = edge_adjacency(n, tris)
    assert (adj != adj.T).nnz == 0 and adj.diagonal().sum() == 0
    const = np.full(n, 2.5)
    assert np.allclose(laplacian_smooth(const, adj, 7), 2.5)
    rng = np.random.default_rng(2)
    noise = rng.normal(size=n)
    out = laplacian_smooth(noise, adj, 200)
    assert out[-1] == noise[-1]  # no neighbours: never moves
    assert np.ptp(out[:-1]) < 0.05 * np.ptp(noise[:-1])  # a connected surface flattens out
    mask = np.ones(n, bool)
    mask[:5] = False
    kept = laplacian_smooth(noise, adj, 3, mask=mask, mean=neighbour_mean(adj))
    assert np.array_equal(kept[:5], noise[:5]) and not np.allclose(kept[5:-1], noise[5:-1])
    # one step by hand: half way to the neighbour mean
    i = 10
    nbrs = adj[i].indices
    assert np.isclose(laplacian_smooth(noise, adj, 1)[i], 0.5 * noise[i] + 0.5 * noise[nbrs].mean())


def test_vertex_components_label_by_lowest_point():
    pts, counts, idx, _uv, _uidx = _sphere()
    tris = _triangles(counts, idx)
    n = len(pts)
    two = np.vstack([tris + n, tris])  # the second copy listed first: labels still follow the points
    count, labels = vertex_components(2 * n + 1, two)  # and one unused point
    assert count == 3
    assert (labels[:n] == 0).all() and (labels[n:2 * n] == 1).all() and labels[-1] == 2
