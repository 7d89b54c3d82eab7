"""
landmarks.py
------------

The AutorigLandmarks prims: the 37 paper landmarks and MediaPipe's 478 points of a head,
written in the skin mesh's local space with their anchors (``schemas/schema.usda``).
"""

from __future__ import annotations

import numpy as np

from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.scheme import mediapipe_names
from usd_autorig.usd import schema
from usd_autorig.usd.anchors import SkinSpace, local_points

__all__ = ['author_landmarks', 'author_landmark_set', 'DENSE_PRIM', 'GAO37_PRIM']


#: prim names of the two schemes under the given parent
GAO37_PRIM = "LandmarksGao37"


DENSE_PRIM = "LandmarksMediapipe478"


def author_landmarks(landmarks: Landmarks, stage, path, space: SkinSpace | None = None) -> tuple:
    """Author the landmark schemes a :class:`Landmarks` holds as ``AutorigLandmarks`` prims under ``path``.

    Parameters
    ----------
    landmarks : Landmarks
        File space, anchors into ``Head.faces``.
    stage : pxr.Usd.Stage
    path : str or pxr.Sdf.Path
        Parent prim path (defined as needed); the prims are ``<path>/LandmarksGao37`` and,
        when the landmarks have MediaPipe's points, ``<path>/LandmarksMediapipe478``.
    space : SkinSpace, optional
        The skin mesh's frame and place among the head's meshes (:func:`usd_autorig.usd.anchors.skin_space`);
        default: identity, anchors kept. Anchors are renumbered into the skin's own fan triangulation,
        as the schema wants; landmarks anchored outside the skin or not placed get face index -1.

    Returns
    -------
    tuple of pxr.Sdf.Path
        The gao37 prim, then the mediapipe478 prim if written.
    """
    from pxr import Sdf

    space = SkinSpace(np.eye(4)) if space is None else space
    parent = Sdf.Path(str(path))
    if not stage.GetPrimAtPath(parent):
        stage.DefinePrim(parent, "Scope")
    lm = landmarks
    sets = [("gao37", GAO37_PRIM, lm.names, lm.points, lm.face_index, lm.barycentric, lm.confidence)]
    if lm.dense is not None:
        sets.append(("mediapipe478", DENSE_PRIM, mediapipe_names()[: len(lm.dense)], lm.dense, lm.dense_face_index,
                     lm.dense_barycentric, lm.dense_confidence))
    out = []
    for scheme, name, names, points, faces, bary, conf in sets:
        if faces is not None:
            faces = space.faces(faces)
            faces[~np.isfinite(np.asarray(points, dtype=np.float64)).all(axis=1)] = -1
        out.append(author_landmark_set(stage, parent.AppendChild(name), scheme, list(names), points, space.file_to_local,
                                       faces=faces, barycentrics=bary, confidences=conf, detector=lm.detector))
    return tuple(out)


def author_landmark_set(stage, path, scheme: str, names, points, file_to_local, *, faces=None, barycentrics=None,
                     confidences=None, detector: str = ""):
    """Define an ``AutorigLandmarks`` prim (points moved to the head mesh's local space); returns its path.

    Parameters
    ----------
    stage : pxr.Usd.Stage
    path : str or pxr.Sdf.Path
    scheme : {"gao37", "mediapipe478"}
    names : sequence of str
    points : (k, 3) float
        File space; NaN rows are written as the nearest placed point with confidence 0.
    file_to_local : (4, 4) float
    faces : (k,) int, optional
        Skin triangle of each landmark (-1: not placed).
    barycentrics : (k, 3) float, optional
    confidences : (k,) float, optional
    detector : str
    """
    from pxr import Sdf, Vt

    p = np.array(points, dtype=np.float64)
    k = len(p)
    if len(names) != k:
        raise ValueError(f"{len(names)} names for {k} points")
    ok = np.all(np.isfinite(p), axis=1)
    conf = np.ones(k) if confidences is None else np.asarray(confidences, dtype=np.float64).copy()
    face = -np.ones(k, dtype=np.int64) if faces is None else np.asarray(faces, dtype=np.int64).copy()
    bary = np.zeros((k, 3)) if barycentrics is None else np.asarray(barycentrics, dtype=np.float64).copy()
    if not ok.any():
        raise ValueError("no landmark was placed")
    if not ok.all():
        placed = np.nonzero(ok)[0]
        for i in np.nonzero(~ok)[0]:
            j = placed[np.argmin(np.abs(placed - i))]
            p[i] = p[j]
        conf[~ok] = 0.0
        face[~ok] = -1
    bary[face < 0] = 0.0  # no anchor, no weights
    local = local_points(p, file_to_local)
    prim = stage.DefinePrim(Sdf.Path(str(path)), schema.LANDMARKS)
    prim.GetAttribute("scheme").Set(scheme)
    prim.GetAttribute("detector").Set(detector)
    prim.GetAttribute("names").Set(Vt.TokenArray(list(names)))
    prim.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(local.astype(np.float32)))
    prim.GetAttribute("faceIndices").Set(Vt.IntArray.FromNumpy(face.astype(np.int32)))
    prim.GetAttribute("barycentrics").Set(Vt.Vec3fArray.FromNumpy(bary.astype(np.float32)))
    prim.GetAttribute("confidences").Set(Vt.FloatArray.FromNumpy(conf.astype(np.float32)))
    return prim.GetPath()
