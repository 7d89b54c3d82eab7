"""
deltas.py
---------

Per-mesh blendshape deltas: point and normal offsets with their sparse support.

Both bakes (:mod:`usd_autorig.bake.usd`, :mod:`usd_autorig.bake.gltf`) store a
shape as the points it moves. A point is *kept* in a shape when its offset is
longer than ``point_tolerance`` times the diagonal of the head's bounding box
(file space), or when its vertex normal turns by more than
``normal_tolerance`` (length of the unit-normal difference). Everything else is
written as zero: with the default tolerances (1e-6 relative, 1e-5 absolute)
the error this drops is far below float32 resolution of the mesh itself.

Vertex normals are area-weighted over the source polygons: each polygon
contributes its vector area (the sum of its fan triangles' cross products,
which is exact for planar polygons and the usual Newell estimate otherwise)
to each of its corners, then the sums are normalised. A normal offset is the
deformed normal minus the rest normal.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from usd_autorig.geometry.polygons import fan_triangles, index_ranges, vertex_normals
from usd_autorig.head import Head, SourceMesh
from usd_autorig.threads import solver_threads

__all__ = [
    "DEFAULT_NORMAL_TOLERANCE",
    "DEFAULT_POINT_TOLERANCE",
    "DeltaCutter",
    "MeshDelta",
    "ShapeDeltas",
    "fan_triangles",
    "index_ranges",
    "shape_deltas",
    "vertex_normals",
]

#: a point is kept when |offset| > this x head bounding-box diagonal
DEFAULT_POINT_TOLERANCE = 1e-6
#: ... or when its unit normal changes by more than this
DEFAULT_NORMAL_TOLERANCE = 1e-5






@dataclass(frozen=True, slots=True, eq=False)
class MeshDelta:
    """One shape on one mesh, sparse.

    Attributes
    ----------
    indices : (k,) int32
        Kept points, increasing, indices into the mesh's ``points``.
    offsets : (k, 3) float64
        Point offsets at ``indices``, in the space the deltas were made for.
    normal_offsets : (k, 3) float64
        Deformed minus rest unit normals at ``indices``, same space.
    """

    indices: NDArray[np.int32]
    offsets: NDArray[np.float64]
    normal_offsets: NDArray[np.float64]

    @property
    def count(self) -> int:
        return int(len(self.indices))

    def dense(self, n_points: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(n, 3) point offsets and (n, 3) normal offsets, zeros where not kept."""
        p = np.zeros((n_points, 3))
        q = np.zeros((n_points, 3))
        p[self.indices] = self.offsets
        q[self.indices] = self.normal_offsets
        return p, q


@dataclass(frozen=True, slots=True, eq=False)
class ShapeDeltas:
    """Every shape on every mesh.

    Attributes
    ----------
    names : tuple of str
        Shape names, in bake order.
    space : str
        ``"local"`` (each mesh's own space, for USD) or ``"file"`` (for glTF).
    meshes : tuple of tuple of MeshDelta
        ``meshes[i][j]``: mesh ``i`` (``Head.meshes`` order), shape ``j``.
    rest_normals : tuple of (p_i, 3) float64
        Rest vertex normals per mesh in the same space.
    """

    names: tuple[str, ...]
    space: str
    meshes: tuple[tuple[MeshDelta, ...], ...]
    rest_normals: tuple[NDArray[np.float64], ...]

    def in_space(self, head: Head, space: str) -> ShapeDeltas | None:
        """These deltas in ``space`` without recomputing, or None when that needs a recomputation.

        Local and file space differ only by each mesh's transform; when every
        mesh's linear part is the identity (translations change no offset and no
        normal) the same deltas serve both (the USD and the glTF bake of one rig).
        """
        if space == self.space:
            return self
        if all(np.array_equal(m.transform[:3, :3], np.eye(3)) for m in head.meshes):
            return ShapeDeltas(self.names, space, self.meshes, self.rest_normals)
        return None

    def moving_meshes(self) -> tuple[int, ...]:
        """Indices of meshes that at least one shape moves."""
        return tuple(i for i, shapes in enumerate(self.meshes) if any(d.count for d in shapes))




class _Normals:
    """Rest normals of one mesh, and deformed normals recomputed only around moved points.

    Every lookup from moved points to their polygons, triangles and corners
    goes through precomputed index ranges, so one shape costs time in
    proportion to the points it moves, not to the mesh.
    """

    def __init__(self, points: NDArray[np.float64], counts: NDArray, fvi: NDArray):
        self.points = np.asarray(points, dtype=np.float64)
        self.fvi = np.asarray(fvi, dtype=np.int64)
        self.counts = np.asarray(counts, dtype=np.int64)
        self.n_poly = len(self.counts)
        self.starts = np.cumsum(self.counts) - self.counts
        corners, self.tri_poly = fan_triangles(self.counts, self.fvi)
        self.tri = self.fvi[corners]
        self.ntri = np.maximum(self.counts - 2, 0)
        self.tri_first = np.cumsum(self.ntri) - self.ntri
        self.corner_poly = np.repeat(np.arange(self.n_poly, dtype=np.int64), self.counts)
        # point -> its corners (CSR over the corners sorted by point)
        self.by_point = np.argsort(self.fvi, kind="stable")
        n = len(self.points)
        self.point_ncorner = np.bincount(self.fvi, minlength=n).astype(np.int64)
        self.point_first = np.cumsum(self.point_ncorner) - self.point_ncorner
        a, b, c = (self.points[self.tri[:, k]] for k in range(3))
        self.cross = np.cross(b - a, c - a)
        poly_n = np.stack(
            [np.bincount(self.tri_poly, weights=self.cross[:, k], minlength=self.n_poly) for k in range(3)], axis=1
        )
        self.acc = np.stack(
            [np.bincount(self.fvi, weights=poly_n[self.corner_poly, k], minlength=n) for k in range(3)], axis=1
        )
        self.rest = _unit(self.acc, np.tile([0.0, 0.0, 1.0], (n, 1)))

    def deformed(self, moved: NDArray[np.int64], offsets: NDArray[np.float64]):
        """Points whose normal may change when ``moved`` points move by ``offsets`` ((n, 3), zero elsewhere).

        Returns
        -------
        affected : (a,) int64
            Sorted points sharing a polygon with a moved point.
        normals : (a, 3) float64
            Their deformed unit normals.
        """
        corners = self.by_point[index_ranges(self.point_first[moved], self.point_ncorner[moved])]
        # sets as marks, not sorts: one pass over the polygons and points instead of np.unique
        mark = np.zeros(self.n_poly, bool)
        mark[self.corner_poly[corners]] = True
        polys = np.flatnonzero(mark)
        if len(polys) == 0:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        nt = self.ntri[polys]
        tris = index_ranges(self.tri_first[polys], nt)
        owner = np.repeat(np.arange(len(polys)), nt)
        corner = self.tri[tris]
        a, b, c = (self.points[corner[:, k]] + offsets[corner[:, k]] for k in range(3))
        d = np.cross(b - a, c - a) - self.cross[tris]
        d_poly = np.stack([np.bincount(owner, weights=d[:, k], minlength=len(polys)) for k in range(3)], axis=1)
        nc = self.counts[polys]
        pts = self.fvi[index_ranges(self.starts[polys], nc)]
        cowner = np.repeat(np.arange(len(polys)), nc)
        seen = np.zeros(len(self.points), bool)
        seen[pts] = True
        affected = np.flatnonzero(seen)
        slot = np.empty(len(self.points), np.int64)
        slot[affected] = np.arange(len(affected))
        inverse = slot[pts]
        d_acc = np.stack(
            [np.bincount(inverse, weights=d_poly[cowner, k], minlength=len(affected)) for k in range(3)], axis=1
        )
        return affected, _unit(self.acc[affected] + d_acc, self.rest[affected])


def _unit(v: NDArray[np.float64], fallback: NDArray[np.float64]) -> NDArray[np.float64]:
    length = np.linalg.norm(v, axis=1)
    good = length > 1e-300
    out = np.array(fallback, dtype=np.float64, copy=True)
    out[good] = v[good] / length[good, None]
    return out


def _mesh_points(head: Head, mesh: SourceMesh, space: str) -> NDArray[np.float64]:
    if space == "local":
        return np.asarray(mesh.points, dtype=np.float64)
    return head.vertices[mesh.vertex_offset : mesh.vertex_offset + mesh.n_points]


def shape_deltas(
    head: Head,
    shapes: Mapping[str, NDArray] | Sequence[tuple[str, NDArray]],
    *,
    space: str = "local",
    point_tolerance: float = DEFAULT_POINT_TOLERANCE,
    normal_tolerance: float = DEFAULT_NORMAL_TOLERANCE,
    reuse: ShapeDeltas | None = None,
) -> ShapeDeltas:
    """Cut file-space displacement fields into sparse per-mesh deltas.

    Parameters
    ----------
    head : Head
        The head the fields displace.
    shapes : mapping or sequence of (name, (n, 3) float)
        Per-shape displacements of ``head.vertices``, **file space**, in bake
        order (a mapping keeps its insertion order).
    space : {"local", "file"}
        Space of the results: each mesh's local space (``Head.split_offsets``)
        or file space.
    point_tolerance : float
        Relative to the head's bounding-box diagonal (see module docstring).
    normal_tolerance : float
        Absolute, on unit normals.
    reuse : ShapeDeltas, optional
        Deltas computed already for these shapes (e.g. by the other bake, through
        :meth:`ShapeDeltas.in_space`): checked against ``space`` and the shape
        names, then returned as they are.

    Returns
    -------
    ShapeDeltas
    """
    if space not in ("local", "file"):
        raise ValueError(f"space must be 'local' or 'file', got {space!r}")
    items = list(shapes.items()) if isinstance(shapes, Mapping) else list(shapes)
    names = tuple(str(n) for n, _ in items)
    if reuse is not None:
        if reuse.space != space or tuple(reuse.names) != names:
            raise ValueError(f"precomputed deltas must be in {space} space and hold the same shapes in the same order")
        return reuse
    cutter = DeltaCutter(head, space=space, point_tolerance=point_tolerance, normal_tolerance=normal_tolerance)
    # shapes are independent and their array work releases the GIL: cut them on the machine's cores
    workers = min(solver_threads(), max(len(items), 1))
    if workers > 1:
        with ThreadPoolExecutor(workers) as pool:
            cuts = list(pool.map(lambda item: cutter.cut(*item), items))
    else:
        cuts = [cutter.cut(name, field) for name, field in items]
    return cutter.deltas(names, cuts)


class DeltaCutter:
    """Cuts shapes of one head into sparse per-mesh deltas, one shape at a time (:func:`shape_deltas`
    cuts a whole set; a caller that gets shapes one by one, as a solve finishes them, cuts each as it
    comes and assembles at the end). :meth:`cut` only reads the cutter: threads may share it.

    Parameters as :func:`shape_deltas`.
    """

    def __init__(self, head: Head, *, space: str = "local", point_tolerance: float = DEFAULT_POINT_TOLERANCE,
                 normal_tolerance: float = DEFAULT_NORMAL_TOLERANCE):
        if space not in ("local", "file"):
            raise ValueError(f"space must be 'local' or 'file', got {space!r}")
        self.head, self.space, self.normal_tolerance = head, space, normal_tolerance
        diag = float(np.linalg.norm(np.ptp(head.vertices, axis=0))) if head.n_vertices else 1.0
        self.tol = point_tolerance * max(diag, 1e-300)
        self.normals = [_Normals(_mesh_points(head, m, space), m.face_vertex_counts, m.face_vertex_indices)
                        for m in head.meshes]
        self.to_local = [np.linalg.inv(m.transform[:3, :3]) if space == "local" else None for m in head.meshes]

    def cut(self, name: str, field) -> tuple[MeshDelta, ...]:
        """One shape: ``field`` (n, 3) float, file-space displacement of ``head.vertices``; per mesh
        its sparse delta."""
        head, tol = self.head, self.tol
        field = np.asarray(field, dtype=np.float64)
        if field.shape != (head.n_vertices, 3):
            raise ValueError(f"shape {name!r}: offsets must be ({head.n_vertices}, 3), got {field.shape}")
        if not np.isfinite(field).all():
            raise ValueError(f"shape {name!r}: offsets hold NaN or infinity")
        out = []
        for i, m in enumerate(head.meshes):
            file_part = field[m.vertex_offset : m.vertex_offset + m.n_points]
            moved = np.flatnonzero(np.einsum("ij,ij->i", file_part, file_part) > tol * tol)
            if len(moved) == 0:
                empty = np.zeros((0, 3))
                out.append(MeshDelta(np.zeros(0, np.int32), empty, empty))
                continue
            # the same as Head.split_offsets, on the moved points only
            part = file_part[moved] @ self.to_local[i].T if self.to_local[i] is not None else file_part[moved]
            dense = np.zeros((m.n_points, 3))
            dense[moved] = part
            affected, turned = self.normals[i].deformed(moved, dense)
            dn = np.zeros((m.n_points, 3))
            dn[affected] = turned - self.normals[i].rest[affected]
            turned_idx = affected[np.linalg.norm(dn[affected], axis=1) > self.normal_tolerance]
            keep = np.zeros(m.n_points, bool)
            keep[moved] = True
            keep[turned_idx] = True
            idx = np.flatnonzero(keep).astype(np.int32)
            out.append(MeshDelta(idx, dense[idx], dn[idx]))
        return tuple(out)

    def deltas(self, names, cuts) -> ShapeDeltas:
        """The :class:`ShapeDeltas` of shapes ``names`` (bake order) from their :meth:`cut` results."""
        names = tuple(str(n) for n in names)
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate shape names in {names}")
        cuts = list(cuts)
        return ShapeDeltas(
            names=names,
            space=self.space,
            meshes=tuple(tuple(c[i] for c in cuts) for i in range(len(self.head.meshes))),
            rest_normals=tuple(n.rest for n in self.normals),
        )
