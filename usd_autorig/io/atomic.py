"""
atomic.py
---------

Atomic output: every file is written under a temporary name in its own folder
and renamed into place only when all outputs of a command are complete, so a
failure never leaves a partial file behind and never clobbers an old one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from usd_autorig.errors import OutputError

__all__ = ["check_writable", "staged", "staged_many", "write_bytes", "write_text"]


def check_writable(path: str | Path) -> Path:
    """Fail early when ``path`` cannot be created: before any work starts.

    Parameters
    ----------
    path : str or Path
        An output file path; its folder must exist and be writable, and the
        path itself must not be a folder.

    Returns
    -------
    Path
        The path, absolute.
    """
    path = Path(path).absolute()
    if path.is_dir():
        raise OutputError("is a folder, not a file", path)
    folder = path.parent
    if not folder.is_dir():
        raise OutputError(f"the folder {folder} does not exist", path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"the folder {folder} is not writable", path)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError("exists and is not writable", path)
    return path


def _temp_name(path: Path) -> Path:
    # keep the extension last: USD and image writers pick the format from it
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    os.unlink(name)
    return Path(name)


@contextlib.contextmanager
def staged_many(paths: Sequence[str | Path | None]) -> Iterator[list[Path | None]]:
    """Temporary paths for several outputs, renamed into place together.

    Parameters
    ----------
    paths : sequence of str, Path or None
        Final output paths; ``None`` entries are passed through as ``None``.

    Yields
    ------
    list of Path or None
        One temporary path per output, in the same folder as its final path.
        The caller writes each; when the block ends without an exception every
        temporary file is renamed to its final path (``os.replace``), otherwise
        all of them are removed and nothing is left behind.
    """
    finals = [None if p is None else check_writable(p) for p in paths]
    temps = [None if p is None else _temp_name(p) for p in finals]
    try:
        yield temps
        for tmp, final in zip(temps, finals):
            if tmp is None:
                continue
            if not tmp.exists():
                raise OutputError("the writer produced no file", final)
        for tmp, final in zip(temps, finals):
            if tmp is not None:
                os.replace(tmp, final)
    finally:
        for tmp in temps:
            if tmp is not None and tmp.exists():
                with contextlib.suppress(OSError):
                    tmp.unlink()


@contextlib.contextmanager
def staged(path: str | Path) -> Iterator[Path]:
    """One temporary path renamed to ``path`` when the block succeeds."""
    with staged_many([path]) as (tmp,):
        yield tmp


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the final path."""
    with staged(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the final path."""
    return write_bytes(path, text.encode("utf-8"))
