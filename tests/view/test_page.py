"""The viewer page as a file: self-contained, deterministic, built from the vendored three.js; the command."""

from __future__ import annotations

import base64
import hashlib
import json
import re
import subprocess
import sys
import urllib.error
import urllib.request
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path

import pytest

from _synth import bump_shapes, two_part_head
from usd_autorig.bake.gltf import bake_gltf
from usd_autorig.cli import main
from usd_autorig.errors import InputError
from usd_autorig.view.page import THREE_VERSION, build_page, read_glb
from usd_autorig.view.serve import page_server

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def glb(tmp_path_factory) -> Path:
    head = two_part_head()
    path = tmp_path_factory.mktemp("glb") / "head.glb"
    bake_gltf(head, bump_shapes(head, ("jawOpen", "joy")), path)
    return path


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.scripts: dict[str, str] = {}
        self._script = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "script":
            self._script = a.get("id") or a.get("type") or "module"

    def handle_data(self, data):
        if self._script is not None:
            self.scripts[self._script] = self.scripts.get(self._script, "") + data

    def handle_endtag(self, tag):
        if tag == "script":
            self._script = None


def _parse(page: str) -> _Tags:
    tags = _Tags()
    tags.feed(page)
    return tags


def test_page_embeds_the_glb_and_every_module(glb):
    data = glb.read_bytes()
    page = build_page(data, title="head <1>")
    tags = _parse(page)
    assert base64.b64decode(tags.scripts["rig-glb"].strip()) == data
    imports = json.loads(tags.scripts["importmap"])["imports"]
    assert set(imports) == {"three", "three/addons/loaders/GLTFLoader.js", "three/addons/controls/OrbitControls.js",
                            "three/addons/environments/RoomEnvironment.js",
                            "three/addons/utils/BufferGeometryUtils.js"}
    for spec, url in imports.items():
        assert url.startswith("data:text/javascript;base64,"), spec
        code = base64.b64decode(url.split(",", 1)[1]).decode()
        # every import inside a module is a bare specifier the map resolves (a data: module has no base URL)
        for target in re.findall(r"^(?:import|\}|export)[^;'\n]*from\s+'([^']+)'", code, re.M):
            assert target in imports, (spec, target)
    config = json.loads(tags.scripts["rig-config"])
    assert "jawOpen" in config["groups"]["ARKit"] and config["three"] == THREE_VERSION
    # nothing the browser would fetch: no src or href anywhere, a policy that allows only data: and blob:
    assert not [t for t, a in tags.tags if "src" in a or "href" in a]
    csp = next(a["content"] for t, a in tags.tags if t == "meta" and a.get("http-equiv") == "Content-Security-Policy")
    assert "default-src 'none'" in csp and "http" not in csp
    assert "head &lt;1&gt;" in page


def test_same_glb_same_page(glb):
    data = glb.read_bytes()
    assert build_page(data) == build_page(data)
    assert build_page(data) != build_page(data + b"\0\0\0\0")


def test_vendored_three_is_the_recorded_build():
    folder = resources.files("usd_autorig.view") / "_three"
    version = (folder / "VERSION").read_text()
    assert f"three@{THREE_VERSION}" in version
    assert "MIT License" in (folder / "LICENSE").read_text()
    for digest, name in re.findall(r"^\s+([0-9a-f]{64})\s+(\S+\.js)$", version, re.M):
        assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest, name
    assert "const t=\"170\"" in (folder / "three.module.min.js").read_text()[:400]
    text = (ROOT / "pyproject.toml").read_text()
    assert '"usd_autorig.view" = ["page.html", "viewer.js", "_three/*"]' in text


@pytest.mark.parametrize("content, message", [
    (b"not a glb at all", "not a binary glTF"),
    (b"glTF" + (1).to_bytes(4, "little") + (12).to_bytes(4, "little"), "version 1"),
    (b"glTF" + (2).to_bytes(4, "little") + (999).to_bytes(4, "little"), "declares 999 bytes"),
])
def test_bad_glb(tmp_path, content, message):
    path = tmp_path / "bad.glb"
    path.write_bytes(content)
    with pytest.raises(InputError) as error:
        read_glb(path)
    assert message in str(error.value) and str(path) in str(error.value)


def test_view_command(glb, tmp_path, capsys):
    out = tmp_path / "view.html"
    assert main(["view", str(glb), "-o", str(out)]) == 0
    assert out.read_text() == build_page(glb.read_bytes(), title="head")
    assert main(["view", str(glb), "-o", str(tmp_path / "view.txt")]) == 4
    assert main(["view", str(glb), "-o", str(tmp_path / "missing" / "v.html")]) == 4
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"nope")
    assert main(["view", str(bad), "-o", str(tmp_path / "bad.html")]) == 2
    assert main(["view", str(glb)]) == 2
    assert not (tmp_path / "bad.html").exists() and not (tmp_path / "view.txt").exists()


def test_server_serves_the_page_on_loopback_only():
    import threading

    server = page_server("<p>hello</p>")
    host, port = server.server_address
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        assert host == "127.0.0.1" and port > 0
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/") as response:
            assert response.read() == b"<p>hello</p>"
            assert response.headers["Content-Type"].startswith("text/html")
        with pytest.raises(urllib.error.HTTPError) as error:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/../../etc/passwd")
        assert error.value.code == 404
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


def test_view_serve_prints_its_address(glb):
    proc = subprocess.Popen([sys.executable, "-m", "usd_autorig", "view", str(glb), "--serve"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        url = proc.stdout.readline().strip()
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", url)
        with urllib.request.urlopen(url, timeout=30) as response:
            assert response.read().decode() == build_page(glb.read_bytes(), title="head")
    finally:
        proc.terminate()
        proc.wait(30)
        proc.stdout.close()
        proc.stderr.close()


def test_rig_writes_the_viewer_in_the_same_run(sample_rig):
    page = sample_rig["html"].read_text()
    assert page == build_page(sample_rig["glb"].read_bytes(), title="face")
