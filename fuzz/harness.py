"""
harness.py
----------

The loop every fuzz target shares: each input libFuzzer makes is written to a fresh file with the
format's extension in a private folder and loaded; a clean refusal (``InputError``) is the expected
outcome of garbage. A finding is anything else: an exception that escapes, a crash, a hang, memory
past the limit, and also a refusal that only the loader's catch-all made (an ``InputError`` caused
by an exception the readers did not anticipate, e.g. an ``IndexError`` deep in a parser), unless
that exception is a parser's own report of a malformed file (:data:`PARSER_ERRORS`).

Run a target with ``python fuzz/fuzz_obj.py fuzz/corpus/obj -max_total_time=60`` or
``make fuzz FUZZ_SECONDS=60`` (every target in turn). The seeds (small valid files) are written
into the corpus folder when it is empty.
"""

from __future__ import annotations

import itertools
import logging
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import atheris

with atheris.instrument_imports(include=["usd_autorig"]):
    from usd_autorig.errors import InputError
    from usd_autorig.io.load import load

logging.disable(logging.CRITICAL)  # the loader's warnings are expected on garbage


def _parser_errors() -> tuple[type, ...]:
    import json

    import plyfile
    from pxr import Tf

    return (json.JSONDecodeError, UnicodeDecodeError, plyfile.PlyParseError, Tf.ErrorException)


#: exceptions that are a parser's own verdict on a malformed file (the loader wraps them cleanly)
PARSER_ERRORS = _parser_errors()


def run(extension: str, seeds: Callable[[], dict[str, bytes]]) -> None:
    """Fuzz :func:`usd_autorig.io.load.load` on files ending in ``extension``."""
    args = [a for a in sys.argv[1:] if not a.startswith("-")]
    if args:
        corpus = Path(args[0])
        corpus.mkdir(parents=True, exist_ok=True)
        if not any(corpus.iterdir()):
            for name, data in seeds().items():
                (corpus / name).write_bytes(data)
    work = Path(tempfile.mkdtemp(prefix="usdautorig-fuzz-"))
    counter = itertools.count()

    def one(data: bytes) -> None:
        path = work / f"f{next(counter)}{extension}"  # a new name: USD caches layers by path
        path.write_bytes(data)
        try:
            load(path, max_triangles=200_000)
        except InputError as error:
            cause = error.__cause__
            if cause is not None and not isinstance(cause, PARSER_ERRORS):
                raise
        finally:
            os.unlink(path)

    atheris.Setup(sys.argv, one)
    atheris.Fuzz()
