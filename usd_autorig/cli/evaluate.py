"""``usdautorig evaluate DATASET [--report OUT.json] [--preview OUT.png] [--predictor PATH|default] [--json]``."""

from __future__ import annotations

import json
import logging
import sys

NAME = "evaluate"
#: needs the ``train`` extra
EXTRA = "train"
HELP = ("relative error of predicted muscles (Gao et al. Eqs. 7-9): leave-one-out CCA / KCCA curves and "
        "references, or a trained predictor held out")

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("dataset", help="dataset folder written by `usdautorig dataset`")
    parser.add_argument("--report", metavar="OUT.json", help="write the results as JSON")
    parser.add_argument("--preview", metavar="OUT.png", help="write a Fig. 7-style plot of the results (PNG)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON on stdout instead of a table")
    parser.add_argument("--predictor", metavar="PATH|default",
                        help="score this trained predictor on every head (held out); 'default' = the packaged one")
    parser.add_argument("--sizes", default=None,
                        help="leave-one-out training sizes, comma separated (default 10,30,50 and all heads "
                             "but one when there are more)")
    parser.add_argument("--methods", default="cca,kcca", help="leave-one-out methods (default cca,kcca)")


def _table(results) -> str:
    lines = [f"{'method':<14}{'mode':<9}{'n_train':>8}{'mean RE':>10}{'std':>9}"]
    for r in results:
        lines.append(f"{r['method']:<14}{r['mode']:<9}{r['n_train']:>8}{r['mean_re']:>10.4f}{r['std_re']:>9.4f}")
    return "\n".join(lines)


def run(args) -> int:
    from pathlib import Path

    from usd_autorig.errors import InputError
    from usd_autorig.io.atomic import check_writable, staged_many
    from usd_autorig.io.confine import check_outputs
    from usd_autorig.muscles.predictor import METHODS
    from usd_autorig.training.dataset import dataset_files
    from usd_autorig.training.estimator import MusclePredictor
    from usd_autorig.training.evaluate import (
        evaluate_predictor,
        leave_one_out,
        load_training_set,
        plot_results,
        reference_landmarks478,
    )

    predictor = [] if args.predictor in (None, "default") else [args.predictor]
    check_outputs([args.report, args.preview], [*dataset_files(args.dataset), *predictor])
    for out in (args.report, args.preview):
        if out is not None:
            check_writable(out)
    try:
        sizes = [10, 30, 50] if args.sizes is None else [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--sizes must be integers separated by commas, got {args.sizes!r}") from None
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in METHODS:
            raise InputError(f"unknown method {m!r} in --methods (choose from {', '.join(METHODS)})")
    data = load_training_set(args.dataset)
    results = []
    timings: dict = {}
    if args.predictor is not None:
        model = (MusclePredictor.load_default() if args.predictor == "default"
                 else MusclePredictor.load(args.predictor))
        try:
            results.append(evaluate_predictor(model, data))
        except InputError as error:
            raise InputError(error.message, args.predictor) from None
    else:
        if len(data) < 5:
            raise InputError(f"leave-one-out needs at least 5 heads, the dataset has {len(data)}", args.dataset)
        results.extend(leave_one_out(data, methods=[*methods, "mean"], sizes=sizes,
                                     extend=args.sizes is None, timings=timings))
    reference = reference_landmarks478(data)
    if reference is not None:
        results.append(reference)
    else:
        log.warning("reference 'landmarks478' missing: the dataset has no 478-point landmarks")
    document = {"dataset": data.description, "results": results,
                "seconds": {f"{m}@{n}": t for (m, n), t in sorted(timings.items())}}
    text = json.dumps(document, indent=2, sort_keys=True) + "\n"
    with staged_many([args.report, args.preview]) as (json_tmp, plot_tmp):
        if json_tmp is not None:
            json_tmp.write_text(text, encoding="utf-8")
        if plot_tmp is not None:
            plot_results(results, plot_tmp, title=f"Relative error per muscle: {Path(args.dataset).name}")
    sys.stdout.write(text if args.json else _table(results) + "\n")
    return 0
