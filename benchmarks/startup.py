"""Start-up and single-head rig time of this tree against another revision, side by side.

Each measurement is a fresh process, the two trees alternating run by run so that whatever else
the machine is doing weighs on both alike:

* ``import``: ``python -c "import usd_autorig.pipeline"`` (what every command pays first);
* ``rig``: ``usdautorig rig`` on the bundled sample face (or ``--head``; ``python -m usd_autorig
  rig``), the whole job, in one process, to a temporary folder.

The other revision is checked out in a temporary git worktree and run with the same Python
(``PYTHONPATH`` points each run at its tree).

    PYTHONPATH=. python benchmarks/startup.py [--against REV] [--runs 5] [--head HEAD] [--quick] [-o OUT.json]

``--quick``: 2 runs each. ``-o``: the results in the schema of ``benchmarks/harness.py`` (medians of
both trees and their ratio).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import Recorder, add_options

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "meshmonk_face" / "face.ply"


def _time(tree: Path, args: list[str], cwd: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def measure(trees: dict[str, Path], runs: int, head: Path = SAMPLE) -> dict:
    cases = {"import": ["-c", "import usd_autorig.pipeline"]}
    out = {label: {"import": [], "rig": []} for label in trees}
    with tempfile.TemporaryDirectory(prefix="usd_autorig_startup_") as tmp:
        for k in range(runs):
            for label, tree in trees.items():
                out[label]["import"].append(_time(tree, cases["import"], Path(tmp)))
                rig = ["-m", "usd_autorig", "-q", "rig", str(head), "-o", str(Path(tmp) / f"{label}{k}.usdc")]
                out[label]["rig"].append(_time(tree, rig, Path(tmp)))
    return {label: {case: {"median_s": round(statistics.median(v), 3), "runs_s": [round(x, 3) for x in v]}
                    for case, v in cases_.items()} for label, cases_ in out.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", default="HEAD~1", help="the revision to compare with (default HEAD~1)")
    ap.add_argument("--runs", type=int, default=None, help="runs of each tree (default 5, --quick 2)")
    ap.add_argument("--head", type=Path, default=SAMPLE, help="the head the rig runs on (default: the bundled sample)")
    add_options(ap)
    args = ap.parse_args(argv)
    args.runs = args.runs or (2 if args.quick else 5)
    with tempfile.TemporaryDirectory(prefix="usd_autorig_rev_") as tmp:
        other = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(other), args.against], check=True)
        try:
            res = measure({"this tree": ROOT, args.against: other}, args.runs, args.head.resolve())
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(other)], check=False)
    load = os.getloadavg()[0]
    print(f"| case | this tree s | {args.against} s | ratio (this / other) |\n|---|---|---|---|")
    for case in ("import", "rig"):
        a, b = res["this tree"][case]["median_s"], res[args.against][case]["median_s"]
        print(f"| {case} | {a:.2f} | {b:.2f} | {a / b:.2f} |")
    print(f"(median of {args.runs} runs each, alternating; load average at the end {load:.1f})")
    rec = Recorder("startup")
    for case in ("import", "rig"):
        a, b = res["this tree"][case]["median_s"], res[args.against][case]["median_s"]
        rec.add(case, "this tree", a, "s")
        rec.add(case, "other revision", b, "s")
        rec.add(case, "this / other", a / b, "ratio")
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
