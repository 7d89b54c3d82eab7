"""The commit across files, killed (SIGKILL) at every step: before the journal, after it, between
each rename and before the journal is removed. After the next run in that folder the outputs are
all old or all new, never mixed, and no temporary file or journal is left."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from usd_autorig.io.atomic import recover, staged_many

ROOT = Path(__file__).resolve().parents[2]
NAMES = ("rig.usda", "rig.glb", "rig_textures/skin.png")

#: a child that commits three outputs and kills itself before the k-th rename (1 = the
#: journal's own rename) or, with k = 5, before the journal is removed
_CHILD = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    from usd_autorig.io import atomic

    folder, k = Path(sys.argv[1]), int(sys.argv[2])
    calls = {"replace": 0}
    real_replace, real_unlink = os.replace, os.unlink

    def replace(a, b):
        calls["replace"] += 1
        if calls["replace"] == k:
            os.kill(os.getpid(), signal.SIGKILL)
        return real_replace(a, b)

    def unlink(p, *args, **kw):
        if k == 5 and str(p).endswith(".commit.json"):
            os.kill(os.getpid(), signal.SIGKILL)
        return real_unlink(p, *args, **kw)

    atomic.os.replace, atomic.os.unlink = replace, unlink
    finals = [folder / n for n in NAMES]
    with atomic.staged_many(finals) as temps:
        for t in temps:
            t.write_bytes(b"new")
    """).replace("NAMES", repr(NAMES))


def _state(folder: Path) -> set[bytes]:
    return {(folder / n).read_bytes() for n in NAMES}


def _leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*usdautorig-*"))


@pytest.mark.parametrize("step", [1, 2, 3, 4, 5])
def test_killed_commit_ends_all_old_or_all_new(tmp_path, step):
    folder = tmp_path / "out"
    (folder / "rig_textures").mkdir(parents=True)
    for n in NAMES:
        (folder / n).write_bytes(b"old")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result = subprocess.run([sys.executable, "-c", _CHILD, str(folder), str(step)], env=env,
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == -signal.SIGKILL, result.stderr
    if step == 1:
        assert _state(folder) == {b"old"}  # killed before the journal existed
    else:
        assert _leftovers(folder)  # the journal is there for the next run
    for sub in (folder, folder / "rig_textures"):
        recover(sub)  # what the next run writing these outputs does first, in each output folder
    assert _state(folder) == ({b"old"} if step == 1 else {b"new"})
    assert _leftovers(folder) == []


def test_stale_temporary_files_of_a_dead_run_are_removed_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True)
    pid = int(dead.stdout)
    stale = tmp_path / f".rig.usdautorig-{pid}-0a1b2c3d.tmp.usda"
    stale.write_bytes(b"x" * 1000)
    live = tmp_path / f".rig.usdautorig-{os.getpid()}-0a1b2c3d.tmp.glb"
    live.write_bytes(b"y")
    with staged_many([tmp_path / "other.json"]) as (tmp,):
        tmp.write_text("{}")
    assert not stale.exists() and live.exists() and (tmp_path / "other.json").read_text() == "{}"


def test_two_outputs_on_one_file_are_refused_before_writing(tmp_path):
    from usd_autorig.errors import OutputError

    target = tmp_path / "a.json"
    target.write_text("keep")
    os.symlink(target, tmp_path / "b.json")
    with pytest.raises(OutputError, match="two outputs are one file"), \
            staged_many([target, tmp_path / "b.json"]) as temps:
        for t in temps:
            t.write_text("new")
    assert target.read_text() == "keep"
