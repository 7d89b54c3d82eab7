"""Fit the shipped muscle property table (usd_autorig/_data/muscle_properties.json).

Per Gao et al. 2010: the influence angle of each linear muscle is the mean over the training
rigs; fall-off radii and sheet zone length/width/margin are regressed on muscle length.

usage:
    python scripts/fit_muscle_properties.py DATASET_DIR [DATASET_DIR ...] [-o OUT.json]
    python scripts/fit_muscle_properties.py --generate ict:0:50 makehuman:0:50 [--shared ../shared] [-o OUT.json]

The first form reads training sets written by ``usdautorig dataset``; the second builds the same
ground-truth rigs directly from the shared head generators (no landmarks needed for properties).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

import usd_autorig  # noqa: F401
from usd_autorig.cli.seeds import parse_seed_range
from usd_autorig.io.load import load
from usd_autorig.muscles.properties import REGRESSED, fit_properties
from usd_autorig.training import dataset as D

_MM_PER_UNIT = {"ict": 10.0, "makehuman": 100.0}


def _rows_from_muscles(muscles, mm_per_unit):
    m = muscles[:23]
    lengths = np.array([x.length for x in m]) * mm_per_unit
    props = {p: np.full(23, np.nan) for p in D.PROPERTY_NAMES}
    for j, x in enumerate(m):
        if x.kind == "linear":
            props["influence_angle"][j] = x.influence_angle
            props["start_radius"][j] = x.start_radius * mm_per_unit
            props["falloff_radius"][j] = x.falloff_radius * mm_per_unit
        else:
            props["zone_length"][j] = x.zone_length * mm_per_unit
            props["zone_width"][j] = x.zone_width * mm_per_unit
            props["zone_margin"][j] = x.zone_margin * mm_per_unit
    return lengths, props


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("datasets", nargs="*")
    ap.add_argument("--generate", nargs="*", default=[], help="SOURCE:A:B seed ranges to generate directly")
    ap.add_argument("--shared", default=None)
    ap.add_argument("-o", "--output", default=str(Path(usd_autorig.__file__).parent / "_data" / "muscle_properties.json"))
    a = ap.parse_args(argv)
    lengths, props, used = [], {p: [] for p in D.PROPERTY_NAMES}, []
    for folder in a.datasets:
        d = D.read_dataset(folder)
        mm = np.array([h["meters_per_unit"] * 1000.0 for h in d.heads])[:, None]
        lengths.append(d.lengths * mm)
        for p in D.PROPERTY_NAMES:
            props[p].append(d.properties[p] * (1.0 if p == "influence_angle" else mm))
        used.append(f"{folder} ({d.n_heads} heads)")
    shared = D.shared_root(a.shared) if a.generate else None
    for spec in a.generate:
        source, _, text = spec.partition(":")
        seeds = parse_seed_range(text, "--generate")
        with tempfile.TemporaryDirectory() as work:
            for _seed, obj in D._generate(source, shared, seeds, Path(work)):
                L, P = _rows_from_muscles(D.ground_truth_muscles(source, load(obj)), _MM_PER_UNIT[source])
                lengths.append(L[None])
                for p in D.PROPERTY_NAMES:
                    props[p].append(P[p][None])
        used.append(f"{source} seeds {text} (ground-truth template rigs)")
    if not lengths:
        ap.error("give dataset folders or --generate ranges")
    L = np.concatenate(lengths)
    P = {p: np.concatenate(v) for p, v in props.items()}
    table = fit_properties(L, P, source="fitted on " + "; ".join(used) + f"; {len(L)} rigs")
    Path(a.output).write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    for name, rec in table["muscles"].items():
        extra = f" angle {rec['influence_angle']:.1f}" if "influence_angle" in rec else ""
        fits = " ".join(f"{p}={rec[p][0]:.2f}+{rec[p][1]:.3f}L(r2 {rec['r2'].get(p, float('nan')):.2f})"
                        for p in REGRESSED[rec["kind"]])
        print(f"{name:16s}{extra} {fits}")
    print(f"wrote {a.output} from {len(L)} rigs", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
