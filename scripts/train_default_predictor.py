"""Reproduce the packaged default muscle predictor, ``usd_autorig/_data/predictor_default.npz``.

Builds the ICT-FaceKit and MakeHuman training sets from ``../shared/data`` with
``usdautorig dataset`` (development seeds, landmarks detected on each mesh),
pools them and trains ``usdautorig train`` on the pool:

    python scripts/train_default_predictor.py [--seeds 0:61] [--method kcca] [--work DIR] [-o PATH]

The datasets are built under ``--work`` (default ``.cache/datasets``)
and reused when they are complete. Same seeds and method -> the same file, byte for byte.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usd_autorig.cli import main as cli_main  # noqa: E402


def _build(source: str, seeds: str, work: Path) -> Path:
    from usd_autorig.cli.seeds import parse_seed_range
    from usd_autorig.training.dataset import cached_dataset

    return cached_dataset(source, parse_seed_range(seeds), work)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0:61", help="seeds A:B per source (default 0:61: 61 + 61 heads)")
    parser.add_argument("--method", default="kcca", choices=("kcca", "cca"))
    parser.add_argument("--work", default=str(ROOT / ".cache" / "datasets"),
                        help="where datasets are built and kept (shared with benchmarks/muscles.py)")
    parser.add_argument("-o", "--output", default=str(ROOT / "usd_autorig" / "_data" / "predictor_default.npz"))
    args = parser.parse_args()
    work = Path(args.work)
    folders = [_build(source, args.seeds, work) for source in ("ict", "makehuman")]
    return cli_main(["train", *map(str, folders), "-o", args.output, "--method", args.method])


if __name__ == "__main__":
    raise SystemExit(main())
