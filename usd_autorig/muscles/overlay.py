"""
overlay.py
----------

Draw a rig's muscles (origin to insertion, sheet zones, sphincter ellipses)
and its skull outline over a frontal render of the head.
"""

from __future__ import annotations

import logging
import os

import numpy as np
from numpy.typing import NDArray

from usd_autorig.muscles.model import Muscle, Skull

__all__ = ["view_frame", "render_head", "draw_muscles"]

log = logging.getLogger(__name__)

_COLOURS = {
    "linear": (220, 40, 40),
    "sheet": (30, 110, 230),
    "sphincter": (20, 160, 60),
    "skull": (150, 60, 200),
}


def view_frame(muscles, vertices) -> NDArray[np.float64]:
    """3x3 rows (x right-to-left of the subject, y up, z out of the face) from the rig's mouth sphincter,
    or the identity when the rig has none."""
    for m in muscles:
        if m.name == "orb_oris" and m.major_axis is not None:
            x = np.asarray(m.major_axis, dtype=np.float64)
            y = np.asarray(m.minor_axis, dtype=np.float64)
            return np.stack([x, y, np.cross(x, y)])
    return np.eye(3)


def render_head(vertices, faces, rotation, size: int = 1024, *, margin: float = 0.15, focus=None):
    """Orthographic frontal render of a mesh seen along -z of ``rotation``, on white.

    ``focus`` ((k, 3) points, optional) frames the view on those points instead of the whole mesh.

    Returns
    -------
    image : (size, size, 3) uint8
    project : callable
        (k, 3) file-space points -> (k, 2) pixel coordinates.
    """
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender
    import trimesh

    r = np.asarray(rotation, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64) @ r.T
    framed = v if focus is None else np.asarray(focus, dtype=np.float64) @ r.T
    lo, hi = framed.min(axis=0), framed.max(axis=0)
    centre = 0.5 * (lo + hi)
    half = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1]) * (1 + margin)
    hi = np.maximum(hi, v.max(axis=0))
    mesh = trimesh.Trimesh(v, np.asarray(faces), process=False, validate=False)
    scene = pyrender.Scene(bg_color=[1, 1, 1, 1], ambient_light=[0.35, 0.35, 0.35])
    material = pyrender.MetallicRoughnessMaterial(baseColorFactor=[0.85, 0.8, 0.76, 1.0], metallicFactor=0.0, roughnessFactor=1.0)
    scene.add(pyrender.Mesh.from_trimesh(mesh, material=material, smooth=True))
    pose = np.eye(4)
    pose[:3, 3] = [centre[0], centre[1], hi[2] + 10 * half]
    scene.add(pyrender.OrthographicCamera(xmag=half, ymag=half, znear=half, zfar=30 * half), pose=pose)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=pose)
    from usd_autorig.render.offscreen import offscreen_renderer

    colour, depth = offscreen_renderer(size, size).render(scene)
    colour = np.array(colour[:, :, :3])
    colour[depth <= 0] = 255

    def project(points):
        q = np.atleast_2d(np.asarray(points, dtype=np.float64)) @ r.T
        px = (q[:, 0] - centre[0]) / half * (size / 2) + size / 2
        py = size / 2 - (q[:, 1] - centre[1]) / half * (size / 2)
        return np.stack([px, py], axis=1)

    return np.ascontiguousarray(colour[:, :, :3]), project


def _boundary_edges(faces: NDArray[np.int64]) -> NDArray[np.int64]:
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    return uniq[count == 1]


def draw_muscles(vertices, faces, muscles: tuple[Muscle, ...], skull: Skull | None = None, *, size: int = 1024,
                 labels: bool = True, title: str | None = None):
    """Render the head and draw the rig on it.

    Linear muscles: red line origin -> insertion (filled dot at the origin, ring at the insertion).
    Sheet muscles: blue fibre line and their zone rectangle. Sphincters: green ellipse and
    (dashed) influence ellipse. Skull: purple outline (boundary of the skull mesh).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    muscles : tuple of Muscle
    skull : Skull, optional
    size : int
        Image side in pixels.

    Returns
    -------
    PIL.Image.Image
    """
    from PIL import Image, ImageDraw

    rot = view_frame(muscles, vertices)
    focus = [m.origin for m in muscles] + [m.insertion for m in muscles]
    for m in muscles:
        if m.kind == "sphincter" and m.center is not None:
            focus += [m.center + m.influence_scale * s * m.semi_axes[1] * m.minor_axis for s in (-1, 1)]
    image, project = render_head(vertices, faces, rot, size, margin=0.5, focus=np.stack(focus))
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    w = max(1, size // 400)
    if skull is not None and len(skull.faces):
        edges = _boundary_edges(np.asarray(skull.faces))
        a = project(skull.vertices[edges[:, 0]])
        b = project(skull.vertices[edges[:, 1]])
        for p, q in zip(a, b):
            draw.line([tuple(p), tuple(q)], fill=_COLOURS["skull"], width=w)
    out_axis = rot[2]
    for m in muscles:
        colour = _COLOURS.get(m.kind, (0, 0, 0))
        if m.kind == "sphincter" and m.center is not None:
            c = np.asarray(m.center)
            a, b = np.asarray(m.semi_axes)
            t = np.linspace(0, 2 * np.pi, 97)
            for scale, dashed in ((1.0, False), (m.influence_scale, True)):
                ring = c + scale * (a * np.cos(t)[:, None] * m.major_axis + b * np.sin(t)[:, None] * m.minor_axis)
                pts = project(ring)
                for k in range(len(pts) - 1):
                    if dashed and k % 2:
                        continue
                    draw.line([tuple(pts[k]), tuple(pts[k + 1])], fill=colour, width=w)
            if labels:
                p = project(c[None])[0]
                draw.text((p[0] + 3, p[1] + 3), m.name, fill=colour)
            continue
        o, i = project(np.stack([m.origin, m.insertion]))
        if m.kind == "sheet" and m.zone_length > 0:
            d = np.asarray(m.origin) - np.asarray(m.insertion)
            d = d / np.linalg.norm(d)
            across = np.cross(out_axis, d)
            across /= np.linalg.norm(across)
            ins = np.asarray(m.insertion)
            hw = 0.5 * m.zone_width
            corners = [ins - m.zone_margin * d + hw * across, ins + m.zone_length * d + hw * across,
                       ins + m.zone_length * d - hw * across, ins - m.zone_margin * d - hw * across]
            poly = [tuple(p) for p in project(np.stack(corners))]
            draw.polygon(poly, outline=colour, width=w)
        draw.line([tuple(o), tuple(i)], fill=colour, width=2 * w)
        r = 3 * w
        draw.ellipse([o[0] - r, o[1] - r, o[0] + r, o[1] + r], fill=colour)
        draw.ellipse([i[0] - r, i[1] - r, i[0] + r, i[1] + r], outline=colour, width=w)
        if labels:
            draw.text((i[0] + 4, i[1] - 4), m.name, fill=(0, 0, 0))
    if title:
        draw.text((8, 8), title, fill=(0, 0, 0))
    return img
