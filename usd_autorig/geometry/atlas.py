"""
atlas.py
--------

UVs for meshes that have none, and their vertex colours baked into a base-colour texture.

glTF viewers and DCCs mostly ignore vertex colours: a scan that carries its colour per
vertex (a PLY) shows grey there. :func:`uv_atlas` unwraps a triangle mesh with xatlas
(charts packed into [0, 1]^2); :func:`bake_vertex_colors` rasterises the colours over those
charts (barycentric interpolation per triangle, the gaps filled from the nearest chart pixel
so filtering and mip-maps do not bleed grey in).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.head import Head

__all__ = ["uv_atlas", "bake_vertex_colors", "with_color_texture"]


def uv_atlas(points: NDArray, triangles: NDArray, resolution: int = 1024) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A UV atlas of a triangle mesh.

    Parameters
    ----------
    points : (p, 3) float
        Any space (charts follow the surface's own proportions).
    triangles : (t, 3) int
    resolution : int
        Side of the texture the charts are packed for (2 pixels between charts).

    Returns
    -------
    uv : (k, 2) float64
        Texture coordinates in [0, 1], USD convention (v = 0 at the image bottom).
    corner_uv : (t, 3) int64
        The UV of each triangle corner (index into ``uv``), in ``triangles`` order.
    """
    import xatlas

    tris = np.ascontiguousarray(triangles, dtype=np.uint32)
    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(points, dtype=np.float32), tris)
    charts = xatlas.ChartOptions()
    # more, smaller charts grown without refinement passes: 6x faster than xatlas' defaults on a
    # 14k-triangle scan (63 charts instead of 5, 69% of the texture used instead of 71%)
    charts.max_cost, charts.max_iterations = 0.5, 0
    pack = xatlas.PackOptions()
    pack.resolution, pack.padding, pack.bilinear = resolution, 2, True
    atlas.generate(charts, pack)
    vmapping, indices, uvs = atlas[0]
    indices = np.asarray(indices, np.int64).reshape(-1, 3)
    if not np.array_equal(np.asarray(vmapping, np.int64)[indices], tris.astype(np.int64)):
        raise ValueError("xatlas reordered the triangles' corners")
    return np.asarray(uvs, np.float64), indices


def bake_vertex_colors(uv: NDArray, corner_uv: NDArray, corner_colors: NDArray, size: int = 1024) -> NDArray[np.uint8]:
    """Rasterise per-corner colours over a UV atlas.

    Parameters
    ----------
    uv : (k, 2) float
        In [0, 1], v = 0 at the image bottom.
    corner_uv : (t, 3) int
        Each triangle's UV indices.
    corner_colors : (t, 3, 3) float
        RGB in [0, 1] at each triangle corner (as stored: sRGB-encoded for scans).
    size : int
        Texture side, pixels.

    Returns
    -------
    (size, size, 3) uint8
        Row 0 at the image top.
    """
    from scipy import ndimage

    from usd_autorig.geometry.polygons import index_ranges

    px = np.empty_like(np.asarray(uv, np.float64))
    px[:, 0] = uv[:, 0] * size - 0.5
    px[:, 1] = (1.0 - uv[:, 1]) * size - 0.5
    corners = px[np.asarray(corner_uv, np.int64)]  # (t, 3, 2)
    lo = np.clip(np.floor(corners.min(axis=1)), 0, size - 1).astype(np.int64)
    hi = np.clip(np.ceil(corners.max(axis=1)), 0, size - 1).astype(np.int64)
    width, height = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
    count = width * height
    tri = np.repeat(np.arange(len(corners)), count)
    offset = index_ranges(np.zeros(len(count), np.int64), count)
    x = lo[tri, 0] + offset % width[tri]
    y = lo[tri, 1] + offset // width[tri]
    a, b, c = corners[tri, 0], corners[tri, 1], corners[tri, 2]
    p = np.stack([x, y], axis=1).astype(np.float64)
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    wb = ((p[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (p[:, 1] - a[:, 1])) / det
    wc = ((b[:, 0] - a[:, 0]) * (p[:, 1] - a[:, 1]) - (p[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
    wa = 1.0 - wb - wc
    eps = 1e-3  # a hair over the edge, so no pixel between two triangles of one chart stays empty
    inside = ok & (wa >= -eps) & (wb >= -eps) & (wc >= -eps)
    col = np.asarray(corner_colors, np.float64)[tri[inside]]
    w = np.stack([wa[inside], wb[inside], wc[inside]], axis=1)
    rgb = np.einsum("kc,kcj->kj", w, col)
    image = np.zeros((size, size, 3), np.float64)
    filled = np.zeros((size, size), bool)
    image[y[inside], x[inside]] = rgb
    filled[y[inside], x[inside]] = True
    if filled.any() and not filled.all():
        _, (iy, ix) = ndimage.distance_transform_edt(~filled, return_indices=True)
        image = image[iy, ix]
    return np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8)


def with_color_texture(head: Head, size: int = 1024) -> tuple[Head, tuple[str, ...]]:
    """``head`` with a UV atlas and a base-colour texture on every UV-less, vertex-coloured triangle mesh.

    Such a mesh gets ``uv`` / ``uv_indices`` from :func:`uv_atlas`, ``texture`` from
    :func:`bake_vertex_colors` and no vertex colours any more (the texture holds them; a
    viewer multiplying both would square them). Points, polygons and their order are kept.
    Meshes with polygons other than triangles keep their vertex colours (a quad's two
    triangles may fall in two charts, which face-varying UVs per polygon corner cannot say).

    Returns
    -------
    Head
        The same object when nothing changed.
    tuple of str
        Names of the meshes that got a texture.
    """
    meshes = list(head.meshes)
    done = []
    corner_uv = None
    for i, m in enumerate(head.meshes):
        if m.uv is not None or m.colors is None or np.any(np.asarray(m.face_vertex_counts) != 3):
            continue
        tris = np.asarray(m.face_vertex_indices, np.int64).reshape(-1, 3)
        uv, corners = uv_atlas(m.points, tris, size)
        texture = bake_vertex_colors(uv, corners, np.asarray(m.colors, np.float64)[:, :3][tris], size)
        meshes[i] = replace(m, uv=uv, uv_indices=corners.reshape(-1).astype(np.int32), colors=None, texture=texture,
                            texture_path=None, material=m.material or f"{m.name.split('/')[-1]}_baseColor")
        if corner_uv is None:
            corner_uv = (np.array(head.corner_uv, copy=True) if head.corner_uv is not None
                         else np.full((head.n_faces, 3, 2), np.nan))
        # a triangle mesh's triangles are its polygons, in order
        corner_uv[m.face_offset : m.face_offset + len(tris)] = uv[corners]
        done.append(m.name)
    if not done:
        return head, ()
    return replace(head, meshes=tuple(meshes), corner_uv=corner_uv), tuple(done)
