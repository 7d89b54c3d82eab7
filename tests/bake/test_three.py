"""three.js reads the skinned glb as a browser would: GLTFLoader in headless Chromium (Debian chromium).

The page (``consumers/three_probe.html``) is served from a temporary folder on 127.0.0.1 with three.js
from ``.tools/node/node_modules/three`` (installed by ``bash .ci/consumers.sh``); Chromium's
``--dump-dom`` returns what the page computed with three.js's own skinning and morphing.
"""

from __future__ import annotations

import functools
import html
import http.server
import json
import re
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from test_skeleton import baked, character  # noqa: F401  (the Z-up, metre test character and its bakes)

from _synth import require_tool

pytestmark = pytest.mark.consumer

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / ".tools" / "node" / "node_modules" / "three"
PAGE = Path(__file__).resolve().parent / "consumers" / "three_probe.html"


def _three(glb: Path, folder: Path, query: str) -> dict:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    require_tool(chromium, "Chromium (Debian chromium)")
    require_tool(THREE / "package.json", "three.js (npm three)")
    folder.mkdir(exist_ok=True)
    shutil.copy(glb, folder / "model.glb")
    shutil.copy(PAGE, folder / "index.html")
    (folder / "three").symlink_to(THREE)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(folder))
    handler.log_message = lambda *a, **k: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/index.html?{query}"
        run = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=60000",
                              f"--user-data-dir={folder / 'profile'}", "--dump-dom", url],
                             capture_output=True, text=True, timeout=300, check=False)
    finally:
        server.shutdown()
        server.server_close()
    found = re.search(r'<pre id="out">(.*?)</pre>', run.stdout, re.S)
    assert found, run.stderr[-2000:]
    result = json.loads(html.unescape(found.group(1)))
    assert "error" not in result, result["error"]
    return result


def _moved(result, head):
    """Our vertex index -> how far three.js moved it (glTF space = file space turned +Z up -> +Y up)."""
    to_gltf = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    tree = cKDTree(head.vertices @ to_gltf.T)
    out = np.full(head.n_vertices, np.nan)
    for name, rest in result["rest"].items():
        rest, posed = np.asarray(rest), np.asarray(result["posed"][name])
        dist, index = tree.query(rest)
        assert dist.max() < 1e-5, name
        out[index] = np.linalg.norm(posed - rest, axis=1)
    assert not np.isnan(out).any()
    return out


def test_three_skins_and_morphs_the_glb(baked, character, tmp_path):  # noqa: F811
    head, skin, _, jaw_w = character
    glb = baked / "skel.glb"
    vm = head.vertex_mesh
    eye = _three(glb, tmp_path / "eye", "bone=eye_L&degrees=25")
    assert sorted(m["name"] for m in eye["meshes"]) == ["EyeL", "EyeR", "Skin"]
    for m in eye["meshes"]:
        assert m["skinned"] and m["bones"] == ["head", "jaw", "eye_L", "eye_R"] and m["targets"] == ["jawOpen"]
    moved = _moved(eye, head)
    assert moved[vm == 2].max() > 0.02 and np.mean(moved[vm == 2] > 1e-3) > 0.8 and np.all(moved[vm != 2] < 1e-5)
    jaw = _moved(_three(glb, tmp_path / "jaw", "bone=jaw&degrees=25"), head)
    assert np.all(jaw[~skin.moving(1)] < 1e-5) and np.mean(jaw[jaw_w > 0.05] > 1e-4) > 0.95
    morph = _moved(_three(glb, tmp_path / "morph", "morph=jawOpen"), head)
    assert np.allclose(morph[head.vertices[:, 2] < -0.6], 0.05, atol=1e-5)
    assert np.all(morph[head.vertices[:, 2] >= -0.6] < 1e-6)
