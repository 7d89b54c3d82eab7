"""
head.py
-------

The one data structure every stage reads: a head as loaded from its file.

Spaces used throughout the project:

* **local** — a source mesh's own coordinates, as stored in the file.
* **file** — the file's scene space: local points moved by the mesh's world
  transform (glTF node transforms, USD xforms), in the file's own units and
  axes. Landmarks and muscles are reported in this space.
* **working** — centred, unit scale, +Y up, +Z out of the face; see
  :mod:`usd_autorig.geometry.normalize`.

Matrices are 4x4 ``float64`` in the column-vector convention:
``x_file = transform @ [x, y, z, 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["Head", "SourceMesh", "weld_map"]


def weld_map(vertices: NDArray[np.float64], tolerance: float = 1e-6) -> NDArray[np.int64]:
    """Map each vertex to one representative among the vertices at the same place.

    Files split vertices at UV seams and normal creases; topology (holes,
    components) and physics want them joined.

    Parameters
    ----------
    vertices : (n, 3) float
        Any space.
    tolerance : float
        Grid step relative to the bounding-box diagonal: vertices in one cell
        of that grid are one (at least 1e-6, so a cell index fits 20 bits).

    Returns
    -------
    (n,) int64
        For each vertex, the smallest index of a vertex at its position.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) == 0:
        return np.zeros(0, dtype=np.int64)
    scale = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) or 1.0
    step = scale * max(tolerance, 1e-6)
    cells = np.round((v - v.min(axis=0)) / step).astype(np.int64)
    keys = (cells[:, 0] << 42) | (cells[:, 1] << 21) | cells[:, 2]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return first[inverse.reshape(-1)].astype(np.int64)


@dataclass(frozen=True, slots=True, eq=False)
class SourceMesh:
    """One mesh of the source file, exactly as stored there.

    Attributes
    ----------
    name : str
        Source identifier: OBJ object/group, ``"mesh/primitive"`` for glTF,
        the prim path for USD, ``"mesh"`` for PLY.
    points : (p, 3) float64
        The mesh's points in its **local** space, in source order and count.
        Blendshapes are written against exactly these points.
    face_vertex_counts : (f,) int32
        Arity of each source polygon (3, 4, or more).
    face_vertex_indices : (sum(face_vertex_counts),) int32
        Polygon corners, indices into ``points``.
    transform : (4, 4) float64
        local -> file space.
    vertex_offset : int
        Where this mesh's points start in :attr:`Head.vertices`.
    face_offset : int
        Where this mesh's triangles start in :attr:`Head.faces`.
    uv : (k, 2) float64 or None
        Texture coordinates, USD/OBJ convention (v = 0 at the image bottom).
    uv_indices : (sum(face_vertex_counts),) int32 or None
        Face-varying indices into ``uv``, one per polygon corner.
    normals : (p, 3) float64 or None
        Per-point normals in local space when the source has them per point.
    colors : (p, 4) float32 or None
        Per-point RGBA in [0, 1].
    texture : (h, w, 3) uint8 or None
        Diffuse / base-colour image, row 0 at the image top.
    texture_path : str or None
        Where the texture came from (a file path, or ``"<embedded>"``).
    material : str or None
        Source material name.
    """

    name: str
    points: NDArray[np.float64]
    face_vertex_counts: NDArray[np.int32]
    face_vertex_indices: NDArray[np.int32]
    transform: NDArray[np.float64]
    vertex_offset: int
    face_offset: int
    uv: NDArray[np.float64] | None = None
    uv_indices: NDArray[np.int32] | None = None
    normals: NDArray[np.float64] | None = None
    colors: NDArray[np.float32] | None = None
    texture: NDArray[np.uint8] | None = None
    texture_path: str | None = None
    material: str | None = None

    @property
    def n_points(self) -> int:
        return int(len(self.points))

    @property
    def n_faces(self) -> int:
        return int(len(self.face_vertex_counts))


@dataclass(frozen=True, slots=True, eq=False)
class Head:
    """A loaded head: all source meshes, plus one triangle soup over them.

    Attributes
    ----------
    path : str
        The source file.
    format : str
        ``"obj"``, ``"ply"``, ``"gltf"``, ``"glb"``, ``"usd"``, ``"usda"``,
        ``"usdc"`` or ``"usdz"``.
    meshes : tuple of SourceMesh
        In source order.
    vertices : (n, 3) float64
        Every mesh's points in **file** space, concatenated in mesh order
        (mesh ``i`` occupies ``meshes[i].vertex_offset`` onward).
    faces : (m, 3) int64
        Triangles over ``vertices``: the source polygons fan-triangulated,
        counter-clockwise seen from outside where the source is.
    face_mesh : (m,) int32
        The mesh each triangle belongs to.
    face_polygon : (m,) int64
        The polygon (index within its mesh) each triangle was cut from.
    corner_uv : (m, 3, 2) float64 or None
        Texture coordinates at each triangle corner, NaN where a mesh has none;
        None when no mesh has UVs.
    meters_per_unit : float or None
        Metres per file unit where the format says so (glTF: 1; USD: the
        stage's ``metersPerUnit``); None when unknown (OBJ, PLY).
    up_axis : str or None
        ``"Y"`` or ``"Z"`` where the format says so, else None.
    warnings : tuple of str
        Problems that did not stop the load (e.g. a missing texture).
    files : tuple of str
        Every file the load read, resolved, the input first (outputs are checked against them).
    """

    path: str
    format: str
    meshes: tuple[SourceMesh, ...]
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    face_mesh: NDArray[np.int32]
    face_polygon: NDArray[np.int64]
    corner_uv: NDArray[np.float64] | None = None
    meters_per_unit: float | None = None
    up_axis: str | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)
    files: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n_vertices(self) -> int:
        return int(len(self.vertices))

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    @property
    def has_texture(self) -> bool:
        return any(m.texture is not None for m in self.meshes) and self.corner_uv is not None

    @property
    def has_colors(self) -> bool:
        return any(m.colors is not None for m in self.meshes)

    @property
    def vertex_mesh(self) -> NDArray[np.int32]:
        """(n,) int32: the mesh each vertex belongs to."""
        out = np.empty(self.n_vertices, dtype=np.int32)
        for i, m in enumerate(self.meshes):
            out[m.vertex_offset : m.vertex_offset + m.n_points] = i
        return out

    def colors(self) -> NDArray[np.float32] | None:
        """(n, 4) float32 per-vertex RGBA over all meshes (white where a mesh has none), or None."""
        if not self.has_colors:
            return None
        out = np.ones((self.n_vertices, 4), dtype=np.float32)
        for m in self.meshes:
            if m.colors is not None:
                out[m.vertex_offset : m.vertex_offset + m.n_points] = m.colors
        return out

    def to_trimesh(self):
        """A ``trimesh.Trimesh`` over ``vertices``/``faces`` (file space), vertex order kept."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False, validate=False)

    def split_offsets(self, offsets: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """Cut per-vertex file-space vectors into each mesh's **local** space.

        Parameters
        ----------
        offsets : (n, 3) float
            Displacements of ``vertices`` in file space (e.g. a blendshape).

        Returns
        -------
        list of (p_i, 3) float64
            One array per mesh, indexed like that mesh's ``points``, expressed
            in its local space (the inverse of the linear part of its transform).
        """
        offsets = np.asarray(offsets, dtype=np.float64)
        if offsets.shape != (self.n_vertices, 3):
            raise ValueError(f"offsets must be ({self.n_vertices}, 3), got {offsets.shape}")
        out = []
        for m in self.meshes:
            part = offsets[m.vertex_offset : m.vertex_offset + m.n_points]
            linear = np.linalg.inv(m.transform[:3, :3])
            out.append(part @ linear.T)
        return out
