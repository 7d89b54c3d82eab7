"""
progress.py
-----------

A batch's progress: one redrawn line on stderr when it is a terminal (heads done, failed,
running, skipped, and the ETA), nothing when it is not; and with ``--log FILE``, one line per
finished head appended to that file (time, name, status, exit code, stage, seconds, peak memory,
worker, message; tab-separated).
"""

from __future__ import annotations

import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import TextIO

from usd_autorig.batch.worker import HeadResult

__all__ = ["Progress"]


class Progress:
    """Progress of ``total`` heads.

    Parameters
    ----------
    total : int
        Heads in the batch (skipped ones included).
    stream : file, optional
        Where the bar goes (default ``sys.stderr``); drawn only when it is a terminal.
    log : str or Path, optional
        A file to append one line per finished head to.
    """

    def __init__(self, total: int, stream: TextIO | None = None, log: str | Path | None = None):
        self.total = total
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.counts = {"ok": 0, "failed": 0, "skipped": 0}
        self.running = 0
        self._start = time.monotonic()
        self._log = None if log is None else open(log, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()

    def head(self, result: HeadResult) -> None:
        """Count a finished (or skipped) head and log its line."""
        self.counts[result.status] = self.counts.get(result.status, 0) + 1
        if self._log is not None:
            when = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
            peak = "" if result.peak_rss_mb is None else f"{result.peak_rss_mb:.0f}MiB"
            fields = (when, result.name, result.status, f"exit={result.exit_code}", f"stage={result.stage or '-'}",
                      f"{result.wall:.2f}s", peak, result.worker, result.message.replace("\n", " "))
            self._log.write("\t".join(fields) + "\n")
            self._log.flush()
        self.draw()

    def draw(self, running: int | None = None) -> None:
        """Redraw the bar (``running``: heads on a worker now)."""
        if running is not None:
            self.running = running
        if not self.tty:
            return
        finished = sum(self.counts.values())
        worked = finished - self.counts["skipped"]
        elapsed = time.monotonic() - self._start
        left = self.total - finished
        eta = f"{elapsed / worked * left:.0f} s" if worked and left else "-"
        width = 24
        filled = int(width * finished / max(self.total, 1))
        bar = "#" * filled + "." * (width - filled)
        self.stream.write(f"\r[{bar}] {finished}/{self.total}  ok {self.counts['ok']}  failed {self.counts['failed']}"
                          f"  skipped {self.counts['skipped']}  running {self.running}  ETA {eta}   ")
        self.stream.flush()

    def clear(self) -> None:
        """Wipe the bar's line (before a message is logged on the same terminal)."""
        if self.tty:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def close(self) -> None:
        """End the bar's line and close the log."""
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
        if self._log is not None:
            self._log.close()
            self._log = None
