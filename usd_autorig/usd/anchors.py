"""
anchors.py
----------

File space -> the skin mesh's own space, the one mapping every writer of Autorig prims uses.

The stages work in **file** space: points in the space of ``Head.vertices``, anchors (triangle +
barycentric weights) into ``Head.faces``, the fan triangulation of all the file's meshes in order.
The prims store them as ``schemas/schema.usda`` wants: points in the local space of the skin mesh
(the mesh carrying ``AutorigRigAPI``), anchors into that mesh's own fan triangulation (-1 for an
anchor on another mesh), vertex ids into its own points. :class:`SkinSpace` holds what that takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["SkinSpace", "local_points", "skin_space"]


def local_points(points: NDArray, file_to_local: NDArray) -> NDArray[np.float64]:
    """(k, 3) points moved by a (4, 4) column-vector transform (file space -> a mesh's local space)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    m = np.asarray(file_to_local, dtype=np.float64)
    return p @ m[:3, :3].T + m[:3, 3]


@dataclass(frozen=True, slots=True, eq=False)
class SkinSpace:
    """Where the skin mesh sits among the head's meshes, and its frame.

    Attributes
    ----------
    file_to_local : (4, 4) float64
        File space -> the skin mesh's local space (column vectors).
    face_offset : int
        First triangle of the skin mesh in ``Head.faces``.
    face_count : int
        Its triangles.
    vertex_offset : int
        First point of the skin mesh in ``Head.vertices``.
    """

    file_to_local: NDArray[np.float64]
    face_offset: int = 0
    face_count: int = np.iinfo(np.int64).max
    vertex_offset: int = 0

    def points(self, points: NDArray) -> NDArray[np.float64]:
        """(k, 3) file-space points in the skin mesh's local space."""
        return local_points(points, self.file_to_local)

    def faces(self, faces: NDArray) -> NDArray[np.int64]:
        """(k,) triangles of ``Head.faces`` -> triangles of the skin mesh (-1 for -1 and for
        triangles of other meshes)."""
        f = np.asarray(faces, dtype=np.int64)
        local = f - int(self.face_offset)
        return np.where((f >= 0) & (local >= 0) & (local < self.face_count), local, -1)

    def anchors(self, faces: NDArray, barycentrics: NDArray | None) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Anchors into ``Head.faces`` -> anchors into the skin mesh: (k,) triangles (-1 off the
        skin) and (k, 3) weights (zero off the skin; zero throughout when ``barycentrics`` is None)."""
        local = self.faces(faces)
        bary = np.zeros((len(local), 3)) if barycentrics is None else np.array(barycentrics, dtype=np.float64).reshape(-1, 3)
        bary[local < 0] = 0.0
        return local, bary

    def vertices(self, ids: NDArray) -> NDArray[np.int64]:
        """(k,) points of ``Head.vertices`` -> points of the skin mesh."""
        return np.asarray(ids, dtype=np.int64) - int(self.vertex_offset)


def skin_space(asset) -> SkinSpace:
    """The :class:`SkinSpace` of an asset's skin mesh (:class:`usd_autorig.usd.asset.Asset`)."""
    head = asset.head
    mesh = head.meshes[asset.skin_index]
    return SkinSpace(file_to_local=asset.file_to_local(), face_offset=int(mesh.face_offset),
                     face_count=int(np.count_nonzero(head.face_mesh == asset.skin_index)),
                     vertex_offset=int(mesh.vertex_offset))
