"""Every hostile case of :mod:`corpus`, run as the command a farm would run, under a syscall trace:
the exit code, a clean one-line message, nothing written on failure, the input unchanged, and no
file outside the input's folder opened or copied into an output."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from corpus import CANARY, CASES, ROOT

STRACE = shutil.which("strace")
_OPEN = re.compile(r'\b(?:openat2?|open|creat)\((?:AT_FDCWD, |\d+, )?"([^"]*)"')


def _snapshot(folder: Path) -> dict[str, str]:
    """Every entry under ``folder``: file -> sha256, symlink -> its target."""
    out = {}
    if not folder.exists():
        return out
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_symlink():
            out[rel] = "-> " + os.readlink(path)
        elif path.is_file():
            size = path.stat().st_size
            with open(path, "rb") as handle:  # sparse giants: their size and first megabyte
                head = handle.read(1 << 20) if size > 64 << 20 else handle.read()
            out[rel] = f"{size}:{hashlib.sha256(head).hexdigest()}"
        else:
            out[rel] = "dir"
    return out


def _run(argv: list[str], trace: Path | None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", "import sys; from usd_autorig.cli import main; sys.exit(main(sys.argv[1:]))", *argv]
    if trace is not None:
        cmd = [STRACE, "-f", "-qq", "-e", "trace=open,openat,openat2,creat", "-o", str(trace), *cmd]
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900, check=False)


def _opened(trace: Path) -> list[str]:
    paths = []
    for line in trace.read_text(errors="replace").splitlines():
        for m in _OPEN.finditer(line):
            paths.append(m.group(1))
    return paths


@pytest.mark.parametrize("case", [pytest.param(c, id=c.name, marks=[pytest.mark.slow] if c.slow else [])
                                  for c in CASES])
def test_hostile_case(case, tmp_path):
    if STRACE is None and os.environ.get("CI"):
        pytest.fail("strace is needed to trace reads (.ci/consumers.sh installs it)")
    root = tmp_path / "case"
    root.mkdir()
    argv = case.make(root)
    (root / "out").mkdir(exist_ok=True)
    before_in, before_out = _snapshot(root / "input"), _snapshot(root / "out")
    before_outside = _snapshot(root / "outside")
    trace = tmp_path / "trace.txt" if STRACE else None
    result = _run(argv, trace)
    err = result.stderr

    assert result.returncode == case.exit, f"exit {result.returncode}, expected {case.exit}:\n{err[-2000:]}"
    if case.warn:
        assert case.warn in err, err[-2000:]
    # the input and the canaries are untouched, whatever happened
    assert _snapshot(root / "input") == before_in
    assert _snapshot(root / "outside") == before_outside
    if case.exit != 0:
        # nothing written (nor a temporary file left), one clean line naming the problem
        assert _snapshot(root / "out") == before_out
        lines = [line for line in err.splitlines() if line.startswith("error:")]
        assert len(lines) == 1, err[-2000:]
        assert len(lines[0]) <= 400 and "pxrInternal" not in lines[0] and ".cpp" not in lines[0], lines[0]
        assert "internal failure" not in lines[0]
    else:
        for path in (root / "out").rglob("*"):
            if path.is_file():
                data = path.read_bytes()
                if path.suffix == ".usdz":
                    names = zipfile.ZipFile(path).namelist()
                    assert not any(n.endswith(("passwd", "sub.usda", "secret.png")) for n in names), names
                    data = b"".join(zipfile.ZipFile(path).read(n) for n in names)
                assert CANARY not in data, f"{path.name} holds a file from outside the input folder"
    if trace is not None:
        outside = str(root / "outside")
        leaked = [p for p in _opened(trace) if p.startswith(outside)]
        assert not leaked, f"opened outside the input's folder: {leaked}"


def test_every_exit_code_of_the_issue_is_covered():
    assert {c.exit for c in CASES} == {0, 2, 3, 4}


def test_out_of_memory_is_exit_2_naming_the_limit(tmp_path, monkeypatch, capsys):
    from usd_autorig.cli import main
    from usd_autorig.io import load as load_module

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(load_module, "load", exhausted)
    (tmp_path / "h.obj").write_text("v 0 0 0\n")
    assert main(["info", str(tmp_path / "h.obj")]) == 2
    err = capsys.readouterr().err
    assert "out of memory" in err and "--max-triangles" in err
