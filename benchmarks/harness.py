"""
harness.py (benchmarks)
-----------------------

The one result schema of every script under ``benchmarks/``, and ``make bench``.

A benchmark script records each figure as a :class:`Result` (benchmark, case, metric, value,
unit) through a :class:`Recorder` and writes them with ``-o OUT.json``::

    {"schema": "usd_autorig.benchmark/1", "benchmark": "rig", "machine": {...},
     "results": [{"benchmark": "rig", "case": "sample", "metric": "total", "value": 4.1, "unit": "s"}, ...]}

Units say how a figure compares: ``s`` is a speed (lower is better), measured side by side;
everything else (sizes, counts, errors) is compared with the committed baseline's value.

``python benchmarks/harness.py [NAME ...]`` (``make bench``) runs the named benchmarks (default
:data:`MAKE_BENCH`, each with ``--quick``) on this checkout and, alternately in the same run, on
the tree of the commit that last wrote ``benchmarks/baseline.json``; it prints, per figure, the
baseline's stored value, today's value and their ratio, and for speeds the ratio to the baseline
tree measured side by side. ``--write-baseline`` stores this checkout's results as the new
baseline (commit it; later runs then measure against that commit's tree).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
BASELINE = HERE / "baseline.json"
SCHEMA = "usd_autorig.benchmark/1"
#: what ``make bench`` runs: quick enough for one sitting, no data beyond the checkout needed
#: (the shared heads are measured too when ``../shared/data`` is present)
MAKE_BENCH = ("bake", "load", "rig")
#: units that are speeds: compared side by side with the baseline tree, lower is better
SPEED_UNITS = ("s",)

log = logging.getLogger("benchmarks")


def shared_data() -> Path:
    """The shared heads: ``$USD_AUTORIG_SHARED_DATA``, else ``../shared/data`` of the checkout (or of
    the folder above it, for a git worktree one level deeper)."""
    if os.environ.get("USD_AUTORIG_SHARED_DATA"):
        return Path(os.environ["USD_AUTORIG_SHARED_DATA"])
    for parent in (ROOT.parent, ROOT.parent.parent):
        if (parent / "shared" / "data").is_dir():
            return parent / "shared" / "data"
    return ROOT.parent / "shared" / "data"


@dataclass(frozen=True, slots=True)
class Result:
    """One measured figure.

    Attributes
    ----------
    benchmark : str
        The script (``rig``, ``bake``, ...).
    case : str
        What was measured (a head, a size, a setting).
    metric : str
        Which figure (``total``, ``usdc_bytes``, ``matching_mean_pct``, ...).
    value : float
    unit : str
        ``s`` for seconds (a speed); ``MB``, ``bytes``, ``count``, ``%``, ``mm``, ``ratio``, ``1``...
    """

    benchmark: str
    case: str
    metric: str
    value: float
    unit: str


def machine() -> dict:
    """What the figures were measured on: CPU, cores, load, Python, key libraries, the commit."""
    import numpy as np

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                timeout=10).stdout.strip() or None
    except OSError:
        commit = None
    return {"cpu": cpu, "cores": os.cpu_count(), "load_average": list(os.getloadavg()),
            "python": platform.python_version(), "platform": platform.platform(), "numpy": np.__version__,
            "commit": commit}


class Recorder:
    """Collects one benchmark's results and writes them in the schema."""

    def __init__(self, benchmark: str):
        self.benchmark = benchmark
        self.results: list[Result] = []

    def add(self, case: str, metric: str, value, unit: str) -> None:
        """Record one figure (``value`` a number; None and non-finite values are left out)."""
        if value is None or isinstance(value, bool):
            value = None if value is None else float(value)
        if value is None or value != value or value in (float("inf"), float("-inf")):
            return
        self.results.append(Result(self.benchmark, str(case), str(metric), float(value), unit))

    def document(self) -> dict:
        return {"schema": SCHEMA, "benchmark": self.benchmark, "machine": machine(),
                "results": [asdict(r) for r in self.results]}

    def write(self, path) -> None:
        if path is not None:
            Path(path).write_text(json.dumps(self.document(), indent=1) + "\n")


def add_options(parser: argparse.ArgumentParser) -> None:
    """The options every benchmark takes: ``-o`` (results in the schema) and ``--quick``."""
    parser.add_argument("-o", "--output", type=Path, help="write the results (benchmarks/harness.py schema) here")
    parser.add_argument("--quick", action="store_true", help="the smaller set that `make bench` runs")


def read(path) -> list[Result]:
    """The results of a file in the schema."""
    doc = json.loads(Path(path).read_text())
    if doc.get("schema") != SCHEMA:
        raise ValueError(f"{path}: not a {SCHEMA} file")
    return [Result(**r) for r in doc["results"]]


# --------------------------------------------------------------------------- make bench


def _run(tree: Path, name: str, out: Path, extra: list[str]) -> list[Result]:
    """Run ``benchmarks/NAME.py --quick -o OUT`` of ``tree`` in a fresh process; its results."""
    script = tree / "benchmarks" / f"{name}.py"
    if not script.is_file():
        log.warning("%s: no benchmarks/%s.py in that tree", tree, name)
        return []
    # both trees measure the same heads and use the same external tools: those of this checkout
    env = {**os.environ, "PYTHONPATH": str(tree), "USD_AUTORIG_SHARED_DATA": str(shared_data())}
    validator = ROOT / ".tools" / "node" / "node_modules" / "gltf-validator"
    if validator.is_dir():
        env.setdefault("USD_AUTORIG_GLTF_VALIDATOR", str(validator))
    proc = subprocess.run([sys.executable, str(script), "--quick", "-o", str(out), *extra], cwd=tree, env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0 or not out.is_file():
        tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
        log.error("%s (%s): exit %d: %s", name, tree, proc.returncode, tail)
        return []
    return read(out)


def _baseline_tree(folder: Path) -> tuple[Path | None, str | None]:
    """The tree of the commit that last wrote baseline.json, exported into ``folder``."""
    try:
        commit = subprocess.run(["git", "log", "-1", "--format=%H", "--", str(BASELINE.relative_to(ROOT))],
                                cwd=ROOT, capture_output=True, text=True, timeout=30).stdout.strip()
    except OSError:
        return None, None
    if not commit:
        return None, None
    archive = folder / "baseline.tar"
    with open(archive, "wb") as f:
        if subprocess.run(["git", "archive", commit], cwd=ROOT, stdout=f).returncode != 0:
            return None, None
    with tarfile.open(archive) as tar:
        tar.extractall(folder / "tree", filter="data")
    # compiled once up front, as this checkout's modules already are: no run pays the compilation
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(folder / "tree" / "usd_autorig")], check=False)
    return folder / "tree", commit


def _key(r: Result) -> tuple[str, str, str]:
    return r.benchmark, r.case, r.metric


def _best(runs: list[list[Result]]) -> dict:
    """Per figure the lowest value over repeated runs (speeds) or the last value (others)."""
    out: dict = {}
    for results in runs:
        for r in results:
            k = _key(r)
            if k in out and r.unit in SPEED_UNITS:
                out[k] = r if r.value < out[k].value else out[k]
            else:
                out[k] = r
    return out


def table(now: dict, stored: dict, side: dict | None) -> str:
    """The comparison, one figure a line."""
    lines = [f"{'benchmark':10} {'case':24} {'metric':28} {'unit':6} {'baseline':>11} {'now':>11} "
             f"{'now/base':>9} {'side by side':>13}"]
    for k in sorted(now):
        r = now[k]
        b = stored.get(k)
        ratio = f"{r.value / b.value:>9.3f}" if b is not None and b.value else f"{'-':>9}"
        if r.unit in SPEED_UNITS and side is not None and k in side and side[k].value > 0:
            sbs = f"{r.value / side[k].value:>12.3f}x"
        else:
            sbs = f"{'-':>13}"
        base = f"{b.value:>11.4g}" if b is not None else f"{'new':>11}"
        lines.append(f"{r.benchmark:10} {r.case[:24]:24} {r.metric[:28]:28} {r.unit:6} {base} {r.value:>11.4g} "
                     f"{ratio} {sbs}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="run the benchmarks and compare them with benchmarks/baseline.json")
    parser.add_argument("names", nargs="*", default=list(MAKE_BENCH), help=f"benchmarks (default {' '.join(MAKE_BENCH)})")
    parser.add_argument("--repeat", type=int, default=1,
                        help="runs of each tree, alternating (speeds: the best of them); more on a busy machine")
    parser.add_argument("--no-side-by-side", action="store_true", help="skip the baseline tree's runs")
    parser.add_argument("--write-baseline", action="store_true", help="store this checkout's results as the baseline")
    parser.add_argument("-o", "--output", type=Path, help="also write this checkout's results (schema) here")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    stored = {} if not BASELINE.is_file() or args.write_baseline else {_key(r): r for r in read(BASELINE)}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        tree, commit = (None, None) if args.no_side_by_side or args.write_baseline else _baseline_tree(tmp)
        if tree is not None:
            log.info("side by side with the baseline tree of %s", commit[:12])
        now_runs, side_runs = [], []
        turn = 0
        for k in range(args.repeat):
            for name in args.names:
                # the two trees take turns going first, so a drift of the machine's load weighs on both
                first_base = turn % 2 == 0
                turn += 1
                if tree is not None and first_base:
                    side_runs.append(_run(tree, name, tmp / f"base_{name}_{k}.json", []))
                now_runs.append(_run(ROOT, name, tmp / f"now_{name}_{k}.json", []))
                if tree is not None and not first_base:
                    side_runs.append(_run(tree, name, tmp / f"base_{name}_{k}.json", []))
    now = _best(now_runs)
    side = _best(side_runs) if tree is not None else None
    doc = {"schema": SCHEMA, "benchmark": "+".join(args.names), "machine": machine(),
           "results": [asdict(now[k]) for k in sorted(now)]}
    if args.output:
        args.output.write_text(json.dumps(doc, indent=1) + "\n")
    if args.write_baseline:
        BASELINE.write_text(json.dumps(doc, indent=1) + "\n")
        log.info("wrote %s (%d figures): commit it", BASELINE, len(now))
    sys.stdout.write(table(now, stored, side) + "\n")
    expected = {n for n in args.names}
    got = {k[0] for k in now}
    return 0 if expected <= got else 1


if __name__ == "__main__":
    sys.exit(main())
