"""
landmarks.py
------------

Automatic 3D facial landmarks: render, detect in 2D, cast onto the mesh, refine by curvature, iterate.

The first half of Gao et al. 2010 made robust for real inputs. A head is
rendered orthographically (:mod:`usd_autorig.render`), MediaPipe finds 478
points on the image (:mod:`usd_autorig.detect`), each is cast along the view
onto the skin (Embree through trimesh), and the paper's 22 feature points are
moved to the most pronounced point of their curvature type in a search window
(:mod:`usd_autorig.curvature`). The view is found by :mod:`usd_autorig.views`
when the stored frame does not show a face.

Landmark definitions (names, MediaPipe indices, curvature types, groups) live
in ``_data/landmarks_gao37.json`` and are exposed here as :data:`GAO37`.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
from numpy.typing import NDArray

from .errors import NoFaceError, StageError
from .head import Head

__all__ = [
    "GAO37",
    "GROUPS",
    "LandmarkDef",
    "Landmarks",
    "FaceFrame",
    "detect_landmarks",
    "landmark_index",
    "mediapipe_names",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class LandmarkDef:
    """One of the 37 landmarks of Gao et al. 2010.

    Attributes
    ----------
    name : str
        Stable name, e.g. ``FP07_mouth_corner_right`` (subject's own side).
    mediapipe : int
        The MediaPipe Face Landmarker index (0-477) it is read from.
    curvature : str
        Target type of the refinement: ``peak``, ``pit``, ``saddle_ridge``,
        ``nose_tip`` or ``none`` (not refined: pupils and the outline).
    group : str
        ``eyes``, ``brows``, ``nose``, ``mouth`` or ``outline``.
    window : str or None
        Search-window size of Eq. (1): ``mouth`` (L_mouth) or ``eye`` (L_eye).
    mirror : str
        The name of the mirror landmark (itself on the midline).
    fallback : tuple of int
        MediaPipe indices whose mean stands in when the point cannot be cast
        (pupils: the eyelid midpoints).
    """

    name: str
    mediapipe: int
    curvature: str
    group: str
    window: str | None
    mirror: str
    fallback: tuple[int, ...] = ()

    @property
    def refined(self) -> bool:
        return self.curvature != "none"


def _load_table() -> tuple[LandmarkDef, ...]:
    text = (resources.files("usd_autorig") / "_data" / "landmarks_gao37.json").read_text(encoding="utf-8")
    rows = json.loads(text)["landmarks"]
    return tuple(
        LandmarkDef(
            r["name"], int(r["mediapipe"]), r["curvature"], r["group"], r["window"], r["mirror"], tuple(r["fallback"] or ())
        )
        for r in rows
    )


#: the 37 landmarks, FP01-FP22 then CP01-CP15
GAO37: tuple[LandmarkDef, ...] = _load_table()
#: landmark groups, in report order
GROUPS = ("eyes", "brows", "nose", "mouth", "outline")
NAMES: tuple[str, ...] = tuple(d.name for d in GAO37)
MEDIAPIPE_INDEX: NDArray[np.int64] = np.array([d.mediapipe for d in GAO37], dtype=np.int64)

#: MediaPipe indices used by the face frame and search windows
_MP_EYE_OUTER_R, _MP_EYE_OUTER_L = 33, 263
_MP_MOUTH_CORNER_R, _MP_MOUTH_CORNER_L = 61, 291


def landmark_index(name: str) -> int:
    """Position of a landmark name in :data:`GAO37` (``ValueError`` if unknown)."""
    try:
        return NAMES.index(name)
    except ValueError:
        raise ValueError(f"unknown landmark {name!r}") from None


def mediapipe_names() -> tuple[str, ...]:
    """Names of the dense scheme: ``mp000`` ... ``mp477``."""
    return tuple(f"mp{i:03d}" for i in range(478))


@dataclass(frozen=True, slots=True)
class FaceFrame:
    """An orthonormal frame on the face, in file space.

    Attributes
    ----------
    origin : (3,) float64
        Midpoint of the two outer eye corners (FP11, FP12).
    axes : (3, 3) float64
        Rows x, y, z: +x toward the subject's left, +y up, +z out of the face.
    scale : float
        Outer-eye-corner distance, in file units.
    """

    origin: NDArray[np.float64]
    axes: NDArray[np.float64]
    scale: float

    def to_face(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, 3) file-space points -> face frame, in units of :attr:`scale`."""
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.axes.T / self.scale

    def from_face(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, 3) face-frame points (units of :attr:`scale`) -> file space."""
        return np.asarray(points, dtype=np.float64) * self.scale @ self.axes + self.origin

    def matrix(self) -> NDArray[np.float64]:
        """(4, 4) face -> file matrix (column vectors, face units = :attr:`scale`)."""
        m = np.eye(4)
        m[:3, :3] = self.axes.T * self.scale
        m[:3, 3] = self.origin
        return m


@dataclass(frozen=True, slots=True, eq=False)
class Landmarks:
    """The landmarks of one head, in file space (the space of ``Head.vertices``).

    Attributes
    ----------
    path : str
        The head's source file.
    names : (37,) tuple of str
        :data:`NAMES`, FP01-FP22 then CP01-CP15.
    points : (37, 3) float64
        The paper's landmarks, file space and units.
    face_index : (37,) int64
        Anchor triangle in ``Head.faces`` of each point.
    barycentric : (37, 3) float64
        Anchor weights of the triangle's corners (sum 1).
    confidence : (37,) float64
        In [0, 1]: 1 a direct hit refined or kept, lower for points placed by
        the miss/hole rule (see :func:`usd_autorig.views.cast`).
    dense : (478, 3) float64
        MediaPipe's 478 points cast onto the mesh; NaN rows where not placed.
    dense_face_index : (478,) int64
        Anchor triangles of ``dense``, -1 where not placed.
    dense_barycentric : (478, 3) float64
        Anchor weights of ``dense`` (NaN where not placed).
    dense_confidence : (478,) float64
        As ``confidence``, 0 where not placed.
    view_direction, view_up : (3,) float64
        The final (frontal) view: unit vector from the face toward the camera,
        and image up, in file space.
    view_method : str
        How the view was found: ``"stored"`` (the file's own frame showed a
        face), ``"axes"`` (search over the six axis directions), ``"sphere"``
        (search over a sphere of directions); each then squared up from the
        detected face.
    views_tried : int
        Renders the search made.
    score : float
        BlazeFace's face score on the final view, in [0, 1].
    blendshapes : dict of str to float
        MediaPipe's 52 blendshape scores on the final view.
    face_transform : (4, 4) float64
        MediaPipe's facial transformation matrix on the final view (canonical
        face model -> MediaPipe camera space, cm).
    face_rotation : (3, 3) float64
        The rotation part of ``face_transform`` expressed in file space:
        columns are the canonical face's x (subject-left), y (up), z (out).
    refinement_iterations : int
        Detect-cast(-refine) rounds run (1 = a single pass). Each later round
        re-frames the view on the current estimate, detects and casts again
        (and refines); the estimate is the mean over the rounds, snapped to
        the skin.
    refinement_moves : tuple of float
        Largest move of a feature point in each round, in file units (the
        first is the curvature move of the first pass, 0 without
        refinement; later ones are the change of the estimate).
    refinement_shift : (37,) float64
        Distance each landmark moved from its first cast to the end, file units.
    seconds : dict of str to float
        Wall time per step: ``scene``, ``search``, ``render``, ``detect``,
        ``cast``, ``curvature``, ``refine``, ``total``.
    """

    path: str
    names: tuple[str, ...]
    points: NDArray[np.float64]
    face_index: NDArray[np.int64]
    barycentric: NDArray[np.float64]
    confidence: NDArray[np.float64]
    dense: NDArray[np.float64]
    dense_face_index: NDArray[np.int64]
    dense_barycentric: NDArray[np.float64]
    dense_confidence: NDArray[np.float64]
    view_direction: NDArray[np.float64]
    view_up: NDArray[np.float64]
    view_method: str
    views_tried: int
    score: float
    blendshapes: dict[str, float]
    face_transform: NDArray[np.float64]
    face_rotation: NDArray[np.float64]
    refinement_iterations: int
    refinement_moves: tuple[float, ...]
    refinement_shift: NDArray[np.float64]
    seconds: dict[str, float] = field(default_factory=dict)
    view_center: NDArray[np.float64] | None = None
    view_half_size: float = 0.0
    detector: str = ""

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        """The (3,) file-space position of a landmark by name."""
        return self.points[landmark_index(name)]

    @property
    def named(self) -> dict[str, NDArray[np.float64]]:
        """Name -> (3,) position."""
        return {n: self.points[i] for i, n in enumerate(self.names)}

    def frame(self) -> FaceFrame:
        """The face frame: origin between the outer eye corners, +x subject-left,
        +y up, +z out of the face (the final view direction), scale the
        outer-eye-corner distance."""
        right = self.points[landmark_index("FP11_eye_outer_corner_right")]
        left = self.points[landmark_index("FP12_eye_outer_corner_left")]
        x = left - right
        scale = float(np.linalg.norm(x))
        x = x / scale
        z = self.view_direction - x * float(np.dot(self.view_direction, x))
        z = z / np.linalg.norm(z)
        y = np.cross(z, x)
        return FaceFrame((left + right) / 2.0, np.stack([x, y, z]), scale)

    def author_usd(self, stage, path, file_to_local=None, **kwargs) -> tuple:
        """Author both schemes as ``AutorigLandmarks`` prims under ``path``; see
        :func:`usd_autorig.landmark_files.author_landmarks`."""
        from .landmark_files import author_landmarks

        return author_landmarks(self, stage, path, file_to_local, **kwargs)

    def group_mask(self, group: str) -> NDArray[np.bool_]:
        """(37,) bool: the landmarks of one of :data:`GROUPS`."""
        if group not in GROUPS:
            raise ValueError(f"unknown group {group!r}; one of {GROUPS}")
        return np.array([d.group == group for d in GAO37])


def detect_landmarks(
    head: Head,
    *,
    refine: bool = True,
    iterations: int = 3,
    rule: str = "weighted",
    tolerance: float = 0.01,
    search: bool = True,
    pixels: int = 512,
    cavity: bool = True,
    platform: str | None = None,
) -> Landmarks:
    """Find the 37 paper landmarks and MediaPipe's 478 points on a head.

    Parameters
    ----------
    head : Head
        Any orientation, units and clutter; file space throughout.
    refine : bool
        Refine the 22 feature points by curvature (Gao et al. 2010 §3).
    iterations : int
        Cap on detect-cast-refine rounds (1: a single pass; the paper iterates).
    rule : {"weighted", "paper"}
        Candidate choice in the search windows (see :mod:`usd_autorig.curvature`).
    tolerance : float
        Stop iterating when no feature point moved more than this fraction of
        the outer-eye-corner distance.
    search : bool
        Search view directions when the stored frame shows no face; without
        it a head that does not face +Z (+Y up), or -Y (+Z up), fails.
    pixels : int
        Side of the final, face-framed render.
    cavity : bool
        Cavity shading on untextured meshes (see :mod:`usd_autorig.render`).
    platform : {"egl", "osmesa"}, optional
        OpenGL platform (see :func:`usd_autorig.render.gl_platform`).

    Returns
    -------
    Landmarks

    Raises
    ------
    NoFaceError
        No view showed a face: the message gives the best face score and how
        many views were tried.
    """
    from . import views
    from .render import Scene, gl_platform

    if head.n_faces == 0:
        raise StageError("the head has no triangles", head.path)
    gl_platform(platform)
    seconds: dict[str, float] = {}
    start = time.perf_counter()

    t = time.perf_counter()
    scene = Scene(head, cavity=cavity)
    caster = views.Caster(head)
    seconds["scene"] = time.perf_counter() - t

    t = time.perf_counter()
    found, shot = views.find_face(scene, caster, search=search, pixels=pixels, seconds=seconds)
    seconds["search"] = time.perf_counter() - t - sum(seconds.get(k, 0.0) for k in ("render", "detect", "cast"))
    first_points = shot.points37.copy()
    moves: list[float] = []
    rounds = 0
    feature = np.array([d.refined for d in GAO37])
    curv = None
    if refine:
        from . import curvature

        t = time.perf_counter()
        curv = curvature.Curvature.of(head, shot)  # geometry only: computed once
        seconds["curvature"] = time.perf_counter() - t
    results = []
    previous = first_points
    while True:
        rounds += 1
        if curv is not None:
            t = time.perf_counter()
            shot = curvature.refine(curv, caster, shot, rule=rule)
            seconds["refine"] = seconds.get("refine", 0.0) + time.perf_counter() - t
        results.append(shot)
        # the estimate is the mean over rounds: each round's detection sees the face
        # framed a little differently, and their errors average out
        estimate = views.merge_shots(caster, results) if len(results) > 1 else shot
        move = float(np.linalg.norm(estimate.points37 - previous, axis=1)[feature].max())
        moves.append(move)
        previous = estimate.points37.copy()
        if rounds >= iterations or move < tolerance * estimate.scale:
            break
        # detect again around the current estimate: a view re-framed on it
        t = time.perf_counter()
        again = views.reframe(scene, caster, estimate, pixels=pixels, seconds=seconds)
        if again is estimate:
            break
        shot = again
    shot = estimate
    seconds["total"] = time.perf_counter() - start

    detection = shot.detection
    view = shot.view
    rotation = view.basis.T @ _rotation_of(detection.transform)
    return Landmarks(
        path=head.path,
        names=NAMES,
        points=shot.points37,
        face_index=shot.face37,
        barycentric=shot.bary37,
        confidence=shot.conf37,
        dense=shot.dense,
        dense_face_index=shot.dense_face,
        dense_barycentric=shot.dense_bary,
        dense_confidence=shot.dense_conf,
        view_direction=view.direction.copy(),
        view_up=view.up.copy(),
        view_method=found.method,
        views_tried=found.tried,
        score=float(detection.score),
        blendshapes=dict(detection.blendshapes),
        face_transform=detection.transform.copy(),
        face_rotation=rotation,
        refinement_iterations=rounds,
        refinement_moves=tuple(moves),
        refinement_shift=np.linalg.norm(shot.points37 - first_points, axis=1),
        seconds={k: float(v) for k, v in sorted(seconds.items())},
        view_center=view.center.copy(),
        view_half_size=float(view.half_size),
        detector=_detector_name(refine),
    )


def _detector_name(refine: bool) -> str:
    from .detect import MODEL_NAME

    return f"{MODEL_NAME} + orthographic render + ray cast" + (" + curvature refinement" if refine else "")


def _rotation_of(transform: NDArray[np.float64]) -> NDArray[np.float64]:
    """The nearest rotation to the linear part of a 4x4 matrix (SVD)."""
    u, _, vt = np.linalg.svd(np.asarray(transform, dtype=np.float64)[:3, :3])
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return r
