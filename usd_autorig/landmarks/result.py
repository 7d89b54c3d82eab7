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

from usd_autorig.landmarks.scheme import GAO37, GROUPS, NAMES, gao37_from_dense, landmark_index

__all__ = ['FaceFrame', 'Landmarks']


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

    The landmark stage (:func:`usd_autorig.landmarks.stage.detect_landmarks`) fills every field.
    Landmarks read back hold what their source stores, the rest left at its default (None,
    empty or zero): from a rig (:func:`usd_autorig.usd.rig.read_rig`) the points, anchors,
    confidences and detector of both schemes, anchors then indexing the triangles of the rig's
    skin meshes; from a ``usdautorig landmarks -o OUT.json`` file
    (:func:`usd_autorig.landmarks.export.read_landmarks_json`) the points and the detector;
    built from MediaPipe's points alone (:meth:`from_dense`) the 37 read off them.

    Attributes
    ----------
    path : str
        The head's source file.
    names : tuple of str
        :data:`NAMES`, FP01-FP22 then CP01-CP15 (those stored, for landmarks read back).
    points : (37, 3) float64
        The paper's landmarks, file space and units.
    face_index : (37,) int64 or None
        Anchor triangle in ``Head.faces`` of each point.
    barycentric : (37, 3) float64 or None
        Anchor weights of the triangle's corners (sum 1).
    confidence : (37,) float64 or None
        In [0, 1]: 1 a direct hit refined or kept, lower for points placed by
        the miss/hole rule (see :func:`usd_autorig.landmarks.search.cast`).
    dense : (478, 3) float64 or None
        MediaPipe's 478 points cast onto the mesh; NaN rows where not placed.
    dense_face_index : (478,) int64 or None
        Anchor triangles of ``dense``, -1 where not placed.
    dense_barycentric : (478, 3) float64 or None
        Anchor weights of ``dense`` (NaN where not placed).
    dense_confidence : (478,) float64 or None
        As ``confidence``, 0 where not placed.
    detector : str
        What found them.
    view_direction, view_up : (3,) float64 or None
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
        BlazeFace's face score on the final view, in [0, 1] (NaN when not detected here).
    blendshapes : dict of str to float
        MediaPipe's 52 blendshape scores on the final view.
    face_transform : (4, 4) float64 or None
        MediaPipe's facial transformation matrix on the final view (canonical
        face model -> MediaPipe camera space, cm).
    face_rotation : (3, 3) float64 or None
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
    refinement_shift : (37,) float64 or None
        Distance each landmark moved from its first cast to the end, file units.
    seconds : dict of str to float
        Wall time per step: ``scene``, ``search``, ``render``, ``detect``,
        ``cast``, ``curvature``, ``refine``, ``total``.
    view_center : (3,) float64 or None
        Centre of the final view, file space.
    view_half_size : float
        Half the final view's extent, file units (0 when unknown).
    """

    path: str
    names: tuple[str, ...]
    points: NDArray[np.float64]
    face_index: NDArray[np.int64] | None = None
    barycentric: NDArray[np.float64] | None = None
    confidence: NDArray[np.float64] | None = None
    dense: NDArray[np.float64] | None = None
    dense_face_index: NDArray[np.int64] | None = None
    dense_barycentric: NDArray[np.float64] | None = None
    dense_confidence: NDArray[np.float64] | None = None
    detector: str = ""
    view_direction: NDArray[np.float64] | None = None
    view_up: NDArray[np.float64] | None = None
    view_method: str = ""
    views_tried: int = 0
    score: float = float("nan")
    blendshapes: dict[str, float] = field(default_factory=dict)
    face_transform: NDArray[np.float64] | None = None
    face_rotation: NDArray[np.float64] | None = None
    refinement_iterations: int = 0
    refinement_moves: tuple[float, ...] = ()
    refinement_shift: NDArray[np.float64] | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    view_center: NDArray[np.float64] | None = None
    view_half_size: float = 0.0

    @classmethod
    def from_dense(cls, dense, *, path: str = "", detector: str = "") -> Landmarks:
        """Landmarks from MediaPipe's points alone: the 37 read off them (:func:`gao37_from_dense`,
        no curvature refinement), no anchors."""
        d = np.asarray(dense, dtype=np.float64)
        return cls(path=path, names=NAMES, points=gao37_from_dense(d), dense=d, detector=detector)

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
        outer-eye-corner distance. Needs the view (landmarks of the landmark stage)."""
        if self.view_direction is None:
            raise ValueError(f"{self.path}: these landmarks carry no view direction (not detected here)")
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
