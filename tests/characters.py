"""Whole characters for the character tests and ``benchmarks/characters.py``, made on the fly.

``makehuman_character(base, out, variant)``: the MakeHuman base mesh's groups written as OBJ
objects (``body``; ``eyes`` adds eyeballs, lashes, teeth and tongue; ``flat`` a uniform skin
texture; ``clutter`` a ball and a box beside the body; ``head`` the head alone, cut as
``shared/tools/build_mh.py`` cuts it). ``on_body(points, counts, indices, ...)``: any head on a
simple body (capsule torso, legs, arms) in a pose, scale and orientation. Each returns the file
and the indices of its points below the neck (which no shape may move).
``usd_moved_points(rig)``: what a written rig's blendshapes move, to check that against them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SKIN = (224, 180, 160)


def read_obj_groups(path: Path):
    """Points (n, 3), UVs (k, 2) and polygons [(group, vertex ids, uv ids)] of an OBJ, 0-based."""
    v, vt, polys = [], [], []
    group = "default"
    with open(path) as handle:
        for line in handle:
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("vt "):
                vt.append([float(x) for x in line.split()[1:3]])
            elif line.startswith("g "):
                group = line.split()[1]
            elif line.startswith("f "):
                corners = [c.split("/") for c in line.split()[1:]]
                polys.append((group, [int(c[0]) - 1 for c in corners],
                              [int(c[1]) - 1 if len(c) > 1 and c[1] else -1 for c in corners]))
    return np.array(v), np.array(vt), polys


def write_objects(path: Path, objects, texture: tuple[int, int, int] | None = None) -> Path:
    """Write objects [(name, points (p, 3), polygons [ids], uv (p, 2) or None)] as one OBJ (``o`` per object).

    With ``texture``, every object gets UVs (its own, else a planar projection) and an MTL
    whose diffuse map is a 16 x 16 image of that one colour.
    """
    from PIL import Image

    lines = []
    if texture is not None:
        png = path.with_suffix(".png")
        Image.fromarray(np.full((16, 16, 3), texture, dtype=np.uint8)).save(png)
        path.with_suffix(".mtl").write_text(f"newmtl skin\nKd 1 1 1\nmap_Kd {png.name}\n")
        lines += [f"mtllib {path.with_suffix('.mtl').name}"]
    base = 0
    for name, points, polygons, uv in objects:
        lines.append(f"o {name}")
        if texture is not None:
            lines.append("usemtl skin")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in points]
        if texture is not None:
            if uv is None:
                uv = (points[:, :2] - points[:, :2].min(0)) / np.maximum(np.ptp(points[:, :2], axis=0), 1e-9)
            lines += [f"vt {a:.6f} {b:.6f}" for a, b in uv]
            lines += ["f " + " ".join(f"{base + i + 1}/{base + i + 1}" for i in p) for p in polygons]
        else:
            lines += ["f " + " ".join(str(base + i + 1) for i in p) for p in polygons]
        base += len(points)
    path.write_text("\n".join(lines) + "\n")
    return path


def _subset(points, polys, uv=None):
    used = sorted({i for p in polys for i in p})
    remap = {j: k for k, j in enumerate(used)}
    return points[used], [[remap[i] for i in p] for p in polys], None if uv is None else uv[used], np.array(used)


_EYES = ("helper-l-eye", "helper-r-eye", "helper-l-eyelashes-1", "helper-l-eyelashes-2", "helper-r-eyelashes-1",
         "helper-r-eyelashes-2", "helper-upper-teeth", "helper-lower-teeth", "helper-tongue")


def makehuman_neck(points: np.ndarray) -> float:
    """Height of the head cut of ``shared/tools/build_mh.py`` on the base mesh (its units, dm)."""
    jn, jh = points[14534:14542].mean(0), points[14070:14078].mean(0)
    return float(jn[1] - 0.6 * (jh[1] - jn[1]))


def makehuman_character(base: Path, out: Path, variant: str, scale: float = 1.0) -> tuple[Path, np.ndarray]:
    """A MakeHuman character (module docstring) and the ids of its points below the neck.

    ``variant``: ``body``, ``eyes``, ``flat``, ``clutter`` or ``head``; ``scale`` multiplies the
    points (the base mesh is in decimetres: 0.1 gives metres, 10 centimetres, 100 millimetres).
    Below the neck: under the head cut of ``build_mh.py`` (the shoulders).
    """
    points, uv_all, polys = read_obj_groups(base)
    cut = makehuman_neck(points)
    # one UV per point (the body's UVs are continuous but for seams: the first seen is kept)
    uv = np.zeros((len(points), 2))
    for _, vi, ti in polys:
        for a, b in zip(vi, ti):
            if b >= 0:
                uv[a] = uv_all[b]
    objects = []
    body = [p for g, p, _ in polys if g == "body"]
    if variant == "head":
        body = [p for p in body if all(points[i, 1] > cut for i in p)]
    parts = [("body", body)]
    if variant in ("eyes", "flat", "clutter"):
        parts += [(g, [p for gg, p, _ in polys if gg == g]) for g in _EYES]
    below = []
    base_index = 0
    for name, group in parts:
        pts, pp, puv, used = _subset(points, group, uv)
        below.append(base_index + np.flatnonzero(pts[:, 1] < cut))
        objects.append((name, pts * scale, pp, puv))
        base_index += len(pts)
    if variant == "clutter":
        import trimesh

        ball = trimesh.creation.icosphere(subdivisions=3, radius=1.2)
        box = trimesh.creation.box(extents=(2.0, 3.0, 2.0))
        for name, mesh, at in (("ball", ball, (7.0, 6.5, 0.0)), ("box", box, (-7.0, -2.0, 1.0))):
            pts = np.asarray(mesh.vertices) + np.asarray(at)
            objects.append((name, pts * scale, [list(f) for f in mesh.faces], None))
    path = write_objects(out, objects, texture=SKIN if variant == "flat" else None)
    return path, np.concatenate(below)


def _capsule(radius: float, length: float, start, direction, count: int = 24):
    """Points and triangles of a capsule from ``start`` along ``direction`` (its axis ``length`` long)."""
    import trimesh

    mesh = trimesh.creation.capsule(height=length, radius=radius, count=[count, count])
    pts = np.asarray(mesh.vertices, dtype=np.float64)  # along +Z, from 0 to length
    pts[:, 2] -= pts[:, 2].min() - 0.0 + radius
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, d)
    x /= np.linalg.norm(x)
    y = np.cross(d, x)
    return pts @ np.stack([x, y, d]) + np.asarray(start), np.asarray(mesh.faces, dtype=np.int64)


def rotation(axis: str, degrees: float) -> np.ndarray:
    """(3, 3) rotation about a coordinate axis."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def on_body(points: np.ndarray, polygons: list, out: Path, pose: str = "down", scale: float = 1.0,
            turn: np.ndarray | None = None, detail: int = 24) -> tuple[Path, np.ndarray]:
    """A head (facing +Z, +Y up) on a simple body, written as OBJ; and the ids of the body's points.

    ``pose``: ``down`` (arms down), ``t`` (arms spread), ``up`` (hands raised beside the head).
    ``turn`` (3, 3) rotates the whole character (after ``scale``). The body's points are all
    below the neck: no shape may move them.
    """
    lo, hi = points.min(0), points.max(0)
    height = hi[1] - lo[1]
    width = hi[0] - lo[0]
    cx, cz = (lo[0] + hi[0]) / 2.0, (lo[2] + hi[2]) / 2.0 - 0.15 * (hi[2] - lo[2])
    neck = lo[1] + 0.05 * height
    r_torso = 0.85 * width
    torso_len = 2.6 * height
    shoulder = np.array([cx, neck - 0.35 * r_torso, cz])
    arm = 2.3 * height
    arms = {"down": ((-0.35, -1.0, 0.0), (0.35, -1.0, 0.0)), "t": ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
            "up": ((-0.45, 1.0, 0.0), (0.45, 1.0, 0.0))}[pose]
    parts = [("torso", *_capsule(r_torso, torso_len, (cx, neck - 0.5 * r_torso, cz), (0, -1, 0), detail))]
    for k, side in enumerate((-1.0, 1.0)):
        start = shoulder + np.array([side * (r_torso + 0.3 * width), 0.0, 0.0])
        parts.append((f"arm{k}", *_capsule(0.25 * width, arm, start, arms[k], detail)))
        hip = np.array([cx + side * 0.45 * r_torso, neck - 0.5 * r_torso - torso_len, cz])
        parts.append((f"leg{k}", *_capsule(0.35 * width, 3.0 * height, hip, (0, -1, 0), detail)))
    turn = np.eye(3) if turn is None else turn
    objects = [("head", points * scale @ turn.T, polygons, None)]
    below = []
    base = len(points)
    for name, pts, faces in parts:
        objects.append((name, pts * scale @ turn.T, [list(f) for f in faces], None))
        below.append(base + np.arange(len(pts)))
        base += len(pts)
    return write_objects(out, objects), np.concatenate(below)


def obj_polygons(path: Path) -> tuple[np.ndarray, list]:
    """Points and polygons (vertex ids) of a one-object OBJ head."""
    points, _, polys = read_obj_groups(path)
    return points, [p for _, p, _ in polys]


def usd_moved_points(path: Path) -> tuple[set[int], list[int], float]:
    """What the blendshapes of a rig written as USD move: the indices (over all ``Geom`` meshes' points,
    in order) any shape moves, the points of each mesh, and the bounding-box diagonal of ``Geom`` in
    metres (``metersPerUnit``)."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    moved, offset, counts = set(), 0, []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh) or "/Geom/" not in str(prim.GetPath()):
            continue
        n = len(UsdGeom.Mesh(prim).GetPointsAttr().Get())
        for target in UsdSkel.BindingAPI(prim).GetBlendShapeTargetsRel().GetTargets():
            shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
            d = np.asarray(shape.GetOffsetsAttr().Get(), dtype=np.float64)
            idx = shape.GetPointIndicesAttr().Get()
            idx = np.arange(n) if idx is None or len(idx) == 0 else np.asarray(idx)
            moved.update((offset + idx[np.linalg.norm(d, axis=1) > 0]).tolist())
        offset += n
        counts.append(n)
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    box = cache.ComputeWorldBound(stage.GetDefaultPrim().GetChild("Geom")).ComputeAlignedRange()
    size = float(np.linalg.norm(np.asarray(box.GetMax()) - np.asarray(box.GetMin()))) * UsdGeom.GetStageMetersPerUnit(stage)
    return moved, counts, size
