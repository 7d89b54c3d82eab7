"""``usdautorig muscles INPUT -o RIG.usda [--overlay OUT.png] [--predictor PATH|default] [--landmarks JSON]``."""

from __future__ import annotations

import json
import logging
import sys
import time

from usd_autorig.cli.inputs import add_input_arguments

NAME = "muscles"
HELP = "landmarks, muscles, skull and sphincters of a head, written as Autorig prims on a USD asset"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("input", help="head file (OBJ, PLY, glTF/GLB, USD)")
    parser.add_argument("-o", "--output", required=True, help="output .usda, .usdc, .usd or .usdz")
    add_input_arguments(parser)
    parser.add_argument("--overlay", help="also draw the muscles and skull outline on a render into this PNG")
    parser.add_argument("--predictor", help="a trained predictor (.npz from `usdautorig train`), 'default' (the packaged "
                        "one, also used when this is omitted and it is installed) or 'none' (place muscles from "
                        "MediaPipe anchors)")
    parser.add_argument("--landmarks", help="reuse landmarks from `usdautorig landmarks -o OUT.json` instead of detecting them")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


def load_predictor(spec):
    """A saved predictor (inference only, no scikit-learn) from a path or ``"default"`` (the shipped one)."""
    from usd_autorig.muscles.predictor import default_predictor_path, read_predictor

    return read_predictor(default_predictor_path() if spec == "default" else spec)


def run(args) -> int:
    from usd_autorig.io.atomic import check_writable
    from usd_autorig.io.confine import check_outputs
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.export import read_landmarks_json
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.muscles.skull import skull_quality
    from usd_autorig.usd.rig import write_rig

    check_outputs([args.output, args.overlay], [args.input])
    check_writable(args.output)
    if args.overlay:
        check_writable(args.overlay)
    t0 = time.perf_counter()
    head = load(args.input, strict=args.strict, max_triangles=args.max_triangles)
    check_outputs([args.output, args.overlay], head.files)
    if args.predictor == "none":
        predictor = None
    elif args.predictor:
        predictor = load_predictor(args.predictor)
    else:
        from usd_autorig.errors import InputError

        try:
            predictor = load_predictor("default")
        except InputError as error:
            log.warning("warning: %s; muscles placed from MediaPipe anchors", error)
            predictor = None
    t1 = time.perf_counter()
    if args.landmarks:
        landmarks = read_landmarks_json(args.landmarks)
    else:
        from usd_autorig.landmarks.stage import detect_landmarks

        landmarks = detect_landmarks(head)
    layer = build_muscles(head, landmarks, predictor)
    t2 = time.perf_counter()
    written = write_rig(head, args.output, landmarks=landmarks, layer=layer, overlay=args.overlay)
    t3 = time.perf_counter()
    q = skull_quality(layer.skull, head.vertices, head.faces[head.face_mesh == layer.skin_mesh])
    summary = {
        "input": str(args.input), "output": [str(p) for p in written], "placement": layer.placement,
        "muscles": [m.name for m in layer.muscles], "units_per_mm": layer.units_per_mm,
        "skull": {**q.as_dict(), "points": int(len(layer.skull.vertices)), "triangles": int(len(layer.skull.faces))},
        "seconds": {"load": round(t1 - t0, 3), "muscles": round(t2 - t1, 3), "write": round(t3 - t2, 3)},
    }
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=1, default=float) + "\n")
    else:
        sys.stdout.write(f"{len(layer.muscles)} muscles ({layer.placement}), skull {len(layer.skull.vertices)} points, "
              f"min thickness {q.min_thickness_mm:.1f} mm, {q.self_intersections} self-intersections -> "
              + ", ".join(str(p) for p in written) + "\n")
    return 0
