"""
expressions
-----------

``usdautorig expressions RIG.usda [-o OUT.usda] [--preview SHEET.png]``:
solve every expression recipe of a rig and store the shapes.

Input: a rig USD written by ``usdautorig muscles`` — a Mesh with
``AutorigRigAPI`` whose relationships point at its skin meshes, muscles,
skull and landmarks. Recipes: the rig's own ``AutorigExpression`` prims when
it has them (so an edited rig re-bakes), else the shipped library (ARKit 52,
six emotions, one per muscle).

Output (a copy of the input with, under ``<rig mesh>/Expressions``):

* one ``AutorigExpression`` prim per recipe (``autorig:expressions`` of the
  rig lists them in order);
* on each, the solved shape as ``autorig:offsets`` (``vector3f[]``) and
  ``autorig:pointIndices`` (``int[]``): the displacement of every moved
  point, in the **local space** of its skin mesh, points numbered over the
  rig's skin meshes in ``autorig:skin`` order (mesh 0 first); unmoved points
  are left out.

``--preview`` renders a contact sheet of the neutral head and every shape.
The report (stdout) lists whether the lips can part and every shape that
is only approximated or unsupported.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

NAME = "expressions"
HELP = "solve the expression recipes of a rig (ARKit 52, emotions, muscles) and store the shapes"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("rig", help="rig USD written by 'usdautorig muscles'")
    parser.add_argument("-o", "--output", help="output USD (default: RIG_expressions.usda next to the input)")
    parser.add_argument("--preview", help="contact sheet PNG of the neutral head and every shape")
    parser.add_argument("--tile", type=int, default=192, help="contact sheet tile size in pixels (default 192)")


def _mesh_arrays(prim):
    import numpy as np
    from pxr import Usd, UsdGeom

    mesh = UsdGeom.Mesh(prim)
    pts = np.asarray(mesh.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    xf = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), dtype=np.float64)
    tris = []
    start = 0
    for k in counts:
        c = idx[start : start + k]
        for j in range(1, k - 1):
            tris.append((c[0], c[j], c[j + 1]))
        start += k
    return pts, np.asarray(tris, np.int64).reshape(-1, 3), xf


def _read_rig(stage, rig_prim):
    """Skin (file space), muscles, skull and controls of a rig prim."""
    import numpy as np

    from usd_autorig.errors import InputError
    from usd_autorig.expressions.controls import controls_from_gao37, controls_from_mediapipe, controls_from_muscles
    from usd_autorig.usd.muscles import read_muscles, read_skull

    path = stage.GetRootLayer().identifier
    rel = rig_prim.GetRelationship("autorig:skin")
    skin_paths = rel.GetTargets() if rel else []
    skin_prims = [stage.GetPrimAtPath(p) for p in skin_paths] or [rig_prim]
    verts, faces, xforms, counts = [], [], [], []
    offset = 0
    for p in skin_prims:
        pts, tri, xf = _mesh_arrays(p)
        verts.append(pts @ xf[:3, :3] + xf[3, :3])
        faces.append(tri + offset)
        xforms.append(xf)
        counts.append(len(pts))
        offset += len(pts)
    v = np.concatenate(verts)
    f = np.concatenate(faces)
    rig_xf = xforms[0] if rig_prim in skin_prims else _mesh_arrays(rig_prim)[2]

    def to_file(p):
        p = np.asarray(p, float)
        return p @ rig_xf[:3, :3] + rig_xf[3, :3]

    local_to_file = rig_xf.T  # USD matrices are row-vector; Muscle/Skull readers take column-vector
    muscles = list(read_muscles(rig_prim, local_to_file)) if rig_prim.GetRelationship("autorig:muscles") else []
    skull = None
    skull_rel = rig_prim.GetRelationship("autorig:skull")
    for sp in skull_rel.GetTargets() if skull_rel else []:
        skull = read_skull(stage.GetPrimAtPath(sp), local_to_file)
    lm_rel = rig_prim.GetRelationship("autorig:landmarks")
    controls = None
    for lp in lm_rel.GetTargets() if lm_rel else []:
        lprim = stage.GetPrimAtPath(lp)
        scheme = lprim.GetAttribute("scheme").Get()
        pts = to_file(np.asarray(lprim.GetAttribute("points").Get() or [], float).reshape(-1, 3))
        names = [str(n) for n in (lprim.GetAttribute("names").Get() or [])]
        if scheme == "mediapipe478" and len(pts) >= 468:  # the denser set wins
            controls = controls_from_mediapipe(pts)
            break
        if scheme == "gao37" and len(pts) == 37:
            try:
                controls = controls_from_gao37(names, pts)
            except ValueError as error:
                log.warning("warning: %s: %s", lprim.GetPath(), error)
    if controls is None and muscles:
        try:
            controls = controls_from_muscles(muscles)
            log.info("no usable landmarks: face controls read off the muscles")
        except ValueError as error:
            raise InputError(f"{path}: no usable landmarks (AutorigLandmarks gao37 or mediapipe478) and {error}") from error
    if controls is None:
        raise InputError(f"{path}: the rig has no usable landmarks (AutorigLandmarks gao37 or mediapipe478)")
    return v, f, muscles, skull, controls, skin_prims, xforms, counts


def run(args) -> int:
    import numpy as np
    from pxr import Sdf, Usd, Vt

    import usd_autorig  # noqa: F401  (registers the schema)
    from usd_autorig.errors import InputError
    from usd_autorig.expressions.recipes import library
    from usd_autorig.io.atomic import check_writable, staged_many
    from usd_autorig.simulation.model import simulate_expressions
    from usd_autorig.usd.expressions import author_expressions, read_expressions
    from usd_autorig.usd.schema import RIG_API

    src = Path(args.rig)
    if not src.is_file():
        raise InputError(f"{src}: no such file")
    out = Path(args.output) if args.output else src.with_name(src.stem + "_expressions.usda")
    from usd_autorig.io.confine import check_outputs

    check_outputs([out, args.preview], [src])
    check_writable(out)
    if args.preview:
        check_writable(args.preview)
    try:
        stage = Usd.Stage.Open(str(src))
    except Exception as error:  # pxr raises Tf errors of several types
        raise InputError(f"{src}: not a readable USD stage ({error})") from error
    rigs = [p for p in stage.Traverse() if RIG_API in p.GetAppliedSchemas()]
    if not rigs:
        raise InputError(f"{src}: no Mesh with {RIG_API} (write the rig with 'usdautorig muscles' first)")
    rig = rigs[0]
    v, f, muscles, skull, controls, skin_prims, xforms, counts = _read_rig(stage, rig)
    exp_rel = rig.GetRelationship("autorig:expressions")
    recipes = []
    for p in exp_rel.GetTargets() if exp_rel else []:
        recipes += read_expressions(stage.GetPrimAtPath(p))
    if not recipes:
        recipes = library([m.name for m in muscles])
    shapes, report = simulate_expressions(v, f, muscles, skull, controls, recipes)
    log.info("solved %d shapes: factorisation %.2fs, solves %.2fs", len(shapes), report.factor_seconds,
             report.solve_seconds)

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(stage.GetRootLayer())
    out_stage = Usd.Stage.Open(layer)
    scope = rig.GetPath().AppendChild("Expressions")
    if out_stage.GetPrimAtPath(scope):
        out_stage.RemovePrim(scope)
    prims = author_expressions(out_stage, str(scope), recipes)
    starts = np.cumsum([0] + counts)
    for prim, r in zip(prims, recipes):
        d = shapes[r.name]
        local = np.empty_like(d)
        for k, xf in enumerate(xforms):
            lin = np.linalg.inv(xf[:3, :3])
            local[starts[k] : starts[k + 1]] = d[starts[k] : starts[k + 1]] @ lin
        moved = np.flatnonzero(np.abs(local).max(axis=1) > 0)
        prim.CreateAttribute("autorig:pointIndices", Sdf.ValueTypeNames.IntArray, custom=True).Set(
            Vt.IntArray([int(i) for i in moved]))
        prim.CreateAttribute("autorig:offsets", Sdf.ValueTypeNames.Vector3fArray, custom=True).Set(
            Vt.Vec3fArray.FromNumpy(local[moved].astype(np.float32)))
        prim.GetAttribute("support").Set(report.support[r.name])
        prim.GetAttribute("note").Set(report.notes[r.name])
    out_rig = out_stage.GetPrimAtPath(rig.GetPath())
    out_rig.CreateRelationship("autorig:expressions", custom=False).SetTargets([p.GetPath() for p in prims])
    sheet = None
    if args.preview:
        from usd_autorig.render.contact_sheet import render_contact_sheet

        labels = {n: s for n, s in report.support.items() if s != "full"}
        sheet = render_contact_sheet(v, f, shapes, centre=controls.centre, up=controls.up, forward=controls.forward,
                                     face_size=controls.face_size, tile=args.tile, labels=labels,
                                     over={r.name: r.corrective_of for r in recipes if r.corrective_of})
    with staged_many([out, args.preview]) as (tmp_out, tmp_png):
        out_stage.GetRootLayer().Export(str(tmp_out))
        if sheet is not None:
            from PIL import Image

            Image.fromarray(sheet).save(tmp_png, format="PNG")
    sys.stdout.write(f"{out}: {len(prims)} expressions ({report.region_vertices} skin vertices simulated)\n")
    lips = ("separate surfaces (they part)" if report.lips_separate
            else "fused in the input mesh (cannot part; the mouth only stretches)")
    sys.stdout.write(f"lips: {lips}\n")
    for n in sorted(report.support):
        if report.support[n] != "full":
            sys.stdout.write(f"  {n}: {report.support[n]} - {report.notes[n]}\n")
    return 0
