"""
gltf.py
-------

glTF 2.0 / GLB reader (through trimesh): every triangle mesh of the scene with its node
transform, texture coordinates, vertex colours and base-colour texture; +Y up, metres.
"""

from __future__ import annotations

import json
import os
import urllib.parse
from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError, excerpt
from usd_autorig.io.confine import Confinement, check_count
from usd_autorig.io.source import RawMesh, ReadContext

__all__ = ["read"]


#: bytes per component of each accessor componentType, and components per accessor type
_COMPONENT = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def read(path: Path, ctx: ReadContext):
    import trimesh

    warnings = ctx.warnings
    size = ctx.limits.check_size(path)
    data = path.read_bytes()
    if path.suffix.lower() == ".glb":
        if len(data) < 12 or data[:4] != b"glTF":
            raise InputError("is not a GLB file (bad magic)", path)
        declared = int.from_bytes(data[8:12], "little")
        if declared != len(data):
            raise InputError(f"the GLB is truncated or padded: header says {declared} bytes, file has {len(data)}", path)
    has_images = _check_sizes(path, data, size, ctx)
    resolver = _ConfinedResolver(str(path), ctx.confine)
    try:
        scene = trimesh.load(str(path), force="scene", process=False, maintain_order=True, resolver=resolver)
    except (ValueError, IndexError, KeyError, TypeError, AttributeError, OverflowError, UnicodeDecodeError,
            AssertionError, OSError, NotImplementedError, NameError) as error:
        # trimesh's verdict on a document that passed the size checks but does not parse (its
        # parser asserts on some inconsistencies, and trips over others)
        detail = excerpt(str(error)) or "rejected by the parser"
        raise InputError(f"malformed glTF ({type(error).__name__}: {detail})", path) from None
    raw = []
    for node in sorted(scene.graph.nodes_geometry):
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        faces = np.asarray(geom.faces, dtype=np.int64)
        counts = np.full(len(faces), 3, dtype=np.int64)
        indices = faces.reshape(-1)
        uv = uv_idx = colors = texture = texture_path = material = None
        visual = geom.visual
        if getattr(visual, "kind", None) == "texture":
            if getattr(visual, "uv", None) is not None and len(visual.uv) == len(geom.vertices):
                uv = np.asarray(visual.uv, dtype=np.float64)  # trimesh gives v up already
                uv_idx = indices.copy()
            mat = getattr(visual, "material", None)
            material = getattr(mat, "name", None)
            image = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
            if image is not None and ctx.textures:
                texture = np.asarray(image.convert("RGB"), dtype=np.uint8).copy()
                texture_path = "<embedded>"
        elif getattr(visual, "kind", None) == "vertex":
            colors = np.asarray(visual.vertex_colors, dtype=np.float32) / 255.0
        normals = None
        if "vertex_normals" in geom._cache.cache:
            normals = np.asarray(geom.vertex_normals, dtype=np.float64)
        raw.append(RawMesh(f"{node}/{geom_name}", np.asarray(geom.vertices, dtype=np.float64), counts, indices,
                            transform=np.asarray(transform, dtype=np.float64), uv=uv, uv_indices=uv_idx,
                            normals=normals, colors=colors, texture=texture, texture_path=texture_path,
                            material=material))
    for name in resolver.failed:
        warnings.append(f"the file '{name}' it names cannot be read; loaded without it")
    if ctx.textures and has_images and not any(r.texture is not None for r in raw):
        warnings.append("its base-colour texture cannot be read (missing, refused or not an image); "
                        "loaded without it")
    if not raw:
        raise InputError("the file holds no triangle mesh", path)
    # glTF is +Y up, metres (glTF 2.0 specification, "Coordinate System and Units")
    return raw, 1.0, "Y"


def _json_of(path: Path, data: bytes) -> tuple[dict, int]:
    """The glTF JSON and the byte length of the GLB's binary chunk (0 for a .gltf)."""
    if path.suffix.lower() != ".glb":
        return json.loads(data), 0
    json_len = int.from_bytes(data[12:16], "little")
    if data[16:20] != b"JSON" or 20 + json_len > len(data):
        raise InputError("the GLB's first chunk is not a JSON chunk that fits the file", path)
    doc = json.loads(data[20 : 20 + json_len])
    rest = data[20 + json_len + ((-json_len) % 4):]
    bin_len = int.from_bytes(rest[:4], "little") if len(rest) >= 8 and rest[4:8] == b"BIN\0" else 0
    return doc, min(bin_len, max(len(rest) - 8, 0))


def _check_sizes(path: Path, data: bytes, size: int, ctx: ReadContext) -> bool:
    """Check every accessor against its buffer view, every view against its buffer and every
    buffer against the bytes that hold it, and the triangles against the limit, before trimesh
    allocates anything; every file a URI names goes through the confinement. Returns whether
    the file has images."""
    try:
        doc, bin_len = _json_of(path, data)
        if not isinstance(doc, dict):
            raise InputError("the glTF JSON is not an object", path)
        buffers = []
        for i, buffer in enumerate(doc.get("buffers", [])):
            uri = buffer.get("uri")
            if uri is None:
                available = bin_len
            elif uri.startswith("data:"):
                available = len(uri) * 3 // 4
            else:
                target = ctx.confine.allow(urllib.parse.unquote(uri), what=f"buffer {i}")
                available = target.stat().st_size if target is not None and target.is_file() else 0
            length = int(buffer["byteLength"])
            check_count(length, 1, available, f"bytes in buffer {i}", path)
            buffers.append(length)
        views = []
        for i, view in enumerate(doc.get("bufferViews", [])):
            start, length = int(view.get("byteOffset", 0)), int(view["byteLength"])
            if start < 0 or start + length > buffers[int(view["buffer"])]:
                raise InputError(f"buffer view {i} ({length} bytes at {start}) overruns its buffer", path)
            views.append(length)
        counts = []
        for i, accessor in enumerate(doc.get("accessors", [])):
            count = int(accessor["count"])
            item = _COMPONENT[int(accessor["componentType"])] * _WIDTH[accessor["type"]]
            if "bufferView" in accessor:
                room = views[int(accessor["bufferView"])] - int(accessor.get("byteOffset", 0))
            else:  # all zeros (or sparse): as many as the limit allows
                room = 3 * ctx.limits.max_triangles * 16
            check_count(count, item, room, f"items in accessor {i}", path)
            counts.append(count)
        for i, image in enumerate(doc.get("images", [])):
            uri = image.get("uri")
            if uri is not None and not uri.startswith("data:"):
                ctx.confine.allow(urllib.parse.unquote(uri), what=f"image {i}")
        triangles = 0
        for mesh in doc.get("meshes", []):
            for prim in mesh.get("primitives", []):
                key = prim["indices"] if "indices" in prim else prim["attributes"]["POSITION"]
                triangles += counts[int(key)] // 3
        ctx.limits.check_triangles(triangles, path)
        return bool(doc.get("images"))
    except InputError:
        raise
    except (ValueError, KeyError, IndexError, TypeError, AttributeError) as error:
        raise InputError(f"malformed glTF ({type(error).__name__}: {excerpt(str(error))})", path) from None


class _ConfinedResolver:
    """trimesh's resolver for the files a glTF names: only those inside its folder are read."""

    def __init__(self, source: str, confine: Confinement):
        self.parent = os.path.dirname(os.path.abspath(source))
        self.confine = confine
        self.failed: list[str] = []

    def get(self, name: str) -> bytes:
        target = self.confine.allow(urllib.parse.unquote(name), base=self.parent, what="file")
        if target is None:
            raise ValueError(f"{name} lies outside the input's folder")
        try:
            return target.read_bytes()
        except OSError:
            if name not in self.failed:
                self.failed.append(name)
            raise

    __getitem__ = get

    def namespaced(self, namespace: str) -> _ConfinedResolver:
        return _ConfinedResolver(os.path.join(self.parent, namespace, "_"), self.confine)
