"""
load.py
-------

Read a head into one :class:`~usd_autorig.head.Head`: one reader per format behind one registry
(:data:`READERS`, extension -> reader): OBJ (+ MTL and its diffuse texture, :mod:`.obj`), PLY
(:mod:`.ply`), glTF / GLB (:mod:`.gltf`) and USD / USDA / USDC / USDZ (:mod:`.usd`). Each reader
returns raw meshes; the checks every format shares and the assembly into a head live here.

Every source mesh keeps its original points, point order and polygons; the
triangulation is internal. The input file is only ever read.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError, excerpt
from usd_autorig.geometry.polygons import fan_triangles
from usd_autorig.head import Head, SourceMesh
from usd_autorig.io import gltf, obj, ply, usd
from usd_autorig.io.atomic import UNFINISHED, unfinished_commit
from usd_autorig.io.confine import DEFAULT_MAX_TRIANGLES, Confinement, Limits
from usd_autorig.io.source import RawMesh, ReadContext

__all__ = ["READERS", "SUPPORTED_EXTENSIONS", "fan_triangulate", "load"]

Reader = Callable[[Path, ReadContext], tuple[list[RawMesh], "float | None", "str | None"]]

log = logging.getLogger(__name__)

#: file extension (lower case) -> reader: ``read(path, ctx) -> (meshes, meters_per_unit, up_axis)`` with
#: ``meshes`` a list of :class:`~usd_autorig.io.source.RawMesh` (see the format modules)
READERS: dict[str, Reader] = {
    ".obj": obj.read,
    ".ply": ply.read,
    ".gltf": gltf.read,
    ".glb": gltf.read,
    ".usd": usd.read,
    ".usda": usd.read,
    ".usdc": usd.read,
    ".usdz": usd.read,
}
SUPPORTED_EXTENSIONS = tuple(READERS)


# ---------------------------------------------------------------------------
# public entry
# ---------------------------------------------------------------------------


def load(path: str | Path, *, textures: bool = True, strict: bool = False,
         max_triangles: int = DEFAULT_MAX_TRIANGLES) -> Head:
    """Load a head mesh file.

    Parameters
    ----------
    path : str or Path
        An ``.obj``, ``.ply``, ``.gltf``, ``.glb``, ``.usd``, ``.usda``,
        ``.usdc`` or ``.usdz`` file.
    textures : bool
        Read diffuse / base-colour textures (a missing or unreadable texture is
        a warning, never an error).
    strict : bool
        Refuse the file when it names a file outside its own folder (by default such a file
        is skipped with a warning; see :mod:`usd_autorig.io.confine`).
    max_triangles : int
        The most triangles the head may have; larger files, and files declaring more, are
        refused before anything is allocated.

    Returns
    -------
    Head
        All meshes, in file space, with the link to each source mesh kept.

    Raises
    ------
    InputError
        The file is missing, empty, of an unknown type, malformed, holds no
        mesh or no faces, has non-finite coordinates or faces that index
        missing points, exceeds the limits, or its points are degenerate (all coincident,
        collinear, zero area) or an unwelded triangle soup.
    """
    path = Path(path)
    if not path.exists():
        raise InputError("no such file", path)
    if not path.is_file():
        raise InputError("is not a file", path)
    ext = path.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        what = f"extension '{path.suffix}'" if path.suffix else "no extension"
        raise InputError(
            f"unsupported file type ({what}); expected one of {', '.join(SUPPORTED_EXTENSIONS)}", path
        )
    if path.stat().st_size == 0:
        raise InputError("the file is empty", path)
    journal = unfinished_commit(path)
    if journal is not None:
        raise InputError(UNFINISHED.format(journal=journal.name), path)

    start = time.perf_counter()
    warnings: list[str] = []
    limits = Limits(max_triangles)
    ctx = ReadContext(Confinement(path, strict=strict, warnings=warnings), limits, textures, warnings)
    reader = READERS[ext]
    try:
        raw_meshes, meters_per_unit, up_axis = reader(path, ctx)
        head = _assemble(path, ext[1:], raw_meshes, meters_per_unit, up_axis, warnings, ctx)
    except InputError:
        raise
    except MemoryError:
        raise InputError(f"out of memory while reading (the limit is {max_triangles} triangles; "
                         "lower --max-triangles or free memory)", path) from None
    except KeyboardInterrupt:
        raise
    except Exception as error:  # any parser failure is a malformed file
        raise InputError(f"cannot be read as {ext[1:].upper()}: {type(error).__name__}: {excerpt(str(error))}",
                         path) from error
    for w in head.warnings:
        log.warning("warning: %s: %s", path, w)
    log.debug("loaded %s: %d meshes, %d vertices, %d triangles in %.2f s",
              path, len(head.meshes), head.n_vertices, head.n_faces, time.perf_counter() - start)
    return head


# ---------------------------------------------------------------------------
# assembly and checks shared by all formats
# ---------------------------------------------------------------------------


def fan_triangulate(counts: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons.

    Parameters
    ----------
    counts : (f,) int
        Polygon arities (each >= 3).
    indices : (sum(counts),) int
        Polygon corners.

    Returns
    -------
    triangles : (t, 3) int64
        Corner values of ``indices`` for the triangles (c0, ci, ci+1), polygons
        in order; ``t = sum(counts - 2)``.
    polygon : (t,) int64
        The polygon each triangle came from.

    Notes
    -----
    The corners are :func:`usd_autorig.geometry.polygons.fan_triangles`'s, the rule that numbers
    triangles for the skin anchors stored in USD (see ``schemas/schema.usda``), so it must not change.
    """
    indices = np.asarray(indices, dtype=np.int64)
    corners, polygon = fan_triangles(counts, indices)  # the one fan rule (geometry.polygons)
    return indices[corners], polygon


def _assemble(path, fmt, raw_meshes, meters_per_unit, up_axis, warnings, ctx: ReadContext) -> Head:
    if not raw_meshes:
        raise InputError("the file holds no mesh", path)
    meshes: list[SourceMesh] = []
    all_vertices, all_faces, all_face_mesh, all_polygon, all_uv = [], [], [], [], []
    any_uv = False
    v_off = f_off = 0
    for i, raw in enumerate(raw_meshes):
        where = f"mesh '{raw.name}'"
        points = np.ascontiguousarray(raw.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InputError(f"{where} has points of shape {points.shape}, not 3D positions", path)
        counts = np.ascontiguousarray(raw.counts, dtype=np.int32).reshape(-1)
        indices = np.ascontiguousarray(raw.indices, dtype=np.int32).reshape(-1)
        if len(points) == 0:
            raise InputError(f"{where} has no points", path)
        if not np.all(np.isfinite(points)):
            bad = int(np.count_nonzero(~np.isfinite(points).all(axis=1)))
            raise InputError(f"{where} has {bad} points with NaN or infinite coordinates", path)
        if not np.all(np.isfinite(raw.transform)):
            raise InputError(f"{where} has a non-finite transform", path)
        if len(counts) == 0:
            raise InputError(f"{where} has no faces", path)
        if counts.min() < 3:
            raise InputError(f"{where} has {int(np.count_nonzero(counts < 3))} faces with fewer than 3 corners", path)
        if int(counts.sum()) != len(indices):
            raise InputError(f"{where}: face corner count {int(counts.sum())} != {len(indices)} indices", path)
        if indices.min() < 0 or indices.max() >= len(points):
            bad = int(np.count_nonzero((indices < 0) | (indices >= len(points))))
            raise InputError(f"{where} has {bad} face corners indexing missing points (it has {len(points)} points)", path)
        uv = uv_indices = None
        if raw.uv is not None and raw.uv_indices is not None and len(raw.uv):
            uv = np.ascontiguousarray(raw.uv, dtype=np.float64).reshape(-1, 2)
            uv_indices = np.ascontiguousarray(raw.uv_indices, dtype=np.int32).reshape(-1)
            if len(uv_indices) != len(indices) or uv_indices.min() < 0 or uv_indices.max() >= len(uv) \
                    or not np.all(np.isfinite(uv)):
                warnings.append(f"{where}: texture coordinates are inconsistent with the faces; ignored")
                uv = uv_indices = None
        normals = None
        if raw.normals is not None:
            normals = np.ascontiguousarray(raw.normals, dtype=np.float64).reshape(-1, 3)
            if len(normals) != len(points) or not np.all(np.isfinite(normals)):
                normals = None
        colors = None
        if raw.colors is not None:
            colors = np.ascontiguousarray(raw.colors, dtype=np.float32)
            if colors.ndim == 2 and colors.shape[1] == 3:
                colors = np.concatenate([colors, np.ones((len(colors), 1), np.float32)], axis=1)
            if colors.shape != (len(points), 4) or not np.all(np.isfinite(colors)):
                warnings.append(f"{where}: vertex colours do not match the points; ignored")
                colors = None
        tri, polygon = fan_triangulate(counts, indices)
        meshes.append(SourceMesh(
            name=str(raw.name), points=points, face_vertex_counts=counts, face_vertex_indices=indices,
            transform=raw.transform, vertex_offset=v_off, face_offset=f_off, uv=uv, uv_indices=uv_indices,
            normals=normals, colors=colors, texture=raw.texture, texture_path=raw.texture_path,
            material=raw.material,
        ))
        world = points @ raw.transform[:3, :3].T + raw.transform[:3, 3]
        all_vertices.append(world)
        all_faces.append(tri + v_off)
        all_face_mesh.append(np.full(len(tri), i, dtype=np.int32))
        all_polygon.append(polygon)
        if uv is not None:
            any_uv = True
            uv_tri, _ = fan_triangulate(counts, uv_indices)
            all_uv.append(uv[uv_tri])
        else:
            all_uv.append(np.full((len(tri), 3, 2), np.nan))
        v_off += len(points)
        f_off += len(tri)
    vertices, faces = np.concatenate(all_vertices), np.concatenate(all_faces).astype(np.int64)
    ctx.limits.check_triangles(len(faces), path)
    _check_shape(vertices, faces, path)
    # a left-handed USD mesh or a mirroring transform flips the winding
    return Head(
        path=str(path), format=fmt, meshes=tuple(meshes),
        vertices=vertices, faces=faces,
        face_mesh=np.concatenate(all_face_mesh), face_polygon=np.concatenate(all_polygon),
        corner_uv=np.concatenate(all_uv) if any_uv else None,
        meters_per_unit=meters_per_unit, up_axis=up_axis, warnings=tuple(warnings),
        files=tuple(str(p) for p in ctx.confine.read),
    )


def _check_shape(vertices: np.ndarray, faces: np.ndarray, path: Path) -> None:
    """Refuse a head no stage can work on: its used points all coincident or on one line, every
    triangle of zero area, or an unwelded triangle soup (no point shared by two triangles)."""
    used = vertices[np.unique(faces)]
    centred = used - used.mean(axis=0)
    spread = np.linalg.svd(centred[:: max(1, len(centred) // 200_000)], compute_uv=False)
    if spread[0] == 0:
        raise InputError("all the points coincide (a degenerate mesh)", path)
    if spread[1] <= 1e-9 * spread[0]:
        raise InputError("all the points lie on one line (a degenerate mesh)", path)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    if not np.any(np.linalg.norm(np.cross(b - a, c - a), axis=1) > 1e-12 * spread[0] ** 2):
        raise InputError("every triangle has zero area (a degenerate mesh)", path)
    if len(faces) > 1 and np.bincount(faces.ravel()).max() <= 1:
        raise InputError("is an unwelded triangle soup (no two triangles share a point); "
                         "weld its vertices first", path)
