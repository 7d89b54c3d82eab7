"""UV atlas and vertex colours baked into a texture: every vertex reads its own colour back."""

from __future__ import annotations

import dataclasses

import numpy as np

from _synth import _sphere, make_head
from usd_autorig.geometry.atlas import with_color_texture


def _coloured_sphere():
    pts, counts, idx, uv, uvi = _sphere(16, 24)
    tri_counts, tri_idx = [], []
    start = 0
    for c in counts:  # triangles only (quads split), as a scan's PLY is
        poly = idx[start : start + c]
        for t in range(1, c - 1):
            tri_counts.append(3)
            tri_idx += [poly[0], poly[t], poly[t + 1]]
        start += c
    counts, idx = np.array(tri_counts, np.int32), np.array(tri_idx, np.int32)
    head = make_head([("Scan", pts, counts, idx, uv, np.arange(len(idx), dtype=np.int32) % len(uv), np.eye(4), None)])
    colors = np.c_[0.5 + 0.5 * pts, np.ones(len(pts))].astype(np.float32)  # a smooth colour field
    mesh = dataclasses.replace(head.meshes[0], uv=None, uv_indices=None, colors=colors, texture=None,
                               texture_path=None)
    return dataclasses.replace(head, meshes=(mesh,), corner_uv=None), colors


def test_every_vertex_reads_its_colour_back():
    head, colors = _coloured_sphere()
    out, done = with_color_texture(head, size=512)
    assert done == ("Scan",)
    m = out.meshes[0]
    assert m.colors is None and m.texture.shape == (512, 512, 3)
    assert np.array_equal(m.points, head.meshes[0].points)  # points, polygons and order kept
    assert np.array_equal(m.face_vertex_indices, head.meshes[0].face_vertex_indices)
    assert m.uv.min() >= 0 and m.uv.max() <= 1 and len(m.uv_indices) == len(m.face_vertex_indices)
    # each corner's texel (row 0 at the top) holds its vertex's colour
    texel = np.clip((np.c_[m.uv[:, 0], 1 - m.uv[:, 1]] * 512).astype(int), 0, 511)
    got = m.texture[texel[m.uv_indices, 1], texel[m.uv_indices, 0]] / 255.0
    want = colors[m.face_vertex_indices, :3]
    assert np.median(np.abs(got - want)) < 0.02 and np.abs(got - want).max() < 0.15
    assert out.corner_uv is not None and not np.isnan(out.corner_uv).any()


def test_same_input_same_texture_and_untouched_meshes():
    head, _ = _coloured_sphere()
    a, _ = with_color_texture(head, size=256)
    b, _ = with_color_texture(head, size=256)
    assert np.array_equal(a.meshes[0].uv, b.meshes[0].uv) and np.array_equal(a.meshes[0].texture, b.meshes[0].texture)
    plain = dataclasses.replace(head, meshes=(dataclasses.replace(head.meshes[0], colors=None),))
    assert with_color_texture(plain) == (plain, ())
