"""The commit across files, killed (SIGKILL) at every step: before each folder's journal, after
them, between each rename and before the journals are removed. After the next run in those folders
(whichever folder it recovers first) the outputs are all old or all new, never mixed, and no
temporary file or journal is left; meanwhile a reader of an output the commit names refuses it."""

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

#: a child that commits three outputs (in two folders) and kills itself before the k-th rename
#: (1 and 2: the two journals' own renames; 3 to 5: the outputs') or, with k = 6, before the
#: journals are removed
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
        if k == 6 and str(p).endswith(".commit.json"):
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


def _kill_at(tmp_path: Path, step: int) -> Path:
    folder = tmp_path / "out"
    (folder / "rig_textures").mkdir(parents=True)
    for n in NAMES:
        (folder / n).write_bytes(b"old")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result = subprocess.run([sys.executable, "-c", _CHILD, str(folder), str(step)], env=env,
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == -signal.SIGKILL, result.stderr
    return folder


@pytest.mark.parametrize("textures_first", [False, True], ids=["rig-folder-first", "textures-first"])
@pytest.mark.parametrize("step", [1, 2, 3, 4, 5, 6])
def test_killed_commit_ends_all_old_or_all_new(tmp_path, step, textures_first):
    folder = _kill_at(tmp_path, step)
    if step == 1:
        assert _state(folder) == {b"old"}  # killed before any journal existed
    else:
        assert _leftovers(folder)  # a journal is there for the next run
    order = [folder, folder / "rig_textures"]
    for sub in (order[::-1] if textures_first else order):
        recover(sub)  # what the next run writing these outputs does first, in each output folder
    # decided once both journals exist (step 3 on): before that nothing had been renamed
    assert _state(folder) == ({b"old"} if step <= 2 else {b"new"})
    assert _leftovers(folder) == []


def test_one_recovered_folder_completes_the_whole_commit(tmp_path):
    folder = _kill_at(tmp_path, 4)  # one output renamed, two to go, one in the other folder
    recover(folder / "rig_textures")
    assert _state(folder) == {b"new"}
    assert _leftovers(folder) == []


def test_a_commit_killed_before_it_was_decided_leaves_readers_safe(tmp_path):
    from usd_autorig.io.atomic import unfinished_commit

    folder = _kill_at(tmp_path, 2)  # one journal of two: nothing renamed, every output old
    assert _leftovers(folder)
    assert all(unfinished_commit(folder / name) is None for name in NAMES)


@pytest.mark.parametrize("step", [3, 4, 6])
def test_readers_refuse_an_output_an_unfinished_commit_names(tmp_path, step):
    from usd_autorig.bake.validate import validate
    from usd_autorig.errors import InputError
    from usd_autorig.io.atomic import unfinished_commit
    from usd_autorig.io.load import load

    folder = _kill_at(tmp_path, step)
    for name in NAMES:
        assert unfinished_commit(folder / name) is not None, name
    for reader in (load, validate):
        with pytest.raises(InputError, match="commit unfinished") as caught:
            reader(folder / "rig.usda")
        assert caught.value.exit_code == 2
    with pytest.raises(InputError, match="commit unfinished"):
        validate(folder / "rig.glb")
    recover(folder)
    assert unfinished_commit(folder / "rig.usda") is None


def test_the_cli_says_so_in_one_line(tmp_path):
    folder = _kill_at(tmp_path, 4)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for command in (["info", str(folder / "rig.usda")], ["validate", str(folder / "rig.glb")]):
        result = subprocess.run([sys.executable, "-m", "usd_autorig", *command], env=env, capture_output=True,
                                text=True, timeout=300, check=False)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "commit unfinished" in lines[0] and "rig." in lines[0], lines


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
