"""
ply.py
------

Stanford PLY reader (ASCII and binary, through plyfile): points, polygons, vertex colours,
normals and texture coordinates as one source mesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError
from usd_autorig.io.source import RawMesh

__all__ = ["read"]


def read(path: Path, textures: bool, warnings: list[str]):
    ply = _read_plyfile(path)
    names = [e.name for e in ply.elements]
    if "vertex" not in names:
        raise InputError("the file holds no mesh (no vertex element)", path)
    vertex = ply["vertex"].data
    fields = vertex.dtype.names
    if not all(k in fields for k in ("x", "y", "z")):
        raise InputError("vertices have no x, y, z", path)
    points = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(np.float64)
    if "face" not in names or len(ply["face"].data) == 0:
        raise InputError("the file has vertices but zero faces", path)
    face = ply["face"].data
    key = next((k for k in ("vertex_indices", "vertex_index") if k in face.dtype.names), None)
    if key is None:
        raise InputError("faces have no vertex_indices", path)
    polys = face[key]
    if polys.dtype != object and polys.ndim == 2:  # one arity throughout (the fast path)
        counts = np.full(len(polys), polys.shape[1], dtype=np.int64)
        indices = np.asarray(polys, dtype=np.int64).reshape(-1)
    else:
        counts = np.fromiter((len(p) for p in polys), dtype=np.int64, count=len(polys))
        indices = np.concatenate([np.asarray(p, dtype=np.int64) for p in polys])
    colors = None
    if all(k in fields for k in ("red", "green", "blue")):
        rgb = [vertex[k] for k in ("red", "green", "blue")] + ([vertex["alpha"]] if "alpha" in fields else [])
        colors = np.stack(rgb, axis=1).astype(np.float32)
        if np.issubdtype(vertex["red"].dtype, np.integer):
            colors /= 255.0
    normals = None
    if all(k in fields for k in ("nx", "ny", "nz")):
        normals = np.stack([vertex["nx"], vertex["ny"], vertex["nz"]], axis=1).astype(np.float64)
    uv = uv_idx = None
    for a, b in (("s", "t"), ("u", "v"), ("texture_u", "texture_v")):
        if a in fields and b in fields:
            uv = np.stack([vertex[a], vertex[b]], axis=1).astype(np.float64)
            uv_idx = indices.copy()
            break
    return [RawMesh(path.stem, points, counts, indices, uv=uv, uv_indices=uv_idx,
                     normals=normals, colors=colors)], None, None


def _read_plyfile(path: Path):
    """Read with plyfile; binary files whose faces share one arity are memory-mapped in one go."""
    from plyfile import PlyData, PlyElementParseError

    for arity in (3, 4):
        known = {"face": {"vertex_indices": arity, "vertex_index": arity}}
        try:
            with open(path, "rb") as handle:
                ply = PlyData.read(handle, mmap="c", known_list_len=known)
                for element in ply.elements:  # detach from the file before it closes
                    element.data = np.array(element.data)
            return ply
        except PlyElementParseError as error:
            if "unexpected list length" not in str(error):
                raise
    with open(path, "rb") as handle:  # mixed arities: element by element
        return PlyData.read(handle)
