"""
atomic.py
---------

Atomic output across files: every file is written under a temporary name in its own folder
(``.<stem>.usdautorig-<pid>-<random>.tmp<ext>``); when all outputs of a command are complete, a
journal listing every (temporary, final) pair and every journal of the commit is written (itself
by rename) in each folder the outputs go to, then the temporary files are renamed into place and
the journals are removed.

The commit is decided once every one of its journals exists. A run killed before that leaves the
old outputs untouched (nothing was renamed yet; the next run rolls it back); one killed after it
is completed by the next run that writes into any of those folders (:func:`recover`: the journal
is replayed, renaming what is left), so the outputs end all new or all old, never mixed, whatever
folder is recovered first. Stale temporary files of dead processes are removed at the same time. A
failure (an exception) never leaves a partial file behind and never clobbers an old one. A reader
of an output that a killed commit still names learns it from :func:`unfinished_commit` (``load``
and ``validate`` refuse such a file, exit 2, rather than read one that may not match the files
written with it).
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

__all__ = ["check_writable", "recover", "staged", "staged_many", "UNFINISHED", "unfinished_commit", "write_bytes", "write_text"]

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


def _read_journal(journal: Path) -> tuple[list[tuple[str, str]], list[str]]:
    """(pairs, journals of the commit) of a journal; an unreadable one names nothing but itself."""
    try:
        doc = json.loads(journal.read_text())
    except (OSError, ValueError):
        return [], [str(journal)]
    if isinstance(doc, list):  # a journal of an older version: one folder, its pairs only
        return [tuple(p) for p in doc], [str(journal)]
    return [tuple(p) for p in doc.get("pairs", [])], [str(j) for j in doc.get("journals", [journal])]


def _dead_journals(folder: Path) -> list[Path]:
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return [folder / n for n in sorted(names)
            if n.endswith(".commit.json") and (m := _OURS.match(n)) and not _alive(int(m.group(1)))]


def recover(folder: str | Path) -> None:
    """Finish or clean up what killed runs left in ``folder``.

    A journal of a dead process is replayed when every journal of its commit exists (its
    remaining temporary files renamed into place, in every folder), else rolled back (its
    temporary files removed: nothing had been renamed); then its journals are removed.
    Temporary files of dead processes that no journal names are removed.
    """
    folder = Path(folder)
    for journal in _dead_journals(folder):
        pairs, journals = _read_journal(journal)
        decided = all(os.path.exists(j) for j in journals)
        for tmp, final in pairs:
            if os.path.exists(tmp):
                if decided:
                    os.replace(tmp, final)
                else:
                    with contextlib.suppress(OSError):
                        os.unlink(tmp)
        log.info("%s the output commit a killed run left in %s", "completed" if decided else "rolled back", folder)
        for j in journals:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(j)
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        m = _OURS.match(name)
        if m and not _alive(int(m.group(1))) and not name.endswith(".commit.json"):
            with contextlib.suppress(OSError):
                (folder / name).unlink()


#: what a reader says of a file an unfinished commit names
UNFINISHED = ("a killed run left this file's commit unfinished ({journal}): it may not match the files "
              "written with it; the next usdautorig run writing into its folder completes the commit")


def unfinished_commit(path: str | Path) -> Path | None:
    """The journal of a killed run's decided but unfinished commit that names ``path``, if any.

    Such a file may be an old output beside new ones of the same command (or the reverse) until
    :func:`recover` runs in its folder (the next run writing there). A commit killed before it was
    decided renamed nothing: its outputs are all old, and readers are safe (None).
    """
    path = Path(path).absolute()
    for journal in _dead_journals(path.parent):
        pairs, journals = _read_journal(journal)
        if not all(os.path.exists(j) for j in journals):
            continue
        if any(Path(final).absolute() == path or Path(tmp).absolute() == path for tmp, final in pairs):
            return journal
    return None


def _commit(pairs: list[tuple[Path, Path]]) -> None:
    """Rename every temporary file into place, behind a journal in each folder (module docstring)."""
    tag = _tag()
    journals = []
    for folder in dict.fromkeys(f.parent for _, f in pairs):
        stem = next(f.stem for _, f in pairs if f.parent == folder)
        journals.append(folder / f".{stem}.{tag}.commit.json")
    doc = {"pairs": [[str(t), str(f)] for t, f in pairs], "journals": [str(j) for j in journals]}
    for journal in journals:
        staging = journal.with_name(journal.name + ".tmp")
        with open(staging, "w") as handle:
            json.dump(doc, handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(staging, journal)
    for tmp, final in pairs:
        os.replace(tmp, final)
    for journal in journals:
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
