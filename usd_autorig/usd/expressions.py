"""
expressions.py
--------------

The AutorigExpression prims: expression recipes written to and read back from USD
(``schemas/schema.usda``); the recipes themselves are :mod:`usd_autorig.expressions.recipes`.
"""

from __future__ import annotations

from usd_autorig.expressions.recipes import Recipe

__all__ = ['author_expressions', 'read_expressions']


def author_expressions(stage, path: str, recipes) -> list:
    """Write recipes as ``AutorigExpression`` prims under ``path`` (a Scope is defined there when missing).

    Parameters
    ----------
    stage : Usd.Stage
    path : str
        Parent prim path, e.g. ``"/Head/Rig/Expressions"``.
    recipes : iterable of Recipe

    Returns
    -------
    list of Usd.Prim
        The expression prims, in recipe order.
    """
    from pxr import Sdf, UsdGeom, Vt

    from usd_autorig.usd.schema import EXPRESSION

    parent = stage.GetPrimAtPath(path)
    if not parent:
        parent = UsdGeom.Scope.Define(stage, path).GetPrim()
    prims = []
    for r in recipes:
        name = r.name if Sdf.Path.IsValidIdentifier(r.name) else Sdf.Path.MakeValidIdentifier(r.name)
        prim = stage.DefinePrim(parent.GetPath().AppendChild(name), EXPRESSION)
        prim.GetAttribute("category").Set(r.category)
        prim.GetAttribute("muscles").Set(Vt.TokenArray(list(r.muscles)))
        prim.GetAttribute("activations").Set(Vt.FloatArray([float(a) for a in r.activations]))
        prim.GetAttribute("jawOpen").Set(float(r.jaw_open))
        prim.GetAttribute("jawForward").Set(float(r.jaw_forward))
        prim.GetAttribute("jawSideways").Set(float(r.jaw_sideways))
        for attr, val in (("eyelidUpper", r.eyelid_upper), ("eyelidLower", r.eyelid_lower),
                          ("eyeYaw", r.eye_yaw), ("eyePitch", r.eye_pitch)):
            prim.GetAttribute(attr).Set(tuple(float(x) for x in val))
        prim.GetAttribute("support").Set(r.support)
        prim.GetAttribute("note").Set(r.note)
        if r.corrective_of:
            prim.GetAttribute("correctiveOf").Set(r.corrective_of)
        if r.name != name:
            prim.SetCustomDataByKey("autorig:shapeName", r.name)
        prims.append(prim)
    return prims


def read_expressions(prim) -> list[Recipe]:
    """Recipes from an ``AutorigExpression`` prim, or from every such child of ``prim`` (in child order)."""
    from usd_autorig.usd.schema import EXPRESSION

    if prim.GetTypeName() == EXPRESSION:
        return [_read_one(prim)]
    return [_read_one(c) for c in prim.GetChildren() if c.GetTypeName() == EXPRESSION]


def _read_one(prim) -> Recipe:
    def get(name, default):
        attr = prim.GetAttribute(name)
        val = attr.Get() if attr else None
        return default if val is None else val

    name = prim.GetCustomDataByKey("autorig:shapeName") or prim.GetName()
    muscles = tuple(str(m) for m in get("muscles", []))
    acts = tuple(float(a) for a in get("activations", []))
    return Recipe(
        name=str(name),
        category=str(get("category", "custom")),
        muscles=muscles,
        activations=acts,
        jaw_open=float(get("jawOpen", 0.0)),
        jaw_forward=float(get("jawForward", 0.0)),
        jaw_sideways=float(get("jawSideways", 0.0)),
        eyelid_upper=tuple(float(x) for x in get("eyelidUpper", (0, 0))),
        eyelid_lower=tuple(float(x) for x in get("eyelidLower", (0, 0))),
        eye_yaw=tuple(float(x) for x in get("eyeYaw", (0, 0))),
        eye_pitch=tuple(float(x) for x in get("eyePitch", (0, 0))),
        support=str(get("support", "full")),
        note=str(get("note", "")),
        corrective_of=str(get("correctiveOf", "")),
    )
