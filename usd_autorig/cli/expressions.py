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


def _controls(rig):
    """The face controls of a rig read back: from its MediaPipe points, else its 37 landmarks, else its muscles."""
    from usd_autorig.errors import InputError
    from usd_autorig.expressions.controls import controls_from_gao37, controls_from_mediapipe, controls_from_muscles

    lm = rig.landmarks
    if lm is not None and lm.dense is not None and len(lm.dense) >= 468:  # the denser set wins
        return controls_from_mediapipe(lm.dense)
    if lm is not None and len(lm.points) == 37:
        try:
            return controls_from_gao37(list(lm.names), lm.points)
        except ValueError as error:
            log.warning("warning: %s: gao37 landmarks: %s", rig.path, error)
    if rig.muscles:
        try:
            controls = controls_from_muscles(list(rig.muscles))
        except ValueError as error:
            raise InputError(f"{rig.path}: no usable landmarks (AutorigLandmarks gao37 or mediapipe478) and {error}") from error
        log.info("no usable landmarks: face controls read off the muscles")
        return controls
    raise InputError(f"{rig.path}: the rig has no usable landmarks (AutorigLandmarks gao37 or mediapipe478)")


def run(args) -> int:
    import numpy as np
    from pxr import Sdf, Usd, Vt

    import usd_autorig  # noqa: F401  (registers the schema)
    from usd_autorig.errors import InputError
    from usd_autorig.expressions.recipes import library
    from usd_autorig.io.atomic import check_writable, staged_many
    from usd_autorig.simulation.model import simulate_expressions
    from usd_autorig.usd.expressions import author_expressions
    from usd_autorig.usd.rig import find_rig_prim, read_rig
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
    rig_prim = find_rig_prim(stage)
    if rig_prim is None:
        raise InputError(f"{src}: no Mesh with {RIG_API} (write the rig with 'usdautorig muscles' first)")
    rig = read_rig(stage, rig_prim)
    controls = _controls(rig)
    v, f, muscles = rig.points, rig.faces, list(rig.muscles)
    recipes = list(rig.expressions) or library([m.name for m in muscles])
    shapes, report = simulate_expressions(v, f, muscles, rig.skull, controls, recipes)
    log.info("solved %d shapes: factorisation %.2fs, solves %.2fs", len(shapes), report.factor_seconds,
             report.solve_seconds)

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(stage.GetRootLayer())
    out_stage = Usd.Stage.Open(layer)
    scope = rig_prim.GetPath().AppendChild("Expressions")
    if out_stage.GetPrimAtPath(scope):
        out_stage.RemovePrim(scope)
    prims = author_expressions(out_stage, str(scope), recipes)
    starts = np.cumsum([0, *rig.point_counts])
    for prim, r in zip(prims, recipes):
        d = shapes[r.name]
        local = np.empty_like(d)
        for k, xf in enumerate(rig.mesh_to_world):
            lin = np.linalg.inv(xf[:3, :3])
            local[starts[k] : starts[k + 1]] = d[starts[k] : starts[k + 1]] @ lin
        moved = np.flatnonzero(np.abs(local).max(axis=1) > 0)
        prim.CreateAttribute("autorig:pointIndices", Sdf.ValueTypeNames.IntArray, custom=True).Set(
            Vt.IntArray([int(i) for i in moved]))
        prim.CreateAttribute("autorig:offsets", Sdf.ValueTypeNames.Vector3fArray, custom=True).Set(
            Vt.Vec3fArray.FromNumpy(local[moved].astype(np.float32)))
        prim.GetAttribute("support").Set(report.support[r.name])
        prim.GetAttribute("note").Set(report.notes[r.name])
    out_rig = out_stage.GetPrimAtPath(rig_prim.GetPath())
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
