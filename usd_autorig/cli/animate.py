"""``usdautorig animate RIG.usdc TAKE -o ANIM.usdc [--gltf ANIM.glb] [--fps N] [--neutral-frame F]``."""

from __future__ import annotations

import json
import sys

NAME = "animate"
HELP = "turn a performance (Live Link Face CSV, per-frame JSON weights, or a video) into an animation of the rig"


def add_arguments(parser) -> None:
    parser.add_argument("rig", help="the rig from `usdautorig rig` (.usda, .usdc)")
    parser.add_argument("take", help="Live Link Face .csv, per-frame weights .json, a video (.mp4, .mov, .webm, ...) "
                                     "or a folder of images")
    parser.add_argument("-o", "--output", required=True, help="the animation: .usda or .usdc (sublayers the rig)")
    parser.add_argument("--gltf", help="also write a .glb of the rig with the performance clip")
    parser.add_argument("--fps", type=float, help="the take's frame rate (default: what the take says)")
    parser.add_argument("--neutral-frame", type=int, help="the take's frame (0-based) showing the neutral face; "
                                                          "default for videos: the first frames")
    smooth = parser.add_mutually_exclusive_group()
    smooth.add_argument("--smooth", dest="smooth", action="store_true", default=None,
                        help="one-euro smoothing (the default for videos)")
    smooth.add_argument("--no-smooth", dest="smooth", action="store_false", help="no smoothing")
    parser.add_argument("--json", action="store_true", help="print a summary as JSON on stdout")


def run(args) -> int:
    from usd_autorig.performance.animate import animate

    result = animate(args.rig, args.take, args.output, gltf=args.gltf, fps=args.fps,
                     neutral_frame=args.neutral_frame, smooth=args.smooth)
    if args.json:
        anim = result.animation
        summary = {"files": [str(p) for p in result.files], "frames": anim.n_frames, "fps": anim.fps,
                   "start": anim.start, "shapes": list(anim.names), "joints": list(anim.rotations),
                   "ignored": list(anim.ignored), "seconds": result.seconds}
        sys.stdout.write(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    else:
        for path in result.files:
            sys.stdout.write(f"{path}\n")
    return 0
