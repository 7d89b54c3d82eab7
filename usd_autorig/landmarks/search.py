"""
search.py
---------

Finding the face on a head in any orientation, framing it frontally, and casting 2D landmarks onto the mesh.

Search (coarse to fine): the file's own frame first (+Z forward and +Y up, or
-Y forward and +Z up for Z-up files); then the six axis directions with each
of their four perpendicular ups; then a sphere of directions. Each view is
tried on the whole scene and on each separate cluster of geometry (a head
beside other objects), scored by BlazeFace; the best view's MediaPipe
landmarks are cast, and the view is squared up from the face itself
(MediaPipe's face transform for the facing direction, the eye corners for the
roll) and rendered truly frontal, framed on the face.

Casting rule (each of the 478 rays, parallel to the view):

* the expected height of each point along the view comes from MediaPipe's
  relative depth, fitted to the direct hits of all rays (robust line fit);
* a ray keeps the nearest front-facing hit within a tolerance of its
  expected height (confidence 1; a later hit along the ray: 0.6) — so a ray
  through an open mouth, an eye socket or a neck cut does not land on the far
  side of the head;
* a ray with no acceptable hit (a miss just outside the silhouette, or a
  hole) is snapped to the closest surface point to where it was expected
  (the ray at its expected height), confidence 0.3;
* the 15 outline points are cast 3 % of the eye-corner distance inside the
  silhouette (toward the nose tip): exactly on it a ray grazes the skin and
  a pixel of error lands it under the chin or behind the cheek;
* pupils (no surface of their own on meshes with open eye sockets) that are
  not direct hits take the snapped mean of their eyelid midpoints.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import NoFaceError
from usd_autorig.geometry.align import nearest_rotation
from usd_autorig.geometry.surface import barycentric
from usd_autorig.head import Head
from usd_autorig.landmarks.detect import Detection, detector
from usd_autorig.render.offscreen import Scene, View, look_at, render

__all__ = ["FACE_CHECKS", "Caster", "Found", "Shot", "face_geometry", "find_face", "frontal", "implausible",
           "merge_shots", "plausible", "reframe"]

log = logging.getLogger(__name__)

#: BlazeFace score above which a view counts as showing a face
FACE_SCORE = 0.5
#: BlazeFace score a squared-up frontal view of a real face reaches (real heads score 0.9+);
#: weaker candidates are kept only if the whole search finds nothing better
FRONTAL_SCORE = 0.8
#: the least frontal score the best weak candidate needs to be taken as a face at all (a second
#: guard behind the 3D checks of :data:`FACE_CHECKS`, which a torus's face-like patterns fail)
MIN_FACE_SCORE = 0.65
#: side of search renders, pixels (BlazeFace itself looks at 128 x 128)
SEARCH_PIXELS = 192
#: outline points are cast this fraction of the outer-eye distance inside the silhouette
OUTLINE_INSET = 0.03
#: confidence of hits and placed points (see the module docstring)
CONF_HIT, CONF_LATER_HIT, CONF_SNAPPED = 1.0, 0.6, 0.3


@dataclass(frozen=True, slots=True, eq=False)
class Found:
    """Result of the view search.

    Attributes
    ----------
    view : View
        The search view that showed the face best.
    detection : Detection
        MediaPipe's landmarks on it.
    method : str
        ``stored``, ``axes`` or ``sphere``.
    tried : int
        Views rendered.
    """

    view: View
    detection: Detection
    method: str
    tried: int


@dataclass(frozen=True, slots=True, eq=False)
class Shot:
    """One detect-and-cast pass on one view (arrays as in :class:`~usd_autorig.landmarks.stage.Landmarks`)."""

    view: View
    detection: Detection
    dense: NDArray[np.float64]
    dense_face: NDArray[np.int64]
    dense_bary: NDArray[np.float64]
    dense_conf: NDArray[np.float64]
    points37: NDArray[np.float64]
    face37: NDArray[np.int64]
    bary37: NDArray[np.float64]
    conf37: NDArray[np.float64]

    @property
    def scale(self) -> float:
        """Outer-eye-corner distance (file units)."""
        return float(np.linalg.norm(self.dense[33] - self.dense[263]))


class Caster:
    """Rays and closest points on a head (Embree through trimesh).

    Parameters
    ----------
    head : Head
    """

    def __init__(self, head: Head):
        import trimesh

        self.head = head
        self.mesh = trimesh.Trimesh(head.vertices, head.faces, process=False, validate=False)
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector
        except ImportError:  # pragma: no cover - embreex is a dependency
            from trimesh.ray.ray_triangle import RayMeshIntersector
        self.rays = RayMeshIntersector(self.mesh)
        self.face_normals = np.asarray(self.mesh.face_normals, dtype=np.float64)
        self._nearest = None

    def barycentric(self, points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
        """(n, 3) barycentric weights of points on given triangles, clipped to the triangle."""
        bary = np.clip(barycentric(points, self.head.vertices[self.head.faces[faces]]), 0.0, None)
        return bary / np.maximum(bary.sum(axis=1, keepdims=True), 1e-300)

    def closest(self, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Closest surface points and their triangles, (n, 3) and (n,).

        Exact among the triangles around the nearest vertices (a KD-tree on the
        vertices, far cheaper to build than a triangle R-tree); exact
        everywhere for the near-surface points it is used on.
        """
        import trimesh
        from scipy.spatial import cKDTree

        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        if self._nearest is None:
            faces = self.head.faces
            order = np.argsort(faces.ravel(), kind="stable")
            starts = np.searchsorted(faces.ravel()[order], np.arange(self.head.n_vertices + 1))
            self._nearest = (cKDTree(self.head.vertices), order // 3, starts)
        tree, vf, starts = self._nearest
        k = min(8, self.head.n_vertices)
        _, near = tree.query(points, k=k)
        near = np.asarray(near).reshape(len(points), k)
        # candidate triangles: those around the k nearest vertices of each point
        lo, hi = starts[near], starts[near + 1]
        sizes = (hi - lo).ravel()
        owner = np.repeat(np.repeat(np.arange(len(points)), k), sizes)
        offsets = np.repeat(lo.ravel() - np.concatenate([[0], np.cumsum(sizes)[:-1]]), sizes)
        cand = vf[np.arange(int(sizes.sum())) + offsets]
        tri = self.head.vertices[self.head.faces[cand]]
        with np.errstate(all="ignore"):
            cp = trimesh.triangles.closest_point(tri, points[owner])
        dist = np.linalg.norm(cp - points[owner], axis=1)
        dist[~np.isfinite(dist)] = np.inf
        order = np.lexsort((dist, owner))
        first = order[np.searchsorted(owner[order], np.arange(len(points)))]
        return cp[first], cand[first]

    def anchor(self, faces: NDArray[np.int64], bary: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, 3) surface points from anchors."""
        tri = self.head.vertices[self.head.faces[faces]]
        return np.einsum("nij,ni->nj", tri, bary)

    def cast(
        self, view: View, pixels: NDArray[np.float64], relative_depth: NDArray[np.float64], scale: float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """Cast pixels along the view onto the mesh (rule in the module docstring).

        Parameters
        ----------
        view : View
        pixels : (n, 2) float
            Pixel positions (x right, y down).
        relative_depth : (n,) float
            MediaPipe's z (units of image width, negative toward the camera).
        scale : float, optional
            Face size (file units) for the depth tolerance; default: from the
            spread of the pixels.

        Returns
        -------
        points (n, 3) float64, faces (n,) int64, barycentric (n, 3) float64, confidence (n,) float64
        """
        origins, directions = view.rays(pixels)
        n = len(origins)
        tri, ray, loc = self.rays.intersects_id(
            origins, directions, multiple_hits=True, max_hits=16, return_locations=True
        )
        tri = np.asarray(tri, dtype=np.int64)
        ray = np.asarray(ray, dtype=np.int64)
        loc = np.asarray(loc, dtype=np.float64).reshape(-1, 3)
        height = (loc - view.center) @ view.direction
        front = (self.face_normals[tri] @ view.direction) > 0.0
        order = np.lexsort((-height, ray))
        tri, ray, loc, height, front = tri[order], ray[order], loc[order], height[order], front[order]

        width = 2.0 * view.half_size
        if scale is None:
            px = np.asarray(pixels, dtype=np.float64)
            scale = float(np.ptp(px[:, 0]) * width / view.pixels) * 0.5
        # expected height: h = a + b * (-z * width), fitted on each ray's first front hit
        first = np.full(n, np.nan)
        seen = np.zeros(n, dtype=bool)
        for r, h, f in zip(ray, height, front):
            if not seen[r]:
                seen[r] = True
                if f:
                    first[r] = h
        depth = -np.asarray(relative_depth, dtype=np.float64) * width
        expected = _robust_line(depth, first, scale)
        tol = 0.35 * scale

        points = np.full((n, 3), np.nan)
        faces = np.full(n, -1, dtype=np.int64)
        conf = np.zeros(n)
        k = 0
        for r in range(n):
            j = k
            while k < len(ray) and ray[k] == r:
                k += 1
            rank = 0
            for i in range(j, k):
                if front[i] and abs(height[i] - expected[r]) <= tol:
                    points[r], faces[r] = loc[i], tri[i]
                    conf[r] = CONF_HIT if rank == 0 else CONF_LATER_HIT
                    break
                rank += 1
        todo = np.flatnonzero(faces < 0)
        if len(todo):
            target = origins[todo] + directions[todo] * (view.depth - expected[todo])[:, None]
            pts, tris = self.closest(target)
            points[todo], faces[todo], conf[todo] = pts, tris, CONF_SNAPPED
        bary = self.barycentric(points, faces)
        return self.anchor(faces, bary), faces, bary, conf


def _robust_line(x: NDArray[np.float64], y: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    """Predict y from x by a line fitted to the finite y, rejecting outliers (slope in [0.5, 2])."""
    ok = np.isfinite(y)
    if ok.sum() < 3:
        return np.full(len(x), np.nanmedian(y) if ok.any() else 0.0)
    a, b = float(np.median(y[ok] - x[ok])), 1.0
    for _ in range(4):
        resid = y - (a + b * x)
        keep = ok & (np.abs(resid) < max(0.1 * scale, 2.5 * float(np.nanmedian(np.abs(resid[ok])))))
        if keep.sum() < 3:
            break
        b, a = np.polyfit(x[keep], y[keep], 1)
        b = float(np.clip(b, 0.5, 2.0))
        a = float(np.median(y[keep] - b * x[keep]))
    return a + b * x


def _dense_shot(caster: Caster, view: View, detection: Detection) -> Shot:
    from usd_autorig.landmarks.scheme import GAO37, MEDIAPIPE_INDEX

    pix = detection.pixels
    z = detection.points[:, 2]
    # outline points sit on the silhouette, where a ray grazes the skin and a pixel of error
    # lands it far behind (under the chin, behind the cheek): cast them slightly inside
    outline = np.array([d.group == "outline" for d in GAO37])
    idx = MEDIAPIPE_INDEX
    inward = pix[4] - pix[idx[outline]]
    inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-9)
    shift = OUTLINE_INSET * float(np.linalg.norm(pix[263] - pix[33]))
    all_pix = np.concatenate([pix, pix[idx[outline]] + inward * shift])
    all_z = np.concatenate([z, z[idx[outline]]])
    pts, faces, bary, conf = caster.cast(view, all_pix, all_z)
    n = len(pix)
    p37, f37, b37, c37 = pts[idx].copy(), faces[idx].copy(), bary[idx].copy(), conf[idx].copy()
    where = np.flatnonzero(outline)
    p37[where], f37[where], b37[where], c37[where] = pts[n:], faces[n:], bary[n:], conf[n:]
    pts, faces, bary, conf = pts[:n], faces[:n], bary[:n], conf[:n]
    for i, d in enumerate(GAO37):
        if d.fallback and c37[i] < CONF_LATER_HIT:
            target = pts[list(d.fallback)].mean(axis=0, keepdims=True)
            sp, st = caster.closest(target)
            b = caster.barycentric(sp, st)
            p37[i], f37[i], b37[i], c37[i] = caster.anchor(st, b)[0], st[0], b[0], CONF_SNAPPED
    return Shot(view, detection, pts, faces, bary, conf, p37, f37, b37, c37)


def merge_shots(caster: Caster, shots: list[Shot]) -> Shot:
    """The mean of several passes' landmarks, snapped back to the skin (anchors recomputed).

    Confidence is the lowest over the passes; dense points placed in no pass stay NaN.
    The view and detection are the last pass's.
    """
    last = shots[-1]

    def mean_snap(arrays, confs):
        stack = np.stack(arrays)
        ok = np.isfinite(stack).all(axis=2)
        count = ok.sum(axis=0)
        total = np.where(ok[..., None], stack, 0.0).sum(axis=0)
        mean = np.full(stack.shape[1:], np.nan)
        placed = count > 0
        mean[placed] = total[placed] / count[placed, None]
        faces = np.full(len(mean), -1, dtype=np.int64)
        bary = np.full((len(mean), 3), np.nan)
        if placed.any():
            pts, tri = caster.closest(mean[placed])
            b = caster.barycentric(pts, tri)
            mean[placed] = caster.anchor(tri, b)
            faces[placed], bary[placed] = tri, b
        conf = np.min(np.stack(confs), axis=0)
        conf[~placed] = 0.0
        return mean, faces, bary, conf

    p37, f37, b37, c37 = mean_snap([s.points37 for s in shots], [s.conf37 for s in shots])
    pd, fd, bd, cd = mean_snap([s.dense for s in shots], [s.dense_conf for s in shots])
    return Shot(last.view, last.detection, pd, fd, bd, cd, p37, f37, b37, c37)


def _clusters(scene: Scene, caster: Caster) -> list[tuple[NDArray, NDArray]]:
    """Bounding boxes (lo, hi) of separate groups of geometry, largest first.

    Connected components whose boxes overlap are merged (a head's eyes, teeth
    and lashes stay with the head); groups much smaller than the largest are
    dropped. A single group yields nothing (the whole scene is tried anyway).
    """
    import trimesh

    mesh = trimesh.Trimesh(caster.mesh.vertices, caster.mesh.faces, process=False, validate=False)
    mesh.merge_vertices()  # soups (decimated, unwelded exports) connect by position
    if len(mesh.faces) > 2_000_000:
        return []
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    count = int(labels.max()) + 1 if len(labels) else 0
    if count < 2:
        return []
    verts = mesh.vertices[mesh.faces].reshape(-1, 3)
    lab3 = np.repeat(labels, 3)
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    np.minimum.at(lo, lab3, verts)
    np.maximum.at(hi, lab3, verts)
    # specks cannot hide a face: keep the 200 largest components
    diag = np.linalg.norm(hi - lo, axis=1)
    keep = np.argsort(-diag, kind="stable")[:200]
    lo, hi, count = lo[keep], hi[keep], len(keep)
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    overlap = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
    _, group_of = connected_components(csr_matrix(overlap), directed=False)
    groups: dict[int, list[int]] = {}
    for i in range(count):
        groups.setdefault(int(group_of[i]), []).append(i)
    boxes = [(lo[g].min(axis=0), hi[g].max(axis=0)) for g in groups.values()]
    boxes.sort(key=lambda b: -float(np.linalg.norm(b[1] - b[0])))
    if len(boxes) < 2:
        return []
    biggest = float(np.linalg.norm(boxes[0][1] - boxes[0][0]))
    return [b for b in boxes if np.linalg.norm(b[1] - b[0]) >= 0.15 * biggest][:6]


def _candidates(head: Head, level: str) -> list[tuple[NDArray, NDArray]]:
    """(direction, up) pairs of one search level."""
    eye = np.eye(3)
    if level == "stored":
        if head.up_axis == "Z":
            return [(-eye[1], eye[2]), (eye[2], eye[1])]
        return [(eye[2], eye[1])]
    if level == "axes":
        out = []
        for d in (eye[2], -eye[1], -eye[2], eye[1], eye[0], -eye[0]):
            for u in (eye[1], eye[2], -eye[1], -eye[2], eye[0], -eye[0]):
                if abs(float(np.dot(d, u))) < 0.5:
                    out.append((d, u))
        return out
    # sphere: 42 directions of an icosphere, 6 ups (every 60 degrees) each
    import trimesh

    dirs = trimesh.creation.icosphere(subdivisions=1).vertices
    out = []
    for d in dirs:
        d, u0 = look_at(d, eye[1] if abs(d[1]) < 0.9 else eye[2])
        r = np.cross(u0, d)
        for k in range(6):
            a = np.pi * k / 3.0
            out.append((d, np.cos(a) * u0 + np.sin(a) * r))
    return out


def find_face(
    scene: Scene, caster: Caster, search: bool = True, pixels: int = 512, seconds: dict | None = None,
    candidates: list[tuple[NDArray, NDArray]] | None = None,
) -> tuple[Found, Shot]:
    """Search views until one shows a face, then square it up (see the module docstring).

    Every candidate face is confirmed on its frontal view: it must be found
    again there and be face-shaped in 3D (:func:`plausible`); otherwise the
    search goes on. ``candidates`` (direction, up) pairs, when given, are the
    whole search (method ``given``), tried after the stored frame.

    Returns
    -------
    found : Found
        The search view and its detection.
    shot : Shot
        The detection on the squared-up frontal view, cast onto the mesh.

    Raises
    ------
    NoFaceError
        No view showed a face (message: best score and number of views).
    """
    seconds = {} if seconds is None else seconds
    det = detector()
    head = scene.head
    boxes: list = [None]
    clustered = False
    best: tuple[float, View | None, NDArray | None] = (0.0, None, None)
    tried = 0
    rejected = 0
    weak: list = []  # plausible faces whose frontal view scored low, best last resort
    reasons: list[str] = []  # why face-like patterns were not face-shaped in 3D

    def confirm(view, face_box, score, level, image=None):
        nonlocal tried, rejected
        zoomed = _zoom_detect(scene, view, face_box, score, image)
        tried += 1
        if zoomed is None:
            return None
        found = Found(zoomed[0], zoomed[1], level, tried)
        shot = frontal(scene, caster, found, pixels=pixels, seconds=seconds, reasons=reasons)
        tried += 1
        if shot is None:
            rejected += 1
            return None
        if shot.detection.score < FRONTAL_SCORE:
            # a real face seen frontally scores high; a profile or a face-like pattern may pass
            # the 3D test on a weak frontal view: square up once more, else keep it as a fallback
            again = reframe(scene, caster, shot, pixels=pixels, seconds=seconds)
            tried += 1
            if again.detection.score > shot.detection.score:
                shot = again
        if shot.detection.score < FRONTAL_SCORE:
            log.debug("weak frontal face (score %.2f) on view %d (%s): searching on", shot.detection.score, tried, level)
            weak.append((shot.detection.score, found, shot))
            return None
        log.debug("face found on view %d (%s), score %.2f", tried, level, score)
        return found, shot

    levels = ("stored", "axes", "sphere") if search else ("stored",)
    if candidates is not None:
        levels = ("stored", "given")
    for level in levels:
        if level not in ("stored", "given") and not clustered:
            boxes += _clusters(scene, caster)  # separate objects, each framed on its own
            clustered = True
        for direction, up in (candidates if level == "given" else _candidates(head, level)):
            for box in boxes:
                if box is None:
                    view = scene.view_around(direction, up, pixels=SEARCH_PIXELS)
                else:
                    lo, hi = box
                    view = scene.view_around(direction, up, center=(lo + hi) / 2.0, pixels=SEARCH_PIXELS)
                    view = _fit_box(view, lo, hi)
                image = render(scene, view).color
                tried += 1
                score, face_box = det.faces(image)
                if score > best[0]:
                    best = (score, view, face_box)
                if score >= FACE_SCORE:
                    result = confirm(view, face_box, score, level, image)
                    if result is not None:
                        return result
    if best[1] is not None and 0.35 < best[0] < FACE_SCORE:
        result = confirm(best[1], best[2], best[0], levels[-1])
        if result is not None:
            return result
    weak_scores = [w[0] for w in weak]
    weak = [w for w in weak if w[0] >= MIN_FACE_SCORE]
    if weak:
        _, found, shot = max(weak, key=lambda w: w[0])
        log.debug("no strong frontal face; using the best weak one (score %.2f)", shot.detection.score)
        return Found(found.view, found.detection, found.method, tried), shot
    extra = ""
    if rejected:
        # the check most candidates failed, with the first such candidate's value
        checks = [r.rsplit(" ", 3)[0] for r in reasons]  # the check's words, without value and bounds
        common = max(dict.fromkeys(checks), key=checks.count) if checks else None
        why = reasons[checks.index(common)] if common else ""
        extra = f"; {rejected} face-like patterns were not face-shaped in 3D" + (f" ({why})" if why else "")
    if weak_scores:
        extra += f"; the best frontal candidate scored {max(weak_scores):.2f}, below {MIN_FACE_SCORE}"
    raise NoFaceError(f"no face found (best face score {best[0]:.2f} over {tried} views{extra})", head.path,
                      score=best[0], views=tried, best_view=best[1])


def _zoom_detect(
    scene: Scene, view: View, box: NDArray | None, score: float, image: NDArray | None = None
) -> tuple[View, Detection] | None:
    """Zoom on BlazeFace's box (the face filling about half the image) and run the landmarker.

    When the face already fills a good part of the search ``image``, the
    landmarker runs on it directly (it only seeds the frontal view).
    """
    det = detector()
    if image is not None and box is not None and max(box[2] - box[0], box[3] - box[1]) >= 0.35 * view.pixels:
        detection = det.detect(image, score=False)
        if detection is not None:
            return view, replace(detection, score=score)
    candidates = []
    if box is not None:
        centre = np.array([(box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0])
        side = max(box[2] - box[0], box[3] - box[1]) / view.pixels * 2.0 * view.half_size
        origin, _ = view.rays(centre[None])
        center = origin[0] - view.direction * view.depth
        center = view.center + (center - view.center) - view.direction * float(np.dot(center - view.center, view.direction))
        candidates.append(replace(view, center=center, half_size=float(side) * 1.1, pixels=2 * SEARCH_PIXELS))
    candidates.append(replace(view, pixels=2 * SEARCH_PIXELS))
    for v in candidates:
        detection = det.detect(render(scene, v).color, score=False)
        if detection is not None:
            return v, replace(detection, score=score)
    return None


def _fit_box(view: View, lo: NDArray, hi: NDArray) -> View:
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
    rel = (corners - view.center) @ np.stack([view.right, view.up]).T
    return replace(view, half_size=1.05 * float(np.abs(rel).max()))


def _face_view(shot_points: NDArray[np.float64], rotation: NDArray[np.float64], pixels: int, depth: float) -> View:
    """A frontal view framed on cast dense points, squared up from the face."""
    z = rotation[:, 2]
    x = shot_points[263] - shot_points[33]
    direction, up = look_at(z, np.cross(z, x))
    pts = shot_points[np.all(np.isfinite(shot_points), axis=1)]
    right = np.cross(up, direction)
    a, b = pts @ right, pts @ up
    center_2d = np.array([(a.min() + a.max()) / 2.0, (b.min() + b.max()) / 2.0])
    half = 0.5 * max(np.ptp(a), np.ptp(b)) / 0.62
    mid = pts.mean(axis=0)
    center = mid + right * (center_2d[0] - mid @ right) + up * (center_2d[1] - mid @ up)
    return View(direction, up, center, float(half), int(pixels), float(depth))


def _file_rotation(view: View, detection: Detection) -> NDArray[np.float64]:
    return view.basis.T @ nearest_rotation(detection.transform)


def frontal(scene: Scene, caster: Caster, found: Found, pixels: int = 512, seconds: dict | None = None,
            reasons: list[str] | None = None) -> Shot | None:
    """Cast the search detection, square the view up from it and detect again frontally.

    Returns None when the frontal view shows no face or a face that is not
    face-shaped in 3D (:func:`implausible`; its reason is appended to ``reasons``).
    """
    seconds = {} if seconds is None else seconds
    t = time.perf_counter()
    coarse = _dense_shot(caster, found.view, found.detection)
    _add(seconds, "cast", t)
    return _redo(scene, caster, coarse.dense, _file_rotation(found.view, found.detection), pixels, seconds,
                 reasons=reasons)


def reframe(scene: Scene, caster: Caster, shot: Shot, pixels: int = 512, seconds: dict | None = None) -> Shot:
    """Detect again on a view re-framed around (refined) points of ``shot`` (``shot`` itself if that fails)."""
    seconds = {} if seconds is None else seconds
    return _redo(scene, caster, shot.dense, _file_rotation(shot.view, shot.detection), pixels, seconds, shot)


#: MediaPipe points whose rays must hit the skin (eye corners, nose, the lips' outer midline and
#: corners; not the lids and inner lips, which an open scan or a mask leaves over holes): over a
#: hole (a torus's) they snap to some surface nearby instead
_CORE = (33, 133, 263, 362, 1, 4, 98, 327, 168, 6, 61, 291, 0, 17)

#: the 3D checks a candidate face's cast points must pass, in the order they are tried: name ->
#: (least, most, what the value is). Lengths are in outer-eye-corner distances, along the view
#: (toward the camera) or in the face's plane. Measured by ``benchmarks/face_geometry.py`` on 28
#: real heads (3 ICT-FaceKit identities and its full model, 3 MakeHuman heads, Lee Perry-Smith, the
#: MeshMonk template and the sample; 18 of them also turned at random, upside down and mirrored),
#: least..most, against the face-like patterns a torus, a sphere and a plane carrying a face
#: picture offer (a cube offers none):
#:
#: ==========  =============  =====================================================
#: check       real heads     non-faces
#: ==========  =============  =====================================================
#: hits        0.86..1.00     torus 0.07..0.36 (rays through its hole); picture 0..1
#: sides       0.96..1.00     torus down to 0.54
#: drop        0.73..0.96     picture down to 0.17
#: mouth       0.44..0.59     torus down to 0.19
#: nose_level  0.28..0.47     torus -0.03..1.26
#: chin        0.31..0.55     picture down to 0.12
#: nose        0.25..0.48     sphere 0.13, picture -0.03..0.07
#: wings       0.12..0.34     sphere 0.02, picture -0.06..0.09
#: cheeks      0.69..1.16     sphere 0.39, torus 0.04..0.56, picture -0.09..0.23
#: ==========  =============  =====================================================
#:
#: Every non-face candidate fails at least one check; the bounds leave the real heads a margin of
#: about a third of their range or more (expressions move the mouth and chin, stylised heads the nose).
FACE_CHECKS: dict[str, tuple[float, float, str]] = {
    "hits": (0.6, 1.0, "landmark rays hitting the skin"),
    "sides": (0.8, 1.0, "left-right agreement of eyes and mouth"),
    "drop": (0.45, 1.4, "eyes-to-mouth distance"),
    "mouth": (0.25, 1.0, "mouth width"),
    "nose_level": (0.12, 0.7, "nose tip height from mouth to eyes"),
    "chin": (0.15, 1.2, "chin below the mouth"),
    "nose": (0.12, 1.5, "nose tip in front of the face plane"),
    "wings": (0.06, 0.8, "nose tip in front of the nose wings"),
    "cheeks": (0.45, 2.5, "nose tip in front of the face's sides"),
}


def face_geometry(dense: NDArray[np.float64], confidence: NDArray[np.float64],
                  direction: NDArray[np.float64]) -> dict[str, float]:
    """The measures of :data:`FACE_CHECKS` on cast MediaPipe points.

    Parameters
    ----------
    dense : (478, 3) float
        Cast MediaPipe points, file space (NaN where missing).
    confidence : (478,) float
        Their cast confidence (:data:`CONF_SNAPPED` for a point that missed its ray).
    direction : (3,) float
        Unit view direction, toward the camera.

    Returns
    -------
    dict
        Name -> value (NaN when a point it needs is missing or the eyes coincide).
    """
    d = np.asarray(dense, dtype=np.float64)
    out = dict.fromkeys(FACE_CHECKS, float("nan"))
    out["hits"] = float(np.mean(np.asarray(confidence)[list(_CORE)] >= CONF_LATER_HIT))
    need = [4, 33, 263, 61, 291, 152, 98, 327, 234, 454]
    iod = float(np.linalg.norm(d[263] - d[33]))
    if not (np.isfinite(d[need]).all() and iod > 0):
        return out
    normal = np.asarray(direction, dtype=np.float64)
    x = (d[263] - d[33]) / iod
    eyes = (d[263] + d[33]) / 2.0
    mouth = (d[61] + d[291]) / 2.0
    down = mouth - eyes
    drop = down - x * np.dot(down, x)
    drop_len = float(np.linalg.norm(drop))
    mouth_axis = d[291] - d[61]
    out["sides"] = float(np.clip(np.dot(mouth_axis, x) / max(float(np.linalg.norm(mouth_axis)), 1e-12), -1.0, 1.0))
    out["drop"] = drop_len / iod
    out["mouth"] = float(np.linalg.norm(mouth_axis)) / iod
    if drop_len > 0:
        up = -drop / drop_len  # the face's up axis: mouth to eyes, across the eye line
        out["nose_level"] = float(np.dot(d[4] - mouth, up)) / drop_len
        out["chin"] = float(np.dot(mouth - d[152], up)) / iod
    out["nose"] = float(np.dot(d[4] - (eyes + mouth) / 2.0, normal)) / iod
    out["wings"] = float(np.dot(d[4] - (d[98] + d[327]) / 2.0, normal)) / iod
    out["cheeks"] = float(np.dot(d[4] - (d[234] + d[454]) / 2.0, normal)) / iod
    return out


def implausible(shot: Shot) -> str | None:
    """Why cast landmarks do not have the 3D shape of a face (None when they do).

    The first check of :data:`FACE_CHECKS` that fails, in words with its value and bounds, e.g.
    ``"nose tip in front of the face plane 0.02, outside 0.12..1.5"`` (a pattern on a ball, a
    ring or a flat picture of a face).
    """
    measures = face_geometry(shot.dense, shot.dense_conf, shot.view.direction)
    log.debug("face geometry: %s", " ".join(f"{k}={v:.3f}" for k, v in measures.items()))
    for name, (lo, hi, words) in FACE_CHECKS.items():
        value = measures[name]
        if not lo <= value <= hi:  # NaN fails too
            return f"{words} {value:.2f}, outside {lo:g}..{hi:g}"
    return None


def plausible(shot: Shot) -> bool:
    """Whether cast landmarks have the 3D shape of a face (:func:`implausible` finds nothing)."""
    return implausible(shot) is None


def _redo(scene, caster, dense, rotation, pixels, seconds, fallback: Shot | None = None,
          reasons: list[str] | None = None) -> Shot | None:
    view = _face_view(dense, rotation, pixels, 1.5 * scene.diagonal)
    t = time.perf_counter()
    image = render(scene, view).color
    _add(seconds, "render", t)
    t = time.perf_counter()
    detection = detector().detect(image)
    _add(seconds, "detect", t)
    if detection is None:
        return fallback
    t = time.perf_counter()
    shot = _dense_shot(caster, view, detection)
    _add(seconds, "cast", t)
    reason = implausible(shot)
    if reason is not None:
        if reasons is not None:
            reasons.append(reason)
        return fallback
    return shot


def _add(seconds: dict, key: str, since: float) -> None:
    seconds[key] = seconds.get(key, 0.0) + time.perf_counter() - since
