"""``usdautorig info INPUT [--json]``: what a head file holds."""

from __future__ import annotations

import json
import sys

from usd_autorig.cli.inputs import add_input_arguments

NAME = "info"
HELP = "describe a head file: meshes, faces by arity, UVs, textures, colours, units, bounds, topology"


def add_arguments(parser) -> None:
    parser.add_argument("input", help="OBJ, PLY, glTF/GLB or USD/USDA/USDC/USDZ file")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_input_arguments(parser)


def _fmt_bool(value) -> str:
    return "yes" if value else "no"


def _table(info: dict) -> str:
    units = info["units"]
    mpu = units["meters_per_unit"]
    lines = [
        f"file      {info['file']}",
        f"format    {info['format']}",
        f"units     {'unknown' if mpu is None else f'{mpu:g} m per unit'}; up axis {units['up_axis'] or 'unknown'}",
        "bounds    min " + " ".join(f"{v:.4g}" for v in info["bounds"]["min"])
        + "   max " + " ".join(f"{v:.4g}" for v in info["bounds"]["max"])
        + "   size " + " ".join(f"{v:.4g}" for v in info["bounds"]["size"]),
    ]
    t = info["totals"]
    lines.append(
        f"totals    {t['meshes']} meshes, {t['points']} points, {t['faces']} faces ({t['triangles']} triangles), "
        f"{t['components']} components, {t['boundary_edges']} boundary edges, "
        f"{t['non_manifold_edges']} non-manifold edges, watertight {_fmt_bool(t['watertight'])}, "
        f"{t['degenerate_faces']} degenerate faces"
    )
    header = ("mesh", "points", "faces", "by arity", "uvs", "texture", "colors", "components", "boundary",
              "non-manif.", "watertight", "degenerate")
    rows = []
    for m in info["meshes"]:
        tex = m["texture"]
        tex_text = "-" if tex is None else (f"{tex['size'][0]}x{tex['size'][1]}" if tex["loaded"] else "missing")
        rows.append((
            m["name"], str(m["points"]), str(m["faces"]),
            " ".join(f"{k}:{v}" for k, v in m["faces_by_arity"].items()),
            "-" if m["uvs"] is None else str(m["uvs"]), tex_text, _fmt_bool(m["vertex_colors"]),
            str(m["components"]), str(m["boundary_edges"]), str(m["non_manifold_edges"]),
            _fmt_bool(m["watertight"]), str(m["degenerate_faces"]),
        ))
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    lines.append("")
    lines.append("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    lines.extend("  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows)
    for w in info["warnings"]:
        lines.append(f"warning   {w}")
    return "\n".join(lines)


def run(args) -> int:
    from usd_autorig.io.describe import describe_head
    from usd_autorig.io.load import load

    info = describe_head(load(args.input, strict=args.strict, max_triangles=args.max_triangles))
    if args.json:
        sys.stdout.write(json.dumps(info, indent=2, sort_keys=True) + "\n")
    else:
        sys.stdout.write(_table(info) + "\n")
    return 0
