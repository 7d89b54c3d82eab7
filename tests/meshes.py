"""Small meshes the tests generate and write in every input format."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def quad_grid(nx: int = 4, ny: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A bumpy quad grid in the XY plane facing +Z.

    Returns
    -------
    points : (p, 3) float64
    counts : (f,) int32, all 4
    indices : (4 f,) int32
    """
    xs, ys = np.meshgrid(np.linspace(-1, 1, nx + 1), np.linspace(-1, 1, ny + 1))
    z = 0.1 * np.sin(3 * xs) * np.cos(2 * ys)
    points = np.stack([xs.ravel(), ys.ravel(), z.ravel()], axis=1)
    quads = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            quads.append([a, a + 1, a + nx + 2, a + nx + 1])
    quads = np.array(quads, dtype=np.int32)
    return points, np.full(len(quads), 4, dtype=np.int32), quads.ravel()


def write_obj(path: Path, points, counts, indices, uv=None, uv_indices=None, mtl: str | None = None,
              texture: str | None = None) -> Path:
    lines = []
    if mtl:
        lines.append(f"mtllib {mtl}")
        (path.parent / mtl).write_text(f"newmtl skin\nKd 1 1 1\nmap_Kd {texture}\n")
        lines.append("usemtl skin")
    lines += [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in points]
    if uv is not None:
        lines += [f"vt {u:.17g} {v:.17g}" for u, v in uv]
    k = 0
    for c in counts:
        if uv is not None:
            lines.append("f " + " ".join(f"{indices[k + j] + 1}/{uv_indices[k + j] + 1}" for j in range(c)))
        else:
            lines.append("f " + " ".join(str(indices[k + j] + 1) for j in range(c)))
        k += c
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ply(path: Path, points, counts, indices, colors=None) -> Path:
    from plyfile import PlyData, PlyElement

    fields = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vertex = np.zeros(len(points), dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = points.T
    if colors is not None:
        c = np.round(np.asarray(colors) * 255).astype(np.uint8)
        vertex["red"], vertex["green"], vertex["blue"] = c[:, 0], c[:, 1], c[:, 2]
    polys = np.empty(len(counts), dtype=[("vertex_indices", "O")])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    polys["vertex_indices"] = [np.asarray(indices[s : s + c], dtype=np.int32) for s, c in zip(starts, counts)]
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(polys, "face")], text=False).write(str(path))
    return path


def write_glb(path: Path, meshes: list[tuple[np.ndarray, np.ndarray, np.ndarray]], with_texture: bool = False) -> Path:
    """Triangle meshes as a GLB, each under a node with a distinct translation."""
    import trimesh

    scene = trimesh.Scene()
    for i, (points, faces, transform) in enumerate(meshes):
        mesh = trimesh.Trimesh(points, faces, process=False)
        if with_texture:
            from PIL import Image

            img = Image.fromarray((np.indices((8, 8)).sum(axis=0) % 2 * 255).astype(np.uint8)).convert("RGB")
            uv = (points[:, :2] - points[:, :2].min(0)) / np.ptp(points[:, :2], axis=0)
            mesh.visual = trimesh.visual.TextureVisuals(uv=uv, image=img)
        scene.add_geometry(mesh, node_name=f"node{i}", geom_name=f"mesh{i}", transform=transform)
    path.write_bytes(scene.export(file_type="glb"))
    return path


def ict_skin_faces(model) -> np.ndarray:
    """(m, 3) int64: the fan triangles of the ICT-FaceKit head-skin polygons (quads padded with -1 for
    triangles), numbered as ``Head.faces`` numbers them."""
    from usd_autorig.geometry.polygons import fan_triangles

    quads = np.asarray(model["quads"][:11144], dtype=np.int64)
    keep = quads >= 0
    indices = quads[keep]
    corners, _ = fan_triangles(keep.sum(axis=1), indices)
    return indices[corners]
