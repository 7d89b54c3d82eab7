"""``usdautorig landmarks INPUT --json OUT.json [--overlay OUT.png] [--usd OUT.usda]``: find the facial landmarks."""

from __future__ import annotations

import io
import json
import logging
import sys
from pathlib import Path

from usd_autorig.cli.inputs import add_input_arguments

NAME = "landmarks"
HELP = "find the 37 paper landmarks and MediaPipe's 478 points on a head (JSON, overlay PNG, USD)"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("input", help="OBJ, PLY, glTF/GLB or USD/USDA/USDC/USDZ head file")
    parser.add_argument("--json", type=Path, help="write the landmarks as JSON (input file coordinates and units)")
    parser.add_argument("--overlay", type=Path, help="write a PNG render of the head with the landmarks and names")
    parser.add_argument("--usd", type=Path, help="write a USD asset (.usda/.usdc/.usdz) with AutorigLandmarks prims")
    parser.add_argument("--no-refine", action="store_true", help="skip the curvature refinement (MediaPipe + ray cast only)")
    parser.add_argument("--iterations", type=int, default=2, help="cap on detect-cast-refine rounds (default 2)")
    parser.add_argument("--no-search", action="store_true",
                        help="only try the file's own frame (+Z forward, or -Y forward for Z-up files)")
    parser.add_argument("--pixels", type=int, default=512, help="side of the frontal render, pixels (default 512)")
    parser.add_argument("--overlay-pixels", type=int, default=1024, help="side of the overlay image (default 1024)")
    parser.add_argument("--no-seconds", action="store_true",
                        help="leave timings out of the JSON (byte-identical output for identical input)")
    add_input_arguments(parser)
    parser.add_argument("--gl", choices=("egl", "osmesa"), default=None, help="OpenGL platform (default: EGL if present)")


def run(args) -> int:
    from usd_autorig.io.atomic import check_writable, staged_many
    from usd_autorig.errors import InputError
    from usd_autorig.landmarks.export import landmarks_json, overlay_image
    from usd_autorig.io.confine import check_outputs
    from usd_autorig.landmarks.character import detect_character_landmarks
    from usd_autorig.io.load import load

    outputs = [p for p in (args.json, args.overlay, args.usd) if p is not None]
    check_outputs(outputs, [args.input])
    for p in outputs:
        check_writable(p)
    if args.usd is not None and args.usd.suffix.lower() not in (".usda", ".usdc", ".usd", ".usdz"):
        from usd_autorig.errors import OutputError

        raise OutputError(f"unsupported output type '{args.usd.suffix}'; use .usda, .usdc, .usd or .usdz", args.usd)
    if args.pixels < 128 or args.iterations < 1:
        raise InputError("--pixels must be at least 128 and --iterations at least 1", args.input)

    head = load(args.input, strict=args.strict, max_triangles=args.max_triangles)
    check_outputs(outputs, head.files)
    lm = detect_character_landmarks(  # a head, or the head of a whole character
        head, refine=not args.no_refine, iterations=args.iterations, search=not args.no_search,
        pixels=args.pixels, platform=args.gl,
    ).landmarks
    payload: dict[Path, bytes] = {}
    if args.json is not None:
        doc = landmarks_json(lm, head)
        if args.no_seconds:
            doc.pop("seconds", None)
        payload[args.json] = (json.dumps(doc, indent=1) + "\n").encode("utf-8")
    if args.overlay is not None:
        buf = io.BytesIO()
        overlay_image(head, lm, pixels=args.overlay_pixels).save(buf, format="PNG")
        payload[args.overlay] = buf.getvalue()
    if args.usd is not None:
        from usd_autorig.usd.asset import create_asset, save_asset
        from usd_autorig.usd.rig import author_rig

        asset = create_asset(head, args.usd)
        author_rig(asset, lm)
        save_asset(asset, args.usd, extra={str(p): data for p, data in payload.items()})
    else:
        items = sorted(payload.items())
        with staged_many([p for p, _ in items]) as temps:
            for tmp, (_, data) in zip(temps, items):
                tmp.write_bytes(data)
    f = lm.frame()
    sys.stdout.write(
        f"{args.input}: 37 landmarks, {int((lm.dense_face_index >= 0).sum())}/478 dense points; "
        f"view {lm.view_method} ({lm.views_tried} views), face score {lm.score:.2f}, "
        f"eye-corner distance {f.scale:.4g}, refinement {lm.refinement_iterations} rounds, "
        f"{lm.seconds.get('total', 0.0):.2f} s\n"
    )
    return 0
