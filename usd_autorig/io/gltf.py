"""
gltf.py
-------

glTF 2.0 / GLB reader (through trimesh): every triangle mesh of the scene with its node
transform, texture coordinates, vertex colours and base-colour texture; +Y up, metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError
from usd_autorig.io.source import RawMesh

__all__ = ["read"]


def read(path: Path, textures: bool, warnings: list[str]):
    import trimesh

    if path.suffix.lower() == ".glb":
        data = path.read_bytes()
        if len(data) < 12 or data[:4] != b"glTF":
            raise InputError("is not a GLB file (bad magic)", path)
        declared = int.from_bytes(data[8:12], "little")
        if declared != len(data):
            raise InputError(f"the GLB is truncated or padded: header says {declared} bytes, file has {len(data)}", path)
    scene = trimesh.load(str(path), force="scene", process=False, maintain_order=True)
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
            if image is not None and textures:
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
    if not raw:
        raise InputError("the file holds no triangle mesh", path)
    # glTF is +Y up, metres (glTF 2.0 specification, "Coordinate System and Units")
    return raw, 1.0, "Y"
