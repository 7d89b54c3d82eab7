"""
errors.py
---------

The exceptions the pipeline raises, each carrying the process exit code the CLI
returns for it, so a failure deep in a stage surfaces as one clear message.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "AutorigError",
    "InputError",
    "NoFaceError",
    "OutputError",
    "StageError",
    "ValidationError",
    "EXIT_OK",
    "EXIT_FAILURE",
    "EXIT_BAD_INPUT",
    "EXIT_NO_FACE",
    "EXIT_OUTPUT",
]

#: exit codes of the ``usdautorig`` command
EXIT_OK = 0
EXIT_FAILURE = 1  # a stage or a validation failed
EXIT_BAD_INPUT = 2  # unreadable, malformed or unusable input (also argparse usage errors)
EXIT_NO_FACE = 3  # the input loads but no face was found on it
EXIT_OUTPUT = 4  # an output path cannot be written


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

    def __init__(self, message: str, path: str | Path | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class InputError(AutorigError):
    """The input file cannot be read or holds no usable head mesh."""

    exit_code = EXIT_BAD_INPUT


class NoFaceError(AutorigError):
    """The head loads, but the face detector found no face on any view."""

    exit_code = EXIT_NO_FACE


class OutputError(AutorigError):
    """An output path cannot be written."""

    exit_code = EXIT_OUTPUT


class StageError(AutorigError):
    """A pipeline stage failed on an input that loaded."""

    exit_code = EXIT_FAILURE


class ValidationError(AutorigError):
    """A written file failed validation."""

    exit_code = EXIT_FAILURE
