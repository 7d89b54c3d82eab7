"""``usdautorig rig INPUT -o OUT.usda|.usdc|.usdz [--gltf OUT.glb] [--preview SHEET.png] [--hero HERO.png] [--report REPORT.json]``."""

from __future__ import annotations

import json
import sys

NAME = "rig"
HELP = "rig a head end to end (landmarks, muscles, expressions) and bake UsdSkel blendshapes and glTF morph targets"


def add_arguments(parser) -> None:
    parser.add_argument("input", help="OBJ, PLY, glTF/GLB or USD/USDA/USDC/USDZ head")
    parser.add_argument("-o", "--output", required=True, help="the rigged asset: .usda, .usdc or .usdz")
    parser.add_argument("--gltf", help="also write a .glb with morph targets")
    parser.add_argument("--preview", help="also write a contact sheet PNG of every shape, framed on the whole face")
    parser.add_argument("--hero", help="also write a hero sheet PNG: jawOpen, eyeBlink, mouthSmile, browInnerUp, "
                                       "mouthPucker and the six emotions, large")
    parser.add_argument("--report", help="also write the run report as JSON")
    parser.add_argument("--shapes", default="arkit,emotions,muscles",
                        help="groups (arkit, emotions, muscles) and shape names, comma-separated; any alias "
                             "(eyeBlink_L, EyeBlinkLeft, ...) is accepted (default: %(default)s)")
    parser.add_argument("--predictor", help="muscle predictor file from `usdautorig train`, 'default' (the shipped "
                                            "one, also when omitted) or 'none' (muscles from MediaPipe anchors)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON on stdout")


def run(args) -> int:
    from usd_autorig.pipeline import rig

    result = rig(args.input, args.output, gltf=args.gltf, preview=args.preview, hero=args.hero, report=args.report,
                 shapes=args.shapes, predictor=args.predictor, preload=True)
    if args.json:
        sys.stdout.write(json.dumps(result.report, indent=2, sort_keys=True) + "\n")
    else:
        for path in result.files:
            sys.stdout.write(f"{path}\n")
    return 0
