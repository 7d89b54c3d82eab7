"""The shared surface routines: vertex normals, barycentric weights, Laplacian smoothing."""

from __future__ import annotations

import numpy as np

from _synth import _sphere
from meshes import quad_grid
from usd_autorig.geometry import polygons
from usd_autorig.geometry.surface import (
    barycentric,
    edge_adjacency,
    edge_lengths,
    laplacian_smooth,
    neighbour_mean,
    triangle_incidence,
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


def test_smoothing_with_a_per_shape_mask_moves_each_shape_as_its_own_mask_says():
    pts, counts, idx, _uv, _uidx = _sphere()
    tris = _triangles(counts, idx)
    n = len(pts)
    adj = edge_adjacency(n, tris)
    rng = np.random.default_rng(3)
    values = rng.normal(size=(n, 3, 2))  # two shapes' displacements, vertex-major
    mask = np.zeros((n, 1, 2), bool)
    mask[:40, :, 0] = True  # shape 0 moves its first 40 vertices, shape 1 its last 30
    mask[-30:, :, 1] = True
    out = laplacian_smooth(values, adj, 4, mask=mask)
    mean = neighbour_mean(adj)
    for j, rows in ((0, slice(0, 40)), (1, slice(n - 30, n))):
        by_hand = values[:, :, j].copy()
        for _ in range(4):  # every row computed, the unmasked ones put back
            by_hand = np.where(mask[:, :, j], 0.5 * by_hand + 0.5 * (mean @ by_hand), by_hand)
        assert np.array_equal(out[:, :, j], by_hand)  # only the masked rows computed: the same numbers
        assert not np.allclose(out[rows, :, j], values[rows, :, j])
        still = np.ones(n, bool)
        still[rows] = False
        assert np.array_equal(out[still, :, j], values[still, :, j])
    assert np.array_equal(laplacian_smooth(values, adj, 2, mask=np.zeros(n, bool)), values)


def test_edge_lengths_and_triangle_incidence():
    pts = np.array([[0.0, 0, 0], [3, 0, 0], [0, 4, 0], [3, 4, 0], [9, 9, 9]])
    tris = np.array([[0, 1, 2], [1, 3, 2]])
    g = edge_lengths(pts, tris)
    assert (g != g.T).nnz == 0 and g.nnz == 10 and g[4].nnz == 0  # 5 edges, both ways; point 4 unused
    assert (g[0, 1], g[0, 2], g[1, 2], g[1, 3], g[2, 3]) == (3.0, 4.0, 5.0, 4.0, 3.0)
    assert np.array_equal(g.indptr, edge_adjacency(5, tris).indptr)
    assert edge_lengths(np.zeros((3, 3)), [[0, 1, 2]]).data.min() == 1e-12  # coincident points keep their edge
    inc, inc_t = triangle_incidence(5, tris)
    assert inc.shape == (2, 5) and inc_t.shape == (5, 2)
    assert inc.toarray().tolist() == [[1, 1, 1, 0, 0], [0, 1, 1, 1, 0]] and (inc_t != inc.T).nnz == 0
    # the triangles around each triangle (sharing a vertex): both, for both
    assert (inc @ inc_t).toarray().tolist() == [[3, 2], [2, 3]]


def test_vertex_components_label_by_lowest_point():
    pts, counts, idx, _uv, _uidx = _sphere()
    tris = _triangles(counts, idx)
    n = len(pts)
    two = np.vstack([tris + n, tris])  # the second copy listed first: labels still follow the points
    count, labels = vertex_components(2 * n + 1, two)  # and one unused point
    assert count == 3
    assert (labels[:n] == 0).all() and (labels[n:2 * n] == 1).all() and labels[-1] == 2
