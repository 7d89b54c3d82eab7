"""
muscles.py
----------

Write and read the rig's muscle prims (``AutorigLinearMuscle``,
``AutorigSheetMuscle``, ``AutorigSphincterMuscle``) and skull prim
(``AutorigSkull``) following ``schemas/schema.usda``: points in the head
mesh's local space and units.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from usd_autorig.muscles.model import Muscle, Skull
from usd_autorig.usd import schema

__all__ = ["author_muscles", "read_muscles", "author_skull", "read_skull", "KIND_TO_TYPE", "TYPE_TO_KIND"]

KIND_TO_TYPE = {"linear": schema.LINEAR_MUSCLE, "sheet": schema.SHEET_MUSCLE, "sphincter": schema.SPHINCTER_MUSCLE}
TYPE_TO_KIND = {v: k for k, v in KIND_TO_TYPE.items()}


def _similarity(matrix) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """(4x4, linear 3x3, uniform length scale) of a column-vector transform."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"transform must be 4x4, got {m.shape}")
    lin = m[:3, :3]
    scale = float(abs(np.linalg.det(lin)) ** (1.0 / 3.0))
    return m, lin, scale


def _pt(m, p) -> tuple[float, float, float]:
    q = m[:3, :3] @ np.asarray(p, dtype=np.float64) + m[:3, 3]
    return tuple(float(x) for x in q)


def _vec(lin, v) -> tuple[float, float, float]:
    q = lin @ np.asarray(v, dtype=np.float64)
    q = q / np.linalg.norm(q)
    return tuple(float(x) for x in q)


def author_muscles(stage, path, muscles, file_to_local, *, fits: dict | None = None) -> list:
    """Define one muscle prim per muscle under ``path`` (a Scope is defined there if missing).

    Parameters
    ----------
    stage : pxr.Usd.Stage
    path : str or pxr.Sdf.Path
        Parent prim path, e.g. ``/Head/Rig/Muscles``.
    muscles : sequence of Muscle
        File space.
    file_to_local : (4, 4) float
        File space -> the head mesh's local space (e.g. ``Asset.file_to_local()``); lengths
        are scaled by its uniform scale, axes by its linear part.
    fits : dict, optional
        ``{muscle name: {"start_radius": (alpha, beta), ...}}`` regression of each property on
        muscle length (alpha in file units), written to the ``*Fit`` attributes.

    Returns
    -------
    list of pxr.Sdf.Path
        The muscle prims, in the order given.
    """
    from pxr import Gf, Sdf, UsdGeom, Vt

    m, lin, s = _similarity(file_to_local)
    parent = Sdf.Path(str(path))
    if not stage.GetPrimAtPath(parent):
        UsdGeom.Scope.Define(stage, parent)
    fits = fits or {}
    out = []
    for mu in muscles:
        if mu.kind not in KIND_TO_TYPE:
            raise ValueError(f"muscle {mu.name}: unknown kind {mu.kind!r}")
        prim = stage.DefinePrim(parent.AppendChild(mu.name), KIND_TO_TYPE[mu.kind])
        prim.GetAttribute("side").Set(mu.side)
        prim.GetAttribute("actionUnits").Set(Vt.IntArray([int(a) for a in mu.action_units]))
        prim.GetAttribute("origin").Set(Gf.Vec3f(*_pt(m, mu.origin)))
        prim.GetAttribute("insertion").Set(Gf.Vec3f(*_pt(m, mu.insertion)))
        prim.GetAttribute("insertionFaceIndex").Set(int(mu.insertion_face))
        if mu.insertion_barycentric is not None:
            prim.GetAttribute("insertionBarycentric").Set(Gf.Vec3f(*[float(x) for x in mu.insertion_barycentric]))
        prim.GetAttribute("originFaceIndex").Set(int(mu.origin_face))
        if mu.origin_barycentric is not None:
            prim.GetAttribute("originBarycentric").Set(Gf.Vec3f(*[float(x) for x in mu.origin_barycentric]))
        prim.GetAttribute("contractionLimit").Set(float(mu.contraction_limit))
        fit = fits.get(mu.name, {})
        if mu.kind == "linear":
            prim.GetAttribute("influenceAngle").Set(float(mu.influence_angle))
            prim.GetAttribute("startRadius").Set(float(mu.start_radius * s))
            prim.GetAttribute("falloffRadius").Set(float(mu.falloff_radius * s))
            for attr, key in (("startRadiusFit", "start_radius"), ("falloffRadiusFit", "falloff_radius")):
                if key in fit:
                    prim.GetAttribute(attr).Set(Gf.Vec2f(float(fit[key][0] * s), float(fit[key][1])))
        elif mu.kind == "sheet":
            prim.GetAttribute("zoneLength").Set(float(mu.zone_length * s))
            prim.GetAttribute("zoneWidth").Set(float(mu.zone_width * s))
            prim.GetAttribute("zoneMargin").Set(float(mu.zone_margin * s))
            for attr, key in (("zoneLengthFit", "zone_length"), ("zoneWidthFit", "zone_width")):
                if key in fit:
                    prim.GetAttribute(attr).Set(Gf.Vec2f(float(fit[key][0] * s), float(fit[key][1])))
        else:
            prim.GetAttribute("center").Set(Gf.Vec3f(*_pt(m, mu.center)))
            prim.GetAttribute("majorAxis").Set(Gf.Vec3f(*_vec(lin, mu.major_axis)))
            prim.GetAttribute("minorAxis").Set(Gf.Vec3f(*_vec(lin, mu.minor_axis)))
            prim.GetAttribute("semiAxes").Set(Gf.Vec2f(*[float(x * s) for x in mu.semi_axes]))
            prim.GetAttribute("depth").Set(float(mu.depth * s))
            prim.GetAttribute("influenceScale").Set(float(mu.influence_scale))
            if mu.stiffness is not None:
                prim.GetAttribute("stiffness").Set(Gf.Vec3f(*[float(x) for x in mu.stiffness]))
        out.append(prim.GetPath())
    return out


def _get(prim, name, default=None):
    attr = prim.GetAttribute(name)
    if not attr:
        return default
    v = attr.Get()
    return default if v is None else v


def _read_one(prim, m, lin_unit, s) -> Muscle:
    kind = TYPE_TO_KIND[prim.GetTypeName()]

    def pt(v):
        return m[:3, :3] @ np.asarray(v, dtype=np.float64) + m[:3, 3]

    kw: dict = {}
    bary = _get(prim, "insertionBarycentric")
    obary = _get(prim, "originBarycentric")
    if kind == "linear":
        kw.update(influence_angle=float(_get(prim, "influenceAngle", 35.0)),
                  start_radius=float(_get(prim, "startRadius", 0.0)) * s,
                  falloff_radius=float(_get(prim, "falloffRadius", 0.0)) * s)
    elif kind == "sheet":
        kw.update(zone_length=float(_get(prim, "zoneLength", 0.0)) * s,
                  zone_width=float(_get(prim, "zoneWidth", 0.0)) * s,
                  zone_margin=float(_get(prim, "zoneMargin", 0.0)) * s)
    else:
        def axis(v):
            q = lin_unit @ np.asarray(v, dtype=np.float64)
            return q / np.linalg.norm(q)

        kw.update(center=pt(_get(prim, "center")), major_axis=axis(_get(prim, "majorAxis")),
                  minor_axis=axis(_get(prim, "minorAxis")),
                  semi_axes=np.asarray(_get(prim, "semiAxes"), dtype=np.float64) * s,
                  depth=float(_get(prim, "depth", 0.0)) * s,
                  influence_scale=float(_get(prim, "influenceScale", 1.6)),
                  stiffness=np.asarray(_get(prim, "stiffness"), dtype=np.float64))
    ins_face = int(_get(prim, "insertionFaceIndex", -1))
    org_face = int(_get(prim, "originFaceIndex", -1))
    return Muscle(
        name=prim.GetName(), kind=kind, side=str(_get(prim, "side", "midline")),
        action_units=tuple(int(a) for a in (_get(prim, "actionUnits") or [])),
        origin=pt(_get(prim, "origin")), insertion=pt(_get(prim, "insertion")),
        insertion_face=ins_face,
        insertion_barycentric=np.asarray(bary, dtype=np.float64) if ins_face >= 0 and bary is not None else None,
        contraction_limit=float(_get(prim, "contractionLimit", 0.25)),
        origin_face=org_face,
        origin_barycentric=np.asarray(obary, dtype=np.float64) if org_face >= 0 and obary is not None else None,
        **kw,
    )


def read_muscles(prim, local_to_file=None) -> tuple[Muscle, ...]:
    """Read muscles back as :class:`Muscle` records.

    Parameters
    ----------
    prim : pxr.Usd.Prim
        A muscle prim, a prim with ``AutorigRigAPI`` (its ``autorig:muscles`` targets, in
        order), or any other prim (its muscle descendants, in namespace order).
    local_to_file : (4, 4) float, optional
        The head mesh's local space -> file space (default identity: results stay local).

    Returns
    -------
    tuple of Muscle
    """
    from pxr import Usd

    m, lin, s = _similarity(np.eye(4) if local_to_file is None else local_to_file)
    if prim.GetTypeName() in TYPE_TO_KIND:
        prims = [prim]
    elif prim.HasAPI(schema.RIG_API) if hasattr(prim, "HasAPI") else False:
        stage = prim.GetStage()
        prims = [stage.GetPrimAtPath(p) for p in prim.GetRelationship("autorig:muscles").GetTargets()]
    else:
        prims = [p for p in Usd.PrimRange(prim) if p.GetTypeName() in TYPE_TO_KIND]
    return tuple(_read_one(p, m, lin, s) for p in prims if p and p.GetTypeName() in TYPE_TO_KIND)


def author_skull(stage, path, skull: Skull, file_to_local):
    """Define the ``AutorigSkull`` mesh prim at ``path`` (local space of the head mesh); returns its path."""
    from pxr import Sdf, Vt

    m, _lin, s = _similarity(file_to_local)
    prim = stage.DefinePrim(Sdf.Path(str(path)), schema.SKULL)
    pts = np.asarray(skull.vertices, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]
    prim.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    faces = np.asarray(skull.faces, dtype=np.int32)
    prim.GetAttribute("faceVertexCounts").Set(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    prim.GetAttribute("faceVertexIndices").Set(Vt.IntArray.FromNumpy(faces.ravel()))
    prim.GetAttribute("purpose").Set("guide")
    prim.GetAttribute("fitMethod").Set(skull.method)
    prim.GetAttribute("fitSource").Set(skull.source)
    prim.GetAttribute("tissueDepths").Set(Vt.FloatArray.FromNumpy((np.asarray(skull.tissue_depth) * s).astype(np.float32)))
    if skull.skin_vertex is not None:
        prim.GetAttribute("skinVertexIndices").Set(Vt.IntArray.FromNumpy(np.asarray(skull.skin_vertex, dtype=np.int32)))
    prim.GetAttribute("subdivisionScheme").Set("none")
    return prim.GetPath()


def read_skull(prim, local_to_file=None) -> Skull:
    """Read an ``AutorigSkull`` prim back (file space when ``local_to_file`` is given)."""
    m, _lin, s = _similarity(np.eye(4) if local_to_file is None else local_to_file)
    pts = np.asarray(prim.GetAttribute("points").Get(), dtype=np.float64) @ m[:3, :3].T + m[:3, 3]
    faces = np.asarray(prim.GetAttribute("faceVertexIndices").Get(), dtype=np.int64).reshape(-1, 3)
    skin = prim.GetAttribute("skinVertexIndices").Get()
    return Skull(
        vertices=pts, faces=faces,
        tissue_depth=np.asarray(prim.GetAttribute("tissueDepths").Get(), dtype=np.float64) * s,
        skin_vertex=None if skin is None else np.asarray(skin, dtype=np.int64),
        method=str(prim.GetAttribute("fitMethod").Get()), source=str(prim.GetAttribute("fitSource").Get()),
    )
