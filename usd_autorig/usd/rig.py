"""
rig.py
------

The one writer and the one reader of a rig's Autorig prims. :func:`author_rig` writes landmarks
(both schemes), muscles, skull and expressions under ``<asset>/Rig`` and links them from the skin
mesh's ``AutorigRigAPI`` (:mod:`usd_autorig.usd.asset`); :func:`write_rig` saves such an asset;
:func:`read_rig` reads any stage with ``AutorigRigAPI`` back as a typed :class:`Rig`. The
``rig``, ``landmarks``, ``muscles`` and ``expressions`` commands and the training sets all go
through them.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import InputError
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.muscles.layer import MuscleLayer
from usd_autorig.muscles.model import Muscle, Skull
from usd_autorig.usd import schema
from usd_autorig.usd.anchors import skin_space

__all__ = ["Rig", "author_rig", "find_rig_prim", "read_rig", "write_rig"]


def author_rig(asset, landmarks: Landmarks | None = None, layer: MuscleLayer | None = None, *,
               muscles=None, recipes=(), predictor: str | None = None) -> dict:
    """Author a rig's prims under ``asset.rig_path`` and apply ``AutorigRigAPI`` to the skin mesh.

    Prims (those given): ``LandmarksGao37`` and ``LandmarksMediapipe478``, ``Muscles/<name>``,
    ``Skull``, ``Expressions/<name>``. Points go to the skin mesh's local space and anchors into its
    own triangulation (:func:`usd_autorig.usd.anchors.skin_space`).

    Parameters
    ----------
    asset : usd_autorig.usd.asset.Asset
    landmarks : Landmarks, optional
        File space, anchors into ``Head.faces``.
    layer : MuscleLayer, optional
        The muscle stage's result: its muscles (with the property fits of its scale), skull and
        placement.
    muscles : sequence of Muscle, optional
        Muscles without a layer (e.g. a training set's ground truth): no skull, no property fits.
    recipes : sequence of Recipe
        Expression recipes, in blendshape order.
    predictor : str, optional
        What placed the muscles (default: the layer's ``placement``, else empty).

    Returns
    -------
    dict
        ``landmarks``, ``muscles``, ``expressions`` (tuples of prim paths) and ``skull`` (a path or None).
    """
    from usd_autorig.muscles.properties import property_fits
    from usd_autorig.usd.asset import apply_rig_api
    from usd_autorig.usd.expressions import author_expressions
    from usd_autorig.usd.landmarks import author_landmarks
    from usd_autorig.usd.muscles import author_muscles, author_skull

    stage, rig_path = asset.stage, asset.rig_path
    space = skin_space(asset)
    lm_paths = () if landmarks is None else author_landmarks(landmarks, stage, rig_path, space)
    muscles = tuple(layer.muscles if layer is not None else muscles or ())
    muscle_paths = ()
    if muscles:
        local = [replace(m, insertion_face=int(space.faces([m.insertion_face])[0])) for m in muscles]
        fits = None if layer is None else property_fits(units_per_mm=layer.units_per_mm)
        muscle_paths = tuple(author_muscles(stage, rig_path.AppendChild("Muscles"), local, space.file_to_local, fits=fits))
    skull_path = None
    if layer is not None:
        skull = layer.skull
        if skull.skin_vertex is not None:
            skull = replace(skull, skin_vertex=space.vertices(skull.skin_vertex))
        skull_path = author_skull(stage, rig_path.AppendChild("Skull"), skull, space.file_to_local)
    expr_paths = tuple(author_expressions(stage, rig_path.AppendChild("Expressions"), recipes)) if recipes else ()
    if predictor is None:
        predictor = "" if layer is None else layer.placement
    apply_rig_api(asset, landmarks=lm_paths, muscles=muscle_paths, skull=skull_path, expressions=expr_paths,
                  predictor=predictor)
    return {"landmarks": tuple(lm_paths), "muscles": muscle_paths, "skull": skull_path, "expressions": expr_paths}


def write_rig(head, output, *, landmarks: Landmarks | None = None, layer: MuscleLayer | None = None,
              overlay=None) -> list:
    """Write ``head`` with its rig prims (:func:`author_rig`) as a USD component asset, atomically,
    with an overlay PNG of the muscles when asked.

    Parameters
    ----------
    head : Head
    output : str or Path
        ``.usda``, ``.usdc``, ``.usd`` or ``.usdz``.
    landmarks : Landmarks, optional
    layer : MuscleLayer, optional
    overlay : str or Path, optional
        Also draw the muscle layer on a render into this PNG.

    Returns
    -------
    list of Path
        The files written.
    """
    from usd_autorig.io.atomic import check_writable
    from usd_autorig.usd.asset import create_asset, save_asset

    if overlay is not None:
        check_writable(overlay)
    asset = create_asset(head, output)
    author_rig(asset, landmarks, layer)
    extra = {}
    if overlay is not None and layer is not None:
        from usd_autorig.muscles.overlay import draw_muscles

        img = draw_muscles(head.vertices, head.faces[head.face_mesh == layer.skin_mesh], layer.muscles, layer.skull,
                           title=f"{Path(head.path).name}: {layer.placement}")
        buf = io.BytesIO()
        img.save(buf, format="PNG")
        extra[str(overlay)] = buf.getvalue()
    return save_asset(asset, output, extra=extra)


@dataclass(frozen=True, slots=True, eq=False)
class Rig:
    """A rig read back from USD (:func:`read_rig`).

    Positions are in the stage's world space (or, read with ``local=True``, as the prims store them:
    the local space of the rig prim). Anchors index the triangles of :attr:`faces` (the rig's skin
    meshes in ``autorig:skin`` order, each fan-triangulated), or for the skull its own triangles.

    Attributes
    ----------
    path : str
        The stage's root layer.
    prim_path : str
        The prim with ``AutorigRigAPI``.
    skin_paths : tuple of str
        Its ``autorig:skin`` meshes (the prim itself when it lists none).
    points : (n, 3) float64
        The skin meshes' points, meshes in order.
    faces : (m, 3) int64
        Their fan triangles, indexing ``points``.
    point_counts : tuple of int
        Points of each skin mesh.
    mesh_to_world : tuple of (4, 4) float64
        Each skin mesh's local-to-world transform (USD's row-vector convention).
    landmarks : Landmarks or None
        The ``gao37`` prim's names, points, anchors and confidences (empty when there is none) and the
        ``mediapipe478`` prim's as ``dense``; None without landmark prims (those of ``autorig:landmarks``,
        else every ``AutorigLandmarks`` prim of the stage).
    muscles : tuple of Muscle
        In ``autorig:muscles`` order.
    skull : Skull or None
    expressions : tuple of Recipe
        In ``autorig:expressions`` order.
    predictor : str
        ``autorig:predictor``.
    """

    path: str
    prim_path: str
    skin_paths: tuple[str, ...]
    points: NDArray[np.float64]
    faces: NDArray[np.int64]
    point_counts: tuple[int, ...]
    mesh_to_world: tuple[NDArray[np.float64], ...]
    landmarks: Landmarks | None
    muscles: tuple[Muscle, ...]
    skull: Skull | None
    expressions: tuple[Recipe, ...]
    predictor: str = ""


def find_rig_prim(stage):
    """The first prim with ``AutorigRigAPI`` of a stage, in traversal order; None without one."""
    for prim in stage.Traverse():
        if prim.HasAPI(schema.RIG_API):
            return prim
    return None


def _targets(prim, name: str) -> list:
    rel = prim.GetRelationship(name)
    return list(rel.GetTargets()) if rel else []


def _mesh(prim) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Points (local), fan triangles and the row-vector local-to-world matrix of a Mesh prim."""
    from pxr import Usd, UsdGeom

    from usd_autorig.geometry.polygons import fan_triangles

    mesh = UsdGeom.Mesh(prim)
    pts = np.asarray(mesh.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    xf = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), dtype=np.float64)
    corners, _ = fan_triangles(counts, idx)
    return pts, idx[corners].reshape(-1, 3), xf


def _landmarks(stage, prims, to_world, path: str) -> Landmarks | None:
    sets = {}
    for prim in prims:
        if not prim or prim.GetTypeName() != schema.LANDMARKS:
            continue
        names = tuple(str(n) for n in (prim.GetAttribute("names").Get() or []))
        pts = prim.GetAttribute("points").Get()
        pts = to_world(np.asarray(pts, dtype=np.float64).reshape(-1, 3) if pts is not None else np.zeros((0, 3)))
        if len(names) != len(pts):
            raise InputError(f"{path}: landmarks {prim.GetPath()} have {len(names)} names but {len(pts)} points")

        def per_point(attr, dtype, width=None):
            v = prim.GetAttribute(attr).Get()
            if v is None or len(v) != len(pts):
                return None
            a = np.asarray(v, dtype=dtype)
            return a.reshape(-1, width) if width else a

        conf = per_point("confidences", np.float64)
        sets[str(prim.GetAttribute("scheme").Get())] = (
            names, pts, per_point("faceIndices", np.int64), per_point("barycentrics", np.float64, 3),
            np.ones(len(pts)) if conf is None else conf, str(prim.GetAttribute("detector").Get() or ""))
    if not sets:
        return None
    names, pts, faces, bary, conf, detector = sets.get("gao37", ((), np.zeros((0, 3)), None, None, None, ""))
    dense = sets.get("mediapipe478")
    return Landmarks(path=path, names=names, points=pts, face_index=faces, barycentric=bary, confidence=conf,
                     dense=None if dense is None else dense[1], dense_face_index=None if dense is None else dense[2],
                     dense_barycentric=None if dense is None else dense[3],
                     dense_confidence=None if dense is None else dense[4],
                     detector=detector or ("" if dense is None else dense[5]))


def read_rig(stage, prim=None, *, local: bool = False) -> Rig:
    """Read the rig of a stage back: skin geometry, landmarks, muscles, skull and expressions.

    Parameters
    ----------
    stage : pxr.Usd.Stage
    prim : pxr.Usd.Prim, optional
        The prim with ``AutorigRigAPI`` (default :func:`find_rig_prim`).
    local : bool
        Leave landmarks, muscles and skull as the prims store them (the rig prim's local space)
        instead of moving them to world space; the skin points stay in world space.

    Raises
    ------
    InputError
        No prim with ``AutorigRigAPI``, or landmark prims whose names and points disagree.
    """
    from usd_autorig.usd.expressions import read_expressions
    from usd_autorig.usd.muscles import read_muscles, read_skull

    path = str(stage.GetRootLayer().identifier)
    prim = find_rig_prim(stage) if prim is None else prim
    if prim is None:
        raise InputError(f"{path}: no prim with {schema.RIG_API} (not a rigged head)")
    skin_paths = _targets(prim, "autorig:skin")
    skin_prims = [stage.GetPrimAtPath(p) for p in skin_paths] or [prim]
    verts, faces, xforms, counts = [], [], [], []
    offset = 0
    for p in skin_prims:
        pts, tri, xf = _mesh(p)
        verts.append(pts @ xf[:3, :3] + xf[3, :3])
        faces.append(tri + offset)
        xforms.append(xf)
        counts.append(len(pts))
        offset += len(pts)
    rig_xf = xforms[0] if prim in skin_prims else _mesh(prim)[2]
    local_to_file = None if local else rig_xf.T  # USD matrices are row-vector; the readers take column-vector

    def to_world(p):
        return p if local else p @ rig_xf[:3, :3] + rig_xf[3, :3]

    muscles = tuple(read_muscles(prim, local_to_file)) if prim.GetRelationship("autorig:muscles") else ()
    skull = None
    for sp in _targets(prim, "autorig:skull"):
        skull = read_skull(stage.GetPrimAtPath(sp), local_to_file)
    recipes = []
    for ep in _targets(prim, "autorig:expressions"):
        recipes += read_expressions(stage.GetPrimAtPath(ep))
    lm_prims = [stage.GetPrimAtPath(t) for t in _targets(prim, "autorig:landmarks")] or \
        [p for p in stage.Traverse() if p.GetTypeName() == schema.LANDMARKS]
    predictor = prim.GetAttribute("autorig:predictor")
    return Rig(
        path=path, prim_path=str(prim.GetPath()), skin_paths=tuple(str(p.GetPath()) for p in skin_prims),
        points=np.concatenate(verts), faces=np.concatenate(faces).astype(np.int64), point_counts=tuple(counts),
        mesh_to_world=tuple(xforms), landmarks=_landmarks(stage, lm_prims, to_world, path), muscles=muscles,
        skull=skull, expressions=tuple(recipes), predictor=str(predictor.Get() or "") if predictor else "",
    )
