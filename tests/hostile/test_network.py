"""No network and no compiler at run time: the landmark detector (the renderer, and MediaPipe in its
own child process, which ``strace -f`` follows) run under ``strace`` with an empty home folder;
every socket it connects must be local, no DNS query may
leave, no compiler or linker may be started (only the linker-cache query ``ldconfig -p`` that
pyglet's library lookup runs, and matplotlib's one-time font listing), and nothing may be written
under the home folder outside the documented cache folder."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from corpus import ROOT, SAMPLE

STRACE = shutil.which("strace")
_CONNECT = re.compile(r"\b(?:connect|sendto|sendmsg|sendmmsg)\(\d+, .*?sa_family=(AF_INET6?)[^}]*?"
                      r"(?:sin_addr=inet_addr\(\"([^\"]+)\"\)|inet_pton\(AF_INET6, \"([^\"]+)\")")
_EXEC = re.compile(r'\bexecve\("([^"]+)"[^=]*= 0')


@pytest.fixture
def strace():
    if STRACE is None:
        if os.environ.get("CI"):
            pytest.fail("strace is needed (.ci/consumers.sh installs it)")
        pytest.skip("strace is not installed")
    return STRACE


def test_detection_opens_no_network_socket_and_spawns_no_compiler(strace, tmp_path):
    trace = tmp_path / "trace.txt"
    code = "import sys; from usd_autorig.cli import main; sys.exit(main(sys.argv[1:]))"
    env = dict(os.environ, PYTHONPATH=str(ROOT), HOME=str(tmp_path / "home"))
    for name in ("MESA_SHADER_CACHE_DISABLE", "MPLCONFIGDIR", "XDG_CACHE_HOME", "USD_AUTORIG_CACHE"):
        env.pop(name, None)
    (tmp_path / "home").mkdir()
    result = subprocess.run(
        [strace, "-f", "-qq", "-e", "trace=network,execve", "-o", str(trace), sys.executable, "-c", code,
         "landmarks", str(SAMPLE), "-o", str(tmp_path / "l.json")],
        capture_output=True, text=True, env=env, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    text = trace.read_text(errors="replace")
    remote = []
    for m in _CONNECT.finditer(text):
        address = m.group(2) or m.group(3)
        if not (address.startswith("127.") or address == "::1"):
            remote.append(m.group(0)[:160])
    assert not remote, f"non-local sockets: {remote}"
    assert "htons(53)" not in text, "a DNS query was sent"
    programs = {os.path.basename(p) for p in _EXEC.findall(text)} - {os.path.basename(sys.executable), "python3"}
    # ldconfig -p: pyglet's library lookup; fc-list: matplotlib listing fonts once, for its cache
    assert programs <= {"ldconfig", "fc-list"}, f"spawned {sorted(programs)}"
    assert not programs & {"gcc", "cc", "ld", "collect2", "cc1", "as"}
    # and nothing (a shader cache, a model) written under the home folder but the documented cache
    written = [p for p in (tmp_path / "home").rglob("*") if p.is_file()]
    cache = tmp_path / "home" / ".cache" / "usd_autorig"
    assert all(p.is_relative_to(cache) for p in written), written


def test_the_block_lives_in_the_detector_process_environment_only():
    """The switch the test above proves: HTTPS pointed at the loopback's discard port, in the
    environment of the detector's child process; the calling process's environment is untouched."""
    from usd_autorig.landmarks import detect

    names = ("https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY", "no_proxy", "NO_PROXY")
    host = {"HTTPS_PROXY": "http://proxy.studio.example:3128", "NO_PROXY": "*", "PATH": "/usr/bin"}
    env = detect.child_environment(host)
    assert host == {"HTTPS_PROXY": "http://proxy.studio.example:3128", "NO_PROXY": "*", "PATH": "/usr/bin"}
    assert all(env[k] == detect.NO_NETWORK_PROXY for k in ("https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY"))
    assert "NO_PROXY" not in env and "no_proxy" not in env and env["PATH"] == "/usr/bin"
    assert detect.NO_NETWORK_PROXY.startswith("http://127.0.0.1:")

    # and the running child really has it, while this process does not gain it
    before = {k: os.environ.get(k) for k in names}
    det = detect.Detector()
    try:
        raw = (Path("/proc") / str(det._process.pid) / "environ").read_bytes()
        child = dict(item.split("=", 1) for item in raw.decode("utf-8", "replace").split("\0") if "=" in item)
        assert all(child.get(k) == detect.NO_NETWORK_PROXY for k in ("https_proxy", "HTTPS_PROXY", "ALL_PROXY"))
        assert "NO_PROXY" not in child and "no_proxy" not in child
        assert {k: os.environ.get(k) for k in names} == before
    finally:
        det.close()
