"""
stage.py
--------

Automatic 3D facial landmarks: render, detect in 2D, cast onto the mesh, refine by curvature, iterate.

The first half of Gao et al. 2010 made robust for real inputs. A head is
rendered orthographically (:mod:`usd_autorig.render.offscreen`), MediaPipe finds 478
points on the image (:mod:`usd_autorig.landmarks.detect`), each is cast along the view
onto the skin (Embree through trimesh), and the paper's 22 feature points are
moved to the most pronounced point of their curvature type in a search window
(:mod:`usd_autorig.landmarks.curvature`). The view is found by :mod:`usd_autorig.landmarks.search`
when the stored frame does not show a face.

Landmark definitions (names, MediaPipe indices, curvature types, groups) live
in ``_data/landmarks_gao37.json`` and are exposed here as :data:`GAO37`.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from usd_autorig.errors import StageError
from usd_autorig.geometry.align import nearest_rotation
from usd_autorig.head import Head
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.landmarks.scheme import GAO37, NAMES

__all__ = ["detect_landmarks"]

log = logging.getLogger(__name__)

















def detect_landmarks(
    head: Head,
    *,
    refine: bool = True,
    iterations: int = 2,
    rule: str = "weighted",
    tolerance: float = 0.01,
    search: bool = True,
    pixels: int = 512,
    cavity: bool = True,
    platform: str | None = None,
    candidates: list | None = None,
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
        Measured on ICT heads, later rounds change the matching points by
        under 0.1 % of the eye-corner distance on average (MediaPipe's own
        jitter dominates), so the default stops after two.
    rule : {"weighted", "paper"}
        Candidate choice in the search windows (see :mod:`usd_autorig.landmarks.curvature`).
    tolerance : float
        Stop iterating when no feature point moved more than this fraction of
        the outer-eye-corner distance.
    search : bool
        Search view directions when the stored frame shows no face; without
        it a head that does not face +Z (+Y up), or -Y (+Z up), fails.
    pixels : int
        Side of the final, face-framed render.
    cavity : bool
        Cavity shading on untextured meshes (see :mod:`usd_autorig.render.offscreen`).
    platform : {"egl", "osmesa"}, optional
        OpenGL platform (see :func:`usd_autorig.render.offscreen.gl_platform`).
    candidates : list of ((3,) float, (3,) float), optional
        (direction, up) views that replace the search after the stored frame
        (see :func:`usd_autorig.landmarks.search.find_face`).

    Returns
    -------
    Landmarks

    Raises
    ------
    NoFaceError
        No view showed a face: the message gives the best face score and how
        many views were tried.
    """
    from usd_autorig.landmarks import search as views
    from usd_autorig.render.offscreen import Scene, gl_platform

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
    found, shot = views.find_face(scene, caster, search=search, pixels=pixels, seconds=seconds,
                                  candidates=candidates)
    seconds["search"] = time.perf_counter() - t - sum(seconds.get(k, 0.0) for k in ("render", "detect", "cast"))
    first_points = shot.points37.copy()
    moves: list[float] = []
    rounds = 0
    feature = np.array([d.refined for d in GAO37])
    curv = None
    if refine:
        from usd_autorig.landmarks import curvature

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
    rotation = view.basis.T @ nearest_rotation(detection.transform)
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
    from usd_autorig.landmarks.detect import MODEL_NAME

    return f"{MODEL_NAME} + orthographic render + ray cast" + (" + curvature refinement" if refine else "")




