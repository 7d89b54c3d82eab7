"""
parts.py
--------

How a head splits into the skin the physical model solves on and its other parts: eyeballs,
lower teeth and tongue moving with the jaw, and followers (lashes, tear lines, upper teeth) that
ride on the closest point of the skin (file space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from usd_autorig.geometry.surface import ClosestPoints, barycentric, vertex_components

__all__ = ["Parts", "find_parts"]


@dataclass(frozen=True, slots=True, eq=False)
class Parts:
    """How the head's vertices split into skin and rigid parts.

    Attributes
    ----------
    skin : (n,) bool
        Vertices of the skin surface(s) the physical model solves on.
    eyes : tuple of two (n,) bool
        (right, left) eyeball vertices (empty when the head has none).
    jaw_rigid : (n,) bool
        Lower teeth / tongue vertices moving rigidly with the jaw.
    follow : (n,) int64
        For every other non-skin vertex, the skin vertex closest to it (-1 for skin and rigid parts).
    descriptions : tuple of str
        What was found, for the report.
    follow_corners, follow_weights : (n, 3) int64, (n, 3) float64
        For those vertices, the corners of the closest skin triangle and the
        barycentric weights of the closest point on it: a follower moves with that
        point, so neighbouring follower vertices move smoothly (rows of other
        vertices are unused).
    """

    skin: NDArray[np.bool_]
    eyes: tuple[NDArray[np.bool_], NDArray[np.bool_]]
    jaw_rigid: NDArray[np.bool_]
    follow: NDArray[np.int64]
    descriptions: tuple[str, ...]
    follow_corners: NDArray[np.int64]
    follow_weights: NDArray[np.float64]


def find_parts(vertices: NDArray, faces: NDArray, controls) -> Parts:
    """Split a head into skin and parts (eyeballs, lower teeth/tongue, followers).

    Connected components whose area is at least 10% of the largest are skin;
    smaller ones near an eye centre and close to a sphere are eyeballs; small
    ones around the mouth below the lip line move with the jaw; the rest
    (lashes, tear lines, upper teeth...) follow the closest point of the skin.

    Parameters
    ----------
    vertices : (n, 3) float
        File space.
    faces : (m, 3) int
    controls : usd_autorig.expressions.controls.FaceControls
        Eye centres and widths, mouth centre, jaw pivot and the face frame.
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    n = len(v)
    ncomp, comp = vertex_components(n, f)
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    comp_area = np.bincount(comp[f[:, 0]], weights=area, minlength=ncomp)
    used = np.zeros(n, bool)
    used[f.ravel()] = True
    skin_comp = comp_area >= 0.1 * comp_area.max()
    skin = skin_comp[comp] & used
    eyes = [np.zeros(n, bool), np.zeros(n, bool)]
    jaw_rigid = np.zeros(n, bool)
    desc = []
    ew = controls.eye_width
    t_mouth = None
    for k in np.flatnonzero(~skin_comp):
        members = np.flatnonzero((comp == k) & used)
        if len(members) == 0:
            continue
        p = v[members]
        cen = p.mean(axis=0)
        rad = np.linalg.norm(p - cen, axis=1)
        spherical = rad.mean() > 0.15 * ew and rad.std() < 0.15 * rad.mean()
        de = np.linalg.norm(controls.eye_centres - cen, axis=1)
        side = int(np.argmin(de))
        if spherical and de[side] < 0.5 * ew:
            eyes[side][members] = True
            desc.append(f"eyeball ({'right' if side == 0 else 'left'}): {len(members)} vertices")
            continue
        dm = np.linalg.norm(cen - controls.mouth_centre)
        if dm < 0.45 * controls.face_size:
            rel = cen - controls.jaw_pivot
            if t_mouth is None:
                r0 = controls.mouth_centre - controls.jaw_pivot
                t_mouth = np.arctan2(-(r0 @ controls.up), r0 @ controls.forward)
            theta = np.arctan2(-(rel @ controls.up), rel @ controls.forward)
            if theta > t_mouth:
                jaw_rigid[members] = True
                desc.append(f"lower mouth part (teeth/tongue): {len(members)} vertices, moves with the jaw")
                continue
    follow = np.full(n, -1, np.int64)
    corners = np.zeros((n, 3), np.int64)
    weights = np.zeros((n, 3))
    rest = ~skin & ~eyes[0] & ~eyes[1] & ~jaw_rigid
    skin_faces = f[skin[f].all(axis=1)]
    if rest.any() and len(skin_faces):
        idx = np.flatnonzero(rest)
        closest, _dist, tri = ClosestPoints(v, skin_faces)(v[idx])
        c3 = skin_faces[tri]
        corners[idx] = c3
        weights[idx] = barycentric(closest, v[c3], clip=True)
        follow[idx] = c3[np.arange(len(idx)), np.argmax(weights[idx], axis=1)]
        desc.append(f"{len(idx)} other part vertices follow the closest point of the skin")
    return Parts(skin, (eyes[0], eyes[1]), jaw_rigid, follow, tuple(desc), corners, weights)
