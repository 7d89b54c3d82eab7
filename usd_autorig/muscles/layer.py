"""
layer.py
--------

The muscle layer of any head: from its landmarks, place the 23 linear and
sheet muscles (by a trained predictor, or straight from MediaPipe anchors),
fit the skull, project origins onto it, anchor insertions on the skin, add
the sphincters and the per-muscle properties.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import InputError
from usd_autorig.geometry.surface import barycentric, closest_points, vertex_normals
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.scheme import gao37_from_dense
from usd_autorig.muscles.model import Muscle, Skull
from usd_autorig.muscles.properties import muscle_properties
from usd_autorig.muscles.skull import fit_skull_mesh, units_per_mm
from usd_autorig.muscles.specs import MUSCLE_NAMES, mediapipe_endpoints
from usd_autorig.muscles.sphincters import sphincters_from_mediapipe

__all__ = ["MuscleLayer", "build_muscles", "skin_mesh_index", "place_endpoints", "anchor_on_skin"]

log = logging.getLogger(__name__)

@dataclass(frozen=True, slots=True, eq=False)
class MuscleLayer:
    """Everything the muscle stage produces for one head (file space).

    Attributes
    ----------
    muscles : tuple of Muscle
        The 23 of :data:`usd_autorig.muscles.specs.MUSCLE_NAMES`, then the three sphincters.
    skull : Skull
    placement : str
        ``"predictor: <name>"`` or ``"mediapipe anchors"``.
    units_per_mm : float
        The face's measured scale.
    dense : (478, 3) float64
        The MediaPipe points used.
    skin_mesh : int
        The mesh of ``Head.meshes`` the skull was fitted to and the insertions anchored on.
    skin_origins : (23, 3) float64
        The origins' anchors on the skin, before their projection onto the skull.
    """

    muscles: tuple[Muscle, ...]
    skull: Skull
    placement: str
    units_per_mm: float
    dense: NDArray[np.float64]
    skin_mesh: int = 0
    skin_origins: NDArray[np.float64] | None = None


def anchor_on_skin(vertices, faces, points):
    """Closest skin points: (k, 3) points, (k,) triangle ids, (k, 3) barycentrics."""
    import trimesh

    faces = np.asarray(faces, dtype=np.int64)
    # anchor on triangles with an area only: a degenerate one has no barycentric frame
    keep = np.flatnonzero(trimesh.Trimesh(vertices, faces, process=False, validate=False).area_faces > 0)
    mesh = trimesh.Trimesh(vertices, faces[keep], process=False, validate=False)
    c, _d, t = closest_points(mesh.vertices, mesh.faces, points)
    b = barycentric(c, mesh.triangles[t], clip=True)
    t = keep[t]
    tris = np.asarray(vertices, dtype=np.float64)[faces[t]]
    return np.einsum("ij,ijk->ik", b, tris), t.astype(np.int64), b


def place_endpoints(dense478, gao37=None, predictor=None) -> tuple[NDArray[np.float64], str]:
    """(23, 2, 3) endpoints: the predictor's from the 37 landmarks, else MediaPipe anchors (skin origins)."""
    if predictor is not None:
        lm = gao37 if gao37 is not None else gao37_from_dense(dense478)
        pred = np.asarray(predictor.predict(np.asarray(lm, dtype=np.float64)[None]), dtype=np.float64)
        pred = pred.reshape(-1, len(MUSCLE_NAMES), 2, 3)[0]
        method = getattr(predictor, "method", None)
        name = getattr(predictor, "name", None) or (
            f"{type(predictor).__name__}({method})" if method else type(predictor).__name__)
        return pred, f"predictor: {name}"
    return mediapipe_endpoints(dense478), "mediapipe anchors"


def _dense(landmarks) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """(MediaPipe points, the 37 landmarks or None) of an array or a :class:`Landmarks`."""
    if isinstance(landmarks, Landmarks):
        if landmarks.dense is None:
            raise InputError(f"{landmarks.path or '<landmarks>'}: the muscle layer needs MediaPipe's 478 points")
        return np.asarray(landmarks.dense, dtype=np.float64), np.asarray(landmarks.points, dtype=np.float64)
    return np.asarray(landmarks, dtype=np.float64), None


def skin_mesh_index(head) -> int:
    """The head's skin mesh: the one with most triangles (as :mod:`usd_autorig.usd.asset` picks it)."""
    return int(np.argmax(np.bincount(head.face_mesh, minlength=len(head.meshes))))


def build_muscles(head, landmarks=None, predictor=None, *, skin_mesh: int | None = None) -> MuscleLayer:
    """Muscles, skull and sphincters for ``head``.

    Parameters
    ----------
    head : Head
    landmarks : (478, 3) float, Landmarks, or None
        MediaPipe's points on the head's skin (file space), or :class:`~usd_autorig.landmarks.result.Landmarks`
        with them (their 37 points feed the predictor);
        None runs :func:`usd_autorig.landmarks.stage.detect_landmarks`.
    predictor : object with ``predict((1, 37, 3)) -> (1, 23, 2, 3)``, optional
        A trained muscle predictor; None places muscles from MediaPipe anchors (``docs/muscles.md`` (muscle set)).
    skin_mesh : int, optional
        The mesh of ``head.meshes`` that is the skin (default :func:`skin_mesh_index`): the skull
        is fitted and insertions are anchored on it only. Anchors index ``head.faces``; the
        skull's ``skin_vertex`` indexes ``head.vertices``.

    Returns
    -------
    MuscleLayer
    """
    if landmarks is None:
        try:
            from usd_autorig.landmarks.stage import detect_landmarks
        except ImportError as error:
            raise InputError(f"{head.path}: no landmarks given and the landmark stage is not available ({error})") from error
        landmarks = detect_landmarks(head)
    dense, gao37 = _dense(landmarks)
    if dense.shape[0] < 468 or dense.shape[1] != 3:
        raise InputError(f"{head.path}: expected (478, 3) MediaPipe points, got {dense.shape}")
    v = head.vertices
    skin = skin_mesh_index(head) if skin_mesh is None else int(skin_mesh)
    face_ids = np.nonzero(head.face_mesh == skin)[0]
    f = head.faces[face_ids]
    scale = units_per_mm(dense)
    skull = fit_skull_mesh(v, f, dense)
    ends, placement = place_endpoints(dense, gao37, predictor)
    # insertions: on the skin; origins: from their skin anchor along the inward skin normal onto the
    # skull (both anchored in one query of the skin)
    k = len(ends)
    points, faces_hit, bary = anchor_on_skin(v, f, np.concatenate([ends[:, 1], ends[:, 0]]))
    ins, ins_face, ins_bary = points[:k], faces_hit[:k], bary[:k]
    skin_o, o_face, o_bary = points[k:], faces_hit[k:], bary[k:]
    n = vertex_normals(v, f)
    normals = np.einsum("ij,ijk->ik", o_bary, n[f[o_face]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True).clip(1e-12)
    from usd_autorig.muscles.skull import project_onto_skull

    origins, s_face, s_bary = project_onto_skull(skull, ends[:, 0], -normals)
    endpoints = np.stack([origins, ins], axis=1)
    muscles = muscle_properties(endpoints, units_per_mm=scale, insertion_faces=face_ids[ins_face],
                                insertion_barycentrics=ins_bary, origin_faces=s_face, origin_barycentrics=s_bary)
    sph = sphincters_from_mediapipe(dense)
    return MuscleLayer(muscles=tuple(muscles) + tuple(sph), skull=skull, placement=placement, units_per_mm=scale,
                       dense=dense, skin_mesh=skin, skin_origins=skin_o)


