"""
lips.py
-------

Which side of the mouth (or an eye) each skin vertex is on, and whether the two lips (lids) are
separate surfaces that can part or one fused surface (file space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from usd_autorig.geometry.surface import edge_adjacency, laplacian_smooth

__all__ = ["LipAnalysis", "analyse_lips", "smoothstep"]


def smoothstep(t: NDArray) -> NDArray:
    """3 t^2 - 2 t^3 of ``t`` clipped to [0, 1]: a smooth ramp from 0 to 1."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3 - 2 * t)


#: how close to the edge :func:`falloff` stays a plain cosine: its power is ``1 + r^k`` for this k
FALLOFF_SHARPNESS = 8.0


def falloff(r: NDArray) -> NDArray:
    """A cosine fall-off with a C1 edge: ``cos(pi/2 r)^(1 + r^k)`` of ``r`` clipped to [0, 1] (k:
    :data:`FALLOFF_SHARPNESS`). 1 at ``r = 0``, 0 from ``r = 1`` on, and, as its power reaches 2 at the
    edge, zero slope there: a field that fades out by it has no kink where its reach ends (a plain
    cosine meets zero at an angle, a crease along the field's edge). Inside, the power stays near 1,
    so the field keeps the plain cosine's strength (97 % of its integral along a line, 94 % over a
    disc; cos^2 keeps 79 % and 65 %, and the calibrated recipes would fall short)."""
    r = np.clip(r, 0.0, 1.0)
    return np.where(r < 1.0, np.cos(np.pi / 2 * r) ** (1.0 + r ** FALLOFF_SHARPNESS), 0.0)


@dataclass(frozen=True, slots=True, eq=False)
class LipAnalysis:
    """Whether the lips (or lids) are separate surfaces, and which side each vertex is on.

    Attributes
    ----------
    separate : bool
        True when the upper and lower surfaces meet only at the corners
        (the mesh can part them), False when they are fused.
    lower : (n,) float64
        Smoothed label in [0, 1]: 1 on the lower side, 0 on the upper.
    geodesic_ratio : float
        Mesh-path / straight distance between the two midpoints.
    """

    separate: bool
    lower: NDArray[np.float64]
    geodesic_ratio: float


def _front_most(v: NDArray, used: NDArray, probe: NDArray, up: NDArray, forward: NDArray, reach: float,
                fallback: int) -> int:
    """The vertex (of ``used``) seen first from the front at ``probe``: the one furthest along ``forward``
    among those within ``reach`` of the probe across the view (``fallback`` when there is none)."""
    fw = np.asarray(forward, float) / max(float(np.linalg.norm(forward)), 1e-30)
    rel = v[used] - probe
    across = rel - np.outer(rel @ fw, fw)
    near = np.flatnonzero(np.einsum("ij,ij->i", across, across) <= reach * reach)
    if len(near) == 0:
        return fallback
    return int(used[near[np.argmax(rel[near] @ fw)]])


def analyse_lips(
    vertices: NDArray, faces: NDArray, graph, upper: NDArray, lower: NDArray, width: float, radius: float,
    up: NDArray | None = None, forward: NDArray | None = None,
) -> LipAnalysis:
    """Label the two sides of a mouth (or an eye) and tell whether they are separate.

    Parameters
    ----------
    vertices, faces : (n, 3) float, (m, 3) int
        The skin.
    graph : sparse (n, n)
        Edge-length graph of the skin.
    upper, lower : (3,) float
        Points on the upper and lower side (inner-lip / lid-margin midpoints).
    width : float
        Mouth (eye) width, file units.
    radius : float
        How far from the midpoints to label, file units.
    up : (3,) float, optional
        The face's up direction. With it the two sides are probed a little above
        the upper and below the lower midpoint (6 % of ``width``): on a closed
        mouth the detected inner-lip points nearly coincide and would otherwise
        both land on the same lip.
    forward : (3,) float, optional
        The direction the face looks. With it (and ``up``) each probe is taken on the
        surface seen from the front (the front-most vertex within 4 % of ``width`` of the
        probe across the view), not the nearest one: where the lips overlap (the lower
        lip's edge tucked behind the upper one), or the detected points lie inside the
        lip's volume, the nearest vertex can be on a lip's inner side, from where the
        surface runs through the mouth to the other lip and the two look fused.
    """
    v = np.asarray(vertices, float)
    n = len(v)
    used = np.unique(np.asarray(faces, np.int64))
    tree = cKDTree(v[used])
    probe_u, probe_l = np.asarray(upper, float), np.asarray(lower, float)
    if up is not None:
        step = 0.06 * width * np.asarray(up, float) / max(float(np.linalg.norm(up)), 1e-30)
        probe_u, probe_l = probe_u + step, probe_l - step
    iu, il = int(used[tree.query(probe_u)[1]]), int(used[tree.query(probe_l)[1]])
    if up is not None and forward is not None:
        iu, il = (_front_most(v, used, p, up, forward, 0.04 * width, i) for p, i in ((probe_u, iu), (probe_l, il)))
    d = csgraph.dijkstra(graph, indices=[iu, il], limit=3 * radius)
    straight = max(float(np.linalg.norm(v[iu] - v[il])), 1e-3 * width)
    g = float(d[0, il])
    geodesic_ratio = g / straight if np.isfinite(g) else np.inf
    # separate: the surface path goes around a corner (closed lips: far longer than the gap), or
    # it is clearly longer and the straight line crosses an opening (open eyes, parted lips)
    gap = float(tree.query(0.5 * (v[iu] + v[il]))[0])
    around = g > 3.0 * straight and g > 0.25 * width
    opening = g > 1.5 * straight and gap > 0.25 * straight
    separate = bool(iu != il and (not np.isfinite(g) or around or opening))
    du, dl = d[0], d[1]
    big = 3 * radius
    du_c, dl_c = np.minimum(du, big), np.minimum(dl, big)
    # continuous side label: the share of the path to the lower midpoint; sharp along a slit (one
    # distance goes around the corner), gradual around the corners and across a fused mouth
    ratio = du_c / np.maximum(du_c + dl_c, 1e-30)
    label = smoothstep((ratio - 0.15) / 0.7)
    reach = np.isfinite(du) | np.isfinite(dl)
    label[~reach] = 0.5
    label = laplacian_smooth(label, edge_adjacency(n, faces), 4)
    return LipAnalysis(separate, label, geodesic_ratio)
