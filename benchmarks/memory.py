"""
memory.py (benchmark)
---------------------

Peak resident memory of ``usdautorig rig`` against the head's point count and shape count: the
measurement behind the memory estimate ``usd_autorig.io.confine.check_memory`` makes before the
heavy stages.

The ICT-FaceKit identity 0 skin at about 10k, 50k and 200k triangles (made as in
``benchmarks/rig.py``), each rigged in a fresh process with every default shape, and the 50k head
again with 8 shapes, so the per-point and the per-point-and-shape terms separate. Each run's peak
RSS (``ru_maxrss``) is fitted by least squares as ``fixed + points * (a + b * shapes)``; the table
shows the fit, the estimate the code makes today and their ratio to the measurement (the estimate
must stay above every measurement).

Usage::

    PYTHONPATH=. python benchmarks/memory.py [--quick] [-o OUT.json]

``--quick``: 10k and 50k only.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from harness import Recorder, add_options, shared_data
from rig import _resized

ROOT = Path(__file__).resolve().parents[1]

_RUN = r"""
import json, resource, sys
from usd_autorig.pipeline import rig
src, out, shapes = sys.argv[1], sys.argv[2], sys.argv[3]
kw = {} if shapes == "default" else {"shapes": shapes}
result = rig(src, out + ".usdc", preload=True, **kw)
rep = result.report
print(json.dumps({"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "points": rep["head"]["points"], "triangles": rep["head"]["triangles"],
                  "shapes": rep["shapes"]["count"]}))
"""

#: the few shapes of the second 50k run (its per-shape share of the memory is what the others add)
FEW = "jawOpen,mouthSmile_L,mouthSmile_R,eyeBlink_L,eyeBlink_R,browInnerUp,mouthPucker,mouthFunnel"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[1])
    parser.add_argument("--data", type=Path, default=shared_data())
    add_options(parser)
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from usd_autorig.io import confine

    targets = (10_000, 50_000) if args.quick else (10_000, 50_000, 200_000)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = [(f"ict_{t // 1000}k", _resized(args.data, tmp, t), "default") for t in targets]
        runs.append(("ict_50k few shapes", runs[1][1], FEW))
        for name, path, shapes in runs:
            proc = subprocess.run([sys.executable, "-c", _RUN, str(path), str(tmp / name.replace(" ", "_")), shapes],
                                  capture_output=True, text=True, cwd=ROOT)
            if proc.returncode != 0:
                print(f"{name}: FAILED exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}")
                return 1
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            row["case"] = name
            rows.append(row)
    n = np.array([r["points"] for r in rows], dtype=np.float64)
    s = np.array([r["shapes"] for r in rows], dtype=np.float64)
    peak = np.array([r["peak_rss_mb"] for r in rows]) * (1 << 20)
    design = np.column_stack([np.ones_like(n), n, n * s])
    (fixed, per_point, per_point_shape), *_ = np.linalg.lstsq(design, peak, rcond=None)
    print(f"{'case':20} {'points':>8} {'tris':>8} {'shapes':>6} {'peak MB':>8} {'fit MB':>8} {'estimate MB':>11}"
          f" {'estimate/peak':>13}")
    rec = Recorder("memory")
    for r, p, f in zip(rows, peak, design @ [fixed, per_point, per_point_shape]):
        est = confine.memory_estimate(r["points"], r["shapes"])
        print(f"{r['case']:20} {r['points']:>8} {r['triangles']:>8} {r['shapes']:>6} {p / 2**20:>8.0f}"
              f" {f / 2**20:>8.0f} {est / 2**20:>11.0f} {est / p:>13.2f}")
        rec.add(r["case"], "peak_rss", round(p / 2**20, 1), "MB")
        rec.add(r["case"], "estimate_over_peak", round(est / p, 3), "ratio")
    print(f"fit: {fixed / 2**20:.0f} MB + points * ({per_point:.0f} + {per_point_shape:.1f} * shapes) bytes")
    rec.add("fit", "fixed", round(fixed / 2**20, 1), "MB")
    rec.add("fit", "per_point", round(per_point, 1), "bytes")
    rec.add("fit", "per_point_shape", round(per_point_shape, 2), "bytes")
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
