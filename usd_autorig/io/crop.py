"""
crop.py
-------

A region of a loaded head (or of a whole character) as a head of its own, and the way back.

A body is searched and rigged through its head region only: :func:`crop` keeps the source
polygons whose corners all lie in a vertex mask and builds a :class:`~usd_autorig.head.Head`
of them (every mesh that has such polygons, with its local points, UVs, colours, texture and
transform), and the returned :class:`Crop` maps its vertices and triangles back to the
original's, so landmarks and shapes found on the region are carried to the whole character.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.head import Head, SourceMesh

__all__ = ["Crop", "crop"]


@dataclass(frozen=True, slots=True, eq=False)
class Crop:
    """A region of a head as a head of its own.

    Attributes
    ----------
    head : Head
        The region: same file, format, units and axes as the original.
    vertices : (k,) int64
        Index in the original's ``vertices`` of each region vertex.
    faces : (t,) int64
        Index in the original's ``faces`` of each region triangle.
    """

    head: Head
    vertices: NDArray[np.int64]
    faces: NDArray[np.int64]

    def scatter(self, values: NDArray[np.float64], n_vertices: int) -> NDArray[np.float64]:
        """(k, ...) per-region-vertex values -> (n_vertices, ...) over the original, zero elsewhere."""
        values = np.asarray(values)
        out = np.zeros((n_vertices,) + values.shape[1:], dtype=values.dtype)
        out[self.vertices] = values
        return out


def crop(head: Head, keep: NDArray[np.bool_]) -> Crop:
    """The polygons of ``head`` whose corners are all in ``keep``, as a head.

    Parameters
    ----------
    head : Head
    keep : (n,) bool
        Over ``head.vertices``.

    Returns
    -------
    Crop

    Raises
    ------
    ValueError
        No polygon lies wholly in ``keep``.
    """
    keep = np.asarray(keep, dtype=bool)
    if keep.shape != (head.n_vertices,):
        raise ValueError(f"keep must be ({head.n_vertices},), got {keep.shape}")
    tri_in = keep[head.faces].all(axis=1)
    # a polygon is kept when all of its triangles are
    meshes, tri_ids, vert_ids, uvs = [], [], [], []
    v_off = f_off = 0
    for i, m in enumerate(head.meshes):
        lo, hi = m.face_offset, m.face_offset + int(np.count_nonzero(head.face_mesh == i))
        if hi == lo:
            continue
        poly = head.face_polygon[lo:hi]
        bad = np.zeros(m.n_faces, dtype=bool)
        bad[poly[~tri_in[lo:hi]]] = True
        polys = np.flatnonzero(~bad)
        if len(polys) == 0:
            continue
        starts = np.concatenate([[0], np.cumsum(m.face_vertex_counts)[:-1]])
        counts = m.face_vertex_counts[polys]
        corner = np.repeat(starts[polys], counts) + _ramp(counts)
        used = np.unique(m.face_vertex_indices[corner])
        local = np.full(m.n_points, -1, dtype=np.int64)
        local[used] = np.arange(len(used))
        tris = lo + np.flatnonzero(~bad[poly])
        renumber = np.full(m.n_faces, -1, dtype=np.int64)
        renumber[polys] = np.arange(len(polys))
        meshes.append(SourceMesh(
            name=m.name, points=m.points[used], face_vertex_counts=counts.astype(np.int32),
            face_vertex_indices=local[m.face_vertex_indices[corner]].astype(np.int32), transform=m.transform,
            vertex_offset=v_off, face_offset=f_off, uv=m.uv,
            uv_indices=None if m.uv_indices is None else m.uv_indices[corner],
            normals=None if m.normals is None else m.normals[used],
            colors=None if m.colors is None else m.colors[used],
            texture=m.texture, texture_path=m.texture_path, material=m.material,
        ))
        tri_ids.append(tris)
        vert_ids.append(m.vertex_offset + used)
        uvs.append((renumber, poly[~bad[poly]]))
        v_off += len(used)
        f_off += len(tris)
    if not tri_ids:
        raise ValueError("no polygon lies in the region")
    faces = np.concatenate(tri_ids)
    vertices = np.concatenate(vert_ids)
    back = np.full(head.n_vertices, -1, dtype=np.int64)
    back[vertices] = np.arange(len(vertices))
    face_mesh = np.concatenate([np.full(len(t), k, dtype=np.int32) for k, t in enumerate(tri_ids)])
    face_polygon = np.concatenate([ren[p] for ren, p in uvs])
    region = replace(
        head, meshes=tuple(meshes), vertices=head.vertices[vertices], faces=back[head.faces[faces]],
        face_mesh=face_mesh, face_polygon=face_polygon,
        corner_uv=None if head.corner_uv is None else head.corner_uv[faces],
    )
    return Crop(head=region, vertices=vertices, faces=faces)


def _ramp(counts: NDArray[np.int32]) -> NDArray[np.int64]:
    """0, 1, .., c-1 for each count c, concatenated."""
    total = int(counts.sum())
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    return np.arange(total, dtype=np.int64) - starts
