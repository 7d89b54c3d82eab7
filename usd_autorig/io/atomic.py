"""
atomic.py
---------

Atomic output across files: every file is written under a temporary name in its own folder
(``.<stem>.usdautorig-<pid>-<random>.tmp<ext>``); when all outputs of a command are complete, a
journal listing every (temporary, final) pair is written (itself by rename) in the first
output's folder, then the temporary files are renamed into place and the journal is removed.

A run killed before the journal exists leaves the old outputs untouched; one killed after it
is completed by the next run that writes into that folder (:func:`recover`: the journal is
replayed, renaming what is left), so the outputs end all new or all old, never mixed. Stale
temporary files of dead processes are removed at the same time. A failure (an exception) never
leaves a partial file behind and never clobbers an old one.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import secrets
from collections.abc import Iterator, Sequence
from pathlib import Path

from usd_autorig.errors import OutputError
from usd_autorig.io.confine import check_outputs

__all__ = ["check_writable", "recover", "staged", "staged_many", "write_bytes", "write_text"]

log = logging.getLogger(__name__)

#: what our temporary files and journals are called (the pid tells a live run from a dead one)
_OURS = re.compile(r"^\..*\.usdautorig-(\d+)-[0-9a-f]+\.(tmp.*|commit\.json|commit\.json\.tmp)$")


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


def _tag() -> str:
    return f"usdautorig-{os.getpid()}-{secrets.token_hex(4)}"


def _temp_name(path: Path) -> Path:
    # keep the extension last: USD and image writers pick the format from it
    return path.parent / f".{path.stem}.{_tag()}.tmp{path.suffix}"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover(folder: str | Path) -> None:
    """Finish or clean up what killed runs left in ``folder``.

    A journal of a dead process is replayed (its remaining temporary files renamed into place,
    then it is removed); temporary files of dead processes that no journal names are removed.
    """
    folder = Path(folder)
    try:
        names = os.listdir(folder)
    except OSError:
        return
    stale = [(n, m) for n in names if (m := _OURS.match(n)) and not _alive(int(m.group(1)))]
    for name, _ in stale:
        if name.endswith(".commit.json"):
            journal = folder / name
            try:
                pairs = json.loads(journal.read_text())
            except (OSError, ValueError):
                pairs = []
            for tmp, final in pairs:
                if os.path.exists(tmp):
                    os.replace(tmp, final)
            log.info("completed the output commit a killed run left in %s", folder)
            journal.unlink()
    for name, _ in stale:
        path = folder / name
        if not name.endswith(".commit.json") and path.exists():
            with contextlib.suppress(OSError):
                path.unlink()


def _commit(pairs: list[tuple[Path, Path]]) -> None:
    """Rename every temporary file into place, behind a journal (see the module docstring)."""
    journal = pairs[0][1].parent / f".{pairs[0][1].stem}.{_tag()}.commit.json"
    staging = journal.with_name(journal.name + ".tmp")
    with open(staging, "w") as handle:
        json.dump([[str(t), str(f)] for t, f in pairs], handle)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(staging, journal)
    for tmp, final in pairs:
        os.replace(tmp, final)
    os.unlink(journal)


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
    check_outputs(finals)
    for folder in dict.fromkeys(p.parent for p in finals if p is not None):
        recover(folder)
    temps = [None if p is None else _temp_name(p) for p in finals]
    try:
        yield temps
        for tmp, final in zip(temps, finals):
            if tmp is None:
                continue
            if not tmp.exists():
                raise OutputError("the writer produced no file", final)
        pairs = [(t, f) for t, f in zip(temps, finals) if t is not None]
        if pairs:
            _commit(pairs)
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
