"""
surface.py
----------

Geometry of triangle surfaces that several stages share.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["ClosestPoints", "closest_points", "vertex_normals"]


def vertex_normals(vertices: NDArray, faces: NDArray) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals.

    Parameters
    ----------
    vertices : (n, 3) float
        Any space.
    faces : (m, 3) int
        Triangles, counter-clockwise seen from outside.

    Returns
    -------
    (n, 3) float64
        Unit normals, in the vertices' space; zero where a vertex has no face
        with an area.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = twice the area
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


class ClosestPoints:
    """Closest-point queries against one triangle surface, its AABB tree built once.

    libigl's AABB tree (``igl.AABB``); about ten times faster than trimesh's
    R-tree query on a 50k-triangle head, and reusable across the queries of an
    iterative fit.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    """

    def __init__(self, vertices: NDArray, faces: NDArray):
        import igl

        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
        self._tree = igl.AABB()
        self._tree.init(self.vertices, self.faces)

    def __call__(self, points: NDArray):
        """The closest surface point to each query point.

        Parameters
        ----------
        points : (k, 3) float
            Same space as ``vertices``.

        Returns
        -------
        closest : (k, 3) float64
            The closest surface points.
        distance : (k,) float64
            Their distances, in the vertices' units.
        face : (k,) int64
            The triangle each closest point lies on (one of them, on an edge).
        """
        p = np.ascontiguousarray(np.atleast_2d(points), dtype=np.float64)
        if len(p) == 0:
            return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64)
        sq, face, closest = self._tree.squared_distance(self.vertices, self.faces, p)
        return np.asarray(closest, dtype=np.float64), np.sqrt(np.maximum(sq, 0.0)), np.asarray(face, dtype=np.int64)

    def signed(self, points: NDArray):
        """Signed distance of each query point to the surface (positive outside), with the tree built once.

        The sign follows the angle-weighted pseudonormal at the closest point
        (Bærentzen & Aanæs): the face normal inside a triangle, the mean of the two
        faces' normals on an edge, the angle-weighted vertex normal at a corner;
        the same convention as libigl's ``signed_distance(..., PSEUDONORMAL)``.

        Parameters
        ----------
        points : (k, 3) float
            Same space as ``vertices``.

        Returns
        -------
        signed : (k,) float64
            Signed distances, in the vertices' units.
        closest : (k, 3) float64
        face : (k,) int64
        normal : (k, 3) float64
            Unit pseudonormals at the closest points.
        """
        import igl

        closest, dist, face = self(points)
        if not hasattr(self, "_face_n"):
            v, f = self.vertices, self.faces
            fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            self._face_n = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
            self._vert_n = igl.per_vertex_normals(v, f, igl.PerVertexNormalsWeightingType.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE)
            self._across = np.asarray(igl.triangle_triangle_adjacency(f)[0], dtype=np.int64)
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        f = self.faces[face]
        a, b, c = (self.vertices[f[:, k]] for k in range(3))
        # barycentric coordinates of the closest point
        v0, v1, v2 = b - a, c - a, closest - a
        d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
        d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
        den = np.maximum(d00 * d11 - d01 * d01, 1e-300)
        w1 = (d11 * d20 - d01 * d21) / den
        w2 = (d00 * d21 - d01 * d20) / den
        bary = np.stack([1.0 - w1 - w2, w1, w2], axis=1)
        eps = 1e-6
        normal = self._face_n[face].copy()
        on_edge = (bary < eps).sum(axis=1) == 1
        if on_edge.any():
            i = np.flatnonzero(on_edge)
            opposite = np.argmin(bary[i], axis=1)  # edge k joins corners k and k+1: opposite corner k+2
            other = self._across[face[i], (opposite + 1) % 3]
            both = self._face_n[face[i]] + np.where(other[:, None] >= 0, self._face_n[np.maximum(other, 0)], 0.0)
            normal[i] = both / np.maximum(np.linalg.norm(both, axis=1, keepdims=True), 1e-300)
        corner = (bary < eps).sum(axis=1) >= 2
        if corner.any():
            i = np.flatnonzero(corner)
            normal[i] = self._vert_n[f[i, np.argmax(bary[i], axis=1)]]
        sign = np.where(((p - closest) * normal).sum(axis=1) < 0, -1.0, 1.0)
        return sign * dist, closest, face, normal


def closest_points(vertices: NDArray, faces: NDArray, points: NDArray):
    """The closest point of a triangle surface to each query point (one query; see :class:`ClosestPoints`).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    points : (k, 3) float
        Same space as ``vertices``.

    Returns
    -------
    closest : (k, 3) float64
    distance : (k,) float64
    face : (k,) int64
    """
    return ClosestPoints(vertices, faces)(points)
