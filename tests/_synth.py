"""Synthetic heads and displacement fields for the bake, validate and consumer tests.

``two_part_head()``: a UV sphere (quads + triangle fans at the poles, a UV seam,
a texture) and a quad grid with a rotated, non-uniformly scaled, moved
transform, as one :class:`usd_autorig.Head`. ``head_stage()`` authors the same
meshes on a new USD stage. ``bump_shapes()`` makes sparse Gaussian bumps.
"""

from __future__ import annotations

import numpy as np

import usd_autorig  # noqa: F401  (registers the schema before pxr.Usd)
from usd_autorig.head import Head, SourceMesh


def _sphere(n_lat=12, n_lon=16, radius=1.0):
    """Points, polygons and UVs of a UV sphere: poles + rings, quads and pole triangles, seam at u=0/1."""
    pts = [(0.0, radius, 0.0)]
    for i in range(1, n_lat):
        th = np.pi * i / n_lat
        for j in range(n_lon):
            ph = 2 * np.pi * j / n_lon
            pts.append((radius * np.sin(th) * np.sin(ph), radius * np.cos(th), radius * np.sin(th) * np.cos(ph)))
    pts.append((0.0, -radius, 0.0))
    pts = np.array(pts)
    south = len(pts) - 1

    def ring(i, j):
        return 1 + (i - 1) * n_lon + (j % n_lon)

    # uv grid (n_lat+1) x (n_lon+1): duplicated seam column
    uv = np.array([(j / n_lon, 1.0 - i / n_lat) for i in range(n_lat + 1) for j in range(n_lon + 1)])

    def uvi(i, j):
        return i * (n_lon + 1) + j

    counts, idx, uidx = [], [], []
    for j in range(n_lon):  # north cap, counter-clockwise seen from outside
        counts.append(3)
        idx += [0, ring(1, j), ring(1, j + 1)]
        uidx += [uvi(0, j), uvi(1, j), uvi(1, j + 1)]
    for i in range(1, n_lat - 1):
        for j in range(n_lon):
            counts.append(4)
            idx += [ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)]
            uidx += [uvi(i, j), uvi(i + 1, j), uvi(i + 1, j + 1), uvi(i, j + 1)]
    for j in range(n_lon):
        counts.append(3)
        idx += [ring(n_lat - 1, j), south, ring(n_lat - 1, j + 1)]
        uidx += [uvi(n_lat - 1, j), uvi(n_lat, j), uvi(n_lat - 1, j + 1)]
    return pts, np.array(counts, np.int32), np.array(idx, np.int32), uv, np.array(uidx, np.int32)


def _grid(nx=6, ny=5):
    xs, ys = np.meshgrid(np.linspace(-0.5, 0.5, nx), np.linspace(-0.4, 0.4, ny))
    pts = np.stack([xs.ravel(), ys.ravel(), np.zeros(nx * ny)], axis=1)
    counts, idx = [], []
    for r in range(ny - 1):
        for c in range(nx - 1):
            a = r * nx + c
            counts.append(4)
            idx += [a, a + 1, a + nx + 1, a + nx]
    uv = np.stack([(xs.ravel() + 0.5), (ys.ravel() + 0.4) / 0.8], axis=1)
    return pts, np.array(counts, np.int32), np.array(idx, np.int32), uv, np.array(idx, np.int32)


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _texture(h=16, w=16):
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.stack([xx * 255 // (w - 1), yy * 255 // (h - 1), ((xx // 4 + yy // 4) % 2) * 255], axis=-1)
    return img.astype(np.uint8)


def make_head(parts, path="synthetic.usda", up_axis="Y", meters_per_unit=0.01) -> Head:
    """A Head from (name, points, counts, indices, uv, uv_indices, transform, texture) tuples."""
    meshes, verts, faces, fmesh, fpoly, cuv = [], [], [], [], [], []
    voff = foff = 0
    for k, (name, pts, counts, idx, uv, uidx, xf, tex) in enumerate(parts):
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        tris, polys, tri_uv = [], [], []
        for p, (s, c) in enumerate(zip(starts, counts)):
            for t in range(1, c - 1):
                tris.append([idx[s], idx[s + t], idx[s + t + 1]])
                tri_uv.append([uv[uidx[s]], uv[uidx[s + t]], uv[uidx[s + t + 1]]])
                polys.append(p)
        meshes.append(
            SourceMesh(
                name=name, points=np.asarray(pts, float), face_vertex_counts=counts, face_vertex_indices=idx,
                transform=xf, vertex_offset=voff, face_offset=foff, uv=uv, uv_indices=uidx, texture=tex,
                texture_path=None if tex is None else "<embedded>", material=f"{name}_mat",
            )
        )
        homog = np.c_[pts, np.ones(len(pts))] @ xf.T
        verts.append(homog[:, :3])
        faces.append(np.array(tris, np.int64) + voff)
        fmesh.append(np.full(len(tris), k, np.int32))
        fpoly.append(np.array(polys, np.int64))
        cuv.append(np.array(tri_uv))
        voff += len(pts)
        foff += len(tris)
    return Head(
        path=path, format="usda", meshes=tuple(meshes), vertices=np.concatenate(verts),
        faces=np.concatenate(faces), face_mesh=np.concatenate(fmesh), face_polygon=np.concatenate(fpoly),
        corner_uv=np.concatenate(cuv), meters_per_unit=meters_per_unit, up_axis=up_axis,
    )


def two_part_head(n_lat=12, n_lon=16) -> Head:
    """Sphere 'Skin' (identity transform, textured) + grid 'Patch' (rotated, scaled x2/x0.5, moved)."""
    s = _sphere(n_lat, n_lon)
    g = _grid()
    xf = np.eye(4)
    xf[:3, :3] = _rotation((1, 2, 0.5), 0.7) @ np.diag([2.0, 0.5, 1.0])
    xf[:3, 3] = (0.3, -0.2, 1.4)
    return make_head([("Skin", *s, np.eye(4), _texture()), ("Patch", *g, xf, None)])


def bump_shapes(head: Head, names, radius=0.35, amplitude=0.1, seed=0) -> dict[str, np.ndarray]:
    """One Gaussian bump per name, around a random vertex, cut to zero beyond 3 radii: sparse fields (file space)."""
    rng = np.random.default_rng(seed)
    out = {}
    v = head.vertices
    for name in names:
        c = v[rng.integers(len(v))]
        d = rng.normal(size=3)
        d *= amplitude / np.linalg.norm(d)
        r = np.linalg.norm(v - c, axis=1)
        w = np.exp(-0.5 * (r / radius) ** 2)
        w[r > 3 * radius] = 0.0
        out[name] = w[:, None] * d[None, :]
    return out


def head_stage(head: Head, root="/Head"):
    """An in-memory stage with the head's meshes (local points, transforms, UVs) under ``root``; returns (stage, paths)."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    top = UsdGeom.Xform.Define(stage, root)
    stage.SetDefaultPrim(top.GetPrim())
    Usd.ModelAPI(top.GetPrim()).SetKind("component")
    UsdGeom.Scope.Define(stage, f"{root}/Geo")
    paths = []
    for m in head.meshes:
        path = f"{root}/Geo/{m.name}"
        mesh = UsdGeom.Mesh.Define(stage, path)
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(m.points.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(m.face_vertex_counts))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(m.face_vertex_indices))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
        if not np.allclose(m.transform, np.eye(4)):
            mesh.AddTransformOp().Set(Gf.Matrix4d(m.transform.T.tolist()))
        if m.uv is not None:
            pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
                "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
            )
            pv.Set(Vt.Vec2fArray.FromNumpy(m.uv.astype(np.float32)))
            pv.SetIndices(Vt.IntArray.FromNumpy(m.uv_indices))
        paths.append(path)
    return stage, paths


def require_tool(path, what: str):
    """``path`` when it exists; else skip (fail under CI=true) naming the installer."""
    import os
    from pathlib import Path

    import pytest

    if path is not None and Path(path).exists():
        return Path(path)
    message = f"{what} is not installed ({path}): run `bash .ci/consumers.sh`"
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(message)
    pytest.skip(message)


def require_gltf_validator():
    from usd_autorig.bake.validate import find_gltf_validator

    node, package = find_gltf_validator()
    require_tool(node, "Node.js")
    return require_tool(package, "the Khronos glTF-Validator (npm gltf-validator)")
