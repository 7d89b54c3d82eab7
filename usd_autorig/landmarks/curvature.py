"""
curvature.py
------------

Curvature refinement of the 22 feature points (Gao et al. 2010 §3).

Mean (H) and Gaussian (K) curvature come from libigl's ``principal_curvature``
on the face region, with a ball radius scaled to the face (a fraction of the
outer-eye-corner distance) and the sign convention of the paper: H < 0 where
the skin is convex toward the viewer. Each vertex gets an HK type (Besl &
Jain's table, the paper's Table 2) with zero thresholds relative to the face
size. Each feature point then searches a square window in the view plane
(side L_mouth or L_eye from Eq. (1)) for visible vertices of its Table 1 type
and moves to the one whose matching curvature is most pronounced.

Two search rules are offered (``rule``):

* ``"paper"``: the most pronounced matching vertex anywhere in the window;
* ``"weighted"`` (default): per-group windows tighter than the paper's
  (:data:`WINDOW_SCALE`), pronounced curvature times a Gaussian of the
  distance from the detected point (:data:`SIGMA`), no move unless the
  winner is more pronounced than the curvature at the detected point (a
  confidence test, :data:`GAIN`), and the move goes to the weighted centroid
  of the matching vertices snapped to the skin (:data:`CENTROID`) rather
  than to one vertex — it keeps good detections where a window holds a
  stronger but wrong feature (an eyelid crease next to an eye corner, a
  commissure fold next to a mouth corner).

The nose tip takes the frontmost peak vertex in its window (pronasale).
Outline points and pupils are never moved.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.geometry.surface import vertex_normals
from usd_autorig.head import Head

__all__ = ["HK_TYPES", "Curvature", "classify", "curvatures", "refine"]

log = logging.getLogger(__name__)

#: HK types (Besl & Jain 1988; Gao et al. 2010 Table 2), by (sign K, sign H)
HK_TYPES = {
    (1, -1): "peak",
    (1, 1): "pit",
    (-1, -1): "saddle_ridge",
    (-1, 1): "saddle_valley",
    (0, -1): "ridge",
    (0, 1): "valley",
    (0, 0): "flat",
    (1, 0): "none",  # K > 0 with H = 0 cannot happen on a surface
    (-1, 0): "minimal",
}
#: ball radius of the curvature fit, in outer-eye-corner distances
RADIUS = 0.06
#: zero thresholds: |H| below EPS_H / iod counts as 0, |K| below (EPS_K / iod)^2
EPS_H = 0.4
EPS_K = 0.4
#: dense meshes: curvature is fitted on a copy clustered to cells of iod / RESOLUTION
CLUSTER = True
RESOLUTION = 40.0
#: fallback region (no window known), in outer-eye-corner distances from the face centre
REGION = 1.15
#: margin of the curvature region around each search window, in outer-eye-corner distances
REACH = 0.5


def curvatures(vertices: NDArray[np.float64], faces: NDArray[np.int64], radius: float) -> tuple[NDArray, NDArray]:
    """Mean and Gaussian curvature per vertex (libigl ``principal_curvature``).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    radius : float
        Ball radius in units of the mean edge length (libigl's convention).

    Returns
    -------
    H, K : (n,) float64
        In 1/length and 1/length^2 of the vertices' units; H < 0 where the
        surface is convex toward its (winding) normals' side — the paper's
        sign. Vertices libigl could not fit are 0.
    """
    import igl

    v_all = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    h_all = np.zeros(len(v_all))
    k_all = np.zeros(len(v_all))
    # libigl's fit assumes a clean manifold: drop degenerate and repeated triangles and
    # the vertices no triangle uses (it can crash on them), fit on what is left
    e1 = v_all[f[:, 1]] - v_all[f[:, 0]]
    e2 = v_all[f[:, 2]] - v_all[f[:, 0]]
    area = np.linalg.norm(np.cross(e1, e2), axis=1)
    scale = float(np.median(area)) if len(area) else 0.0
    f = f[(area > 1e-8 * scale) & (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    if len(f):
        _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
        f = f[np.sort(first)]
    if len(f) < 4:
        return h_all, k_all
    used, local = np.unique(f, return_inverse=True)
    v = np.ascontiguousarray(v_all[used])
    f = np.ascontiguousarray(local.reshape(-1, 3), dtype=np.int64)
    _, _, k1, k2, bad = igl.principal_curvature(v, f, max(2, int(round(radius))), False)
    h = -(k1 + k2) / 2.0
    k = k1 * k2
    if len(bad):
        h[np.asarray(bad, dtype=np.int64)] = 0.0
        k[np.asarray(bad, dtype=np.int64)] = 0.0
    h_all[used] = np.nan_to_num(h)
    k_all[used] = np.nan_to_num(k)
    return h_all, k_all


def classify(h: NDArray[np.float64], k: NDArray[np.float64], eps_h: float, eps_k: float) -> NDArray[np.object_]:
    """(n,) HK type names (see :data:`HK_TYPES`) with zero thresholds ``eps_h``, ``eps_k``."""
    sh = np.where(np.abs(h) < eps_h, 0, np.sign(h)).astype(int)
    sk = np.where(np.abs(k) < eps_k, 0, np.sign(k)).astype(int)
    return np.array([HK_TYPES[(a, b)] for a, b in zip(sk, sh)], dtype=object)


@dataclass(frozen=True, slots=True, eq=False)
class Curvature:
    """Curvature of the face region of a head.

    Attributes
    ----------
    vertices : (r,) int64
        Head vertex ids of the region.
    h, k : (r,) float64
        Mean and Gaussian curvature (paper's sign), oriented toward the view.
    types : (r,) object
        HK type names.
    iod : float
        Outer-eye-corner distance used for the scales (file units).
    """

    vertices: NDArray[np.int64]
    h: NDArray[np.float64]
    k: NDArray[np.float64]
    types: NDArray[np.object_]
    iod: float
    vertex_face: NDArray[np.int64]

    @classmethod
    def of(cls, head: Head, shot) -> Curvature:
        """Compute on the part of ``head`` around the face of ``shot`` (a :class:`~usd_autorig.landmarks.search.Shot`)."""
        from scipy.spatial import cKDTree

        from usd_autorig.landmarks.scheme import GAO37

        iod = shot.scale
        # only around the search windows (with a margin for the fit's ball and later rounds)
        sides = window_sides(shot.points37)
        centres, reach = [], []
        for i, d in enumerate(GAO37):
            if d.refined and d.window is not None and np.isfinite(shot.points37[i]).all():
                side = sides[d.window] * WINDOW_SCALE.get(d.group, 1.0)
                centres.append(shot.points37[i])
                reach.append(0.75 * side + REACH * iod)
        if not centres:
            centres, reach = [shot.points37[np.isfinite(shot.points37).all(axis=1)].mean(axis=0)], [REGION * iod]
        near = np.zeros(head.n_vertices, dtype=bool)
        tree = cKDTree(head.vertices)
        for c, r in zip(centres, reach):
            near[tree.query_ball_point(c, r)] = True
        keep = near[head.faces].all(axis=1)
        faces = head.faces[keep]
        ids, inverse = np.unique(faces, return_inverse=True)
        local = inverse.reshape(-1, 3)
        verts = head.vertices[ids]
        edges = np.linalg.norm(verts[local[:, [1, 2, 0]]] - verts[local], axis=2)
        mean_edge = float(edges.mean()) if edges.size else 1.0
        cell = iod / RESOLUTION
        log.debug("curvature region: %d vertices, mean edge %.3g, iod %.3g", len(verts), mean_edge, iod)
        if CLUSTER and mean_edge < 0.6 * cell and len(verts) > 2000:
            # a dense mesh: fit on a vertex-clustered copy at the face-relative resolution
            # (the fit's cost grows with the vertices in its ball), read back per vertex
            cverts, cfaces, cell_of = _clustered(verts, local, cell)
            cedges = np.linalg.norm(cverts[cfaces[:, [1, 2, 0]]] - cverts[cfaces], axis=2)
            ch, ck = curvatures(cverts, cfaces, RADIUS * iod / float(cedges.mean()))
            h, k = ch[cell_of], ck[cell_of]
        else:
            h, k = curvatures(verts, local, RADIUS * iod / mean_edge)
        # orient: winding may be inside-out; H must be negative where skin bulges toward the camera
        normals = vertex_normals(verts, local)
        facing = np.sign(normals @ shot.view.direction)
        facing[facing == 0] = 1.0
        h = h * facing
        types = classify(h, k, EPS_H / iod, (EPS_K / iod) ** 2)
        # one incident triangle per region vertex, for anchors
        vertex_face = np.full(len(ids), -1, dtype=np.int64)
        face_ids = np.flatnonzero(keep)
        vertex_face[local.ravel()] = np.repeat(face_ids, 3)
        return cls(ids, h, k, types, iod, vertex_face)


def _clustered(verts: NDArray, faces: NDArray, cell: float) -> tuple[NDArray, NDArray, NDArray]:
    """Vertex clustering on a grid of ``cell`` size: (cluster points, surviving faces, cluster of each vertex)."""
    key = np.floor((verts - verts.min(axis=0)) / cell).astype(np.int64)
    _, cell_of, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    cell_of = cell_of.ravel()
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, cell_of, verts)
    cverts = sums / counts[:, None]
    cf = cell_of[faces]
    keep = (cf[:, 0] != cf[:, 1]) & (cf[:, 1] != cf[:, 2]) & (cf[:, 0] != cf[:, 2])
    cf = cf[keep]
    _, first = np.unique(np.sort(cf, axis=1), axis=0, return_index=True)
    return cverts, cf[np.sort(first)], cell_of


def _pronounced(target: str, h: NDArray, k: NDArray, iod: float) -> NDArray[np.float64]:
    """How strongly each vertex shows its type, dimensionless (face scale)."""
    if target == "saddle_ridge":
        return np.sqrt(np.abs(k)) * iod
    return np.abs(h) * iod


def window_sides(points37: NDArray[np.float64]) -> dict[str, float]:
    """Eq. (1): L_mouth and L_eye from the current landmarks (file units)."""
    p = points37
    # FP13..16 at positions 12..15, FP17/18 at 16/17, FP01/02 at 0/1
    mouth = 0.5 * (np.linalg.norm(p[12] - p[14]) + np.linalg.norm(p[13] - p[15]))
    eye = 0.5 * (np.linalg.norm(p[16] - p[0]) + np.linalg.norm(p[17] - p[1]))
    return {"mouth": float(mouth), "eye": float(eye)}


#: "weighted" rule: Gaussian distance weight (sigma as a fraction of the window side),
#: and how much more pronounced than the detected point's own curvature a move must be
SIGMA = 1.0 / 10.0
GAIN = 1.0
#: "weighted" rule: move to the weight-averaged position of the matching vertices
#: (snapped to the skin) rather than to the single best vertex
CENTROID = True
#: search-window side per group, as a fraction of Eq. (1)'s L (1 = the paper's). Measured on
#: ICT heads (benchmarks/landmarks.py): the paper's full windows pull mouth corners into the
#: commissure folds and outer eye corners along the lid creases; tighter ones keep the gains
#: (inner eye corners, nasion) without those losses.
WINDOW_SCALE = {"eyes": 0.35, "brows": 0.3, "nose": 1.0, "mouth": 0.3}


def refine(curv: Curvature, caster, shot, rule: str = "weighted"):
    """Move each feature point to its curvature type's most pronounced visible vertex in its window.

    Parameters
    ----------
    curv : Curvature
    caster : usd_autorig.landmarks.search.Caster
    shot : usd_autorig.landmarks.search.Shot
        The current landmarks.
    rule : {"weighted", "paper"}
        See the module docstring.

    Returns
    -------
    Shot
        ``shot`` with the feature points (``points37``, anchors) replaced.
    """
    from usd_autorig.landmarks.scheme import GAO37

    if rule not in ("weighted", "paper"):
        raise ValueError(f"rule must be 'weighted' or 'paper', not {rule!r}")
    head = caster.head
    view = shot.view
    sides = window_sides(shot.points37)
    region = head.vertices[curv.vertices]
    rel = (region - view.center) @ view.basis.T  # right, up, height
    # visibility (one ray per vertex) only where some window looks
    wanted = np.zeros(len(region), dtype=bool)
    for i, d in enumerate(GAO37):
        if d.refined and d.window is not None and np.isfinite(shot.points37[i]).all():
            side = sides[d.window] * (WINDOW_SCALE.get(d.group, 1.0) if rule == "weighted" else 1.0)
            p = (shot.points37[i] - view.center) @ view.basis.T
            wanted |= (np.abs(rel[:, 0] - p[0]) <= side / 2) & (np.abs(rel[:, 1] - p[1]) <= side / 2)
    visible = np.zeros(len(region), dtype=bool)
    if wanted.any():
        idx = np.flatnonzero(wanted)
        visible[idx] = _visible(caster, view, region[idx], rel[idx], curv.iod)
    points = shot.points37.copy()
    faces = shot.face37.copy()
    bary = shot.bary37.copy()
    for i, d in enumerate(GAO37):
        if not d.refined or d.window is None:
            continue
        side = sides[d.window] * (WINDOW_SCALE.get(d.group, 1.0) if rule == "weighted" else 1.0)
        if not np.isfinite(side) or side <= 0:
            continue
        p = (shot.points37[i] - view.center) @ view.basis.T
        inside = visible & (np.abs(rel[:, 0] - p[0]) <= side / 2) & (np.abs(rel[:, 1] - p[1]) <= side / 2)
        inside &= np.abs(rel[:, 2] - p[2]) <= side  # same sheet of skin, not a fold behind
        target = "peak" if d.curvature == "nose_tip" else d.curvature
        match = inside & (curv.types == target)
        if not match.any():
            continue
        cand = np.flatnonzero(match)
        if d.curvature == "nose_tip":
            score = rel[cand, 2].copy()
            if rule == "weighted":
                dist = np.linalg.norm(rel[cand, :2] - p[:2], axis=1)
                score -= 0.5 * dist  # frontmost, but not far off to a side
        else:
            strength = _pronounced(target, curv.h[cand], curv.k[cand], curv.iod)
            score = strength
            if rule == "weighted":
                dist = np.linalg.norm(rel[cand, :2] - p[:2], axis=1)
                score = strength * np.exp(-0.5 * (dist / (side * SIGMA)) ** 2)
                # confidence test: the detected point's own curvature
                here = int(np.argmin(np.linalg.norm(rel[:, :2] - p[:2], axis=1) + 1e3 * ~inside))
                own = _pronounced(target, curv.h[here : here + 1], curv.k[here : here + 1], curv.iod)[0]
                own = own if curv.types[here] == target else 0.0
                if strength[int(np.argmax(score))] < GAIN * own:
                    continue
                if CENTROID:
                    w = score / score.sum()
                    goal = (w[:, None] * region[cand]).sum(axis=0)
                    sp, st = caster.closest(goal[None])
                    b = caster.barycentric(sp, st)
                    points[i], faces[i], bary[i] = caster.anchor(st, b)[0], st[0], b[0]
                    continue
        best = cand[int(np.argmax(score))]
        vid = int(curv.vertices[best])
        f = int(curv.vertex_face[best])
        w = (head.faces[f] == vid).astype(np.float64)
        points[i], faces[i], bary[i] = head.vertices[vid], f, w
    return replace(shot, points37=points, face37=faces, bary37=bary)


def _visible(caster, view, region, rel, iod) -> NDArray[np.bool_]:
    """Region vertices the view sees: the first hit of the ray through each is the vertex itself."""
    pixels = view.project(region)[:, :2]
    origins, directions = view.rays(pixels)
    hit, ray, loc = caster.rays.intersects_id(origins, directions, multiple_hits=False, return_locations=True)
    first = np.full(len(region), -np.inf)
    if len(ray):
        first[np.asarray(ray)] = (np.asarray(loc).reshape(-1, 3) - view.center) @ view.direction
    return np.abs(first - rel[:, 2]) < 0.02 * iod
