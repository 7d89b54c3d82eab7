"""
result.py
---------

What the landmark stage hands on: :class:`Landmarks` (the 37 named points and MediaPipe's 478,
in file space, with their skin anchors and how they were found) and the face frame they define.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from usd_autorig.landmarks.scheme import GAO37, GROUPS, landmark_index

__all__ = ['FaceFrame', 'Landmarks', 'landmark_arrays']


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
        the miss/hole rule (see :func:`usd_autorig.landmarks.search.cast`).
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


    def group_mask(self, group: str) -> NDArray[np.bool_]:
        """(37,) bool: the landmarks of one of :data:`GROUPS`."""
        if group not in GROUPS:
            raise ValueError(f"unknown group {group!r}; one of {GROUPS}")
        return np.array([d.group == group for d in GAO37])


def landmark_arrays(result) -> dict:
    """Normalise a landmark result to the arrays a dataset stores.

    Accepts a dict already in this form, or a landmark-stage result object exposing the 37
    named landmarks (``names`` + ``points``, or ``named`` as a name -> xyz mapping), optionally
    their ``face_indices``/``faces``, ``barycentrics``, ``confidences``, the dense MediaPipe
    points (``dense478``/``dense``) and a ``detector`` string.

    Returns
    -------
    dict
        ``gao37_names`` (37 str), ``gao37`` (37, 3), optional ``gao37_faces`` (37,),
        ``gao37_barycentrics`` (37, 3), ``gao37_confidences`` (37,), ``dense478`` (478, 3),
        ``dense_faces``, ``dense_barycentrics``, ``dense_confidences`` and ``detector`` (str).
        File space; faces index ``Head.faces``.
    """
    if isinstance(result, dict) and "gao37" in result:
        return result
    out: dict = {}
    named = getattr(result, "named", None)
    if isinstance(named, dict) and getattr(result, "points", None) is None:
        out["gao37_names"] = tuple(named)
        out["gao37"] = np.asarray([named[k] for k in named], dtype=np.float64)
    else:
        out["gao37_names"] = tuple(str(n) for n in result.names)
        out["gao37"] = np.asarray(result.points, dtype=np.float64)
    for attrs, key in ((("face_index", "face_indices"), "gao37_faces"), (("barycentric", "barycentrics"), "gao37_barycentrics"),
                       (("confidence", "confidences"), "gao37_confidences"), (("dense", "dense478"), "dense478"),
                       (("dense_face_index",), "dense_faces"), (("dense_barycentric",), "dense_barycentrics"),
                       (("dense_confidence",), "dense_confidences")):
        for attr in attrs:
            val = getattr(result, attr, None)
            if val is not None:
                out[key] = np.asarray(val, dtype=np.float64 if key == "dense478" else None)
                break
    out["detector"] = str(getattr(result, "detector", "") or "usd_autorig.landmarks.stage")
    if out["gao37"].shape != (37, 3):
        raise ValueError(f"expected 37 landmarks, got {out['gao37'].shape}")
    return out
