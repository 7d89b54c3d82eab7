"""
mouth_bag.py
------------

A dark mouth bag behind the lips of heads that have no mouth interior, moved by the jaw.

Without one, an open mouth shows the back of the lips and the inside of the head. The bag
is a cup (an ellipsoid with its front cut away) behind the lips, its open side facing them,
wound so its inside faces the viewer, coloured near-black red. Its lower half follows the
jaw: :func:`bag_shapes` moves it with each recipe's jaw (the same rigid jaw motion the solver
gives the lower teeth), and :func:`bag_jaw_weights` gives the jaw skinning weights.

Sizes are relative to the face (``FaceControls.face_size`` and ``mouth_width``), file space.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.expressions.controls import FaceControls, move_with_jaw
from usd_autorig.head import Head, SourceMesh

__all__ = ["BAG_COLOR", "BAG_NAME", "MouthBag", "has_mouth_interior", "mouth_bag", "with_mouth_bag"]

BAG_NAME = "MouthBag"
#: linear RGB of the bag (a dark, slightly red throat)
BAG_COLOR = (0.05, 0.012, 0.012)
_OPENING = 0.08  # face sizes behind the mouth centre (on the lips) where the cup opens
_DEPTH = 0.30  # its depth, face sizes
_HALF_HEIGHT = 0.22  # face sizes
_HALF_WIDTH = 0.5  # mouth widths
_OPEN = 115.0  # degrees from the back pole where the cup ends (its opening faces the lips)


@dataclass(frozen=True, slots=True, eq=False)
class MouthBag:
    """The bag's surface and how it follows the jaw.

    Attributes
    ----------
    points : (k, 3) float64
        File space.
    face_vertex_counts : (f,) int32
    face_vertex_indices : (sum(counts),) int32
        Triangles and quads, inside facing the mouth.
    jaw_weights : (k,) float64
        1 on the lower half (moves with the jaw), 0 on the upper, a smooth band between.
    """

    points: NDArray[np.float64]
    face_vertex_counts: NDArray[np.int32]
    face_vertex_indices: NDArray[np.int32]
    jaw_weights: NDArray[np.float64]


def _frame(c: FaceControls):
    reach = -np.cos(np.radians(_OPEN))  # how far in front of the centre the opening is, in forward semi-axes
    centre = c.mouth_centre - (_OPENING + reach * _DEPTH) * c.face_size * c.forward
    radii = np.array([_HALF_WIDTH * c.mouth_width, _HALF_HEIGHT * c.face_size, _DEPTH * c.face_size])
    return centre, radii


def has_mouth_interior(vertices: NDArray, controls: FaceControls) -> bool:
    """Whether any of ``vertices`` (n, 3, file space) lies inside where the bag would go (teeth, a mouth socket)."""
    centre, radii = _frame(controls)
    rel = np.asarray(vertices, np.float64) - centre
    local = np.stack([rel @ controls.left, rel @ controls.up, rel @ controls.forward], axis=1) / (0.8 * radii)
    return bool(np.any(np.einsum("ij,ij->i", local, local) < 1.0))


def mouth_bag(controls: FaceControls, rings: int = 10, segments: int = 20) -> MouthBag:
    """The bag for a face (see the module docstring)."""
    c = controls
    centre, radii = _frame(c)
    # an ellipsoid kept from its back pole to _OPEN degrees: the opening faces the lips
    theta = np.linspace(0.0, np.radians(_OPEN), rings + 1)[1:]
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    local = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), -np.cos(t)], axis=-1).reshape(-1, 3)
    local = np.vstack([[0.0, 0.0, -1.0], local])  # back pole first
    scaled = local * radii
    axes = np.stack([c.left, c.up, c.forward])
    points = centre + scaled @ axes
    counts, idx = [], []
    ring = lambda i, j: 1 + i * segments + (j % segments)  # noqa: E731
    for j in range(segments):  # back cap: triangles, wound to face inward
        counts.append(3)
        idx += [0, ring(0, j), ring(0, j + 1)]
    for i in range(rings - 1):
        for j in range(segments):
            counts.append(4)
            idx += [ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)]
    height = scaled[:, 1] / radii[1]
    x = np.clip(0.5 - height / 0.5, 0.0, 1.0)
    weights = x * x * (3.0 - 2.0 * x)
    return MouthBag(points=points, face_vertex_counts=np.asarray(counts, np.int32),
                    face_vertex_indices=np.asarray(idx, np.int32), jaw_weights=weights)


def with_mouth_bag(head: Head, bag: MouthBag) -> Head:
    """``head`` with the bag appended as one more mesh (:data:`BAG_NAME`, identity transform, dark colour)."""
    from usd_autorig.geometry.polygons import fan_triangles

    n, m = head.n_vertices, head.n_faces
    colors = np.tile(np.array([*BAG_COLOR, 1.0], np.float32), (len(bag.points), 1))
    mesh = SourceMesh(name=BAG_NAME, points=bag.points.copy(), face_vertex_counts=bag.face_vertex_counts,
                      face_vertex_indices=bag.face_vertex_indices, transform=np.eye(4), vertex_offset=n,
                      face_offset=m, colors=colors, material=BAG_NAME)
    corners, polygon = fan_triangles(bag.face_vertex_counts, bag.face_vertex_indices)
    tris = np.asarray(bag.face_vertex_indices, np.int64)[corners] + n
    corner_uv = head.corner_uv
    if corner_uv is not None:
        corner_uv = np.concatenate([corner_uv, np.full((len(tris), 3, 2), np.nan)])
    return replace(head, meshes=head.meshes + (mesh,), vertices=np.vstack([head.vertices, bag.points]),
                   faces=np.vstack([head.faces, tris]),
                   face_mesh=np.concatenate([head.face_mesh, np.full(len(tris), len(head.meshes), np.int32)]),
                   face_polygon=np.concatenate([head.face_polygon, np.asarray(polygon, np.int64)]),
                   corner_uv=corner_uv)


def bag_shapes(bag: MouthBag, recipes, controls: FaceControls) -> dict[str, NDArray[np.float64]]:
    """Recipe name -> (k, 3) displacement of the bag: its lower half moved by the recipe's jaw."""
    out = {}
    for r in recipes:
        if r.jaw_open or r.jaw_forward or r.jaw_sideways:
            out[r.name] = move_with_jaw(bag.points, controls, r, bag.jaw_weights) - bag.points
        else:
            out[r.name] = np.zeros_like(bag.points)
    return out
