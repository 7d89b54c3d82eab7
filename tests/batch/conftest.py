"""Fixtures of the batch tests: a real Dask ``LocalCluster`` of two worker processes (bound to
127.0.0.1), a few shared heads plus a bad file and a faceless mesh, one batch over them, and the
same heads rigged one by one with ``usdautorig rig`` as the reference."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pytest

from meshes import quad_grid, write_obj

distributed = pytest.importorskip("distributed", reason="the batch extra (dask[distributed]) is not installed")

from usd_autorig.cli import main  # noqa: E402

#: few and small shapes: the tests are about the batch, not the rig
SHAPES = "jawOpen,eyeBlinkLeft"
#: the shared heads the batch rigs (names of the ``heads`` fixture)
HEADS = ("ict_facekit", "makehuman", "meshmonk_template")


@pytest.fixture(scope="session")
def cluster():
    """A LocalCluster of 2 worker processes, one thread each, on 127.0.0.1 only."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=logging.ERROR) as local:
        yield local


@pytest.fixture(scope="session")
def client(cluster):
    with distributed.Client(cluster) as dask_client:
        yield dask_client


@pytest.fixture(scope="session")
def cast(heads, tmp_path_factory) -> dict[str, Path]:
    """Name -> input file: the shared heads, a file that is not a mesh, and a flat plane (no face)."""
    folder = tmp_path_factory.mktemp("cast")
    found = {name: heads[name] for name in HEADS}
    bad = folder / "broken.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")
    found["broken"] = bad
    points, counts, indices = quad_grid(8, 8)
    found["plane"] = write_obj(folder / "plane.obj", points, counts, indices)
    return found


@pytest.fixture(scope="session")
def batch(client, cast, tmp_path_factory):
    """One batch over the cast on the LocalCluster (glb, contact and hero sheets), with a log."""
    from usd_autorig.batch import rig_many

    out = tmp_path_factory.mktemp("batch")
    log = out.parent / f"{out.name}.log"
    seen = []
    result = rig_many([str(p) for p in cast.values()], out / "cast", client=client, shapes=SHAPES, gltf=True, hero=True,
                      log_file=log, on_head=seen.append)
    return result, log, seen


@pytest.fixture(scope="session")
def reference(heads, tmp_path_factory) -> Path:
    """The shared heads rigged one by one by the command, into <dir>/<name>/ as the batch names them
    (glb, contact and hero sheets, report)."""
    out = tmp_path_factory.mktemp("reference")
    for key in HEADS:
        src = heads[key]
        folder = out / src.stem
        folder.mkdir()
        stem = folder / src.stem
        assert main(["-q", "rig", str(src), "-o", f"{stem}.usdc", "--gltf", f"{stem}.glb",
                     "--preview", f"{stem}_sheet.png", "--hero", f"{stem}_hero.png",
                     "--report", f"{stem}_report.json", "--shapes", SHAPES]) == 0
    return out


def chromium_driver():
    """A headless Chromium under Selenium (Debian chromium + chromium-driver); skip when absent,
    fail under CI=true."""
    from _synth import require_tool

    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (the test extra)")
    binary = require_tool(next((p for p in ("/usr/bin/chromium", "/usr/bin/chromium-browser") if os.path.exists(p)),
                               "/usr/bin/chromium"), "Chromium")
    driver = require_tool("/usr/bin/chromedriver", "chromium-driver")
    options = webdriver.ChromeOptions()
    options.binary_location = str(binary)
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--allow-file-access-from-files"):
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=webdriver.ChromeService(executable_path=str(driver)))
