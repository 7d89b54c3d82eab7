"""
polygons.py
-----------

Polygons as USD stores them (face vertex counts + flat corner indices): fan triangulation (the
one rule that numbers the triangles of ``Head.faces`` and the skin anchors stored in USD),
area-weighted vertex normals over polygons (triangles included), and ragged index gathers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["fan_triangles", "vertex_normals", "index_ranges"]


def fan_triangles(face_vertex_counts: NDArray, face_vertex_indices: NDArray) -> tuple[NDArray, NDArray]:
    """Fan-triangulate polygons given as counts + flat corner indices.

    Parameters
    ----------
    face_vertex_counts : (f,) int
        Corners per polygon (>= 3; smaller polygons produce no triangle).
    face_vertex_indices : (sum(counts),) int
        Corner point indices.

    Returns
    -------
    corners : (t, 3) int64
        Positions *into face_vertex_indices* (corner numbers, not point
        numbers) of each triangle: polygon (c0..ck) gives (c0, ci, ci+1).
    polygon : (t,) int64
        The polygon each triangle comes from.
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    ntri = np.maximum(counts - 2, 0)
    polygon = np.repeat(np.arange(len(counts), dtype=np.int64), ntri)
    # index of each triangle inside its polygon: 0 .. ntri-1
    first = np.concatenate([[0], np.cumsum(ntri)[:-1]]).astype(np.int64)
    k = np.arange(int(ntri.sum()), dtype=np.int64) - np.repeat(first, ntri)
    s = starts[polygon]
    corners = np.stack([s, s + k + 1, s + k + 2], axis=1)
    return corners, polygon


def vertex_normals(
    points: NDArray[np.float64],
    face_vertex_counts: NDArray,
    face_vertex_indices: NDArray,
    *,
    fallback: NDArray | None = None,
) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals over polygons.

    Parameters
    ----------
    points : (p, 3) float
        Points, any space (the normals come out in the same space).
    face_vertex_counts, face_vertex_indices : int arrays
        Polygons, as in USD.
    fallback : (p, 3) float, optional
        Used where a point has no area around it (unreferenced or degenerate);
        defaults to +Z.

    Returns
    -------
    (p, 3) float64
        Unit normals, right-handed (counter-clockwise corners face the viewer).
    """
    points = np.asarray(points, dtype=np.float64)
    fvi = np.asarray(face_vertex_indices, dtype=np.int64)
    counts = np.asarray(face_vertex_counts, dtype=np.int64)
    corners, polygon = fan_triangles(counts, fvi)
    tri = fvi[corners]
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    cross = np.cross(b - a, c - a)  # length = twice the area
    nf = len(counts)
    poly_n = np.stack([np.bincount(polygon, weights=cross[:, i], minlength=nf) for i in range(3)], axis=1)
    # every corner gets its polygon's area vector, summed corner slot by corner slot (all first
    # corners, then all second ones, ...): one fixed order of the sums
    owner = np.repeat(np.arange(nf, dtype=np.int64), counts)
    slot = np.arange(len(fvi), dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    order = np.lexsort((owner, slot))
    per_corner = poly_n[owner[order]]
    n = np.stack([np.bincount(fvi[order], weights=per_corner[:, i], minlength=len(points)) for i in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    good = length[:, 0] > 0
    if fallback is None:
        out[~good] = (0.0, 0.0, 1.0)
    else:
        out[~good] = np.asarray(fallback, dtype=np.float64)[~good]
    return out


def index_ranges(starts: NDArray[np.int64], lengths: NDArray[np.int64]) -> NDArray[np.int64]:
    """Concatenated ``arange(s, s + n)`` for each (s, n)."""
    total = int(lengths.sum())
    first = np.cumsum(lengths) - lengths
    return np.repeat(starts - first, lengths) + np.arange(total, dtype=np.int64)
