"""``usdautorig batch`` against a shell loop of ``usdautorig rig``: heads per minute, side by side.

Rigs the same heads three ways, one after the other in one run: a loop of ``usdautorig rig``
processes (one per head, as a shell loop would), ``usdautorig batch --jobs 1`` and
``usdautorig batch --jobs 2``; every head to ``.usdc`` + ``.glb`` + contact sheet + report, with
the default shapes. Per head, seconds are split into start-up, work (load to preview) and write:
for the loop, start-up is the process's wall time outside the stages (interpreter, imports not
hidden behind the load, tear-down); for a batch it is every worker slot's time outside the stages
(cluster start, each worker's one-off loading, scheduling, the tail when one worker is idle), per
head. The outputs of the three runs are compared by SHA-256: they must be equal byte for byte.
Target: ``--jobs 2`` at least 1.6x the loop's heads per minute on 2 cores.

    python benchmarks/batch.py [--heads 20] [--json OUT.json] [--data ../shared/data] [--shapes SEL]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGE_WORK = ("load", "landmarks", "muscles", "expressions", "bake", "preview")


def cast(data: Path, count: int) -> list[Path]:
    """``count`` heads: the shared ICT and MakeHuman samples alternately, Lee Perry-Smith and the sample."""
    heads = data / "heads"
    fixed = [heads / "lee_perry_smith" / "LeePerrySmith_textured.glb", ROOT / "samples" / "meshmonk_face" / "face.ply"]
    ict = sorted((heads / "ict_facekit" / "samples_public").glob("ict_id_seed*.obj"))
    mh = sorted(p for p in (heads / "makehuman" / "samples_public").glob("mh_head_seed*.obj") if "neutral" not in p.name)
    mixed = [p for pair in zip(ict, mh) for p in pair]
    chosen = fixed + mixed[: max(count - len(fixed), 0)]
    if len(chosen) < count:
        sys.exit(f"only {len(chosen)} heads found under {data}")
    return chosen[:count]


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _command() -> list[str]:
    return [sys.executable, "-m", "usd_autorig", "-q"]


def shell_loop(heads: list[Path], out: Path, shapes: str) -> dict:
    rows, start = [], time.perf_counter()
    for src in heads:
        name = src.stem
        folder = out / name
        folder.mkdir(parents=True)
        stem = folder / name
        t = time.perf_counter()
        run = subprocess.run(_command() + ["rig", str(src), "-o", f"{stem}.usdc", "--gltf", f"{stem}.glb",
                                           "--preview", f"{stem}_sheet.png", "--report", f"{stem}_report.json",
                                           "--shapes", shapes, "--json"],
                             env=_env(), capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t
        if run.returncode != 0:
            sys.exit(f"rig failed on {src}: {run.stderr[-2000:]}")
        seconds = json.loads(run.stdout)["seconds"]
        work, write = sum(seconds.get(k, 0.0) for k in STAGE_WORK), seconds.get("write", 0.0)
        rows.append({"name": name, "startup": wall - work - write, "work": work, "write": write})
    return {"wall": time.perf_counter() - start, "heads": rows, "slots": 1}


def batch(heads: list[Path], out: Path, shapes: str, jobs: int) -> dict:
    start = time.perf_counter()
    run = subprocess.run(_command() + ["batch", *map(str, heads), "-o", str(out), "--jobs", str(jobs), "--gltf",
                                       "--shapes", shapes, "--dashboard", "127.0.0.1:0"],
                         env=_env(), capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if run.returncode != 0:
        sys.exit(f"batch --jobs {jobs} failed ({run.returncode}): {run.stderr[-2000:]}")
    summary = json.loads((out / "summary.json").read_text())
    rows = []
    for head in summary["heads"]:
        seconds = head["stage_seconds"]
        rows.append({"name": head["name"], "work": sum(seconds.get(k, 0.0) for k in STAGE_WORK),
                     "write": seconds.get("write", 0.0), "peak_rss_mb": head["peak_rss_mb"]})
    stage_time = sum(r["work"] + r["write"] for r in rows)
    for r in rows:  # every worker slot's time outside the stages, shared out per head
        r["startup"] = (wall * jobs - stage_time) / len(rows)
    return {"wall": wall, "heads": rows, "slots": jobs, "cluster_seconds": summary["seconds"]["cluster"]}


def hashes(out: Path) -> dict[str, str]:
    """SHA-256 of every rig output (reports aside: they hold timings and their own paths)."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.glob("*/*")) if p.suffix in (".usdc", ".glb", ".png")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--heads", type=int, default=20)
    parser.add_argument("--shapes", default="arkit,emotions,muscles")
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    parser.add_argument("--json", type=Path, help="write the figures as JSON")
    args = parser.parse_args()
    if not args.data.is_dir():
        args.data = ROOT.parent.parent / "shared" / "data"
    heads = cast(args.data, args.heads)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        tmp = Path(tmp)
        runs = {"shell loop of rig": shell_loop(heads, tmp / "loop", args.shapes),
                "batch --jobs 1": batch(heads, tmp / "jobs1", args.shapes, 1),
                "batch --jobs 2": batch(heads, tmp / "jobs2", args.shapes, 2)}
        digests = {name: hashes(tmp / folder) for name, folder in zip(runs, ("loop", "jobs1", "jobs2"))}
    load_after = os.getloadavg()
    reference = digests["shell loop of rig"]
    loop_rate = len(heads) / runs["shell loop of rig"]["wall"] * 60
    print(f"{len(heads)} heads, shapes {args.shapes}, {os.cpu_count()} cores; "
          f"load average {load_before[0]:.1f} before, {load_after[0]:.1f} after")
    print(f"{'run':<20} {'wall s':>8} {'heads/min':>10} {'x loop':>7} {'start-up s':>11} {'work s':>7} "
          f"{'write s':>8} {'same bytes':>11}")
    table = {}
    for name, run in runs.items():
        rate = len(heads) / run["wall"] * 60
        mean = {k: sum(r[k] for r in run["heads"]) / len(run["heads"]) for k in ("startup", "work", "write")}
        same = digests[name] == reference and len(reference) == 3 * len(heads)
        table[name] = dict(run, heads_per_minute=rate, ratio=rate / loop_rate, mean=mean, same_outputs=same,
                           files=len(digests[name]))
        print(f"{name:<20} {run['wall']:>8.1f} {rate:>10.2f} {rate / loop_rate:>7.2f} {mean['startup']:>11.2f} "
              f"{mean['work']:>7.2f} {mean['write']:>8.3f} {'yes' if same else 'NO':>11}")
    print("(per-head seconds: mean; a batch's start-up is its worker slots' time outside the stages, per head)")
    if args.json:
        args.json.write_text(json.dumps({"heads": [str(h) for h in heads], "shapes": args.shapes,
                                         "cores": os.cpu_count(), "load_average": [load_before, load_after],
                                         "runs": table}, indent=2) + "\n")


if __name__ == "__main__":
    main()
