"""``usdautorig train DATASET... -o PREDICTOR.npz [--method kcca|cca]``: fit a muscle predictor."""

from __future__ import annotations

import json
import logging
import sys

NAME = "train"
#: needs the ``train`` extra
EXTRA = "train"
HELP = "train a muscle predictor (CCA or kernel CCA) on rigged training heads"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("datasets", nargs="+", metavar="DATASET",
                        help="dataset folder(s) written by `usdautorig dataset`; several are pooled")
    parser.add_argument("-o", "--output", required=True, help="predictor file to write (.npz)")
    parser.add_argument("--method", choices=("kcca", "cca"), default="kcca", help="learning method (default kcca)")
    parser.add_argument("--cv", type=int, default=5, help="cross-validation folds for the hyper-parameters")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout instead of a line")


def run(args) -> int:
    import time

    from usd_autorig.errors import InputError
    from usd_autorig.io.atomic import check_writable
    from usd_autorig.io.confine import check_outputs
    from usd_autorig.training.dataset import dataset_files, pool
    from usd_autorig.training.estimator import MIN_HEADS, MusclePredictor
    from usd_autorig.training.evaluate import load_training_set

    check_outputs([args.output], [f for d in args.datasets for f in dataset_files(d)])
    check_writable(args.output)
    data = pool([(p, load_training_set(p)) for p in args.datasets])
    if len(data) < MIN_HEADS:
        raise InputError(f"only {len(data)} heads: training needs at least {MIN_HEADS}", args.datasets[0])
    log.info("training %s on %d heads", args.method, len(data))
    t0 = time.perf_counter()
    model = MusclePredictor(args.method, cv=args.cv).fit(
        data.landmarks, data.endpoints.reshape(len(data), -1, 3),
        muscle_names=data.muscle_names, landmark_names=data.landmark_names,
        training_set=data.description,
    )
    seconds = time.perf_counter() - t0
    model.save(args.output)
    summary = {"output": str(args.output), "method": args.method, "n_heads": len(data),
               "hyperparameters": model.hyperparameters_, "cv_error": model.cv_error_, "seconds": seconds}
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    else:
        sys.stdout.write(f"{args.output}: {args.method} on {len(data)} heads in {seconds:.1f} s, "
                         f"cv error {model.cv_error_:.4g}, {model.hyperparameters_}\n")
    return 0
