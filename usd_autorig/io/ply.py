"""
ply.py
------

Stanford PLY reader (ASCII and binary, through plyfile): points, polygons, vertex colours,
normals and texture coordinates as one source mesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError, excerpt
from usd_autorig.io.confine import check_count
from usd_autorig.io.source import RawMesh, ReadContext

__all__ = ["read"]


_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
          "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}

#: the longest header read (a real one is a few hundred bytes)
_MAX_HEADER = 1 << 16


def read(path: Path, ctx: ReadContext):
    size = ctx.limits.check_size(path)
    _check_header(path, size, ctx)
    try:
        ply = _read_plyfile(path)
    except InputError:
        raise
    except (ValueError, OverflowError, IndexError, EOFError, TypeError, KeyError, UnicodeDecodeError) as error:
        # plyfile's verdict on a malformed header or body (a value out of its type's range, a short
        # body, a bad list length): the file's fault, said in one line
        raise InputError(f"malformed PLY ({type(error).__name__}: {excerpt(str(error))})", path) from None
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


def _check_header(path: Path, size: int, ctx: ReadContext) -> None:
    """Check the header's element counts against the body's bytes (and faces against the triangle
    limit) before plyfile allocates anything."""
    with open(path, "rb") as handle:
        head = handle.read(_MAX_HEADER)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise InputError("is not a PLY file (no 'ply' ... 'end_header' header)", path)
    body = size - (head.find(b"\n", end) + 1 if head.find(b"\n", end) >= 0 else end + 10)
    binary = True
    elements: list[list] = []  # [name, count, fewest bytes per item]
    for line in head[:end].decode("ascii", errors="replace").splitlines():
        words = line.split()
        if not words:
            continue
        try:
            if words[0] == "format":
                binary = words[1] != "ascii"
            elif words[0] == "element":
                elements.append([words[1], int(words[2]), 0])
            elif words[0] == "property" and elements:
                if words[1] == "list":
                    # a count, then (for faces) at least three indices
                    least = _SIZES[words[2]] + (3 * _SIZES[words[3]] if elements[-1][0] == "face" else 0)
                else:
                    least = _SIZES[words[1]]
                elements[-1][2] += least if binary else 2  # ASCII: a digit and a separator at least
        except (IndexError, KeyError, ValueError):
            raise InputError(f"malformed PLY header line '{line[:60]}'", path) from None
    need = 0
    for name, count, least in elements:
        check_count(count, max(least, 1), body - need, f"{name} elements", path)
        need += count * least
        if name == "face":
            ctx.limits.check_triangles(count, path)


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
