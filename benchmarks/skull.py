"""Skull-fit quality on shared heads: self-intersections, thickness, smoothness, depth residual, seconds.

usage: python benchmarks/skull.py [--ict 0:10] [--makehuman 0:10] [--json OUT.json]

Landmarks: on ICT-FaceKit and MakeHuman heads the MediaPipe points come from the templates'
fixed correspondence tables (usd_autorig.muscles.specs.template_mediapipe), so the figures measure the
skull fit itself, not the detector. Heads are generated with ../shared/tools.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

import usd_autorig  # noqa: F401
from usd_autorig.io.load import load
from usd_autorig.muscles import skull as S
from usd_autorig.muscles import specs as A
from usd_autorig.training import dataset as D


def _range(text):
    a, b = (int(x) for x in text.split(":"))
    return range(a, b)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ict", default="0:10")
    ap.add_argument("--makehuman", default="0:10")
    ap.add_argument("--shared", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    shared = D.shared_root(a.shared)
    rows = []
    for source, seeds in (("ict", _range(a.ict)), ("makehuman", _range(a.makehuman))):
        if len(seeds) == 0:
            continue
        template = A.load_template(source)
        with tempfile.TemporaryDirectory() as work:
            for seed, obj in D._generate(source, shared, seeds, Path(work)):
                head = load(obj)
                dense = A.template_mediapipe(head.vertices, template)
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
    print(json.dumps(summary, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
