"""Muscle prediction accuracy and speed, end to end from head meshes (detected landmarks).

Builds (or reuses) training sets of rigged ICT-FaceKit and MakeHuman heads with
``usdautorig dataset ict|makehuman --seeds A:B -o DIR`` from ``../shared/data``
(development seeds 0-999; the landmarks of every head are detected by the
pipeline on its mesh), then measures the relative error of Gao et al. Eqs. 7-9:

* leave-one-out on each source for CCA, kernel CCA and the mean template at
  n = 10, 30, 50 training heads (and all heads but one when there are more);
* two references: the muscles placed straight from the 478 detected landmarks
  with the MediaPipe anchors of usd_autorig.muscles.specs.MUSCLE_SPECS, origins left on the skin
  (``usd_autorig.muscles.specs.mediapipe_endpoints``, method ``landmarks478``) and,
  as the rig pipeline does without a predictor, origins projected onto the
  fitted skull (``usd_autorig.muscles.layer.build_muscles``, method
  ``landmarks478_skull``, on the first ``--skull-heads`` heads: it fits a skull
  per head); and the mean template scaled to the head (method ``mean``);
* cross-source: trained on every ICT head, scored on every MakeHuman head, and
  the reverse;
* seconds to train (mean over the leave-one-out fits) and to predict one head.

Targets (issue 4): KCCA mean RE <= 0.10 at n = 50 on ICT leave-one-out, KCCA
better than CCA, both better than the two references.

    python benchmarks/muscles.py [--ict DIR] [--makehuman DIR] [--seeds 0:61]
                                 [--work DIR] [-o OUT.json] [--quick] [--plot-dir DIR]
                                 [--skull-heads 20] [--loo-json SOURCE=EVALUATE.json]

``--ict`` / ``--makehuman`` reuse dataset folders; otherwise they are built
under ``--work`` (default ``.cache/datasets``, kept between runs).
Cross-source and skull-reference results are kept under ``--work``/results
and reused by later runs (delete them to recompute). ``--loo-json ict=FILE`` reuses the JSON of an earlier
``usdautorig evaluate DIR --report FILE`` (leave-one-out, same dataset) instead
of recomputing that source's leave-one-out runs. ``--quick``: seeds 0:12, two heads for the skull
reference. ``-o``: the results in the schema of ``benchmarks/harness.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from harness import Recorder, add_options

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usd_autorig.training.estimator import MusclePredictor  # noqa: E402
from usd_autorig.training.evaluate import (  # noqa: E402
    evaluate_predictor,
    leave_one_out,
    load_training_set,
    plot_results,
    reference_landmarks478,
)

TARGET_RE = 0.10


def _dataset(source: str, given: str | None, seeds: str, work: Path) -> Path:
    if given:
        return Path(given)
    from usd_autorig.cli.seeds import parse_seed_range
    from usd_autorig.training.dataset import cached_dataset

    return cached_dataset(source, parse_seed_range(seeds), work)


def _skull_reference(folder: Path, data, count: int) -> dict | None:
    """RE of muscles placed from the 478 landmarks with origins projected onto the fitted skull."""
    import numpy as np

    from usd_autorig.io.load import load
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.training.evaluate import relative_errors, summarise

    if data.dense_landmarks is None or count <= 0:
        return None
    index = list(range(min(count, len(data))))
    pred = []
    for i in index:
        head = load(folder / f"{data.head_names[i]}.usda")
        layer = build_muscles(head, data.dense_landmarks[i])
        by_name = {m.name: m for m in layer.muscles}
        pred.append([[by_name[n].origin, by_name[n].insertion] for n in data.muscle_names])
    re = relative_errors(np.asarray(pred), data.endpoints[index])
    return summarise("landmarks478_skull", "heldout", 0, re, data.muscle_names)


def _cached(work: Path, key: str, compute):
    """``compute()`` once per key: results kept as JSON under ``work/results`` (delete to recompute)."""
    path = work / "results" / f"{key}.json"
    if path.is_file():
        return json.loads(path.read_text())
    value = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value, sort_keys=True))
    return value


def _cross(train, test, method: str) -> tuple[dict, float, float]:
    t0 = time.perf_counter()
    model = MusclePredictor(method).fit(train.landmarks, train.endpoints.reshape(len(train), -1, 3),
                                        muscle_names=train.muscle_names)
    t1 = time.perf_counter()
    result = evaluate_predictor(model, test)
    t2 = time.perf_counter()
    return result, t1 - t0, (t2 - t1) / len(test)


def run(args) -> dict:
    work = Path(args.work)
    folders = {"ict": _dataset("ict", args.ict, args.seeds, work),
               "makehuman": _dataset("makehuman", args.makehuman, args.seeds, work)}
    data = {name: load_training_set(folder) for name, folder in folders.items()}
    runs = []
    reuse = dict(item.split("=", 1) for item in args.loo_json)
    for name, d in data.items():
        t0 = time.perf_counter()
        if args.no_loo:
            results, seconds = [], {}
        elif name in reuse:
            earlier = json.loads(Path(reuse[name]).read_text())
            results = [r for r in earlier["results"] if r["mode"] == "loo"]
            seconds = earlier.get("seconds", {})
        else:
            timings: dict = {}
            results = leave_one_out(d, methods=("cca", "kcca", "mean"), sizes=(10, 30, 50), timings=timings)
            seconds = {f"{m}@{n}": t for (m, n), t in sorted(timings.items())}
        missing = []
        skull = _cached(work, f"skull_{folders[name].name}_{args.skull_heads}",
                        lambda: _skull_reference(folders[name], d, args.skull_heads))
        for ref in (reference_landmarks478(d), skull):
            if ref is not None:
                results.append(ref)
        for method in ("landmarks478", "landmarks478_skull"):
            if not any(r["method"] == method for r in results):
                missing.append(method)
        runs.append({"train": name, "test": name, "heads": len(d), "results": results, "seconds": seconds,
                     "wall_seconds": time.perf_counter() - t0, "missing_references": missing,
                     "skull_reference_heads": min(args.skull_heads, len(d))})
        if args.plot_dir:
            plot_results(results, Path(args.plot_dir) / f"muscles_loo_{name}.png", title=f"leave-one-out, {name}")
    for train, test in (("ict", "makehuman"), ("makehuman", "ict")):
        results, seconds = [], {}
        for method in ("cca", "kcca", "mean"):
            result, fit_s, predict_s = _cached(
                work, f"cross_{folders[train].name}_{folders[test].name}_{method}",
                lambda: _cross(data[train], data[test], method))
            results.append(result)
            seconds[f"{method}@{len(data[train])}"] = {"fit": fit_s, "predict": predict_s}
        runs.append({"train": train, "test": test, "heads": len(data[test]), "results": results, "seconds": seconds})
    return {"datasets": {k: str(v) for k, v in folders.items()}, "runs": runs, "checks": _checks(runs)}


def _checks(runs) -> dict:
    ict = next(r for r in runs if r["train"] == r["test"] == "ict")
    if not any(r["mode"] == "loo" for r in ict["results"]):
        return {}
    at = {(r["method"], r["n_train"]): r["mean_re"] for r in ict["results"]}
    n = 50 if ("kcca", 50) in at else max((k[1] for k in at if k[0] == "kcca"), default=None)
    if n is None:
        return {}
    kcca, cca, mean = at[("kcca", n)], at[("cca", n)], at[("mean", n)]
    refs = {"mean": mean}
    for ref in ("landmarks478", "landmarks478_skull"):
        if (ref, 0) in at:
            refs[ref] = at[(ref, 0)]
    return {
        "n": n,
        f"kcca_re_le_{TARGET_RE}": kcca <= TARGET_RE,
        "kcca_better_than_cca": kcca < cca,
        "both_better_than_references": all(kcca < v and cca < v for v in refs.values()),
        "references_checked": sorted(refs),
    }


def _print(doc) -> None:
    print(f"{'train':<10}{'test':<10}{'method':<20}{'mode':<9}{'n':>4}{'mean RE':>9}{'std':>8}"
          f"{'fit s':>8}{'predict ms':>11}")
    for run in doc["runs"]:
        for r in run["results"]:
            t = run["seconds"].get(f"{r['method']}@{r['n_train']}", {})
            fit = f"{t['fit']:.2f}" if t else "-"
            pred = f"{t['predict'] * 1000:.2f}" if t else "-"
            print(f"{run['train']:<10}{run['test']:<10}{r['method']:<20}{r['mode']:<9}{r['n_train']:>4}"
                  f"{r['mean_re']:>9.4f}{r['std_re']:>8.4f}{fit:>8}{pred:>11}")
    for run in doc["runs"]:
        if run.get("missing_references"):
            print(f"missing reference on {run['train']}: {', '.join(run['missing_references'])}")
    print("checks:", json.dumps(doc["checks"], sort_keys=True))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ict", help="an existing ICT dataset folder")
    parser.add_argument("--makehuman", help="an existing MakeHuman dataset folder")
    parser.add_argument("--seeds", default=None, help="seeds A:B of the datasets to build (default 0:61, --quick 0:12)")
    parser.add_argument("--work", default=str(ROOT / ".cache" / "datasets"),
                        help="where datasets are built and kept (shared with scripts/train_default_predictor.py)")
    parser.add_argument("--plot-dir", help="write Fig. 7-style plots of the leave-one-out runs here")
    parser.add_argument("--no-loo", action="store_true", help="skip the leave-one-out runs")
    parser.add_argument("--skull-heads", type=int, default=None,
                        help="heads per source for the skull-projected placement reference "
                             "(default 20, --quick 2; 0: skip)")
    parser.add_argument("--loo-json", action="append", default=[], metavar="SOURCE=FILE",
                        help="reuse the leave-one-out results of `usdautorig evaluate` for a source")
    add_options(parser)
    args = parser.parse_args()
    args.seeds = args.seeds or ("0:12" if args.quick else "0:61")
    args.skull_heads = (2 if args.quick else 20) if args.skull_heads is None else args.skull_heads
    if args.plot_dir:
        Path(args.plot_dir).mkdir(parents=True, exist_ok=True)  # before the long runs, not after
    doc = run(args)
    _print(doc)
    rec = Recorder("muscles")
    for run_ in doc["runs"]:
        for r in run_["results"]:
            case = f"{run_['train']}->{run_['test']} {r['mode']} n={r['n_train']}"
            rec.add(case, f"{r['method']} mean RE", r["mean_re"], "1")
        for key, t in run_["seconds"].items():
            case = f"{run_['train']}->{run_['test']} {key}"
            if isinstance(t, dict):  # cross-source: one fit, predictions per head
                rec.add(case, "fit", t.get("fit"), "s")
                rec.add(case, "predict", t.get("predict"), "s")
            else:  # leave-one-out: mean fit
                rec.add(case, "fit", t, "s")
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
