"""
errors.py
---------

The exceptions the pipeline raises, each carrying the process exit code the CLI
returns for it, so a failure deep in a stage surfaces as one clear message.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILURE",
    "EXIT_NO_FACE",
    "EXIT_OK",
    "EXIT_OUTPUT",
    "AutorigError",
    "InputError",
    "NoFaceError",
    "OutputError",
    "StageError",
    "UsageError",
    "ValidationError",
    "excerpt",
    "failure_record",
]

#: exit codes of the ``usdautorig`` command
EXIT_OK = 0
EXIT_FAILURE = 1  # a stage or a validation failed
EXIT_BAD_INPUT = 2  # unreadable, malformed or unusable input (also argparse usage errors)
EXIT_NO_FACE = 3  # the input loads but no face was found on it
EXIT_OUTPUT = 4  # an output path cannot be written


#: the location prefix of USD's C++ errors ("Error in 'pxrInternal_..::Fn' at line 12 in file x.cpp : ")
_CPP_WHERE = re.compile(r"(Error in )?'?pxrInternal\S*'? at line \d+ in file \S+ : |\bpxrInternal_\w+::")


def excerpt(text: str, limit: int = 160) -> str:
    """``text`` as a short single line for an error message: C++ locations dropped, whitespace
    collapsed, at most ``limit`` characters (a file's bad content is never echoed at length)."""
    line = " ".join(_CPP_WHERE.sub("", str(text)).split())
    line = "".join(c if c.isprintable() else "?" for c in line)
    return line if len(line) <= limit else line[: limit - 3] + "..."


class AutorigError(Exception):
    """Base of every error the tool reports to a user.

    Parameters
    ----------
    message : str
        What went wrong, in one sentence.
    path : str or Path, optional
        The file the problem is about; it is named first in ``str(error)``.
    """

    exit_code = EXIT_FAILURE
    #: the pipeline stage that failed, when a stage did (set by :func:`usd_autorig.pipeline.rig`)
    stage: str | None = None

    def __init__(self, message: str, path: str | Path | None = None):
        message = excerpt(message, 300)  # one line; a file's bad content is never echoed at length
        self.message = message
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class InputError(AutorigError):
    """The input file cannot be read or holds no usable head mesh."""

    exit_code = EXIT_BAD_INPUT


class UsageError(AutorigError):
    """The command was asked for something it does not offer (an unknown shape name, a bad option value)."""

    exit_code = EXIT_BAD_INPUT


class NoFaceError(AutorigError):
    """The head loads, but the face detector found no face on any view.

    Parameters
    ----------
    message, path
        As :class:`AutorigError`.
    score : float
        The best face score of the views tried.
    views : int
        How many views were tried.
    best_view : object, optional
        The view that scored best (a :class:`usd_autorig.render.offscreen.View`).
    """

    exit_code = EXIT_NO_FACE

    def __init__(self, message: str, path: str | Path | None = None, *, score: float = 0.0, views: int = 0,
                 best_view: object = None):
        super().__init__(message, path)
        self.score = float(score)
        self.views = int(views)
        self.best_view = best_view


class OutputError(AutorigError):
    """An output path cannot be written."""

    exit_code = EXIT_OUTPUT


def failure_record(error: BaseException, stage: str | None = None) -> dict:
    """What a failed run reports to automation: ``{"ok": false, "error", "exit_code", "stage"}``.

    ``error`` is any exception: a user-facing :class:`AutorigError` gives its
    message and exit code, anything else is an internal failure (exit 1).
    ``stage`` defaults to the error's own ``stage``.
    """
    if isinstance(error, AutorigError):
        message, code = str(error), error.exit_code
        stage = stage or error.stage
    else:
        message, code = f"internal failure: {type(error).__name__}: {error}", EXIT_FAILURE
        stage = stage or getattr(error, "stage", None)
    return {"ok": False, "error": message, "exit_code": int(code), "stage": stage}


class StageError(AutorigError):
    """A pipeline stage failed on an input that loaded."""

    exit_code = EXIT_FAILURE


class ValidationError(AutorigError):
    """A written file failed validation."""

    exit_code = EXIT_FAILURE
