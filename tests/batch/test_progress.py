"""The progress line: drawn on a terminal (done, failed, running, ETA), silent otherwise; the log
has one line per head."""

from __future__ import annotations

import io

from usd_autorig.batch.progress import Progress
from usd_autorig.batch.worker import HeadResult


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _heads():
    return [HeadResult("a", "/in/a.obj", "ok", 0, wall=2.0, peak_rss_mb=512.0, worker="tcp://127.0.0.1:1"),
            HeadResult("b", "/in/b.obj", "failed", 3, stage="landmarks", message="/in/b.obj: no face found",
                       wall=1.0, worker="tcp://127.0.0.1:2"),
            HeadResult("c", "/in/c.obj", "skipped", 0)]


def test_progress_on_a_terminal_and_in_the_log(tmp_path):
    stream, log = _Terminal(), tmp_path / "batch.log"
    progress = Progress(4, stream=stream, log=log)
    progress.draw(running=2)
    for head in _heads():
        progress.head(head)
    progress.clear()
    assert stream.getvalue().endswith("\r\x1b[K")
    progress.close()
    frames = stream.getvalue().replace("\r\x1b[K", "").split("\r")
    assert "0/4  ok 0  failed 0  skipped 0  running 2  ETA -" in frames[1]
    assert "3/4  ok 1  failed 1  skipped 1  running 2  ETA" in frames[-1]
    assert "ETA -" not in frames[-1]  # two heads rigged, one left: an estimate
    assert stream.getvalue().endswith("\n")
    lines = [line.split("\t") for line in log.read_text().splitlines()]
    assert [line[1:6] for line in lines] == [["a", "ok", "exit=0", "stage=-", "2.00s"],
                                             ["b", "failed", "exit=3", "stage=landmarks", "1.00s"],
                                             ["c", "skipped", "exit=0", "stage=-", "0.00s"]]
    assert lines[0][6] == "512MiB" and lines[1][8] == "/in/b.obj: no face found"


def test_progress_is_quiet_when_not_a_terminal():
    stream = io.StringIO()
    progress = Progress(3, stream=stream)
    progress.draw(running=1)
    for head in _heads():
        progress.head(head)
    progress.close()
    assert stream.getvalue() == ""
