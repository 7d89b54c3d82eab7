"""Small scenes the skin-model tests solve on: a flat sheet, a Waters muscle over it, a symmetric sphere
"head" with face controls and a mirrored pair of muscles."""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from usd_autorig.expressions.controls import face_controls
from usd_autorig.muscles.model import Muscle


def sheet(n: int = 41, size: float = 2.0):
    """A flat square sheet in z = 0, normals +z, n x n vertices."""
    xs = np.linspace(-size / 2, size / 2, n)
    gx, gy = np.meshgrid(xs, xs, indexing="xy")
    v = np.c_[gx.ravel(), gy.ravel(), np.zeros(n * n)]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    return v, f


def mouth_on_a_sheet():
    """A flat sheet facing +z with the face points of a mouth across its middle (width 0.8): vertices,
    faces and :class:`FaceControls`."""
    v, f = sheet(61, 2.0)
    c = face_controls(
        eye_corners=[[(-0.15, 0.6, 0.0), (-0.55, 0.6, 0.0)], [(0.15, 0.6, 0.0), (0.55, 0.6, 0.0)]],
        lid_upper=[(-0.35, 0.65, 0.0), (0.35, 0.65, 0.0)], lid_lower=[(-0.35, 0.55, 0.0), (0.35, 0.55, 0.0)],
        mouth_corners=[(-0.4, 0.0, 0.0), (0.4, 0.0, 0.0)], lip_upper=(0.0, 0.005, 0.0), lip_lower=(0.0, -0.005, 0.0),
        chin=(0.0, -0.8, 0.0), jaw_joints=[(-0.9, 0.4, -0.8), (0.9, 0.4, -0.8)])
    return v, f, c


def waters_muscle():
    return Muscle(
        "test_linear", "linear", "midline", (12,), origin=np.array([-0.6, 0.0, -0.05]),
        insertion=np.array([0.2, 0.0, 0.0]), contraction_limit=0.1, influence_angle=40.0,
        start_radius=0.72, falloff_radius=1.12,
    )


def sphere_head():
    """A symmetric sphere 'head' (radius 1, face toward +z) with mirrored face points and muscles."""
    s = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    v = np.asarray(s.vertices, float)
    f = np.asarray(s.faces, np.int64)
    # make it exactly mirror-symmetric in x: snap to the mirror of a KD partner
    def on(p):
        p = np.asarray(p, float)
        return p / np.linalg.norm(p)
    def pair(p):
        p = np.asarray(p, float)
        return [on(p * [-1, 1, 1]), on(p)]
    c = face_controls(
        eye_corners=[pair([0.12, 0.3, 0.95])[::-1][::-1], pair([0.45, 0.3, 0.85])][0:1] * 0 + [
            [on([-0.12, 0.3, 0.95]), on([-0.45, 0.3, 0.85])], [on([0.12, 0.3, 0.95]), on([0.45, 0.3, 0.85])]],
        lid_upper=[on([-0.28, 0.36, 0.9]), on([0.28, 0.36, 0.9])],
        lid_lower=[on([-0.28, 0.25, 0.92]), on([0.28, 0.25, 0.92])],
        mouth_corners=[on([-0.25, -0.45, 0.86]), on([0.25, -0.45, 0.86])],
        lip_upper=on([0.0, -0.42, 0.9]), lip_lower=on([0.0, -0.48, 0.88]), chin=on([0.0, -0.85, 0.5]),
        jaw_joints=[on([-0.95, 0.1, 0.2]), on([0.95, 0.1, 0.2])],
    )
    ms = []
    for sfx, sx in (("_R", -1.0), ("_L", 1.0)):
        o = on([0.6 * sx, 0.05, 0.8]) * 0.9
        i = on([0.3 * sx, -0.45, 0.86])
        ms.append(Muscle("zyg_major" + sfx, "linear", "left" if sx > 0 else "right", (12,), o, i,
                         contraction_limit=0.3, influence_angle=40, start_radius=0.9 * np.linalg.norm(i - o),
                         falloff_radius=1.4 * np.linalg.norm(i - o)))
    return v, f, ms, c


def mirror_map(v):
    d, j = cKDTree(v).query(v * [-1, 1, 1])
    return j, d
