"""
rig.py
------

The rig's Autorig prims under ``<asset>/Rig``: landmarks (both schemes), muscles and skull,
written from the stage results into an asset (:mod:`usd_autorig.usd.asset`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_autorig.muscles.layer import MuscleLayer, gao37_from_dense

__all__ = ['author_rig_prims', 'write_muscle_rig']


def _skin_anchors(asset, faces, barycentrics):
    """Anchors into ``Head.faces`` -> anchors into the skin mesh's own triangulation (-1 elsewhere)."""
    head = asset.head
    mesh = head.meshes[asset.skin_index]
    n_tris = int(np.count_nonzero(head.face_mesh == asset.skin_index))
    faces = np.asarray(faces, dtype=np.int64)
    local = faces - mesh.face_offset
    off = (faces < 0) | (local < 0) | (local >= n_tris)
    local[off] = -1
    bary = np.asarray(barycentrics, dtype=np.float64).copy()
    bary[off] = 0.0
    return local, bary


def author_rig_prims(asset, layer, landmarks) -> dict:
    """Author the landmarks (both schemes), muscles and skull of a rig under ``asset.rig_path``.

    Parameters
    ----------
    asset : usd_autorig.usd.asset.Asset
    layer : usd_autorig.muscles.layer.MuscleLayer
    landmarks : usd_autorig.landmarks.stage.Landmarks

    Returns
    -------
    dict
        ``landmarks`` (two paths), ``muscles`` (paths), ``skull`` (path).
    """
    from dataclasses import replace

    from usd_autorig.muscles.specs import property_fits
    from usd_autorig.usd.landmarks import author_landmarks
    from usd_autorig.usd.muscles import author_muscles, author_skull

    stage, rig_path, head = asset.stage, asset.rig_path, asset.head
    f2l = asset.file_to_local()
    mesh = head.meshes[asset.skin_index]
    lm = author_landmarks(landmarks, stage, rig_path, f2l, face_offset=mesh.face_offset,
                          face_count=int(np.count_nonzero(head.face_mesh == asset.skin_index)))
    muscles = []
    for m in layer.muscles:
        (face,), _ = _skin_anchors(asset, [m.insertion_face], np.zeros((1, 3)))
        muscles.append(replace(m, insertion_face=int(face)))
    skull = layer.skull
    if skull.skin_vertex is not None:
        skull = replace(skull, skin_vertex=skull.skin_vertex - mesh.vertex_offset)
    muscle_paths = author_muscles(stage, rig_path.AppendChild("Muscles"), muscles, f2l,
                                  fits=property_fits(units_per_mm=layer.units_per_mm))
    skull_path = author_skull(stage, rig_path.AppendChild("Skull"), skull, f2l)
    return {"landmarks": lm, "muscles": muscle_paths, "skull": skull_path}


def write_muscle_rig(head, layer: MuscleLayer, output, *, overlay=None, landmark_detector: str = "") -> list:
    """Write ``head`` with its muscle layer as a USD component asset (atomically, with the overlay PNG).

    Prims under ``<root>/Rig``: ``Landmarks37`` (gao37), ``Landmarks478`` (mediapipe478),
    ``Muscles/<name>``, ``Skull``; the skin mesh gets ``AutorigRigAPI`` linking them.

    Parameters
    ----------
    head : Head
    layer : MuscleLayer
    output : str or Path
        ``.usda``, ``.usdc``, ``.usd`` or ``.usdz``.
    overlay : str or Path, optional
        Also draw the rig on a render into this PNG.

    Returns
    -------
    list of Path
        The files written.
    """
    import io
    from dataclasses import replace

    from usd_autorig.io.atomic import check_writable
    from usd_autorig.usd.asset import apply_rig_api, create_asset, save_asset
    from usd_autorig.usd.landmarks import author_landmark_set
    from usd_autorig.usd.muscles import author_muscles, author_skull

    if overlay is not None:
        check_writable(overlay)
    asset = create_asset(head, output)
    skin = asset.skin_index
    mesh = head.meshes[skin]
    n_skin_tris = int(np.sum(head.face_mesh == skin))
    f2l = asset.file_to_local()
    # anchors of the USD prims index the skin mesh's own fan triangulation and points
    local_muscles = []
    for m in layer.muscles:
        face = m.insertion_face - mesh.face_offset if m.insertion_face >= 0 else -1
        if face >= n_skin_tris:
            face = -1
        local_muscles.append(replace(m, insertion_face=int(face)))
    skin_vertex = layer.skull.skin_vertex
    skull = replace(layer.skull, skin_vertex=None if skin_vertex is None else skin_vertex - mesh.vertex_offset)
    stage = asset.stage
    rig = asset.rig_path
    arrays = layer.extra.get("landmarks")
    if arrays is None:
        from usd_autorig.landmarks.scheme import NAMES

        arrays = {"gao37_names": NAMES, "gao37": gao37_from_dense(layer.dense), "dense478": layer.dense,
                  "detector": landmark_detector or "MediaPipe points given to build_muscles"}
    detector = landmark_detector or str(arrays.get("detector", ""))

    def local_faces(faces):
        if faces is None:
            return None
        faces = np.asarray(faces, dtype=np.int64) - mesh.face_offset
        return np.where((faces >= 0) & (faces < n_skin_tris), faces, -1)

    lm = [author_landmark_set(stage, rig.AppendChild("Landmarks37"), "gao37", list(arrays["gao37_names"]), arrays["gao37"], f2l,
                           faces=local_faces(arrays.get("gao37_faces")), barycentrics=arrays.get("gao37_barycentrics"),
                           confidences=arrays.get("gao37_confidences"), detector=detector),
          author_landmark_set(stage, rig.AppendChild("Landmarks478"), "mediapipe478",
                              [f"mp{i:03d}" for i in range(len(layer.dense))],
                           layer.dense, f2l, faces=local_faces(arrays.get("dense_faces")),
                           barycentrics=arrays.get("dense_barycentrics"), confidences=arrays.get("dense_confidences"),
                           detector=detector)]
    from usd_autorig.muscles.specs import property_fits

    paths = author_muscles(stage, rig.AppendChild("Muscles"), local_muscles, f2l,
                           fits=property_fits(units_per_mm=layer.units_per_mm))
    skull_path = author_skull(stage, rig.AppendChild("Skull"), skull, f2l)
    apply_rig_api(asset, landmarks=lm, muscles=paths, skull=skull_path, predictor=layer.placement)
    extra = {}
    if overlay is not None:
        from usd_autorig.muscles.overlay import draw_muscles

        img = draw_muscles(head.vertices, head.faces[head.face_mesh == skin], layer.muscles, layer.skull,
                           title=f"{Path(head.path).name}: {layer.placement}")
        buf = io.BytesIO()
        img.save(buf, format="PNG")
        extra[str(overlay)] = buf.getvalue()
    return save_asset(asset, output, extra=extra)
