"""``usdautorig batch INPUTS... -o OUTDIR [--jobs N | --scheduler tcp://HOST:PORT] [--resume]``."""

from __future__ import annotations

import logging
import sys

from usd_autorig.io.confine import DEFAULT_MAX_TRIANGLES

NAME = "batch"
HELP = "rig many heads (files, folders, globs, CSV/JSON manifests) on Dask: a local cluster or a farm"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("inputs", nargs="+", metavar="INPUT",
                        help="head files, folders, globs (quoted; ** recurses) or manifests (.csv, .json: one row per "
                             "head with input and optional name, shapes, predictor, gltf, usdz, preview, hero, "
                             "profile, jaw, mouth_bag, units, strict, max_triangles)")
    parser.add_argument("-o", "--outdir", required=True, help="the batch's folder: OUTDIR/<name>/ per head, "
                                                              "summary.json, summary.csv, index.html")
    parser.add_argument("--shapes", default="arkit,emotions,muscles",
                        help="shapes of heads a manifest does not set, as `usdautorig rig --shapes` (default: %(default)s)")
    parser.add_argument("--predictor", help="muscle predictor of heads a manifest does not set, as `usdautorig rig`")
    parser.add_argument("--gltf", action="store_true", help="also write OUTDIR/<name>/<name>.glb")
    parser.add_argument("--usdz", action="store_true", help="write the rig as .usdz rather than .usdc")
    parser.add_argument("--no-preview", dest="preview", action="store_false", help="no contact sheets")
    parser.add_argument("--hero", action="store_true", help="also write OUTDIR/<name>/<name>_hero.png (as `rig --hero`)")
    parser.add_argument("--profile", choices=("full", "arkit", "game"), default="full",
                        help="profile of heads a manifest does not set, as `usdautorig rig --profile` (arkit: .usdz)")
    parser.add_argument("--jaw", choices=("blendshape", "joint"), default="blendshape",
                        help="jaw of heads a manifest does not set, as `usdautorig rig --jaw`")
    parser.add_argument("--no-mouth-bag", dest="mouth_bag", action="store_false",
                        help="no mouth bag for heads a manifest does not set, as `usdautorig rig --no-mouth-bag`")
    parser.add_argument("--units", help="unit of heads a manifest does not set whose file does not say, "
                                        "as `usdautorig rig --units`")
    parser.add_argument("--strict", action="store_true",
                        help="for heads a manifest does not set: refuse an input that names a file outside its own "
                             "folder, as `usdautorig rig --strict` (default: skip that file with a warning)")
    parser.add_argument("--max-triangles", type=int, default=DEFAULT_MAX_TRIANGLES, metavar="N",
                        help="for heads a manifest does not set: refuse inputs with more triangles, as "
                             "`usdautorig rig --max-triangles` (default %(default)s)")
    parser.add_argument("--resume", action="store_true",
                        help="skip heads whose outputs exist with the same input content, options and tool version")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("-j", "--jobs", type=int, help="worker processes of the local cluster (default: the cores)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask scheduler")
    parser.add_argument("--threads", type=int,
                        help="solver threads per worker (default: each host's cores over its workers)")
    parser.add_argument("--memory-limit", default="auto",
                        help="memory per local worker, as Dask takes it ('auto', '4GiB', 'none'; default: %(default)s)")
    parser.add_argument("--dashboard", default="127.0.0.1:0", metavar="HOST:PORT|off",
                        help="where the local cluster's dashboard listens (bokeh, in the batch extra); its address "
                             "is printed on stderr when it is up; 'off': none (default: %(default)s, a free port)")
    parser.add_argument("--log", metavar="FILE", help="append one line per finished head to FILE")


def run(args) -> int:
    from usd_autorig.batch import rig_many
    from usd_autorig.errors import UsageError

    if args.threads is not None and args.threads < 1:
        raise UsageError(f"--threads must be at least 1, not {args.threads}")
    limit = None if str(args.memory_limit).lower() in ("none", "0") else args.memory_limit
    dashboard = None if str(args.dashboard).strip().lower() in ("off", "none", "") else args.dashboard
    result = rig_many(args.inputs, args.outdir, shapes=args.shapes, predictor=args.predictor, gltf=args.gltf,
                      usdz=args.usdz, preview=args.preview, hero=args.hero, profile=args.profile, jaw=args.jaw,
                      mouth_bag=args.mouth_bag, units=args.units, strict=args.strict,
                      max_triangles=args.max_triangles, resume=args.resume, jobs=args.jobs,
                      scheduler=args.scheduler, threads=args.threads, memory_limit=limit, dashboard=dashboard,
                      log_file=args.log)
    counts = {}
    for head in result.heads:
        counts[head.status] = counts.get(head.status, 0) + 1
    log.info("batch: %s in %.1f s on %d worker(s)", ", ".join(f"{v} {k}" for k, v in sorted(counts.items())),
             result.seconds["total"], result.workers)
    for kind in ("html", "json", "csv"):
        sys.stdout.write(f"{result.summary[kind]}\n")
    return result.exit_code
