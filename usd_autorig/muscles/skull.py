"""
skull.py
--------

Fit a skull surface inside a head: the face skin offset inward by soft-tissue
depths taken at landmarks and interpolated over the face, then smoothed; plus
its quality figures and the projection of muscle origins onto it.

Depths come from 19 landmark pairs of the 2023 global forensic T-Table of Hona
& Stephan (see :data:`DEPTH_SOURCE` and :data:`DEPTH_ROW_SOURCE`), interpolated
over the face. Landmark positions are MediaPipe's 478 points on the
skin, in the head's file space. Lengths are converted from millimetres with a
scale measured on the face itself (the outer-canthus distance), so inputs in
any units work.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import RBFInterpolator

from usd_autorig.errors import InputError
from usd_autorig.geometry.surface import (
    ClosestPoints,
    barycentric,
    closest_points,
    edge_adjacency,
    laplacian_smooth,
    neighbour_mean,
    vertex_components,
    vertex_normals,
)
from usd_autorig.muscles.model import Skull

__all__ = [
    "DEPTH_TABLE",
    "DEPTH_SOURCE",
    "DEPTH_ROW_SOURCE",
    "BIOCULAR_WIDTH_MM",
    "FACE_OVAL_MP",
    "SkullQuality",
    "units_per_mm",
    "face_frame",
    "face_region",
    "tissue_depths",
    "fit_skull",
    "fit_skull_mesh",
    "skull_quality",
    "project_onto_skull",
]

log = logging.getLogger(__name__)

#: Soft-tissue depth table: (landmark, MediaPipe anchors (right, left) or (midline,),
#: depth male mm, depth female mm).
#:
#: Every row is a landmark pair of the 2023 global "T-Table" of Hona & Stephan, Int. J.
#: Legal Med. 138(2):519-535 (2024), doi:10.1007/s00414-023-03087-x: sexes-pooled adult
#: grand means (weighted over the published adult studies, all measurement methods and
#: populations; bone landmark to soft-tissue landmark; 0.5 mm resolution), as transcribed in
#: the "Total weighted mean" column of esomjai/Forensic-Craniofacial-Approximation-Database,
#: FSTT/Generating FSTT cylinders in Slicer.md (secondary source; the primary table was not
#: reachable here). The pair used for each row is in :data:`DEPTH_ROW_SOURCE`; the table is
#: pooled over sex, so the male and female columns are equal. Pairs without a MediaPipe
#: counterpart on the face are left out (vertex, opisthocranion; alar curvature, supra- and
#: infracanine, mid-mandibular border, whose soft-tissue points MediaPipe does not mark);
#: elsewhere (forehead, temples, lateral orbit) the depth is interpolated from these rows.
DEPTH_TABLE: tuple[tuple[str, tuple[int, ...], float, float], ...] = (
    ("glabella", (9,), 5.5, 5.5),
    ("nasion", (168,), 6.0, 6.0),
    ("midnasale", (6,), 4.5, 4.5),
    ("rhinion", (197,), 3.0, 3.0),
    ("subnasale", (2,), 13.5, 13.5),
    ("mid_philtrum", (164,), 11.5, 11.5),
    ("upper_lip_margin", (0,), 12.0, 12.0),
    ("lower_lip_margin", (17,), 13.5, 13.5),
    ("chin_lip_fold", (18,), 11.0, 11.0),
    ("mental_eminence", (199,), 11.0, 11.0),
    ("gnathion", (175,), 7.5, 7.5),
    ("beneath_chin", (152,), 7.0, 7.0),
    ("supraorbital", (105, 334), 7.0, 7.0),
    ("suborbital", (119, 348), 6.5, 6.5),
    ("zygomatic_arch", (227, 447), 7.5, 7.5),
    ("gonion", (172, 397), 12.5, 12.5),
    ("supra_m2", (187, 411), 26.0, 26.0),
    ("occlusal_line", (192, 416), 19.5, 19.5),
    ("sub_m2", (135, 364), 22.0, 22.0),
)
_TTABLE = "T-Table 2023 (Hona & Stephan 2024) "
#: Where each row of :data:`DEPTH_TABLE` comes from: the T-Table landmark pair
#: (bone - soft tissue, Caple & Stephan 2016 nomenclature).
DEPTH_ROW_SOURCE: dict[str, str] = {
    "glabella": _TTABLE + "g-g'",
    "nasion": _TTABLE + "n-se'",
    "midnasale": _TTABLE + "mn-mn'",
    "rhinion": _TTABLE + "rhi-rhi'",
    "subnasale": _TTABLE + "ss-sn'",
    "mid_philtrum": _TTABLE + "mp-mp'",
    "upper_lip_margin": _TTABLE + "pr-ls'",
    "lower_lip_margin": _TTABLE + "id-li'",
    "chin_lip_fold": _TTABLE + "sm-sm'",
    "mental_eminence": _TTABLE + "pg-pg'",
    "gnathion": _TTABLE + "gn-gn'",
    "beneath_chin": _TTABLE + "me-me'",
    "supraorbital": _TTABLE + "mso-mso'",
    "suborbital": _TTABLE + "mio-mio'",
    "zygomatic_arch": _TTABLE + "zy-zy'",
    "gonion": _TTABLE + "go-go'",
    "supra_m2": _TTABLE + "ecm2-sM2'",
    "occlusal_line": _TTABLE + "mr-mr' (mid-ramus, near the occlusal plane)",
    "sub_m2": _TTABLE + "ecm2-iM2'",
}
DEPTH_SOURCE = (
    "19 landmarks: sexes-pooled adult grand means of the 2023 T-Table, Hona & Stephan, "
    "Int. J. Legal Med. 138(2):519-535 (2024), doi:10.1007/s00414-023-03087-x (weighted means over "
    "published adult studies, all methods; as transcribed in esomjai/Forensic-Craniofacial-Approximation-"
    "Database, FSTT/Generating FSTT cylinders in Slicer.md); interpolated between them by a thin-plate "
    "spline (see usd_autorig.muscles.skull.DEPTH_ROW_SOURCE)"
)

#: Mean adult outer-canthus (exocanthion) distance, mm: mean of the male 98.2 and female 94.4
#: of Table 9 of Maxillofac. Plast. Reconstr. Surg. 41 (2019), doi:10.1186/s40902-019-0191-7.
BIOCULAR_WIDTH_MM = 96.3

#: MediaPipe FACEMESH face oval, in order around the face (from forehead top 10, subject-left first).
FACE_OVAL_MP: tuple[int, ...] = (
    10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377,
    152, 148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109,
)
_EYES_MP = {"R": (33, 133, 159, 145), "L": (263, 362, 386, 374)}
_NOSE_TIP_MP, _RHINION_MP, _SUBNASALE_MP = 4, 197, 2
_ALAR_MP = (129, 358)
_ALAR_CREASE_MP = (98, 327)
_LIPS_MP = (61, 291, 0, 17)


def units_per_mm(dense478: NDArray[np.float64]) -> float:
    """File units per millimetre, measured as outer-canthus distance / :data:`BIOCULAR_WIDTH_MM`.

    Parameters
    ----------
    dense478 : (478, 3) float
        MediaPipe landmarks on the skin (file space); NaN rows are missing points.
    """
    d = float(np.linalg.norm(np.asarray(dense478)[263] - np.asarray(dense478)[33]))
    if not np.isfinite(d) or d <= 0:
        raise InputError("<landmarks>: outer eye corners (MediaPipe 33, 263) are missing; cannot measure the face scale")
    return d / BIOCULAR_WIDTH_MM


def face_frame(dense478: NDArray[np.float64]) -> NDArray[np.float64]:
    """4x4 file -> face-frame matrix (origin between the eyes, +x subject left, +y up, +z out of the face)."""
    p = np.asarray(dense478, dtype=np.float64)
    x = p[454] - p[234]
    y = p[10] - p[152]
    x = x / np.linalg.norm(x)
    y = y - x * (y @ x)
    y = y / np.linalg.norm(y)
    z = np.cross(x, y)
    centre = 0.5 * (p[33] + p[263])
    m = np.eye(4)
    m[:3, :3] = np.stack([x, y, z])
    m[:3, 3] = -m[:3, :3] @ centre
    return m


def _ellipse_inside(q: NDArray[np.float64], pts: NDArray[np.float64], scale_x: float, scale_y: float) -> NDArray[np.bool_]:
    c = pts.mean(axis=0)
    ax = max(np.ptp(pts[:, 0]) / 2 * scale_x, 1e-12)
    ay = max(np.ptp(pts[:, 1]) / 2 * scale_y, 1e-12)
    return ((q[:, 0] - c[0]) / ax) ** 2 + ((q[:, 1] - c[1]) / ay) ** 2 < 1.0


def _in_polygon(points: NDArray[np.float64], polygon: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Even-odd point-in-polygon test for (k, 2) points against a closed (p, 2) polygon."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddle = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (straddle & (x < xc)).sum(axis=1) % 2 == 1


def face_region(vertices, faces, dense478, *, margin: float = 0.05) -> NDArray[np.bool_]:
    """Skin vertices backed by bone: inside the face oval (grown by ``margin`` of the face width,
    forehead extended up), front-facing, and outside the orbits and the cartilaginous nose.

    Parameters
    ----------
    vertices : (n, 3) float
        Skin vertices, file space.
    faces : (m, 3) int
        Triangles.
    dense478 : (478, 3) float
        MediaPipe landmarks on that skin.

    Returns
    -------
    (n,) bool
    """
    v = np.asarray(vertices, dtype=np.float64)
    p = np.asarray(dense478, dtype=np.float64)
    frame = face_frame(p)
    q = v @ frame[:3, :3].T + frame[:3, 3]
    lm = p @ frame[:3, :3].T + frame[:3, 3]
    oval_ids = [i for i in FACE_OVAL_MP if np.all(np.isfinite(lm[i]))]
    width = np.ptp(lm[oval_ids, 0])
    oval = lm[oval_ids, :2].copy()
    centre = oval.mean(axis=0)
    grown = centre + (oval - centre) * (1.0 + margin * width / np.linalg.norm(oval - centre, axis=1, keepdims=True).clip(1e-12))
    inside = _in_polygon(q[:, :2], grown)
    n = vertex_normals(v, faces) @ frame[:3, :3].T
    depth_ok = q[:, 2] > lm[[234, 454], 2].mean() - 0.1 * width
    front = n[:, 2] > -0.2
    orbit = np.zeros(len(v), dtype=bool)
    for ids in _EYES_MP.values():
        e = lm[list(ids)]
        half_w = 0.5 * np.ptp(e[:, 0])
        c = e.mean(axis=0)
        ax, ay = 1.45 * half_w, max(2.6 * 0.5 * np.ptp(e[:, 1]), 0.75 * half_w)  # narrow-eyed heads: keep the socket out
        in_eye = ((q[:, 0] - c[0]) / ax) ** 2 + ((q[:, 1] - c[1]) / ay) ** 2 < 1.0
        orbit |= in_eye & (q[:, 2] > c[2] - 0.08 * width)
    # cartilaginous nose: the dorsum below the nasal bones (a third of the way from rhinion to
    # tip) and the alae; the nasal sidewalls beside them are maxilla and stay
    tip, rhin = lm[_NOSE_TIP_MP], lm[_RHINION_MP]
    half_alar = 0.5 * abs(lm[_ALAR_MP[1], 0] - lm[_ALAR_MP[0], 0])
    y_cut = rhin[1] - 0.3 * (rhin[1] - tip[1])
    in_front = q[:, 2] > lm[list(_ALAR_CREASE_MP), 2].mean() - 0.03 * width
    above_base = q[:, 1] > lm[_SUBNASALE_MP, 1] - 0.02 * width
    dorsum = (q[:, 1] < y_cut) & (np.abs(q[:, 0] - tip[0]) < 0.75 * half_alar)
    alae = np.zeros(len(v), dtype=bool)
    for i in _ALAR_MP:
        alae |= np.linalg.norm(q[:, :2] - lm[i, :2], axis=1) < 0.45 * half_alar
    nose = in_front & above_base & (dorsum | alae)
    # the lips are not bone-backed (teeth behind): cut inside the outer lip contour
    lips = _ellipse_inside(q[:, :2], lm[list(_LIPS_MP), :2], 1.3, 1.45)
    # clean the outline: a few rounds of majority smoothing of the face mask over the mesh remove
    # ragged bits from noisy normals (scans) and pinholes; then cut the holes exactly
    face = (inside & depth_ok & front).astype(np.float64)
    face = laplacian_smooth(face, edge_adjacency(len(v), faces), 4) > 0.5
    return face & inside & ~orbit & ~nose & ~lips


def tissue_depths(points, dense478, *, scale: float | None = None, sex: str = "mean") -> NDArray[np.float64]:
    """Soft-tissue depth at arbitrary skin points, interpolated from the depth table.

    A thin-plate-spline RBF (with a little smoothing) through the table's landmark depths,
    clamped to the table's range.

    Parameters
    ----------
    points : (k, 3) float
        Skin points, file space.
    dense478 : (478, 3) float
        MediaPipe landmarks on the same skin.
    scale : float, optional
        File units per millimetre (default: :func:`units_per_mm`).
    sex : {"mean", "male", "female"}
        Which column of the table.

    Returns
    -------
    (k,) float64
        Depths in file units.
    """
    p = np.asarray(dense478, dtype=np.float64)
    s = units_per_mm(p) if scale is None else float(scale)
    ctrl, vals = [], []
    for _name, ids, male, female in DEPTH_TABLE:
        d = {"male": male, "female": female}.get(sex, 0.5 * (male + female))
        for i in ids:
            if np.all(np.isfinite(p[i])):
                ctrl.append(p[i])
                vals.append(d)
    if len(ctrl) < 10:
        raise InputError("<landmarks>: too few depth landmarks were placed to fit a skull")
    ctrl = np.asarray(ctrl)
    vals = np.asarray(vals)
    lo, hi = vals.min(), vals.max()
    rbf = RBFInterpolator(ctrl / s, vals, kernel="thin_plate_spline", smoothing=1.0, degree=1)
    d = rbf(np.asarray(points, dtype=np.float64) / s)
    return np.clip(d, lo, hi) * s


@dataclass(frozen=True, slots=True)
class SkullQuality:
    """Quality figures of a fitted skull (lengths in file units and in mm).

    Attributes
    ----------
    self_intersections : int
        Skull edges crossing a non-adjacent skull triangle.
    min_thickness, mean_thickness : float
        Closest distance from skull vertices to the skin (file units).
    min_thickness_mm : float
        The same, in millimetres of the face's measured scale.
    outside : int
        Skull vertices on the outer side of the skin.
    max_dihedral_deg, mean_dihedral_deg : float
        Angles between the normals of adjacent skull triangles (smoothness).
    depth_residual_mm : float
        Mean |closest skin distance - target depth| over skull vertices.
    """

    self_intersections: int
    min_thickness: float
    mean_thickness: float
    min_thickness_mm: float
    outside: int
    max_dihedral_deg: float
    mean_dihedral_deg: float
    depth_residual_mm: float

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__slots__}


def _largest_component(faces: NDArray[np.int64], keep: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Restrict a face mask to its largest vertex-connected component (drops islands in nostrils, ears)."""
    idx = np.nonzero(keep)[0]
    if len(idx) == 0:
        return keep
    sub = faces[idx]
    _count, labels = vertex_components(int(faces.max()) + 1, sub)
    face_label = labels[sub[:, 0]]
    best = np.bincount(face_label).argmax()
    out = np.zeros_like(keep)
    out[idx[face_label == best]] = True
    return out


def _offset_and_smooth(v, normals, depth, avg, used, iterations):
    """Offset skin points inward by depth, then Taubin-smooth (lambda 0.5, mu -0.53) over the region;
    ``avg`` is the region's neighbour-mean operator (:func:`usd_autorig.geometry.surface.neighbour_mean`
    of the adjacency among ``used``)."""
    pts = (v - depth[:, None] * normals)[used]
    for _ in range(iterations):
        pts = pts + 0.5 * (avg @ pts - pts)
        pts = pts - 0.53 * (avg @ pts - pts)
    return pts


def fit_skull_mesh(vertices, faces, dense478, *, smoothing: int = 30, sex: str = "mean") -> Skull:
    """Fit the offset-skin skull on a bare triangle mesh (see :func:`fit_skull`)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    p = np.asarray(dense478, dtype=np.float64)
    scale = units_per_mm(p)
    region = face_region(v, f, p)
    keep = _largest_component(f, region[f].all(axis=1))
    if keep.sum() < 50:
        raise InputError("<head>: the face region is too small to fit a skull (landmarks off the mesh?)")
    used = np.unique(f[keep])
    adj = edge_adjacency(len(v), f)
    mask = np.zeros(len(v), dtype=bool)
    mask[used] = True
    depth = np.zeros(len(v))
    depth[used] = tissue_depths(v[used], p, scale=scale, sex=sex)
    avg = neighbour_mean(adj)
    depth = laplacian_smooth(depth, adj, 10, mask=mask, mean=avg)
    normals = vertex_normals(v, f)
    # smooth the offset direction heavily: offsets along raw normals cross in concave folds
    n_s = laplacian_smooth(normals, adj, smoothing, mean=avg)
    n_s /= np.linalg.norm(n_s, axis=1, keepdims=True).clip(1e-12)
    import trimesh

    skin = trimesh.Trimesh(v, f, process=False, validate=False)
    target = depth.copy()
    skin_fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    remap_used = -np.ones(len(v), dtype=np.int64)
    remap_used[used] = np.arange(len(used))
    skin_query = ClosestPoints(v, f)
    region_avg = neighbour_mean(adj[used][:, used])  # the attempts below only change the depths
    for _attempt in range(8):
        pts = _offset_and_smooth(v, n_s, depth, region_avg, used, smoothing)
        closest, dist, tri = skin_query(pts)
        side = np.einsum("ij,ij->i", pts - closest, skin.face_normals[tri])
        bad = (side > 0) | (dist < 0.5 * depth[used])
        # folds: skull triangles turned over relative to their skin triangles (offset beyond the
        # local radius of curvature, e.g. under the brow of a coarse mesh)
        local = remap_used[f[keep]]
        skull_n = np.cross(pts[local[:, 1]] - pts[local[:, 0]], pts[local[:, 2]] - pts[local[:, 0]])
        flipped = np.einsum("ij,ij->i", skull_n, skin_fn[keep]) <= 0
        if flipped.any():
            bad[np.unique(local[flipped])] = True
        if not bad.any():
            break
        # not enough room under the skin here (open mouth/eye sockets): thin the tissue locally
        shrink = np.ones(len(v))
        shrink[used[bad]] = 0.6
        shrink = laplacian_smooth(shrink, adj, 3, mask=mask, mean=avg)
        depth = depth * shrink
    else:
        # still no room: cut those points out of the skull
        keep_pts = np.ones(len(v), dtype=bool)
        keep_pts[used[bad]] = False
        keep &= keep_pts[f].all(axis=1)
        old = used
        used = np.unique(f[keep])
        pts = pts[np.searchsorted(old, used)]
    remap = -np.ones(len(v), dtype=np.int64)
    remap[used] = np.arange(len(used))
    sf = remap[f[keep]]
    depth = target
    achieved = np.linalg.norm(v[used] - pts, axis=1)
    return Skull(
        vertices=pts,
        faces=sf,
        tissue_depth=achieved,
        skin_vertex=used.astype(np.int64),
        method="offsetSkin",
        source=DEPTH_SOURCE,
        units_per_mm=float(scale),
        target_depth=depth[used],
    )


def _dense_points(landmarks) -> NDArray[np.float64]:
    """(478, 3) MediaPipe points from an array or a landmarks result object."""
    if isinstance(landmarks, np.ndarray) or isinstance(landmarks, (list, tuple)):
        arr = np.asarray(landmarks, dtype=np.float64)
    else:
        arr = None
        for attr in ("dense478", "dense", "mediapipe478", "points478", "mediapipe"):
            if hasattr(landmarks, attr):
                arr = np.asarray(getattr(landmarks, attr), dtype=np.float64)
                break
        if arr is None:
            raise TypeError(f"cannot read MediaPipe points from {type(landmarks).__name__}")
    if arr.shape != (478, 3) and arr.shape != (468, 3):
        raise InputError(f"<landmarks>: expected (478, 3) MediaPipe points, got {arr.shape}")
    return arr


def fit_skull(head, landmarks, *, sex: str = "mean") -> Skull:
    """Fit a skull surface inside ``head``.

    The face skin (bone-backed region, :func:`face_region`) is offset inward along
    heavily smoothed normals by the soft-tissue depth field (:func:`tissue_depths`),
    then Taubin-smoothed. Only the head's skin meshes matter; eyes, teeth and other
    meshes beside the skin are ignored by the region test (they are rarely front-facing
    skin inside the face oval; pass a skin-only head when they are).

    Parameters
    ----------
    head : Head
        The loaded head (file space).
    landmarks : (478, 3) float or landmarks result
        MediaPipe's points on the head's skin, file space.
    sex : {"mean", "male", "female"}

    Returns
    -------
    Skull
        File space; ``skin_vertex`` indexes ``head.vertices``.
    """
    return fit_skull_mesh(head.vertices, head.faces, _dense_points(landmarks), sex=sex)


def _dihedral(vertices, faces) -> NDArray[np.float64]:
    import trimesh

    m = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    return np.degrees(m.face_adjacency_angles)


def _self_intersections(vertices, faces) -> int:
    """Count skull edges that pass through a skull triangle not sharing their endpoints."""
    import trimesh

    m = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    edges = m.edges_unique
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    ok = length > 0
    a, d, length, edges = a[ok], d[ok] / length[ok, None], length[ok], edges[ok]
    loc, ri, ti = m.ray.intersects_location(a, d, multiple_hits=True)
    if len(ri) == 0:
        return 0
    dist = np.einsum("ij,ij->i", loc - a[ri], d[ri])
    tri = faces[ti]
    shares = (tri == edges[ri, 0:1]).any(axis=1) | (tri == edges[ri, 1:2]).any(axis=1)
    crossing = (~shares) & (dist > 1e-9 * length[ri]) & (dist < length[ri] * (1 - 1e-9))
    return int(len(np.unique(ri[crossing])))


def skull_quality(skull: Skull, skin_vertices, skin_faces) -> SkullQuality:
    """Measure a skull against its skin: self-intersections, thickness, smoothness, depth residual.

    Parameters
    ----------
    skull : Skull
    skin_vertices : (n, 3) float
    skin_faces : (m, 3) int
    """
    import trimesh

    skin = trimesh.Trimesh(skin_vertices, skin_faces, process=False, validate=False)
    closest, dist, tri = closest_points(skin_vertices, skin_faces, skull.vertices)
    # inside test: the skull point lies behind the skin at its closest point
    fn = skin.face_normals[tri]
    side = np.einsum("ij,ij->i", skull.vertices - closest, fn)
    outside = int(np.sum(side > 1e-9))
    scale = float(skull.units_per_mm)
    ang = _dihedral(skull.vertices, skull.faces)
    target = skull.target_depth
    resid = float(np.mean(np.abs(dist - target)) / scale) if target is not None else float("nan")
    return SkullQuality(
        self_intersections=_self_intersections(skull.vertices, skull.faces),
        min_thickness=float(dist.min()),
        mean_thickness=float(dist.mean()),
        min_thickness_mm=float(dist.min() / scale),
        outside=outside,
        max_dihedral_deg=float(ang.max()) if len(ang) else 0.0,
        mean_dihedral_deg=float(ang.mean()) if len(ang) else 0.0,
        depth_residual_mm=resid,
    )


def project_onto_skull(skull: Skull, points, directions=None):
    """Project points onto the skull: along ``directions`` (e.g. inward skin normals) where the
    ray hits it, else to the closest skull point.

    Parameters
    ----------
    skull : Skull
    points : (k, 3) float
        File space.
    directions : (k, 3) float, optional
        Unit ray directions; rays are cast both ways along them.

    Returns
    -------
    projected : (k, 3) float64
    face : (k,) int64
        Skull triangle of each projected point.
    barycentric : (k, 3) float64
    """
    import trimesh

    m = trimesh.Trimesh(skull.vertices, skull.faces, process=False, validate=False)
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    out = np.full_like(pts, np.nan)
    face = -np.ones(len(pts), dtype=np.int64)
    if directions is not None:
        dirs = np.atleast_2d(np.asarray(directions, dtype=np.float64))
        best = np.full(len(pts), np.inf)
        for sign in (1.0, -1.0):
            loc, ri, ti = m.ray.intersects_location(pts, sign * dirs, multiple_hits=True)
            if len(ri):
                dist = np.linalg.norm(loc - pts[ri], axis=1)
                order = np.lexsort((dist, ri))
                for j in order:
                    r = ri[j]
                    if dist[j] < best[r]:
                        best[r] = dist[j]
                        out[r] = loc[j]
                        face[r] = ti[j]
    miss = face < 0
    if miss.any():
        c, _d, t = closest_points(m.vertices, m.faces, pts[miss])
        out[miss] = c
        face[miss] = t
    bary = barycentric(out, m.triangles[face])
    return out, face, bary
