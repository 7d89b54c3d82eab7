"""
cli
---

The ``usdautorig`` command: a thin argparse layer over the library.

Each subcommand lives in its own module of this package and exposes
``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int`` (and
``EXTRA`` when it needs an optional extra of the package); heavy imports happen
inside ``run`` so ``usdautorig --help`` stays fast.

One convention for every command: results go to stdout (``--json``: as JSON),
progress and diagnostics to stderr; files are named by ``-o``/``--output``,
``--report``, ``--preview`` and ``--overlay``; seeds use one syntax
(:mod:`usd_autorig.cli.seeds`); ``-v``/``-q`` go before or after the command.
Exit codes are those of :mod:`usd_autorig.errors` (0 ok, 1 failure, 2 bad
input or usage, 3 no face, 4 unwritable output). A command run with ``--json``
prints one JSON object on failure too: ``{"ok": false, "error", "exit_code",
"stage"}``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Sequence

from usd_autorig import __version__
from usd_autorig.errors import EXIT_BAD_INPUT, EXIT_FAILURE, AutorigError, InputError, excerpt, failure_record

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
    "calibrate",
)

#: the import names each optional extra brings (``pip install usd-autorig[EXTRA]``)
_EXTRAS = {"train": ("sklearn", "cca_zoo")}


def _logging_options(parser: argparse.ArgumentParser, default) -> None:
    parser.add_argument("-v", "--verbose", action="store_true", default=default,
                        help="debug logging and full tracebacks")
    parser.add_argument("-q", "--quiet", action="store_true", default=default, help="only errors on stderr")


def _missing_module(extra: str) -> str | None:
    """The first module of ``extra`` that does not import, or None when the extra is installed."""
    for name in _EXTRAS[extra]:
        try:
            importlib.import_module(name)
        except ImportError:
            return name
    return None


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
    _logging_options(parser, default=False)
    # the same flags after the command; SUPPRESS keeps the values given before it
    after = argparse.ArgumentParser(add_help=False)
    _logging_options(after, default=argparse.SUPPRESS)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        module = importlib.import_module(f"{__name__}.{name}")
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP, parents=[after])
        module.add_arguments(p)
        p.set_defaults(_run=module.run, _extra=getattr(module, "EXTRA", None))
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
        if args._extra is not None and (missing := _missing_module(args._extra)) is not None:
            raise InputError(f"usdautorig {args.command} needs the {args._extra} extra (no module {missing!r}): "
                             f"pip install usd-autorig[{args._extra}]")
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
