"""
region.py
---------

Where the solve works: the face region (the skin an actuator or a control reaches, grown by a
margin along the surface, and by a wider one around the brow muscles: the forehead and the root
of the nose follow the brows over loose tissue) and the local numbering of the vertices the solve touches (the region,
which is solved, and its rim, which stays at its targets).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csgraph

__all__ = ["face_region", "LocalVertices"]


def face_region(support: NDArray[np.float64], jaw: NDArray[np.float64], lids, skin: NDArray[np.bool_], graph,
                margin: float, brows: NDArray[np.float64] | None = None, brow_margin: float = 0.0) -> NDArray[np.bool_]:
    """The skin vertices the solve moves.

    Parameters
    ----------
    support : (n,) float64
        Largest actuator influence per vertex (0 where no actuator reaches).
    jaw : (n,) float64
        Jaw weight per vertex.
    lids : two pairs of (n,) float64
        Per eye (right, left), the upper and lower lid weights.
    skin : (n,) bool
        Skin vertices.
    graph : (n, n) sparse
        Edge lengths of the skin surface, working frame.
    margin : float
        How far (working units: face sizes) the reached vertices are grown along the surface.
    brows : (n,) float64, optional
        Largest influence of the brow muscles (frontalis and its galea, corrugator) per vertex.
    brow_margin : float
        How far the vertices the brow muscles reach are grown (face sizes; used when larger than
        ``margin``): the skin around the brows (the glabella and the root of the nose, the
        temples, the top of the forehead) is dragged along with them.

    Returns
    -------
    (n,) bool
    """
    lid_any = np.maximum.reduce([w for pair in lids for w in pair])
    seed = (support > 1e-4) | (jaw > 1e-4) | (lid_any > 1e-4)
    seeds = np.flatnonzero(seed & skin)
    if len(seeds) == 0:
        raise ValueError("no skin vertex is reached by any actuator or control")
    dist = csgraph.dijkstra(graph, indices=seeds, limit=margin, min_only=True)
    region = np.isfinite(dist)
    if brows is not None and brow_margin > margin:
        brow_seeds = np.flatnonzero((brows > 1e-4) & skin)
        if len(brow_seeds):
            region |= np.isfinite(csgraph.dijkstra(graph, indices=brow_seeds, limit=brow_margin, min_only=True))
    return region & skin


@dataclass(frozen=True, slots=True, eq=False)
class LocalVertices:
    """The head vertices the solve touches, numbered ``0 .. nl - 1`` in increasing head order.

    Arrays in the solve are indexed by these local numbers ("local vertices").

    Attributes
    ----------
    region : (n,) bool
        The solved (free) head vertices.
    vertices : (nl,) int64
        Head indices of the local vertices, sorted: the region and its rim (the other corners of
        the triangles that touch the region).
    position : (n,) int64
        Local number of every head vertex, -1 for those the solve does not touch.
    free : (nf,) int64
        Local numbers of the region's vertices.
    fixed : (nx,) int64
        Local numbers of the rim's vertices (they stay at their control targets).
    is_free : (nl,) bool
        True at the free local vertices.
    """

    region: NDArray[np.bool_]
    vertices: NDArray[np.int64]
    position: NDArray[np.int64]
    free: NDArray[np.int64]
    fixed: NDArray[np.int64]
    is_free: NDArray[np.bool_]

    @classmethod
    def around(cls, region: NDArray[np.bool_], triangles: NDArray[np.int64]) -> LocalVertices:
        """The region (n,) bool and the rim of the ``triangles`` (m, 3) int64 (head indices) touching it."""
        free = np.flatnonzero(region)
        fixed = np.setdiff1d(np.unique(triangles.ravel()), free)
        vertices = np.union1d(free, fixed)
        position = np.full(len(region), -1, np.int64)
        position[vertices] = np.arange(len(vertices))
        is_free = np.zeros(len(vertices), bool)
        is_free[position[free]] = True
        return cls(region, vertices, position, position[free], position[fixed], is_free)
