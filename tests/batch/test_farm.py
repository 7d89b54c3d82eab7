"""``usdautorig batch --scheduler`` on a farm of real processes (``dask scheduler`` and two
``dask worker``, all on 127.0.0.1), one worker killed with SIGKILL in the middle of a head: the
head is rigged again on the other worker, every output is whole and equal to the single run's."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import distributed
import pytest
from test_batch import assert_same_outputs

from conftest import SHAPES

ROOT = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).with_name("dask")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def farm(tmp_path):
    """A scheduler and two workers (no nanny: a killed worker stays dead), as processes."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    logs = tmp_path / "farm_logs"
    logs.mkdir()
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                              stderr=open(logs / "scheduler.log", "w"))]  # noqa: SIM115
    try:
        for i in range(2):
            procs.append(subprocess.Popen([str(DASK), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                           "--no-nanny", "--no-dashboard", "--name", f"w{i}"],
                                          env=env, stdout=subprocess.DEVNULL,
                                          stderr=open(logs / f"worker{i}.log", "w")))  # noqa: SIM115
        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
            yield address, client
    finally:
        for proc in reversed(procs):  # workers first, then the scheduler
            if proc.poll() is None:
                proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_farm_survives_a_killed_worker(farm, cast, reference, tmp_path):
    address, client = farm
    pids = client.run(os.getpid)
    keys = ("ict_facekit", "makehuman", "meshmonk_template")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    batch = subprocess.Popen([sys.executable, "-m", "usd_autorig", "-q", "batch", *[str(cast[k]) for k in keys],
                              "-o", str(out), "--scheduler", address, "--shapes", SHAPES, "--gltf", "--hero"],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    try:
        deadline = time.monotonic() + 300
        while killed is None and time.monotonic() < deadline and batch.poll() is None:
            for worker, tasks in client.processing().items():
                # mid-head: the worker has made the head's folder (after its start-up) and is still on it
                names = [k.split("-")[1] for k in map(str, tasks) if k.startswith("usdautorig-")]
                if names and (out / names[0]).is_dir():
                    time.sleep(0.5)
                    if any(str(k).startswith(f"usdautorig-{names[0]}-") for k in client.processing().get(worker, ())):
                        os.kill(pids[worker], signal.SIGKILL)
                        killed = (worker, names[0])
                    break
            time.sleep(0.05)
        stdout, stderr = batch.communicate(timeout=600)
    finally:
        if batch.poll() is None:
            batch.kill()
    assert killed is not None, "no head was caught running"
    assert batch.returncode == 0, stderr
    assert stdout.splitlines()[0] == str(out / "index.html")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"] == {"ok": 3}
    rows = {r["name"]: r for r in summary["heads"]}
    worker, name = killed
    assert rows[name]["worker"] != worker and rows[name]["worker"] in pids  # re-run on the surviving worker
    for k in keys:
        stem = Path(cast[k]).stem
        assert_same_outputs(out / stem, reference / stem)
        assert not list((out / stem).glob(".*"))  # the dead attempt's temporary files are swept
