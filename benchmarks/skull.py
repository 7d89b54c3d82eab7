"""Skull-fit quality on shared heads: self-intersections, thickness, smoothness, depth residual, seconds.

usage: python benchmarks/skull.py [--ict 0:10] [--makehuman 0:10] [--quick] [-o OUT.json]

Landmarks: on ICT-FaceKit and MakeHuman heads the MediaPipe points come from the templates'
fixed correspondence tables (usd_autorig.training.templates.template_mediapipe), so the figures measure the
skull fit itself, not the detector. Heads are generated with ../shared/tools. ``--quick``: seeds 0:2 of each. ``-o``: the
results in the schema of ``benchmarks/harness.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import Recorder, add_options

import usd_autorig  # noqa: F401
from usd_autorig.cli.seeds import parse_seed_range
from usd_autorig.io.load import load
from usd_autorig.muscles import skull as S
from usd_autorig.training import dataset as D
from usd_autorig.training.templates import load_template, template_mediapipe


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ict", default=None, help="ICT seeds A:B (default 0:10, --quick 0:2; none: skip)")
    ap.add_argument("--makehuman", default=None, help="MakeHuman seeds A:B (default 0:10, --quick 0:2)")
    ap.add_argument("--shared", default=None)
    add_options(ap)
    a = ap.parse_args(argv)
    default = "0:2" if a.quick else "0:10"
    shared = D.shared_root(a.shared)
    rows = []
    for source, text in (("ict", a.ict or default), ("makehuman", a.makehuman or default)):
        seeds = range(0) if text == "none" else parse_seed_range(text)
        if len(seeds) == 0:
            continue
        template = load_template(source)
        with tempfile.TemporaryDirectory() as work:
            for seed, obj in D._generate(source, shared, seeds, Path(work)):
                head = load(obj)
                dense = template_mediapipe(head.vertices, template)
                t0 = time.perf_counter()
                skull = S.fit_skull(head, dense)
                t1 = time.perf_counter()
                q = S.skull_quality(skull, head.vertices, head.faces)
                rows.append({"source": source, "seed": seed, "points": len(skull.vertices), "seconds": round(t1 - t0, 3),
                             **{k: (round(v, 4) if isinstance(v, float) else v) for k, v in q.as_dict().items()}})
    cols = ("source", "seed", "points", "self_intersections", "outside", "min_thickness_mm", "max_dihedral_deg",
            "mean_dihedral_deg", "depth_residual_mm", "seconds")
    print("  ".join(f"{c:>18s}" for c in cols))
    for r in rows:
        print("  ".join(f"{r[c]:>18}" for c in cols))
    summary = {
        "heads": len(rows),
        "self_intersections_total": int(sum(r["self_intersections"] for r in rows)),
        "outside_total": int(sum(r["outside"] for r in rows)),
        "min_thickness_mm": float(min(r["min_thickness_mm"] for r in rows)),
        "mean_depth_residual_mm": float(np.mean([r["depth_residual_mm"] for r in rows])),
        "max_dihedral_deg": float(max(r["max_dihedral_deg"] for r in rows)),
        "mean_dihedral_deg": float(np.mean([r["mean_dihedral_deg"] for r in rows])),
        "mean_seconds": float(np.mean([r["seconds"] for r in rows])),
    }
    sys.stdout.write(json.dumps(summary, indent=1) + "\n")
    rec = Recorder("skull")
    units = {"self_intersections_total": "count", "outside_total": "count", "min_thickness_mm": "mm",
             "mean_depth_residual_mm": "mm", "max_dihedral_deg": "deg", "mean_dihedral_deg": "deg",
             "mean_seconds": "s", "heads": "count"}
    for k, v in summary.items():
        rec.add("all heads", k, v, units[k])
    rec.write(a.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
