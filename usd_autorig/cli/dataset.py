"""``usdautorig dataset ict|makehuman --seeds A:B -o DIR``: write a training set of rigged heads."""

from __future__ import annotations

import json

NAME = "dataset"
HELP = "write a training set (one rigged .usda per head) from the shared ICT-FaceKit or MakeHuman head generators"


def add_arguments(parser) -> None:
    parser.add_argument("source", choices=("ict", "makehuman"), help="which head generator")
    parser.add_argument("--seeds", required=True, help="A:B, seeds A (inclusive) to B (exclusive), e.g. 0:50")
    parser.add_argument("-o", "--output", required=True, help="dataset folder (created; heads of the same names replaced)")
    parser.add_argument("--shared", help="the shared folder holding data/ and tools/ (default: found from ../shared)")
    parser.add_argument("--cache", help="landmark cache folder (default DIR/.landmark_cache)")


def parse_seeds(text: str) -> range:
    from usd_autorig.errors import InputError

    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--seeds {text!r}: expected A:B with integers A < B", text) from None
    if a < 0 or b <= a:
        raise InputError(f"--seeds {text!r}: expected 0 <= A < B", text)
    return range(a, b)


def run(args) -> int:
    from usd_autorig.training.dataset import build_dataset

    meta = build_dataset(args.source, parse_seeds(args.seeds), args.output, shared=args.shared, cache=args.cache)
    print(json.dumps({"output": args.output, "heads": len(meta["heads"]), "seconds": meta["seconds"]}))
    return 0
