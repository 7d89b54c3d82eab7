"""
gltf.py
-------

Write the head as a binary glTF 2.0 (.glb) with morph targets and the emotion clip.

Layout of the file :func:`bake_gltf` writes:

* one scene; a root node named after the input file carrying the file -> glTF
  conversion (a rotation taking the file's up axis to +Y and a uniform scale
  to metres, when the head knows them);
* one glTF **mesh per source mesh** (a glTF source's multi-primitive mesh stays
  one mesh), named as in the source, each in a node of that name with
  ``extras.sourcePath`` (the source prim path / node / object). Without a
  skin the nodes sit under the root in the source hierarchy (USD prim paths);
  skinned, they are scene roots, as glTF wants of skinned meshes (their joints
  place them);
* with a skin (:class:`~usd_autorig.bake.skeleton.Skinning`): the joint nodes
  ``head`` > ``jaw``, ``eye_L``, ``eye_R`` under the root, one ``skin`` (inverse
  bind matrices in file space) on every mesh node, and ``JOINTS_0`` /
  ``WEIGHTS_0`` on every primitive;
* a primitive per source mesh (``Head.meshes`` order), each
  with ``POSITION`` (file space, min/max), ``NORMAL`` (area-weighted over the
  source polygons), ``TEXCOORD_0`` when the source has UVs, ``COLOR_0`` when
  it has colours, triangle indices, and a material (base colour texture as PNG
  when the source has one);
* every primitive has the same morph targets in the same order, one per
  shape, each with ``POSITION`` and ``NORMAL`` deltas; an accessor is sparse
  whenever that is smaller than dense, and has no data at all (all zeros, as
  glTF allows) when the shape does not move that primitive; morph POSITION
  accessors carry min/max too;
* ``mesh.weights`` (zeros) and ``mesh.extras.targetNames`` (the shape names);
* one animation, ``emotions``, on every mesh node's ``weights`` (LINEAR, one key
  per frame of :mod:`usd_autorig.bake.emotion_clip`) and, with a joint clip,
  on the joints' ``rotation`` / ``translation``.
  Further named clips (a performance from ``usdautorig animate``) follow on the
  mesh nodes' ``weights`` the same way;
* with ``overlays``, the root node's ``extras.autorig``: the rig's landmarks,
  muscles and skull for a viewer (:mod:`usd_autorig.bake.overlays`), in file
  space, with ``fileToNode`` (a column-major 4x4) taking them into the root
  node's space (identity, or the file -> glTF conversion of a skinned file).

Vertex order: glTF needs one UV per vertex, so a source point used with
several UVs (a UV seam) becomes several glTF vertices. glTF vertex ``k`` of
primitive ``i`` is source point ``GltfBake.source_points[i][k]`` of
``head.meshes[i]``; the vertices are sorted by (source point, UV index), so a
mesh without seams keeps its source order exactly, and points no polygon uses
are kept (with UV 0). Every duplicate of a point carries that point's deltas.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from usd_autorig import __version__
from usd_autorig.bake.deltas import DEFAULT_NORMAL_TOLERANCE, DEFAULT_POINT_TOLERANCE, ShapeDeltas, shape_deltas
from usd_autorig.bake.emotion_clip import Clip, emotion_clip
from usd_autorig.bake.skeleton import JOINT_NAMES, JointClip, Skinning
from usd_autorig.geometry.polygons import fan_triangles, index_ranges
from usd_autorig.head import Head, SourceMesh

__all__ = ["GltfBake", "bake_gltf", "gltf_vertices", "mesh_groups", "read_accessor", "root_transform"]

log = logging.getLogger(__name__)

_ARRAY_BUFFER = 34962
_ELEMENT_ARRAY_BUFFER = 34963
_FLOAT = 5126
_UINT8 = 5121
_UINT16 = 5123
_UINT32 = 5125
_NUMPY = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@dataclass(frozen=True, slots=True, eq=False)
class GltfBake:
    """What :func:`bake_gltf` produced.

    Attributes
    ----------
    glb : bytes
        The file's bytes.
    names : tuple of str
        Target names (``mesh.extras.targetNames``).
    source_points : tuple of (k_i,) int64
        glTF vertex -> source point of ``head.meshes[i]``, per primitive.
    sparse_bytes, dense_bytes : int
        Bytes of morph data as written, and as it would be all dense.
    deltas : ShapeDeltas
        The file-space deltas, per source point.
    clip : Clip
    """

    glb: bytes = field(repr=False)
    names: tuple[str, ...]
    source_points: tuple[NDArray[np.int64], ...] = field(repr=False)
    sparse_bytes: int
    dense_bytes: int
    deltas: ShapeDeltas = field(repr=False)
    clip: Clip = field(repr=False)


def gltf_vertices(mesh: SourceMesh) -> tuple[NDArray[np.int64], NDArray[np.int64] | None, NDArray[np.int64]]:
    """Split a source mesh's points at UV seams.

    Parameters
    ----------
    mesh : SourceMesh

    Returns
    -------
    source_point : (k,) int64
        The source point of each glTF vertex (sorted, every point at least once).
    uv_index : (k,) int64 or None
        Index into ``mesh.uv`` of each glTF vertex (0 for unused points), None without UVs.
    corner_vertex : (sum(face_vertex_counts),) int64
        The glTF vertex of each polygon corner.
    """
    fvi = np.asarray(mesh.face_vertex_indices, dtype=np.int64)
    n = mesh.n_points
    if mesh.uv is None or mesh.uv_indices is None:
        return np.arange(n, dtype=np.int64), None, fvi.copy()
    uvi = np.asarray(mesh.uv_indices, dtype=np.int64)
    used = np.zeros(n, dtype=bool)
    used[fvi] = True
    unused = np.flatnonzero(~used)
    pairs = np.concatenate([np.stack([fvi, uvi], axis=1), np.stack([unused, np.zeros_like(unused)], axis=1)])
    key = pairs[:, 0] * (int(uvi.max(initial=0)) + 1) + pairs[:, 1]
    uniq, inverse = np.unique(key, return_inverse=True)
    stride = int(uvi.max(initial=0)) + 1
    return uniq // stride, uniq % stride, inverse[: len(fvi)].astype(np.int64)


def root_transform(head: Head) -> tuple[list[float] | None, list[float] | None]:
    """The root node's (rotation quaternion xyzw, uniform scale xyz) taking file space to glTF (+Y up, metres)."""
    rotation = None
    if head.up_axis == "Z":
        s = float(np.sqrt(0.5))
        rotation = [-s, 0.0, 0.0, s]  # -90 degrees about X: +Z up -> +Y up
    scale = None
    if head.meters_per_unit is not None and head.meters_per_unit != 1.0:
        k = float(head.meters_per_unit)
        scale = [k, k, k]
    return rotation, scale


def _png(image: NDArray[np.uint8]) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image[..., :3], dtype=np.uint8), "RGB").save(buf, format="PNG", optimize=False)
    return buf.getvalue()


class _Writer:
    """Accumulates the binary chunk and the accessor / bufferView lists."""

    def __init__(self, gltf):
        self.gltf = gltf
        self.blob = bytearray()

    def view(self, data: bytes, target: int | None = None) -> int:
        import pygltflib

        pad = -len(self.blob) % 4
        self.blob += b"\0" * pad
        self.gltf.bufferViews.append(
            pygltflib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target)
        )
        self.blob += data
        return len(self.gltf.bufferViews) - 1

    def accessor(self, array, kind, component, target=None, minmax=False, normalized=None) -> int:
        import pygltflib

        a = np.ascontiguousarray(array, dtype=_NUMPY[component])
        count = len(a)
        acc = pygltflib.Accessor(
            bufferView=self.view(a.tobytes(), target), componentType=component, count=count, type=kind,
            normalized=normalized,
        )
        if minmax:
            flat = a.reshape(count, -1)
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def morph(self, n: int, keep: NDArray[np.int64], values: NDArray, shared_indices: dict) -> tuple[int, int]:
        """A VEC3 float morph accessor of ``n`` deltas, ``values`` at ``keep`` and zero elsewhere.

        Written sparse, empty (no data: all zeros) or dense, whichever is
        smallest; ``shared_indices`` lets the POSITION and NORMAL accessors of
        one target share their sparse index view. Returns (accessor, bytes).
        """
        import pygltflib

        k = len(keep)
        values = np.ascontiguousarray(values, dtype=np.float32).reshape(k, 3)
        # min/max after sparse substitution: over the kept values, and 0 when anything is left out
        bounds = values if k == n else np.concatenate([values, np.zeros((1, 3), np.float32)])
        lo = [float(x) for x in bounds.min(axis=0)] if len(bounds) else [0.0] * 3
        hi = [float(x) for x in bounds.max(axis=0)] if len(bounds) else [0.0] * 3
        if k == 0:
            acc = pygltflib.Accessor(componentType=_FLOAT, count=n, type="VEC3", min=lo, max=hi, byteOffset=None)
            self.gltf.accessors.append(acc)
            return len(self.gltf.accessors) - 1, 0
        itype, isize = (_UINT16, 2) if n <= 65535 else (_UINT32, 4)
        if k * (isize + 12) < n * 12:
            new = "view" not in shared_indices
            if new:
                shared_indices["view"] = self.view(np.asarray(keep, dtype=_NUMPY[itype]).tobytes())
            acc = pygltflib.Accessor(
                componentType=_FLOAT, count=n, type="VEC3", min=lo, max=hi, byteOffset=None,
                sparse=pygltflib.Sparse(
                    count=k,
                    indices=pygltflib.AccessorSparseIndices(bufferView=shared_indices["view"], componentType=itype),
                    values=pygltflib.AccessorSparseValues(bufferView=self.view(values.tobytes())),
                ),
            )
            self.gltf.accessors.append(acc)
            return len(self.gltf.accessors) - 1, k * 12 + (isize * k if new else 0)
        dense = np.zeros((n, 3), np.float32)
        dense[keep] = values
        index = self.accessor(dense, "VEC3", _FLOAT, target=_ARRAY_BUFFER)
        self.gltf.accessors[index].min, self.gltf.accessors[index].max = lo, hi
        return index, n * 12


def bake_gltf(
    head: Head,
    shapes: Mapping[str, NDArray],
    path=None,
    *,
    clip: Clip | None = None,
    recipes: Mapping[str, Mapping[str, float]] | None = None,
    point_tolerance: float = DEFAULT_POINT_TOLERANCE,
    normal_tolerance: float = DEFAULT_NORMAL_TOLERANCE,
    deltas: ShapeDeltas | None = None,
    skin: Skinning | None = None,
    joint_clip: JointClip | None = None,
    joints: NDArray | None = None,
    more_clips: Mapping[str, Clip] | None = None,
    overlays: dict | None = None,
) -> GltfBake:
    """Build the .glb of ``head`` with one morph target per shape.

    Parameters
    ----------
    head : Head
    shapes : mapping str -> (n, 3) float
        Shape name -> displacement of ``head.vertices``, **file space**, in
        target order.
    path : str or Path, optional
        Where to write the file (atomically); without it only the bytes are returned.
    clip : Clip, optional
        The animation; default :func:`usd_autorig.bake.emotion_clip.emotion_clip` over the
        shape names with ``recipes``.
    point_tolerance, normal_tolerance : float
        Sparsity thresholds, see :mod:`usd_autorig.bake.deltas`.
    deltas : ShapeDeltas, optional
        ``shape_deltas(head, shapes, space="file")`` computed already (e.g. shared
        between the USD and glTF bakes through :meth:`ShapeDeltas.in_space`).
    skin : Skinning, optional
        Joint influences of ``head.vertices``: the meshes get a ``skin``
        (``JOINTS_0`` / ``WEIGHTS_0``) over the four joint nodes.
    joint_clip : JointClip, optional
        Joint poses per clip frame: rotation and translation channels in the animation.
    joints : (4, 3) float, optional
        Joint rest positions, file space (required with ``skin``).
    more_clips : mapping str -> Clip, optional
        Further animations after ``emotions``, by name (columns the rig lacks are dropped).
    overlays : dict, optional
        JSON for the root node's ``extras.autorig`` (:func:`usd_autorig.bake.overlays.rig_overlays`).

    Returns
    -------
    GltfBake
    """
    import pygltflib

    if skin is not None and joints is None:
        raise ValueError("a skin needs the joint positions")

    deltas = shape_deltas(head, shapes, space="file", point_tolerance=point_tolerance,
                          normal_tolerance=normal_tolerance, reuse=deltas)
    names = deltas.names
    if clip is None:
        clip = emotion_clip(names, recipes)

    # skinned, the vertices are in glTF space (the root node's rotation and scale applied to the data,
    # see _scene); unskinned, the root node carries them
    lin, turn = (_root_linear(head) if skin is not None else (np.eye(3), np.eye(3)))
    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0", generator=f"usd_autorig {__version__}"))
    w = _Writer(gltf)
    primitives, source_points = [], []
    sparse_bytes = dense_bytes = 0
    for i, m in enumerate(head.meshes):
        src, uv_index, corner_vertex = gltf_vertices(m)
        source_points.append(src)
        k = len(src)
        pts = head.vertices[m.vertex_offset : m.vertex_offset + m.n_points] @ lin.T
        flip = np.linalg.det(m.transform[:3, :3]) < 0  # mirrored: file-space winding is reversed
        normals = deltas.rest_normals[i] @ turn.T * (-1.0 if flip else 1.0)
        attrs = pygltflib.Attributes(
            POSITION=w.accessor(pts[src], "VEC3", _FLOAT, _ARRAY_BUFFER, minmax=True),
            NORMAL=w.accessor(normals[src], "VEC3", _FLOAT, _ARRAY_BUFFER),
        )
        if uv_index is not None:
            uv = np.asarray(m.uv, dtype=np.float64)[uv_index]
            attrs.TEXCOORD_0 = w.accessor(np.c_[uv[:, 0], 1.0 - uv[:, 1]], "VEC2", _FLOAT, _ARRAY_BUFFER)
        if m.colors is not None:
            attrs.COLOR_0 = w.accessor(np.asarray(m.colors, np.float32)[src], "VEC4", _FLOAT, _ARRAY_BUFFER)
        if skin is not None:
            j4 = np.zeros((k, 4), np.uint8)
            w4 = np.zeros((k, 4), np.float32)
            j4[:, :2], w4[:, :2] = skin.influences(m.vertex_offset + src)  # the unused two: joint 0, weight 0
            attrs.JOINTS_0 = w.accessor(j4, "VEC4", _UINT8, _ARRAY_BUFFER)
            attrs.WEIGHTS_0 = w.accessor(w4, "VEC4", _FLOAT, _ARRAY_BUFFER)
        corners, _ = fan_triangles(m.face_vertex_counts, m.face_vertex_indices)
        tris = corner_vertex[corners]
        if flip:
            tris = tris[:, ::-1]
        itype = _UINT16 if k <= 65535 else _UINT32
        indices = w.accessor(tris.reshape(-1), "SCALAR", itype, _ELEMENT_ARRAY_BUFFER)

        targets = []
        # glTF vertices of source point p: first[p] .. first[p] + copies[p] - 1 (src is sorted)
        copies = np.bincount(src, minlength=m.n_points).astype(np.int64)
        first = np.cumsum(copies) - copies
        sign = -1.0 if flip else 1.0
        for j in range(len(names)):
            d = deltas.meshes[i][j]
            reps = copies[d.indices]
            keep = index_ranges(first[d.indices], reps)
            shared: dict = {}
            pa, pb = w.morph(k, keep, np.repeat(d.offsets @ lin.T, reps, axis=0), shared)
            na, nb = w.morph(k, keep, sign * np.repeat(d.normal_offsets @ turn.T, reps, axis=0), shared)
            sparse_bytes += pb + nb
            dense_bytes += 2 * k * 12
            targets.append({"POSITION": pa, "NORMAL": na})
        material = _material(gltf, w, m, i)
        primitives.append(
            pygltflib.Primitive(attributes=attrs, indices=indices, material=material, targets=targets or None, mode=4)
        )

    _scene(gltf, w, head, primitives, names, clip, skin, joint_clip, joints, more_clips, overlays)
    w.blob += b"\0" * (-len(w.blob) % 4)
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(w.blob)))
    gltf.set_binary_blob(bytes(w.blob))
    glb = b"".join(gltf.save_to_bytes())
    if path is not None:
        from usd_autorig.io.atomic import write_bytes

        write_bytes(path, glb)
    log.info("glTF: %d targets on %d primitives, %d bytes", len(names), len(primitives), len(glb))
    return GltfBake(
        glb=glb, names=names, source_points=tuple(source_points), sparse_bytes=sparse_bytes,
        dense_bytes=dense_bytes, deltas=deltas, clip=clip,
    )


def _root_linear(head: Head) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(3, 3) matrices of the root node's rotation and scale, and of its rotation alone."""
    rotation, scale = root_transform(head)
    turn = np.eye(3)
    if rotation is not None:
        x, y, z, w = rotation
        turn = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    k = 1.0 if scale is None else float(scale[0])
    return turn * k, turn


def _source_node(head: Head, m: SourceMesh) -> str:
    """The source node a mesh came from: the prim path (USD), the node (glTF), the object / file stem."""
    if head.format in ("gltf", "glb"):
        return m.name.rsplit("/", 1)[0] or m.name
    return m.name


def mesh_groups(head: Head) -> list[tuple[str, list[int]]]:
    """Source meshes grouped as the source's own meshes: (source node, ``head.meshes`` indices), in first-seen order.

    A glTF source mesh with several primitives was loaded as one ``SourceMesh`` per
    primitive; they become one glTF mesh again, with its primitives in order.
    """
    groups: dict[str, list[int]] = {}
    for i, m in enumerate(head.meshes):
        groups.setdefault(_source_node(head, m), []).append(i)
    return list(groups.items())


def _node_names(paths: list[str]) -> list[list[str]]:
    """Each source path split into its node names (USD prim paths: the components under their common root)."""
    parts = [[p for p in path.split("/") if p] or [path] for path in paths]
    if len(parts) > 1:
        k = 0
        while all(len(p) > k + 1 for p in parts) and len({p[k] for p in parts}) == 1:
            k += 1
        parts = [p[k:] for p in parts]
    elif parts:
        parts = [parts[0][-1:]]
    return parts


def _scene(gltf, w: _Writer, head: Head, primitives, names, clip, skin, joint_clip, joints, more_clips=None,
           overlays=None) -> None:
    """Nodes (root, joints, the source meshes by name and hierarchy), the skin and the animations."""
    import pygltflib

    rotation, scale = root_transform(head) if skin is None else (None, None)
    extras = {}
    if overlays:
        to_node = np.eye(4)
        if skin is not None:
            to_node[:3, :3] = _root_linear(head)[0]
        extras = {"autorig": {**overlays, "fileToNode": [float(x) for x in to_node.T.reshape(-1)]}}
    gltf.nodes.append(pygltflib.Node(name=_root_name(head), rotation=rotation, scale=scale, extras=extras))
    gltf.scenes.append(pygltflib.Scene(name="Scene", nodes=[0]))
    gltf.scene = 0
    skin_index = joint_nodes = None
    if skin is not None:
        # skinned: no transform above the joints (importers such as Blender's place a skinned mesh in
        # its armature's space); joints, vertices and joint motions are all in glTF space (+Y up, metres)
        lin, turn = _root_linear(head)
        p = np.asarray(joints, np.float64).reshape(len(JOINT_NAMES), 3)
        joint_nodes = []
        for j, path in enumerate(JOINT_NAMES):
            parent = path.rsplit("/", 1)[0] if "/" in path else None
            offset = lin @ (p[j] - (p[JOINT_NAMES.index(parent)] if parent else 0.0))
            gltf.nodes.append(pygltflib.Node(name=path.rsplit("/", 1)[-1], translation=[float(x) for x in offset]))
            joint_nodes.append(len(gltf.nodes) - 1)
            owner = gltf.nodes[joint_nodes[JOINT_NAMES.index(parent)] if parent else 0]
            owner.children = (owner.children or []) + [joint_nodes[-1]]
        ibm = np.tile(np.eye(4), (len(JOINT_NAMES), 1, 1))
        ibm[:, :3, 3] = -(p @ lin.T)
        inverse = w.accessor(np.transpose(ibm, (0, 2, 1)).reshape(-1, 16), "MAT4", _FLOAT)
        gltf.skins.append(pygltflib.Skin(name="Skel", joints=joint_nodes, skeleton=joint_nodes[0],
                                         inverseBindMatrices=inverse))
        skin_index = 0

    groups = mesh_groups(head)
    node_of: dict[tuple[str, ...], int] = {}
    mesh_nodes = []
    for (source, members), path in zip(groups, _node_names([g for g, _ in groups])):
        parent = 0
        if skin_index is not None:
            # glTF ignores the parents of a skinned mesh node (its joints place it): it must be a scene
            # root (Khronos NODE_SKINNED_MESH_NON_ROOT); the source hierarchy stays in extras.sourcePath
            path = path[-1:]
        for depth in range(1, len(path)):
            key = tuple(path[:depth])
            if key not in node_of:
                gltf.nodes.append(pygltflib.Node(name=path[depth - 1]))
                node_of[key] = len(gltf.nodes) - 1
                gltf.nodes[parent].children = (gltf.nodes[parent].children or []) + [node_of[key]]
            parent = node_of[key]
        mesh = pygltflib.Mesh(name=path[-1], primitives=[primitives[i] for i in members])
        if names:
            mesh.weights = [0.0] * len(names)
            mesh.extras = {"targetNames": list(names)}
        gltf.meshes.append(mesh)
        gltf.nodes.append(pygltflib.Node(name=path[-1], mesh=len(gltf.meshes) - 1, skin=skin_index,
                                         extras={"sourcePath": source}))
        mesh_nodes.append(len(gltf.nodes) - 1)
        if skin_index is not None:
            gltf.scenes[0].nodes.append(mesh_nodes[-1])
        else:
            gltf.nodes[parent].children = (gltf.nodes[parent].children or []) + [mesh_nodes[-1]]

    samplers, channels = [], []
    if clip.n_frames > 1 and ((names and clip.names) or (joint_clip is not None and joint_clip.moves)):
        times = w.accessor(clip.times, "SCALAR", _FLOAT, minmax=True)
        if names and clip.names:
            values = w.accessor(clip.weights_for(names).reshape(-1), "SCALAR", _FLOAT)
            samplers.append(pygltflib.AnimationSampler(input=times, output=values, interpolation="LINEAR"))
            for node in mesh_nodes:
                channels.append(pygltflib.AnimationChannel(
                    sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(node=node, path="weights")))
        if joint_nodes is not None and joint_clip is not None and joint_clip.moves:
            for j, node in enumerate(joint_nodes):
                t = joint_clip.translations[:, j] @ lin.T
                q = joint_clip.rotations[:, j]
                if np.abs(q[:, 1:]).max() > 0:
                    # a rotation about axis a in file space is one about turn @ a in glTF space
                    xyzw = np.concatenate([q[:, 1:] @ turn.T, q[:, :1]], axis=1)
                    samplers.append(pygltflib.AnimationSampler(
                        input=times, output=w.accessor(xyzw, "VEC4", _FLOAT), interpolation="LINEAR"))
                    channels.append(pygltflib.AnimationChannel(
                        sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(node=node, path="rotation")))
                if np.abs(t - t[:1]).max() > 0:
                    samplers.append(pygltflib.AnimationSampler(
                        input=times, output=w.accessor(t, "VEC3", _FLOAT), interpolation="LINEAR"))
                    channels.append(pygltflib.AnimationChannel(
                        sampler=len(samplers) - 1,
                        target=pygltflib.AnimationChannelTarget(node=node, path="translation")))
    if channels:
        gltf.animations.append(pygltflib.Animation(name="emotions", samplers=samplers, channels=channels))
    for name, more in (more_clips or {}).items():
        if not (names and set(more.names) & set(names) and more.n_frames > 1):
            continue
        times = w.accessor(more.times, "SCALAR", _FLOAT, minmax=True)
        values = w.accessor(more.weights_for(names).reshape(-1), "SCALAR", _FLOAT)
        sampler = pygltflib.AnimationSampler(input=times, output=values, interpolation="LINEAR")
        gltf.animations.append(pygltflib.Animation(name=name, samplers=[sampler], channels=[
            pygltflib.AnimationChannel(sampler=0, target=pygltflib.AnimationChannelTarget(node=node, path="weights"))
            for node in mesh_nodes]))


def _root_name(head: Head) -> str:
    from pathlib import Path

    return Path(head.path).stem or "Head"


def _material(gltf, w: _Writer, m: SourceMesh, i: int) -> int:
    import pygltflib

    pbr = pygltflib.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=1.0)
    if m.texture is not None and m.uv is not None:
        view = w.view(_png(m.texture))
        gltf.images.append(pygltflib.Image(bufferView=view, mimeType="image/png", name=f"{m.name}_baseColor"))
        if not gltf.samplers:
            gltf.samplers.append(pygltflib.Sampler(magFilter=9729, minFilter=9987, wrapS=10497, wrapT=10497))
        gltf.textures.append(pygltflib.Texture(sampler=0, source=len(gltf.images) - 1))
        pbr.baseColorTexture = pygltflib.TextureInfo(index=len(gltf.textures) - 1)
    gltf.materials.append(pygltflib.Material(name=m.material or f"{m.name}_material", pbrMetallicRoughness=pbr))
    return len(gltf.materials) - 1


def read_accessor(gltf, index: int) -> NDArray:
    """The data of accessor ``index`` of a loaded ``pygltflib.GLTF2`` (binary blob), densified.

    Returns
    -------
    (count, width) array of the accessor's component type; sparse
    substitutions applied; zeros for an accessor without a bufferView.
    """
    acc = gltf.accessors[index]
    width = _WIDTH[acc.type]
    dtype = _NUMPY[acc.componentType]
    blob = gltf.binary_blob()

    def read_view(view_index, offset, count, dt, wd):
        view = gltf.bufferViews[view_index]
        start = (view.byteOffset or 0) + (offset or 0)
        item = np.dtype(dt).itemsize * wd
        stride = view.byteStride or item
        if stride == item:
            return np.frombuffer(blob, dtype=dt, count=count * wd, offset=start).reshape(count, wd).copy()
        rows = [np.frombuffer(blob, dtype=dt, count=wd, offset=start + r * stride) for r in range(count)]
        return np.array(rows).reshape(count, wd)

    if acc.bufferView is None:
        out = np.zeros((acc.count, width), dtype=dtype)
    else:
        out = read_view(acc.bufferView, acc.byteOffset, acc.count, dtype, width)
    if acc.sparse is not None and acc.sparse.count:
        s = acc.sparse
        idx = read_view(s.indices.bufferView, s.indices.byteOffset, s.count, _NUMPY[s.indices.componentType], 1)[:, 0]
        vals = read_view(s.values.bufferView, s.values.byteOffset, s.count, dtype, width)
        out[idx.astype(np.int64)] = vals
    return out
