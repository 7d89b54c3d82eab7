"""``usdautorig calibrate --ict MODEL.npz -o RECIPES.json [--report FIT.json]``: fit the expression recipes."""

from __future__ import annotations

import json
import sys

from usd_autorig.cli.seeds import SYNTAX, parse_seeds

NAME = "calibrate"
#: needs the ``train`` extra
EXTRA = "train"
HELP = ("fit the ARKit expression recipes to ICT-FaceKit's artist-made shapes and score them on held-out "
        "identities (regenerates usd_autorig/_data/expressions.json)")


def add_arguments(parser) -> None:
    parser.add_argument("--ict", required=True, help="ict_facekit_model.npz (ICT-FaceKit's morphable model)")
    parser.add_argument("-o", "--output", required=True, help="recipes JSON to write")
    parser.add_argument("--report", help="also write the fit report (per shape held-out scores) as JSON")
    parser.add_argument("--muscles", metavar="MODULE:FUNCTION",
                        help="an importable function giving (muscles, controls) for (vertices, faces, "
                             "landmarks68); default: the ICT muscle template")
    parser.add_argument("--train", default="0:100", help=f"training seeds, {SYNTAX} (default %(default)s)")
    parser.add_argument("--test", default="900:910",
                        help="held-out seeds, never used in the fit (default %(default)s)")
    parser.add_argument("--refine", type=int, default=5, help="defect-correction rounds after the linear fit")
    parser.add_argument("--refine-heads", type=int, default=12, help="training heads solved for real in each round")
    parser.add_argument("--json", action="store_true", help="print the fit report as JSON on stdout")


def run(args) -> int:
    from usd_autorig.io.atomic import check_writable, staged_many
    from usd_autorig.io.confine import check_outputs
    from usd_autorig.training.calibrate import calibrate

    train, test = parse_seeds(args.train, "--train"), parse_seeds(args.test, "--test")
    check_outputs([args.output, args.report], [args.ict])
    for path in (args.output, args.report):
        if path is not None:
            check_writable(path)
    recipes, report, summary = calibrate(args.ict, train, test, muscles=args.muscles, refine=args.refine,
                                         refine_heads=args.refine_heads, train_label=args.train,
                                         test_label=args.test)
    with staged_many([args.output, args.report]) as (recipes_tmp, report_tmp):
        recipes_tmp.write_text(recipes, encoding="utf-8")
        if report_tmp is not None:
            report_tmp.write_text(json.dumps(report, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    if args.json:
        sys.stdout.write(json.dumps(report, indent=2, sort_keys=True) + "\n")
        return 0
    for n, s in summary.items():
        sys.stdout.write(f"{n:22s} rel {s['median_relative_error']:.3f} cos {s['median_cosine']:.3f}\n")
    sec = report["seconds"]
    sys.stdout.write(f"median rel {report['median_relative_error']:.3f} cos {report['median_cosine']:.3f}; "
                     f"fit {sec['fit']:.0f}s, evaluation {sec['evaluate']:.0f}s\n")
    return 0
