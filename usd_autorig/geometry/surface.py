"""
surface.py
----------

Geometry of triangle surfaces that several stages share: vertex normals, barycentric
coordinates, closest points and signed distances, the edge adjacency, connected components and uniform
Laplacian smoothing of per-vertex values.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csr_matrix, diags
from scipy.sparse.csgraph import connected_components

from usd_autorig.geometry import polygons

__all__ = ["ClosestPoints", "barycentric", "closest_points", "edge_adjacency", "edge_lengths", "laplacian_smooth",
           "neighbour_mean", "triangle_incidence", "vertex_components", "vertex_normals"]


def vertex_normals(vertices: NDArray, faces: NDArray) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals of triangles (:func:`usd_autorig.geometry.polygons.vertex_normals`
    with every polygon a triangle).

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
    return polygons.vertex_normals(v, np.full(len(f), 3, dtype=np.int64), f.ravel(), fallback=np.zeros_like(v))


def barycentric(points: NDArray, triangles: NDArray, *, clip: bool = False) -> NDArray[np.float64]:
    """Barycentric weights of points in triangles (trimesh's ``points_to_barycentric``, Cramer's rule).

    Parameters
    ----------
    points : (k, 3) float
        One point per triangle, same space.
    triangles : (k, 3, 3) float
        Corners a, b, c of each triangle.
    clip : bool
        Clip the weights to [0, 1] and renormalise them to sum 1 (a point off its triangle is
        moved onto it).

    Returns
    -------
    (k, 3) float64
        Weights of (a, b, c); (1, 0, 0) for a degenerate triangle (no area).
    """
    import trimesh

    t = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = trimesh.triangles.points_to_barycentric(t, p)
    bad = ~np.isfinite(w).all(axis=1)
    w[bad] = (1.0, 0.0, 0.0)
    if clip:
        w = np.clip(w, 0.0, 1.0)
        w /= w.sum(axis=1, keepdims=True)
    return w


def edge_adjacency(n_points: int, faces: NDArray) -> csr_matrix:
    """(n, n) symmetric 0/1 matrix of the triangles' edges (isolated points have empty rows)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    a = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_points, n_points)).tocsr()
    a.data[:] = 1.0
    return a


def edge_lengths(vertices: NDArray, faces: NDArray) -> csr_matrix:
    """(n, n) symmetric CSR float64 matrix of the triangles' edge lengths (file units) at ``vertices``
    (n, 3): the pattern of :func:`edge_adjacency`, each length at least 1e-12 so that no edge reads as
    missing (the graph of the geodesic distances along the surface)."""
    v = np.asarray(vertices, dtype=np.float64)
    g = edge_adjacency(len(v), faces)
    rows = np.repeat(np.arange(g.shape[0]), np.diff(g.indptr))
    g.data = np.maximum(np.linalg.norm(v[rows] - v[g.indices], axis=1), 1e-12)
    return g


def triangle_incidence(n_points: int, faces: NDArray) -> tuple[csr_matrix, csr_matrix]:
    """The (m, n) triangle-vertex incidence of ``faces`` (m, 3) (a one at each corner) and its (n, m)
    transpose, both CSR float64."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    m = len(f)
    inc = coo_matrix((np.ones(3 * m), (np.repeat(np.arange(m), 3), f.ravel())), shape=(m, n_points)).tocsr()
    return inc, inc.T.tocsr()


def vertex_components(n_points: int, faces: NDArray) -> tuple[int, NDArray[np.int32]]:
    """Edge-connected components of a triangle surface: their count and each point's label
    (components numbered by their lowest point; every unused point is a component of its own)."""
    return connected_components(edge_adjacency(n_points, faces), directed=False)


def neighbour_mean(adjacency: csr_matrix) -> csr_matrix:
    """The neighbour-mean operator of an adjacency: rows scaled by 1 / degree (isolated rows zero)."""
    deg = np.asarray(adjacency.sum(axis=1)).ravel()
    deg[deg == 0] = 1.0
    return (diags(1.0 / deg) @ adjacency).tocsr()


def laplacian_smooth(values: NDArray, adjacency: csr_matrix, iterations: int, *, mask: NDArray | None = None,
                     mean: csr_matrix | None = None) -> NDArray[np.float64]:
    """Uniform Laplacian smoothing of per-vertex values: each iteration moves every value half way to
    the mean of its neighbours (all values at once, from the previous iteration's).

    Parameters
    ----------
    values : (n,) or (n, ...) float
        One value, vector or stack of them per vertex (e.g. (n, 3, S): S shapes' displacements).
    adjacency : (n, n) sparse
        :func:`edge_adjacency` of the surface.
    iterations : int
    mask : (n,) or (n, ...) bool, optional
        Only these vertices move (all by default); a mask shaped like ``values`` (or broadcasting to
        it) says per entry, e.g. per shape. Vertices without neighbours never move. Only the rows
        some entry of the mask moves are computed.
    mean : (n, n) sparse, optional
        :func:`neighbour_mean` of ``adjacency`` when already built.

    Returns
    -------
    float64 array shaped like ``values`` (C order)
    """
    mean = neighbour_mean(adjacency) if mean is None else mean
    out = np.array(values, dtype=np.float64, order="C", copy=True)
    n = len(out)
    linked = np.asarray(adjacency.getnnz(axis=1) > 0)
    move = linked if mask is None else np.asarray(mask, dtype=bool)
    if move.ndim == 1:
        move = move.reshape((n,) + (1,) * (out.ndim - 1))
    move = move & linked.reshape((n,) + (1,) * (move.ndim - 1))
    rows = np.flatnonzero(move.reshape(n, -1).any(axis=1))
    if len(rows) == 0:
        return out
    whole = len(rows) == n
    near_mean = mean if whole else mean[rows]
    move = move if whole else move[rows]
    for _ in range(iterations):
        flat = out if out.ndim == 1 else out.reshape(n, -1)
        near = (near_mean @ flat).reshape((len(rows),) + out.shape[1:])
        now = out if whole else out[rows]
        new = np.where(move, 0.5 * now + 0.5 * near, now)
        if whole:
            out = new
        else:
            out[rows] = new
    return out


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
        bary = barycentric(closest, self.vertices[f])  # of the closest point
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
