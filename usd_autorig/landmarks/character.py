"""
character.py
------------

Finding the head on a whole character (a body, with clothes, hair and props) and its landmarks.

In a view of a whole body the face is a few dozen pixels wide, too small for the detector.
On an elongated input (:func:`body_axes`: standing, or arms spread) the head is looked for first:

1. where the file names it: a ``head`` joint (glTF node, USD skeleton joint;
   :func:`usd_autorig.io.joints.head_joint`) gives the head's place and the body's up
   (a region :data:`JOINT_HEAD` of the body's extent around it);
2. else at each end of each long axis (the file's up end first): the top
   :data:`HEAD_FRACTION` of the extent, then windows as deep a little lower
   (:data:`WINDOWS`: raised hands can be the top), each split into separate
   compact groups of geometry (a hand beside the head is its own group, an arm
   across the window is not compact), largest first.

Each region is cut out as a head of its own (:func:`usd_autorig.io.crop.crop`), so it
fills the search renders at the detector's resolution, and searched on a ring of views
around the body's axis: first its skin alone (its largest connected piece; hair cards,
helmets or helper shells in front of a face hide it), then, when that shows a weak face or
none, the whole region. The landmarks found are carried back to the whole character.
When no region shows a face, the whole mesh is searched as any head is.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import NoFaceError
from usd_autorig.head import Head, weld_map
from usd_autorig.io.crop import Crop, crop
from usd_autorig.io.joints import head_joint
from usd_autorig.landmarks.refusal import what_was_seen
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.search import FRONTAL_SCORE
from usd_autorig.landmarks.stage import detect_landmarks

__all__ = ["CharacterLandmarks", "HeadRegion", "NECK_BLEND", "body_axes", "detect_character_landmarks",
           "head_regions", "neck_weights", "skin_only"]

log = logging.getLogger(__name__)

#: an input is searched as a character when its longest side is this many times its middle one
#: and BODY_DEPTH times its smallest, or when its two longest sides are SPREAD_DEPTH times the smallest
BODY_ELONGATION, BODY_DEPTH, SPREAD_DEPTH = 1.6, 2.5, 3.0
#: the head region: this fraction of the body's extent from its top (adult head top to below the chin),
#: and the offsets below the top of the windows tried
HEAD_FRACTION = 0.16
WINDOWS = (0.0, 0.08, 0.16, 0.24)
#: around a head joint, the head's size as a fraction of the body's extent (an adult's head is an
#: eighth of their height); the region spans half of it below the joint, one and a half above
JOINT_HEAD = 0.12
#: a group of geometry may be a head when its box's middle side is this fraction of its longest
COMPACT = 0.4
#: views of the ring around the body axis
RING_VIEWS = 8
#: the neck blend, in outer-eye distances below the chin: shapes in full above the first,
#: at rest below the second (an adult's neck is about 1.1 of them long)
NECK_BLEND = (0.3, 1.0)


@dataclass(frozen=True, slots=True, eq=False)
class HeadRegion:
    """A place on a character where a head may be.

    Attributes
    ----------
    mask : (n,) bool
        Over the character's vertices.
    up : (3,) float64
        Unit vector from the body toward the head (file space).
    how : str
        How it was found (``joint 'Head'``, ``top of +Y``, ...).
    """

    mask: NDArray[np.bool_]
    up: NDArray[np.float64]
    how: str


@dataclass(frozen=True, slots=True, eq=False)
class CharacterLandmarks:
    """Landmarks of a character and where its head was found.

    Attributes
    ----------
    landmarks : Landmarks
        On the whole input (anchors index its triangles).
    region : HeadRegion or None
        The head region searched; None when the input was searched as a head.
    crop : Crop or None
        The region as a head of its own (what was searched).
    views : int
        Views rendered in all, regions that showed no face included.
    """

    landmarks: Landmarks
    region: HeadRegion | None
    crop: Crop | None
    views: int


def body_axes(head: Head) -> list[NDArray[np.float64]]:
    """Unit axes (file space) along which ``head`` is body-like, the file's up first; empty for a head.

    Two frames are tried, the file's axes first, then the principal axes of
    the surface (area-weighted, so a densely meshed head on a coarse body does
    not dominate; snapped to the file's axes within 10 degrees) for a body
    turned in the file. In a frame, with extents measured along its axes:
    standing (arms down or in an A-pose), the longest extent is at least
    :data:`BODY_ELONGATION` times the middle one and :data:`BODY_DEPTH` times
    the smallest; arms spread (T-pose, or props beside the body), the two
    longest are within 25 % of each other and at least :data:`SPREAD_DEPTH`
    times the smallest (both are tried). Heads with a neck reach 1.5 and 1.5;
    face masks 1.2 and 1.8.
    """
    up = np.eye(3)[2 if head.up_axis == "Z" else 1]
    for axes in (list(np.eye(3)), _principal_axes(head)):
        ext = np.array([float(np.ptp(head.vertices @ a)) for a in axes])
        order = np.argsort(-ext, kind="stable")
        e0, e1, e2 = ext[order]
        if e0 <= 0:
            return []
        if e0 >= BODY_ELONGATION * e1 and e0 >= BODY_DEPTH * e2:
            chosen = [axes[order[0]]]
        elif e1 >= 0.75 * e0 and e0 >= SPREAD_DEPTH * e2:
            chosen = [axes[order[0]], axes[order[1]]]
        else:
            continue
        chosen.sort(key=lambda a: -abs(float(np.dot(a, up))))
        return chosen
    return []


def _principal_axes(head: Head) -> list[NDArray[np.float64]]:
    """The surface's three principal axes (area-weighted triangle centres), snapped to file axes within 10 degrees."""
    tri = head.vertices[head.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not area.sum() > 0:
        return list(np.eye(3))
    centres = tri.mean(axis=1)
    rel = centres - (centres * area[:, None]).sum(axis=0) / area.sum()
    _, vectors = np.linalg.eigh((rel * area[:, None]).T @ rel)
    axes = []
    for k in range(3):
        a = vectors[:, k] * np.sign(vectors[int(np.argmax(np.abs(vectors[:, k]))), k])
        if np.abs(a).max() > np.cos(np.radians(10.0)):
            a = np.eye(3)[int(np.argmax(np.abs(a)))]
        axes.append(a)
    return axes


def _axis_name(axis: NDArray[np.float64]) -> str:
    """``+Y``, ``-Z`` for file axes, else the components."""
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(float(axis[k])) - 1.0) < 1e-12:
        return f"{'+' if axis[k] > 0 else '-'}{'XYZ'[k]}"
    return "(" + ", ".join(f"{c:.2f}" for c in axis) + ")"


def head_regions(head: Head) -> list[HeadRegion]:
    """Candidate head regions of a character, most likely first (see the module docstring)."""
    v = head.vertices
    out: list[HeadRegion] = []
    axes = body_axes(head)
    joint = head_joint(head) if axes else None  # a head-only asset's skeleton changes nothing
    if joint is not None:
        name, where = joint
        # the body's up: from the mean of the points toward the joint, snapped to the long axis
        up = where - v.mean(axis=0)
        if axes:
            a = max(axes, key=lambda ax: abs(float(np.dot(ax, up))))
            up = a * np.sign(np.dot(a, up) or 1.0)
        up = up / max(float(np.linalg.norm(up)), 1e-300)
        # the head's size from the body's: hands raised above it must not stretch the region
        size = JOINT_HEAD * float(np.ptp(v @ up))
        rel = v - where
        h = rel @ up
        lateral = np.linalg.norm(rel - np.outer(h, up), axis=1)
        mask = (h >= -0.5 * size) & (h <= 1.5 * size) & (lateral <= size)
        if mask.any():
            out.append(HeadRegion(mask, up, f"joint '{name}'"))
    for axis in axes:
        for sign in (1.0, -1.0):
            up = axis * sign
            h = v @ up
            top, extent = float(h.max()), float(np.ptp(h))
            label = f"top of {_axis_name(up)}"
            for step, offset in enumerate(WINDOWS):
                # hands raised above the head push the top up: windows lower down
                window = (h <= top - offset * extent) & (h >= top - (offset + HEAD_FRACTION) * extent)
                groups = _groups(head, window)
                for k, mask in enumerate(groups):
                    how = label if step == 0 else f"{label}, {offset:.0%} down"
                    out.append(HeadRegion(mask, up, how if len(groups) == 1 else f"{how}, group {k + 1}"))
    return out


def _groups(head: Head, mask: NDArray[np.bool_], most: int = 3) -> list[NDArray[np.bool_]]:
    """Vertex masks of the separate, compact groups of geometry within ``mask``, largest first.

    Connected pieces (triangles wholly in the mask, welded by position) whose
    boxes overlap are one group. A group may hold a head when its box is
    compact (:data:`COMPACT`; an arm across the window is not) and not tiny
    (a third of the largest compact group's box diagonal).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from usd_autorig.geometry.surface import vertex_components

    tri = head.faces[mask[head.faces].all(axis=1)]
    if len(tri) == 0:
        return []
    weld = weld_map(head.vertices)
    t = weld[tri]
    n = head.n_vertices
    _, label = vertex_components(n, t)
    used = np.unique(t)
    comp = np.unique(label[used], return_inverse=True)[1].reshape(-1)
    count = int(comp.max()) + 1
    pts = head.vertices[used]
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    np.minimum.at(lo, comp, pts)
    np.maximum.at(hi, comp, pts)
    overlap = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
    _, group = connected_components(coo_matrix(overlap), directed=False)
    member_of_weld = np.full(n, -1, dtype=np.int64)
    member_of_weld[used] = group[comp]
    member = member_of_weld[weld]
    sizes = {}
    for g in range(int(group.max()) + 1):
        sel = group == g
        side = np.sort(hi[sel].max(axis=0) - lo[sel].min(axis=0))
        if side[1] >= COMPACT * side[2]:
            sizes[g] = float(np.linalg.norm(side))
    if not sizes:
        return []
    order = sorted(sizes, key=lambda g: -sizes[g])
    keep = [g for g in order if sizes[g] >= sizes[order[0]] / 3.0][:most]
    return [(member == g) & mask for g in keep]


def skin_only(region: Crop) -> Crop | None:
    """The region's largest connected piece (see :func:`_pieces`), or None when it is the whole region.

    Hair cards and helper shells in front of a face hide it from the detector;
    eye sockets without eyeballs do not (heads without them are found as well).
    """
    labels = _pieces(region.head.vertices, region.head.faces)
    if int(labels.max()) == 0:
        return None
    largest = int(np.argmax(np.bincount(labels)))
    keep = np.zeros(region.head.n_vertices, dtype=bool)
    keep[region.head.faces[labels == largest]] = True
    inner = crop(region.head, keep)
    return Crop(head=inner.head, vertices=region.vertices[inner.vertices], faces=region.faces[inner.faces])


def _pieces(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.int64]:
    """(t,) connected piece of each triangle.

    Pieces share vertex indices; two pieces whose open borders mostly lie on
    each other (a mesh split at its UV seams, a soup) are one, but a shell
    that only touches the skin here and there (a fitted hair or clothes
    helper) stays apart.
    """
    import trimesh
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    tri_piece = np.asarray(trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(faces)))
    count = int(tri_piece.max()) + 1
    if count < 2:
        return tri_piece
    piece = np.full(len(vertices), -1, dtype=np.int64)
    piece[faces] = tri_piece[:, None]
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, uses = np.unique(edges, axis=0, return_counts=True)
    border = np.unique(uniq[uses == 1])
    weld = weld_map(vertices)
    border_count = np.bincount(piece[border], minlength=count)
    # border points of different pieces at one position
    order = np.lexsort((piece[border], weld[border]))
    w, p = weld[border][order], piece[border][order]
    same = (w[1:] == w[:-1]) & (p[1:] != p[:-1])
    a, b = p[:-1][same], p[1:][same]
    pairs, shared = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1), axis=0, return_counts=True)
    if len(pairs) == 0:
        return tri_piece
    join = shared >= 0.5 * np.minimum(border_count[pairs[:, 0]], border_count[pairs[:, 1]])
    graph = coo_matrix((np.ones(int(join.sum())), (pairs[join, 0], pairs[join, 1])), shape=(count, count))
    _, merged = connected_components(graph, directed=False)
    return merged[tri_piece]


def _ring(head: Head, up: NDArray[np.float64]) -> list[tuple[NDArray, NDArray]]:
    """(direction, up) pairs around ``up``: the file's forward first, then every 45 degrees."""
    forward = np.array([0.0, -1.0, 0.0]) if head.up_axis == "Z" else np.array([0.0, 0.0, 1.0])
    f = forward - up * float(np.dot(forward, up))
    if np.linalg.norm(f) < 1e-6:
        f = np.eye(3)[int(np.argmin(np.abs(up)))]
        f = f - up * float(np.dot(f, up))
    f /= np.linalg.norm(f)
    side = np.cross(up, f)
    out = []
    for k in range(RING_VIEWS):
        a = 2.0 * np.pi * k / RING_VIEWS
        out.append((np.cos(a) * f + np.sin(a) * side, up.copy()))
    return out


def _carry(marks: Landmarks, region: Crop, head: Head, method: str, views: int) -> Landmarks:
    """Landmarks found on a region, anchored on the whole character's triangles."""
    dense_face = np.where(marks.dense_face_index >= 0, region.faces[np.maximum(marks.dense_face_index, 0)], -1)
    return replace(marks, path=head.path, face_index=region.faces[marks.face_index], dense_face_index=dense_face,
                   view_method=method, views_tried=views)


def detect_character_landmarks(head: Head, **options) -> CharacterLandmarks:
    """Landmarks of a head or of a whole character (see the module docstring).

    Parameters
    ----------
    head : Head
    **options
        Passed to :func:`usd_autorig.landmarks.stage.detect_landmarks`.

    Returns
    -------
    CharacterLandmarks

    Raises
    ------
    NoFaceError
        No region and no view of the whole showed a face: the message gives
        the best score and the views tried over every region and the whole.
    """
    regions = head_regions(head) if options.get("search", True) else []
    if not regions:
        try:
            marks = detect_landmarks(head, **options)
        except NoFaceError as error:
            raise _refusal(head, error, error.message) from None
        return CharacterLandmarks(marks, None, None, marks.views_tried)
    views, best = 0, 0.0
    tried: list[str] = []
    start = time.perf_counter()
    for region in regions:
        try:
            cut = crop(head, region.mask)
        except ValueError:
            continue
        variants = [(cut, region.how)]
        skin = skin_only(cut)
        if skin is not None:  # the skin alone first: what lies around it more often hides the face than helps
            variants.insert(0, (skin, region.how + ", skin only"))
        found = []  # (marks, part, how) of this region; a weak face lets the next variant try
        for part, how in variants:
            try:
                marks = detect_landmarks(part.head, candidates=_ring(head, region.up), **options)
            except NoFaceError as error:
                views += error.views
                best = max(best, error.score)
                tried.append(how)
                log.debug("no face on the %s (score %.2f, %d views)", how, error.score, error.views)
                continue
            views += marks.views_tried
            found.append((marks, part, how))
            log.debug("face on the %s: score %.2f", how, marks.score)
            if marks.score >= FRONTAL_SCORE:
                break
        if found:
            marks, part, how = max(found, key=lambda f: f[0].score)
            log.info("head found on the %s (score %.2f, %d views, %.1f s)", how, marks.score, views,
                     time.perf_counter() - start)
            return CharacterLandmarks(_carry(marks, part, head, f"character: {how}", views), region, part, views)
    log.info("no face on %d head regions (%s); searching the whole mesh", len(tried), "; ".join(tried))
    try:
        marks = detect_landmarks(head, **options)
    except NoFaceError as error:
        views += error.views
        best = max(best, error.score)
        raise _refusal(head, NoFaceError("", head.path, score=best, views=views, best_view=error.best_view),
                       f"no face found (best face score {best:.2f} over {views} views, the whole mesh and "
                       f"{len(tried)} head regions: {'; '.join(tried)})") from None
    views += marks.views_tried
    return CharacterLandmarks(replace(marks, views_tried=views), None, None, views)


def neck_weights(head: Head, landmarks: Landmarks) -> NDArray[np.float64]:
    """(n,) float64 in [0, 1]: how much of a shape each vertex of a character keeps.

    Along the face's up (file space): 1 down to :data:`NECK_BLEND` [0]
    outer-eye distances below the chin (MediaPipe point 152), 0 from [1] on,
    smooth in between. Of the connected pieces (:func:`_pieces`) only the
    skin the face is on and the pieces wholly above the neck (eyes, teeth,
    lashes, brows, hair cards) keep anything: a torso, arms or clothes that
    reach below the neck stay at rest even where they come near the head.
    """
    frame = landmarks.frame()
    height = (head.vertices - landmarks.dense[152]) @ frame.axes[1] / frame.scale
    top, bottom = NECK_BLEND
    t = np.clip((height + bottom) / (bottom - top), 0.0, 1.0)
    weights = t * t * (3.0 - 2.0 * t)
    pieces = _pieces(head.vertices, head.faces)
    count = int(pieces.max()) + 1
    skin = int(np.bincount(pieces[landmarks.face_index], minlength=count).argmax())
    lowest = np.full(count, np.inf)
    np.minimum.at(lowest, pieces, height[head.faces].min(axis=1))
    keep = (lowest > -bottom) | (np.arange(count) == skin)
    vertex_keep = np.zeros(head.n_vertices, dtype=bool)
    vertex_keep[head.faces[keep[pieces]]] = True
    return np.where(vertex_keep, weights, 0.0)


def _refusal(head: Head, error: NoFaceError, message: str) -> NoFaceError:
    """The refusal, saying what the best view showed (:mod:`usd_autorig.landmarks.refusal`)."""
    seen = what_was_seen(head, error.best_view)
    if seen:
        message = message.replace("no face found", f"no face found: {seen}", 1)
    return NoFaceError(message, head.path, score=error.score, views=error.views, best_view=error.best_view)
