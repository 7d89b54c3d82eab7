"""``usdautorig rig INPUT -o OUT.usdc|.usda|.usdz [--gltf OUT.glb] [--preview SHEET.png] [--hero HERO.png]
[--report REPORT.json] [--view VIEW.html] [--profile full|arkit|game] [--jaw blendshape|joint] [--no-mouth-bag]``."""

from __future__ import annotations

import json
import sys

from usd_autorig.cli.inputs import add_input_arguments

NAME = "rig"
HELP = "rig a head end to end (landmarks, muscles, expressions) and bake UsdSkel blendshapes and glTF morph targets"


def add_arguments(parser) -> None:
    parser.add_argument("input", help="OBJ, PLY, glTF/GLB or USD/USDA/USDC/USDZ head")
    parser.add_argument("-o", "--output", required=True,
                        help="the rigged asset; the extension decides the format: .usdc (binary, the usual choice), "
                             ".usda (text) or .usdz (package)")
    parser.add_argument("--gltf", help="also write a .glb with morph targets")
    parser.add_argument("--preview", help="also write a contact sheet PNG of every shape, framed on the whole face")
    parser.add_argument("--hero", help="also write a hero sheet PNG: jawOpen, eyeBlink, mouthSmile, browInnerUp, "
                                       "mouthPucker and the six emotions, large")
    parser.add_argument("--report", help="also write the run report as JSON")
    parser.add_argument("--view", help="also write a self-contained HTML viewer of the rig (see `usdautorig view`)")
    parser.add_argument("--shapes", default="arkit,emotions,muscles",
                        help="groups (arkit, emotions, muscles) and shape names, comma-separated; any alias "
                             "(eyeBlink_L, EyeBlinkLeft, ...) is accepted (default: %(default)s)")
    parser.add_argument("--predictor", help="muscle predictor file from `usdautorig train`, 'default' (the shipped "
                                            "one, also when omitted) or 'none' (muscles from MediaPipe anchors)")
    parser.add_argument("--profile", default="full", choices=("full", "arkit", "game"),
                        help="full: every Autorig prim in the asset; arkit: a .usdz for AR Quick Look (passes the "
                             "ARKit compliance checker; the rig prims go to a sidecar layer beside it); game: shapes, "
                             "skeleton and clip only (default: %(default)s)")
    parser.add_argument("--jaw", default="blendshape", choices=("blendshape", "joint"),
                        help="blendshape: the jaw shapes carry the whole jaw motion and the jaw joint binds nothing; "
                             "joint: the jaw joint skins the chin with the solver's jaw weights and the jaw shapes "
                             "are baked on top of the skinned pose (default: %(default)s)")
    parser.add_argument("--no-mouth-bag", action="store_true",
                        help="do not add the dark mouth bag behind the lips of a head without a mouth interior")
    parser.add_argument("--units", choices=["m", "dm", "cm", "mm", "in", "ft"],
                        help="the input's unit when the file does not say (OBJ, PLY); default: guessed from the "
                             "face, with a warning")
    parser.add_argument("--json", action="store_true",
                        help="print the report as JSON on stdout (on failure: ok, error, exit_code, stage)")
    add_input_arguments(parser)


def run(args) -> int:
    from usd_autorig.pipeline import rig

    result = rig(args.input, args.output, gltf=args.gltf, preview=args.preview, hero=args.hero, report=args.report,
                 shapes=args.shapes, predictor=args.predictor, preload=True, profile=args.profile, jaw=args.jaw,
                 mouth_bag=not args.no_mouth_bag, view=args.view, strict=args.strict,
                 max_triangles=args.max_triangles, units=args.units)
    if args.json:
        sys.stdout.write(json.dumps(result.report, indent=2, sort_keys=True) + "\n")
    else:
        for path in result.files:
            sys.stdout.write(f"{path}\n")
    return 0
