"""``usdautorig dataset ict|makehuman --seeds A:B -o DIR``: write a training set of rigged heads."""

from __future__ import annotations

import json
import sys

from usd_autorig.cli.seeds import parse_seed_range

NAME = "dataset"
#: needs the ``train`` extra
EXTRA = "train"
HELP = "write a training set (one rigged .usda per head) from the shared ICT-FaceKit or MakeHuman head generators"


def add_arguments(parser) -> None:
    parser.add_argument("source", choices=("ict", "makehuman"), help="which head generator")
    parser.add_argument("--seeds", required=True, help="A:B, seeds A (inclusive) to B (exclusive), e.g. 0:50")
    parser.add_argument("-o", "--output", required=True, help="dataset folder (created; heads of the same names replaced)")
    parser.add_argument("--shared", help="the shared folder holding data/ and tools/ (default: found from ../shared)")
    parser.add_argument("--cache", help="landmark cache folder (default DIR/.landmark_cache)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


def run(args) -> int:
    from usd_autorig.training.dataset import build_dataset

    meta = build_dataset(args.source, parse_seed_range(args.seeds), args.output, shared=args.shared, cache=args.cache)
    summary = {"output": args.output, "heads": len(meta["heads"]), "seconds": meta["seconds"]}
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    else:
        sys.stdout.write(f"{args.output}: {summary['heads']} heads in {sum(summary['seconds'].values()):.1f} s\n")
    return 0
