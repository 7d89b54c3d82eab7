"""
page.py
-------

Build the viewer page of a rig's glb: one HTML file that needs nothing else.

The page (``page.html`` + ``viewer.js``) loads three.js and its addons from
``data:`` URLs of an import map, the glb from a base64 block inside the page,
and reads the overlays (landmarks, muscles, sphincters, skull) from the glb's
``extras.autorig`` (written by :mod:`usd_autorig.bake.overlays`). Its
content-security policy allows no request beyond ``data:`` and ``blob:``.

The vendored three.js build is ``_three/VERSION``'s, unchanged, except that
the page rewrites the GLTFLoader's one relative import (``../utils/...``) to
the bare specifier the import map resolves: a ``data:`` module cannot import
relative to itself.
"""

from __future__ import annotations

import base64
import json
import re
from importlib import resources
from pathlib import Path

from usd_autorig.errors import InputError
from usd_autorig.expressions.shape_names import ARKIT_52, EMOTIONS, MUSCLE_SHAPES

__all__ = ["THREE_VERSION", "build_page", "read_glb"]

#: the vendored three.js release
THREE_VERSION = "0.170.0"

#: import-map specifier -> vendored file
_MODULES = {
    "three": "three.module.min.js",
    "three/addons/loaders/GLTFLoader.js": "GLTFLoader.js",
    "three/addons/controls/OrbitControls.js": "OrbitControls.js",
    "three/addons/environments/RoomEnvironment.js": "RoomEnvironment.js",
    "three/addons/utils/BufferGeometryUtils.js": "BufferGeometryUtils.js",
}
_RELATIVE = {"'../utils/BufferGeometryUtils.js'": "'three/addons/utils/BufferGeometryUtils.js'"}

_GLB_MAGIC = b"glTF"


def _resource(name: str) -> str:
    return (resources.files("usd_autorig.view") / name).read_text(encoding="utf-8")


def _module_url(name: str) -> str:
    text = _resource(f"_three/{name}")
    for old, new in _RELATIVE.items():
        text = text.replace(old, new)
    return "data:text/javascript;base64," + base64.b64encode(text.encode("utf-8")).decode("ascii")


def _script_json(value) -> str:
    """JSON safe inside a ``<script>`` element."""
    return json.dumps(value, sort_keys=True, separators=(",", ":")).replace("</", "<\\/")


def read_glb(path: str | Path) -> bytes:
    """The bytes of a binary glTF file, after checking its header.

    Raises
    ------
    InputError
        When the file cannot be read or is not a glb (magic, version 2, declared length).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise InputError(f"cannot be read: {error.strerror}", path) from None
    if len(data) < 12 or data[:4] != _GLB_MAGIC:
        raise InputError("is not a binary glTF (.glb) file", path)
    version = int.from_bytes(data[4:8], "little")
    length = int.from_bytes(data[8:12], "little")
    if version != 2:
        raise InputError(f"is glTF version {version}, not 2", path)
    if length != len(data):
        raise InputError(f"declares {length} bytes but has {len(data)}", path)
    return data


def build_page(glb: bytes, *, title: str = "rig") -> str:
    """The viewer page of ``glb``.

    Parameters
    ----------
    glb : bytes
        A binary glTF: a rig from ``usdautorig rig --gltf`` or ``usdautorig animate --gltf``
        (any glb with morph targets shows; overlays need ``extras.autorig`` on a node).
    title : str
        The page title (escaped).

    Returns
    -------
    str
        The HTML, the same for the same input.
    """
    import html

    importmap = {"imports": {spec: _module_url(name) for spec, name in _MODULES.items()}}
    config = {
        "groups": {"ARKit": list(ARKIT_52), "emotions": list(EMOTIONS), "muscles": list(MUSCLE_SHAPES)},
        "three": THREE_VERSION,
    }
    viewer = _resource("viewer.js")
    if "</script" in viewer.lower():
        raise AssertionError("viewer.js must not contain a closing script tag")
    parts = {
        "{{TITLE}}": html.escape(title),
        "{{IMPORTMAP}}": _script_json(importmap),
        "{{CONFIG}}": _script_json(config),
        "{{GLB}}": base64.b64encode(glb).decode("ascii"),
        "{{VIEWER}}": viewer,
    }
    # one pass, so nothing inserted is read as a placeholder
    return re.sub(r"\{\{[A-Z]+\}\}", lambda m: parts[m.group(0)], _resource("page.html"))
