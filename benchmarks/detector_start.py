"""When to start the face detector's process: first thing in the CLI's preload, or at the first detection.

Each run is a fresh ``usdautorig rig`` of the bundled sample face in one process, the two variants
alternating run by run (so whatever else the machine does weighs on both alike):

* ``preload``: :func:`usd_autorig.landmarks.detect.start_detector` put first in the CLI's preload
  (:data:`usd_autorig.preload.MODULES`), so MediaPipe loads in its own process while the head is read;
* ``first detection``: as shipped, the process starts when the landmark stage first asks for a
  detection.

Measured per run: the seconds the main thread waits for the detector's process to be ready (the
first reply it reads), and the whole rig's wall time.

    PYTHONPATH=. python benchmarks/detector_start.py [--runs 4] [--head HEAD] [--quick] [-o OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from harness import Recorder, add_options

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "meshmonk_face" / "face.ply"

#: one rig, timed; argv: variant, input, output
_RUN = r'''
import json, sys, threading, time
import usd_autorig.preload as preload
if sys.argv[1] == "preload":
    preload.preload.__defaults__ = (("usd_autorig.landmarks.detect:start_detector", *preload.MODULES),)
import usd_autorig.landmarks.detect as detect
waits = []
await_open = detect.DetectorProcess._await_open
def timed(self):
    first, t = not self._opened, time.perf_counter()
    await_open(self)
    if first and threading.current_thread() is threading.main_thread():
        waits.append(time.perf_counter() - t)
detect.DetectorProcess._await_open = timed
from usd_autorig.cli import main
t0 = time.perf_counter()
code = main(["-q", "rig", sys.argv[2], "-o", sys.argv[3]])
print(json.dumps({"code": code, "wait": sum(waits), "rig": time.perf_counter() - t0}))
'''

VARIANTS = ("preload", "first detection")


def measure(runs: int, head: Path = SAMPLE) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {v: [] for v in VARIANTS}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with tempfile.TemporaryDirectory(prefix="usd_autorig_detector_start_") as tmp:
        for k in range(runs):
            for v in VARIANTS:
                done = subprocess.run([sys.executable, "-c", _RUN, v, str(head), str(Path(tmp) / f"{k}{v[0]}.usdc")],
                                      capture_output=True, text=True, env=env, cwd=tmp, check=False)
                if done.returncode:
                    raise SystemExit(f"{v} run {k} failed: {done.stderr[-2000:]}")
                out[v].append(json.loads(done.stdout.strip().splitlines()[-1]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="runs of each variant (default 4, --quick 2)")
    ap.add_argument("--head", type=Path, default=SAMPLE, help="the head to rig (default: the bundled sample)")
    add_options(ap)
    args = ap.parse_args(argv)
    runs = args.runs or (2 if args.quick else 4)
    res = measure(runs, args.head)
    rec = Recorder("detector_start")
    print("| child started | wait for the detector s | rig s | waits s |\n|---|---|---|---|")
    for v in VARIANTS:
        wait = statistics.median(r["wait"] for r in res[v])
        rig = statistics.median(r["rig"] for r in res[v])
        each = " ".join(f"{r['wait']:.2f}" for r in res[v])
        print(f"| {v} | {wait:.2f} | {rig:.2f} | {each} |")
        rec.add(v, "wait", round(wait, 3), "s")
        rec.add(v, "rig", round(rig, 3), "s")
    print(f"(median of {runs} runs each, alternating; load average at the end {os.getloadavg()[0]:.1f})")
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
