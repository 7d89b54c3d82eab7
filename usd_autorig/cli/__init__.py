"""
cli
---

The ``usdautorig`` command: a thin argparse layer over the library.

Each subcommand lives in its own module of this package and exposes
``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; heavy
imports happen inside ``run`` so ``usdautorig --help`` stays fast.
Results go to stdout, progress and diagnostics to stderr. Exit codes are those
of :mod:`usd_autorig.errors` (0 ok, 1 failure, 2 bad input or usage, 3 no face,
4 unwritable output). A command run with ``--json`` (the flag that prints its
result on stdout) prints one JSON object on failure too: ``{"ok": false,
"error", "exit_code", "stage"}``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Sequence

from usd_autorig import __version__
from usd_autorig.errors import EXIT_BAD_INPUT, EXIT_FAILURE, AutorigError, excerpt, failure_record

__all__ = ["main"]

log = logging.getLogger("usd_autorig")

#: subcommand modules, in the order ``--help`` lists them
_COMMANDS = (
    "info",
    "landmarks",
    "muscles",
    "expressions",
    "rig",
    "batch",
    "view",
    "animate",
    "validate",
    "dataset",
    "train",
    "evaluate",
)


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usdautorig",
        description="Turn a static head mesh into a muscle-based facial rig, baked to UsdSkel and glTF.",
    )
    parser.add_argument(
        "--version",
        action="version",
        version=f"usdautorig {__version__} (Python {sys.version.split()[0]})",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging and full tracebacks")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors on stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        module = importlib.import_module(f"{__name__}.{name}")
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _configure_logging(verbose: bool, quiet: bool) -> None:
    level = logging.DEBUG if verbose else logging.ERROR if quiet else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    handler.setLevel(level)  # -q quiets stderr only: warnings still reach the run report
    log.handlers[:] = [handler]
    log.setLevel(min(level, logging.WARNING))
    log.propagate = False


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``usdautorig`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit code."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    _configure_logging(args.verbose, args.quiet)
    try:
        return int(args._run(args))
    except AutorigError as error:
        if args.verbose:
            log.exception("error: %s", error)
        else:
            log.error("error: %s", error)
        _json_failure(args, error)
        return error.exit_code
    except KeyboardInterrupt:
        log.error("error: interrupted")
        return 130
    except MemoryError:
        log.error("error: out of memory (lower --max-triangles, use a lighter head or free memory)")
        return EXIT_BAD_INPUT
    except Exception as error:  # a bug, not a user error: say so, keep the trace with -v
        log.error("error: internal failure: %s: %s (run with -v for the traceback)", type(error).__name__,
                  excerpt(str(error)))
        if args.verbose:
            log.exception("traceback")
        _json_failure(args, error)
        return EXIT_FAILURE


def _json_failure(args, error: BaseException) -> None:
    """With ``--json`` as a stdout switch, the failure as one JSON object on stdout."""
    if getattr(args, "json", None) is True:
        sys.stdout.write(json.dumps(failure_record(error), sort_keys=True) + "\n")
