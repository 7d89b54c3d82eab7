"""The fold test: a triangle is folded when its unit normal is more than 90 degrees from the mean
unit normal of its one-ring, whatever the size of its neighbours and the frame it is seen in."""

from __future__ import annotations

import numpy as np

from usd_autorig.geometry.folds import FoldTest, bent_edges, fold_flags, inverted_triangles


def _grid(n: int = 9):
    """A flat (n x n)-vertex grid on [0, 1]^2, two triangles per cell, normals +z."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    verts = np.c_[u.ravel(), v.ravel(), np.zeros(n * n)]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return verts, np.r_[np.c_[a, b, c], np.c_[a, c, d]]


def _reference(vertices, faces):
    """The definition, triangle by triangle: the unit normal against the one-ring's unit normals,
    each neighbour weighted by the corners it shares."""
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    length = np.linalg.norm(n, axis=1)
    unit = np.divide(n, length[:, None], out=np.zeros_like(n), where=length[:, None] > 0)
    out = np.zeros(len(faces), bool)
    for t, tri in enumerate(faces):
        ring = np.zeros(3)
        for u, other in enumerate(faces):
            if u != t:
                ring += len(set(tri) & set(other)) * unit[u]
        out[t] = unit[t] @ ring <= 0
    return out


def test_the_fold_test_is_the_one_ring_definition_on_random_rough_surfaces():
    rng = np.random.default_rng(4)
    v0, f = _grid(7)
    for _ in range(6):
        v = v0 + rng.normal(0, 0.12, v0.shape)  # strong noise: some triangles turn over, most do not
        got, want = fold_flags(v, f), _reference(v, f)
        assert want.any() and not want.all()
        np.testing.assert_array_equal(got, want)


def test_a_small_triangle_turned_against_a_large_neighbour_and_small_ones_is_caught():
    # a fan around vertex 0: five small triangles and two large ones (toward the far vertex 7), facing +z
    ring = [(np.cos(a), np.sin(a), 0.0) for a in np.radians([0, 30, 60, 90, 120, 150])] + [(-8.0, -8.0, 0.0)]
    v = np.array([(0.0, 0.0, 0.0), *ring])
    f = np.array([[0, k, k + 1] for k in range(1, 7)] + [[0, 7, 1]])
    assert not fold_flags(v, f).any()
    bent = v.copy()
    bent[1] = (-0.2, 1.2, 0.0)  # pulled across: the small triangle 0 and the large triangle 6 turn over
    normals = np.cross(bent[f[:, 1]] - bent[f[:, 0]], bent[f[:, 2]] - bent[f[:, 0]])
    assert normals[0, 2] < 0 and normals[6, 2] < 0
    # summed by area, the large turned neighbour outweighs the small ones and hides triangle 0
    area_sum = [normals[t] @ sum(len(set(f[t]) & set(f[u])) * normals[u] for u in range(len(f)) if u != t)
                for t in range(len(f))]
    assert area_sum[0] > 0
    flags = fold_flags(bent, f)
    np.testing.assert_array_equal(flags, _reference(bent, f))
    assert flags[0]


def test_rigid_motions_and_smooth_rolls_fold_nothing_but_a_pleat_is_found():
    v, f = _grid(21)
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot = q * np.sign(np.linalg.det(q))
    test = FoldTest(v, f)
    assert len(test.folds(v @ rot.T + (1.0, -2.0, 3.0) - v)) == 0
    # roll the sheet up around a cylinder by 300 degrees: every normal turns, nothing folds
    angle = np.radians(300) * v[:, 0]
    r = 1 / np.radians(300)
    rolled = np.c_[r * np.sin(angle), v[:, 1], r * (1 - np.cos(angle))]
    folded, turned = inverted_triangles(v, f, rolled - v)
    assert folded == 0 and turned > len(f) // 4
    # a pleat: the strip 0.4 < x < 0.6 doubles back under the sheet (a Z fold)
    x = v[:, 0]
    pleat = v.copy()
    mid = (x > 0.4) & (x < 0.6)
    pleat[mid, 0] = 0.4 - (x[mid] - 0.4)
    pleat[mid, 2] = -0.02
    pleat[x >= 0.6, 0] = x[x >= 0.6] - 0.4
    pleat[x >= 0.6, 2] = -0.04
    found = test.folds(pleat - v)
    assert len(found) > 0
    np.testing.assert_array_equal(found, np.flatnonzero(_reference(pleat, f)))


def test_bent_edges_counts_creases_not_smooth_bends():
    v, f = _grid(21)
    # a smooth roll over many rings bends each edge by a few degrees only
    angle = np.radians(120) * v[:, 0]
    r = 1 / np.radians(120)
    rolled = np.c_[r * np.sin(angle), v[:, 1], r * (1 - np.cos(angle))]
    assert bent_edges(v, f, rolled - v) == 0
    # a sharp crease along x = 0.5: the half beyond it turns up by 60 degrees about that line
    crease = v.copy()
    beyond = v[:, 0] > 0.5
    t = np.radians(60)
    crease[beyond, 0] = 0.5 + (v[beyond, 0] - 0.5) * np.cos(t)
    crease[beyond, 2] = (v[beyond, 0] - 0.5) * np.sin(t)
    bent = bent_edges(v, f, crease - v)
    # exactly the 20 edges along the crease line (each cell on either side stays flat)
    on_line = np.isclose(v[:, 0], 0.5)
    assert bent == bent_edges(v, f, crease - v, mask=on_line | beyond) == 20
    assert bent_edges(v, f, crease - v, degrees=70) == 0
    assert bent_edges(v, f, crease - v, mask=v[:, 0] < 0.4) == 0


def test_many_shapes_over_several_blocks_fold_as_each_shape_alone():
    # more triangles than one block of the element-wise work, several shapes at once, one of them at rest
    v0, f = _grid(51)
    rng = np.random.default_rng(7)
    shapes = [rng.normal(0, 0.012, v0.shape) * (k > 0) for k in range(4)]
    test = FoldTest(v0, f)
    many = test.many(shapes)
    assert len(many[0]) == 0 and all(len(m) for m in many[1:])
    for d, got in zip(shapes, many):
        v = v0 + d
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        unit = n / np.linalg.norm(n, axis=1, keepdims=True)
        at_vertex = np.zeros_like(v)
        for k in range(3):
            np.add.at(at_vertex, f[:, k], unit)
        ring = at_vertex[f].sum(axis=1) - 3 * unit  # each neighbour once per shared corner
        want = np.flatnonzero(np.einsum("ij,ij->i", unit, ring) <= 0)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(test.folds(d), want)


def test_a_sliver_is_not_tested_but_a_thin_triangle_is():
    # a strip of triangles whose first one has its apex lowered toward its long edge (0, 0)-(2, 0)
    for height, counted in ((0.005, False), (0.05, True)):  # altitude over the longest edge: 0.5 %, 5 %
        v = np.array([[0, 0, 0], [2, 0, 0], [1, 2 * height, 0], [2, 2, 0], [0, 2, 0]], float)
        f = np.array([[0, 1, 2], [1, 3, 2], [2, 3, 4], [0, 2, 4]])
        assert FoldTest(v, f).counted.tolist() == [counted, True, True, True]
