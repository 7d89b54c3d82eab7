"""
describe.py
-----------

What a loaded head is made of: counts, attributes, units and the mesh
topology facts a rigger checks first (components, holes, non-manifold edges,
degenerate faces). Feeds ``usdautorig info``.
"""

from __future__ import annotations

import numpy as np

from usd_autorig.geometry.surface import vertex_components
from usd_autorig.head import Head, weld_map

__all__ = ["describe_head", "edge_topology"]


def edge_topology(faces: np.ndarray, n_vertices: int) -> dict[str, int]:
    """Edge facts of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int
        Triangles.
    n_vertices : int
        Number of vertices the faces index.

    Returns
    -------
    dict
        Faces should index welded vertices (:func:`usd_autorig.head.weld_map`)
        when the file splits vertices at seams.
        ``edges`` (unique undirected), ``boundary_edges`` (used by one face),
        ``non_manifold_edges`` (used by more than two), ``components``
        (connected components of the vertices used by faces), ``watertight``.
    """
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys = np.sort(edges[:, 0] * np.int64(n_vertices) + edges[:, 1])
    starts = np.flatnonzero(np.concatenate([[True], keys[1:] != keys[:-1]]))
    counts = np.diff(np.concatenate([starts, [len(keys)]]))
    used = np.zeros(n_vertices, dtype=bool)
    used[faces.ravel()] = True
    n_labels, labels = vertex_components(n_vertices, faces)
    boundary = int(np.count_nonzero(counts == 1))
    non_manifold = int(np.count_nonzero(counts > 2))
    return {
        "edges": int(len(counts)),
        "boundary_edges": boundary,
        "non_manifold_edges": non_manifold,
        "components": int(np.count_nonzero(np.bincount(labels[used], minlength=n_labels))),
        "watertight": boundary == 0 and non_manifold == 0,
    }


def _degenerate(vertices: np.ndarray, faces: np.ndarray) -> int:
    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    scale = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) or 1.0
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    return int(np.count_nonzero(repeated | (area2 <= 1e-12 * scale * scale)))


def describe_head(head: Head) -> dict:
    """A JSON-ready description of ``head``.

    Returns
    -------
    dict
        ``file``, ``format``, ``units`` (``meters_per_unit`` or null when
        unknown, ``up_axis``), ``bounds`` (file space ``min``/``max``/``size``),
        ``totals`` and a ``meshes`` list with per-mesh counts, faces by arity,
        UVs, texture, vertex colours, normals and topology, and ``warnings``.
    """
    meshes = []
    for i, m in enumerate(head.meshes):
        sel = head.face_mesh == i
        faces = head.faces[sel] - m.vertex_offset
        verts = head.vertices[m.vertex_offset : m.vertex_offset + m.n_points]
        arity, n = np.unique(m.face_vertex_counts, return_counts=True)
        # topology of the surface, not of the file's seams: join co-located points
        topo = edge_topology(weld_map(verts)[faces], m.n_points)
        meshes.append({
            "name": m.name,
            "points": m.n_points,
            "faces": m.n_faces,
            "faces_by_arity": {str(int(a)): int(c) for a, c in zip(arity, n)},
            "triangles": int(len(faces)),
            "uvs": None if m.uv is None else int(len(m.uv)),
            "texture": None if m.texture is None and m.texture_path is None else {
                "path": m.texture_path,
                "size": None if m.texture is None else [int(m.texture.shape[1]), int(m.texture.shape[0])],
                "loaded": m.texture is not None,
            },
            "material": m.material,
            "vertex_colors": m.colors is not None,
            "normals": m.normals is not None,
            "transform_identity": bool(np.allclose(m.transform, np.eye(4))),
            **topo,
            "degenerate_faces": _degenerate(verts, faces),
        })
    lo, hi = head.vertices.min(axis=0), head.vertices.max(axis=0)
    if len(head.meshes) == 1:
        all_topo = {k: meshes[0][k] for k in ("boundary_edges", "non_manifold_edges", "components", "watertight")}
    else:
        all_topo = edge_topology(weld_map(head.vertices)[head.faces], head.n_vertices)
    return {
        "file": head.path,
        "format": head.format,
        "units": {"meters_per_unit": head.meters_per_unit, "known": head.meters_per_unit is not None,
                  "up_axis": head.up_axis},
        "bounds": {"min": lo.tolist(), "max": hi.tolist(), "size": (hi - lo).tolist()},
        "totals": {
            "meshes": len(head.meshes),
            "points": head.n_vertices,
            "faces": int(sum(m.n_faces for m in head.meshes)),
            "triangles": head.n_faces,
            "components": all_topo["components"],
            "boundary_edges": all_topo["boundary_edges"],
            "non_manifold_edges": all_topo["non_manifold_edges"],
            "watertight": all_topo["watertight"],
            "degenerate_faces": int(sum(m["degenerate_faces"] for m in meshes)),
        },
        "meshes": meshes,
        "warnings": list(head.warnings),
    }
