"""
obj.py
------

Wavefront OBJ reader: the file's one vertex pool as one source mesh (points in file order),
polygons of any arity, texture coordinates, per-point normals when every corner of a point
agrees, and the diffuse texture (``map_Kd``) of the most used material of its ``mtllib``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError
from usd_autorig.io.source import RawMesh, ReadContext, read_image

__all__ = ["read"]


def read(path: Path, ctx: ReadContext):
    """One SourceMesh for the whole OBJ file: its single vertex pool, in order.

    OBJ's objects and groups share one vertex list; keeping it whole keeps
    every point's index, which is what blendshapes are written against.
    """
    warnings = ctx.warnings
    ctx.limits.check_size(path)
    data = path.read_bytes()
    if b"\0" in data[:4096]:
        raise InputError("is not a text OBJ file (binary data)", path)
    # each face line is at least one triangle: count them before any list is built
    ctx.limits.check_triangles(data.count(b"\nf ") + data.startswith(b"f "), path)
    text = data.decode("utf-8", errors="replace")
    lines = text.splitlines()
    if "usemtl" in text:
        v_lines, vt_lines, vn_lines, f_lines = [], [], [], []
        mtllibs, face_materials = [], []
        material = None
        for line in lines:
            head = line[:2]
            if head == "v ":
                v_lines.append(line[2:])
            elif head == "vt":
                vt_lines.append(line[3:])
            elif head == "vn":
                vn_lines.append(line[3:])
            elif head == "f ":
                f_lines.append(line[2:])
                face_materials.append(material)
            elif line.startswith("usemtl"):
                material = line[6:].strip() or None
            elif line.startswith("mtllib"):
                mtllibs.append(line[6:].strip())
    else:  # one material at most: each kind of line gathered in one pass of its own
        v_lines = [line[2:] for line in lines if line[:2] == "v "]
        vt_lines = [line[3:] for line in lines if line[:2] == "vt"]
        vn_lines = [line[3:] for line in lines if line[:2] == "vn"]
        f_lines = [line[2:] for line in lines if line[:2] == "f "]
        mtllibs = [line[6:].strip() for line in lines if line.startswith("mtllib")]
        face_materials = [None] * len(f_lines)
    if not v_lines:
        raise InputError("the file holds no mesh (no vertices)", path)
    points = _parse_floats(v_lines, 3, "vertex", path)
    uv = _parse_floats(vt_lines, 2, "texture coordinate", path) if vt_lines else None
    normals_pool = _parse_floats(vn_lines, 3, "normal", path) if vn_lines else None
    if not f_lines:
        raise InputError("the file has vertices but zero faces", path)

    counts = np.fromiter((len(f.split()) for f in f_lines), dtype=np.int64, count=len(f_lines))
    n_v = len(points)
    columns = _face_columns(" ".join(f_lines).split(), path)  # per corner: v, vt, vn (None where absent)
    v_idx = columns[0]
    if v_idx is None:
        raise InputError("malformed face line (a corner without a vertex index)", path)
    v_idx = np.where(v_idx < 0, v_idx + n_v, v_idx - 1)
    uv_idx = None
    if uv is not None:
        if columns[1] is not None:
            uv_idx = np.where(columns[1] < 0, columns[1] + len(uv), columns[1] - 1)
        else:
            warnings.append("some faces have no texture coordinates; UVs ignored")
            uv = None

    texture = texture_path = mat_name = None
    if mtllibs:
        texture, texture_path, mat_name = _obj_texture(path, mtllibs, face_materials, ctx)
    return [RawMesh(path.stem, points, counts, v_idx, uv=uv, uv_indices=uv_idx,
                     normals=_obj_point_normals(columns[2], normals_pool, v_idx, n_v),
                     texture=texture, texture_path=texture_path, material=mat_name)], None, None


def _parse_floats(lines: list[str], width: int, what: str, path: Path) -> np.ndarray:
    rows = [line.split() for line in lines]
    if any(len(r) < width for r in rows):
        raise InputError(f"a {what} line has fewer than {width} numbers", path)
    flat = [t for r in rows for t in r[:width]]  # one conversion of them all (extra numbers, e.g. colours, dropped)
    try:
        return np.array(flat, dtype=np.float64).reshape(len(rows), width)
    except ValueError as error:
        raise InputError(f"a {what} line is not numeric ({error})", path) from None


def _face_columns(tokens: list[str], path: Path) -> list[np.ndarray | None]:
    """The v, vt and vn indices (1-based as written) of every face corner token ``v[/vt[/vn]]``;
    a column is None unless every corner has it."""
    if not tokens:
        return [None, None, None]
    slashes = tokens[0].count("/")
    joined = " ".join(tokens)
    try:
        uniform = "//" not in joined and joined.count("/") == slashes * len(tokens) and "/ " not in joined + " "
        if uniform and slashes == 1:  # (with at most two per corner, the count alone settles 0 and 2)
            uniform = all(t.count("/") == 1 for t in tokens)
        if uniform:
            # every corner written the same way (the common case): one conversion for all of them
            flat = np.array(joined.replace("/", " ").split(), dtype=np.int64).reshape(len(tokens), slashes + 1)
            return [flat[:, k] if k <= slashes else None for k in range(3)]
        parts = [t.split("/") for t in tokens]
        out = []
        for k in range(3):
            if all(len(p) > k and p[k] for p in parts):
                out.append(np.array([int(p[k]) for p in parts], dtype=np.int64))
            else:
                out.append(None)
        return out
    except ValueError as error:
        raise InputError(f"malformed face line ({error})", path) from None
    except OverflowError:
        raise InputError("a face index is too large", path) from None


def _obj_point_normals(n_idx, pool, v_idx, n_v):
    """Per-point normals when every corner of a point uses the same normal (``n_idx``: each
    corner's 1-based normal index, or None)."""
    if pool is None or n_idx is None:
        return None
    n_idx = np.where(n_idx < 0, n_idx + len(pool), n_idx - 1)
    if n_idx.min() < 0 or n_idx.max() >= len(pool) or v_idx.min() < 0 or v_idx.max() >= n_v:
        return None
    per_point = np.full(n_v, -1, dtype=np.int64)
    per_point[v_idx] = n_idx
    if np.any(per_point[v_idx] != n_idx) or np.any(per_point < 0):
        return None
    return pool[per_point]


def _obj_texture(path: Path, mtllibs, face_materials, ctx: ReadContext):
    """The diffuse texture of the most used material that has one (libraries and textures
    inside the OBJ's folder only)."""
    warnings = ctx.warnings
    maps: dict[str, str] = {}
    for lib in mtllibs:
        lib_path = ctx.confine.allow(lib, what="material library")
        if lib_path is None:
            continue
        if not lib_path.is_file():
            warnings.append(f"material library {lib} not found")
            continue
        ctx.limits.check_size(lib_path)
        current = None
        for line in lib_path.read_text(errors="replace").splitlines():
            line = line.strip()
            if line.startswith("newmtl"):
                current = line[6:].strip()
            elif line.startswith("map_Kd") and current is not None:
                # options such as -s 1 1 1 may precede the file name: keep the last token
                maps[current] = line.split()[-1]
    used = [m for m in face_materials if m in maps]
    if not used:
        return None, None, (face_materials[0] if face_materials else None)
    names, counts = np.unique(np.array(used, dtype=object), return_counts=True)
    name = str(names[np.argmax(counts)])
    tex_path = ctx.confine.allow(maps[name], what=f"texture of material '{name}'")
    if tex_path is None:
        return None, None, name
    if not ctx.textures:
        return None, str(tex_path), name
    if not tex_path.is_file():
        warnings.append(f"texture {tex_path} of material '{name}' is missing; loaded without it")
        return None, str(tex_path), name
    return read_image(tex_path, warnings, str(tex_path)), str(tex_path), name
