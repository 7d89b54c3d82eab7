"""
load.py
-------

Read a head from OBJ (+ MTL and its diffuse texture), PLY (vertex colours),
glTF / GLB (node transforms, several meshes and primitives, base-colour
texture) or USD / USDA / USDC / USDZ (every Mesh under the default prim with
its world transform, ``primvars:st``, ``displayColor``, UsdPreviewSurface
diffuse texture, ``metersPerUnit``, ``upAxis``) into one :class:`~usd_autorig.head.Head`.

Every source mesh keeps its original points, point order and polygons; the
triangulation is internal. The input file is only ever read.
"""

from __future__ import annotations

import io
import logging
import time
from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError
from usd_autorig.head import Head, SourceMesh

__all__ = ["load", "SUPPORTED_EXTENSIONS", "fan_triangulate"]

log = logging.getLogger(__name__)

SUPPORTED_EXTENSIONS = (".obj", ".ply", ".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz")


# ---------------------------------------------------------------------------
# public entry
# ---------------------------------------------------------------------------


def load(path: str | Path, *, textures: bool = True) -> Head:
    """Load a head mesh file.

    Parameters
    ----------
    path : str or Path
        An ``.obj``, ``.ply``, ``.gltf``, ``.glb``, ``.usd``, ``.usda``,
        ``.usdc`` or ``.usdz`` file.
    textures : bool
        Read diffuse / base-colour textures (a missing or unreadable texture is
        a warning, never an error).

    Returns
    -------
    Head
        All meshes, in file space, with the link to each source mesh kept.

    Raises
    ------
    InputError
        The file is missing, empty, of an unknown type, malformed, holds no
        mesh or no faces, has non-finite coordinates or faces that index
        missing points.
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

    start = time.perf_counter()
    warnings: list[str] = []
    reader = {
        ".obj": _read_obj,
        ".ply": _read_ply,
        ".gltf": _read_gltf,
        ".glb": _read_gltf,
        ".usd": _read_usd,
        ".usda": _read_usd,
        ".usdc": _read_usd,
        ".usdz": _read_usd,
    }[ext]
    try:
        raw_meshes, meters_per_unit, up_axis = reader(path, textures, warnings)
    except InputError:
        raise
    except (MemoryError, KeyboardInterrupt):
        raise
    except Exception as error:  # any parser failure is a malformed file
        raise InputError(f"cannot be read as {ext[1:].upper()}: {type(error).__name__}: {error}", path) from error
    head = _assemble(path, ext[1:], raw_meshes, meters_per_unit, up_axis, warnings)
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
    The same rule numbers triangles for the skin anchors stored in USD (see
    ``schemas/schema.usda``), so it must not change.
    """
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tri = counts - 2
    polygon = np.repeat(np.arange(len(counts), dtype=np.int64), n_tri)
    # position of each triangle within its polygon: 0 .. k-3
    within = np.arange(len(polygon), dtype=np.int64) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    base = starts[polygon]
    corners = np.stack([base, base + within + 1, base + within + 2], axis=1)
    return indices[corners], polygon


class _RawMesh:
    """A source mesh before checks: plain attributes, filled by the readers."""

    def __init__(self, name, points, counts, indices, transform=None, uv=None, uv_indices=None,
                 normals=None, colors=None, texture=None, texture_path=None, material=None):
        self.name = name
        self.points = points
        self.counts = counts
        self.indices = indices
        self.transform = np.eye(4) if transform is None else np.asarray(transform, dtype=np.float64)
        self.uv = uv
        self.uv_indices = uv_indices
        self.normals = normals
        self.colors = colors
        self.texture = texture
        self.texture_path = texture_path
        self.material = material


def _assemble(path, fmt, raw_meshes, meters_per_unit, up_axis, warnings) -> Head:
    if not raw_meshes:
        raise InputError("the file holds no mesh", path)
    meshes: list[SourceMesh] = []
    all_vertices, all_faces, all_face_mesh, all_polygon, all_uv = [], [], [], [], []
    any_uv = False
    v_off = f_off = 0
    for i, raw in enumerate(raw_meshes):
        where = f"mesh '{raw.name}'"
        points = np.ascontiguousarray(raw.points, dtype=np.float64).reshape(-1, 3)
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
    # a left-handed USD mesh or a mirroring transform flips the winding
    return Head(
        path=str(path), format=fmt, meshes=tuple(meshes),
        vertices=np.concatenate(all_vertices), faces=np.concatenate(all_faces).astype(np.int64),
        face_mesh=np.concatenate(all_face_mesh), face_polygon=np.concatenate(all_polygon),
        corner_uv=np.concatenate(all_uv) if any_uv else None,
        meters_per_unit=meters_per_unit, up_axis=up_axis, warnings=tuple(warnings),
    )


def _read_image(source, warnings: list[str], label: str) -> np.ndarray | None:
    """An (h, w, 3) uint8 image from a path or bytes, or None with a warning."""
    from PIL import Image

    try:
        if isinstance(source, (bytes, bytearray)):
            image = Image.open(io.BytesIO(source))
        else:
            image = Image.open(source)
        image.load()
        return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()
    except Exception as error:  # unreadable texture: geometry still loads
        warnings.append(f"texture {label} cannot be read ({type(error).__name__}: {error}); loaded without it")
        return None


# ---------------------------------------------------------------------------
# OBJ
# ---------------------------------------------------------------------------


def _read_obj(path: Path, textures: bool, warnings: list[str]):
    """One SourceMesh for the whole OBJ file: its single vertex pool, in order.

    OBJ's objects and groups share one vertex list; keeping it whole keeps
    every point's index, which is what blendshapes are written against.
    """
    data = path.read_bytes()
    if b"\0" in data[:4096]:
        raise InputError("is not a text OBJ file (binary data)", path)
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
        texture, texture_path, mat_name = _obj_texture(path, mtllibs, face_materials, textures, warnings)
    return [_RawMesh(path.stem, points, counts, v_idx, uv=uv, uv_indices=uv_idx,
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


def _obj_texture(path: Path, mtllibs, face_materials, textures: bool, warnings):
    """The diffuse texture of the most used material that has one."""
    maps: dict[str, str] = {}
    for lib in mtllibs:
        lib_path = (path.parent / lib)
        if not lib_path.is_file():
            warnings.append(f"material library {lib} not found")
            continue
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
    tex_path = path.parent / maps[name]
    if not textures:
        return None, str(tex_path), name
    if not tex_path.is_file():
        warnings.append(f"texture {tex_path} of material '{name}' is missing; loaded without it")
        return None, str(tex_path), name
    return _read_image(tex_path, warnings, str(tex_path)), str(tex_path), name


# ---------------------------------------------------------------------------
# PLY
# ---------------------------------------------------------------------------


def _read_ply(path: Path, textures: bool, warnings: list[str]):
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
    return [_RawMesh(path.stem, points, counts, indices, uv=uv, uv_indices=uv_idx,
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


# ---------------------------------------------------------------------------
# glTF / GLB
# ---------------------------------------------------------------------------


def _read_gltf(path: Path, textures: bool, warnings: list[str]):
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
        raw.append(_RawMesh(f"{node}/{geom_name}", np.asarray(geom.vertices, dtype=np.float64), counts, indices,
                            transform=np.asarray(transform, dtype=np.float64), uv=uv, uv_indices=uv_idx,
                            normals=normals, colors=colors, texture=texture, texture_path=texture_path,
                            material=material))
    if not raw:
        raise InputError("the file holds no triangle mesh", path)
    # glTF is +Y up, metres (glTF 2.0 specification, "Coordinate System and Units")
    return raw, 1.0, "Y"


# ---------------------------------------------------------------------------
# USD
# ---------------------------------------------------------------------------


def _read_usd(path: Path, textures: bool, warnings: list[str]):
    from pxr import Ar, Sdf, Usd, UsdGeom, UsdShade

    if path.suffix.lower() in (".usd", ".usdc", ".usdz"):
        head = path.read_bytes()[:8]
        if path.suffix.lower() == ".usdz" and head[:2] != b"PK":
            raise InputError("is not a USDZ package (not a zip archive)", path)
    try:
        layer = Sdf.Layer.FindOrOpen(str(path))
    except Exception as error:
        raise InputError(f"cannot be opened as USD: {error}".replace("\n", " "), path) from None
    if layer is None:
        raise InputError("cannot be opened as USD", path)
    stage = Usd.Stage.Open(layer, load=Usd.Stage.LoadAll)
    root = stage.GetDefaultPrim()
    if not root or not root.IsValid():
        root = stage.GetPseudoRoot()
    xform_cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    raw = []
    for prim in Usd.PrimRange(root, Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility() == UsdGeom.Tokens.invisible:
            continue
        if imageable.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        mesh = UsdGeom.Mesh(prim)
        points = mesh.GetPointsAttr().Get()
        counts = mesh.GetFaceVertexCountsAttr().Get()
        indices = mesh.GetFaceVertexIndicesAttr().Get()
        if points is None or counts is None or indices is None or len(points) == 0:
            continue
        points = np.asarray(points, dtype=np.float64)
        counts = np.asarray(counts, dtype=np.int64)
        indices = np.asarray(indices, dtype=np.int64)
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            indices = _reverse_polygons(counts, indices)
        transform = np.asarray(xform_cache.GetLocalToWorldTransform(prim), dtype=np.float64).T
        uv, uv_idx = _usd_st(prim, counts, indices, warnings)
        colors = _usd_display_color(prim, len(points))
        normals = None
        n_attr = mesh.GetNormalsAttr()
        if n_attr.HasAuthoredValue() and mesh.GetNormalsInterpolation() in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
            n = n_attr.Get()
            if n is not None and len(n) == len(points):
                normals = np.asarray(n, dtype=np.float64)
        texture = texture_path = material = None
        bound, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        if bound:
            material = bound.GetPrim().GetName()
            texture_path, texture = _usd_diffuse_texture(bound, textures, warnings, Ar)
        raw.append(_RawMesh(str(prim.GetPath()), points, counts, indices, transform=transform, uv=uv,
                            uv_indices=uv_idx, normals=normals, colors=colors, texture=texture,
                            texture_path=texture_path, material=material))
    meters = float(UsdGeom.GetStageMetersPerUnit(stage))
    up = str(UsdGeom.GetStageUpAxis(stage))
    if not stage.HasAuthoredMetadata("metersPerUnit"):
        warnings.append(f"metersPerUnit is not authored; using USD's fallback {meters}")
    if stage.GetRootLayer().customLayerData.get("usdAutorig:unitsKnown") is False:
        meters = None  # written by us from an input that did not say its units
    return raw, meters, up


def _reverse_polygons(counts, indices):
    out = indices.copy()
    start = 0
    for c in counts.tolist():
        out[start + 1 : start + c] = indices[start + 1 : start + c][::-1]
        start += c
    return out


def _usd_st(prim, counts, indices, warnings):
    from pxr import UsdGeom

    api = UsdGeom.PrimvarsAPI(prim)
    pv = next((api.GetPrimvar(n) for n in ("st", "st0", "UVMap", "uv") if api.HasPrimvar(n)), None)
    if pv is None:
        return None, None
    values = pv.Get()
    if values is None or len(values) == 0:
        return None, None
    uv = np.asarray(values, dtype=np.float64)
    interp = pv.GetInterpolation()
    pv_idx = pv.GetIndices() if pv.IsIndexed() else None
    pv_idx = None if pv_idx is None or len(pv_idx) == 0 else np.asarray(pv_idx, dtype=np.int64)
    if interp == UsdGeom.Tokens.faceVarying:
        idx = pv_idx if pv_idx is not None else np.arange(len(indices), dtype=np.int64)
        if len(idx) != len(indices):
            warnings.append(f"{prim.GetPath()}: faceVarying st has {len(idx)} values for {len(indices)} corners; ignored")
            return None, None
    elif interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        per_point = pv_idx if pv_idx is not None else np.arange(len(uv), dtype=np.int64)
        idx = per_point[indices]
    else:
        warnings.append(f"{prim.GetPath()}: st interpolation '{interp}' is not supported; ignored")
        return None, None
    return uv, idx


def _usd_display_color(prim, n_points):
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    if not pv or not pv.HasAuthoredValue():
        return None
    values = pv.ComputeFlattened()
    if values is None or len(values) == 0:
        return None
    values = np.asarray(values, dtype=np.float32)
    interp = pv.GetInterpolation()
    if interp == UsdGeom.Tokens.constant or len(values) == 1:
        return np.repeat(values[:1], n_points, axis=0)
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(values) == n_points:
        return values
    return None


def _usd_diffuse_texture(material, textures, warnings, Ar):
    from pxr import Sdf, UsdShade

    surface = material.ComputeSurfaceSource()[0]
    if not surface:
        return None, None
    diffuse = surface.GetInput("diffuseColor")
    if not diffuse or not diffuse.HasConnectedSource():
        return None, None
    source = diffuse.GetConnectedSources()[0][0].source
    shader = UsdShade.Shader(source.GetPrim())
    file_input = shader.GetInput("file")
    if not file_input:
        return None, None
    asset = file_input.Get()
    if not isinstance(asset, Sdf.AssetPath) or not asset.path:
        return None, None
    resolved = asset.resolvedPath
    label = asset.path
    if not textures:
        return label, None
    if not resolved:
        warnings.append(f"texture {label} is missing; loaded without it")
        return label, None
    try:
        stream = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
        data = bytes(memoryview(stream.GetBuffer())) if stream else None
    except Exception:
        data = None
    if not data:
        warnings.append(f"texture {label} cannot be opened; loaded without it")
        return label, None
    return label, _read_image(data, warnings, label)
