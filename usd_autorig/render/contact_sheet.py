"""
contact_sheet.py
----------------

Render a head and its expression shapes into one labelled contact-sheet PNG.

Offscreen rendering with pyrender (EGL by default, OSMesa if
``PYOPENGL_PLATFORM`` says so): grey Lambert-like shading, a camera looking
at the face along its forward axis, one tile per shape.
"""

from __future__ import annotations

import logging
import os

import numpy as np
from numpy.typing import NDArray

__all__ = ["render_contact_sheet"]

log = logging.getLogger(__name__)


def _look_at(eye: NDArray, target: NDArray, up: NDArray) -> NDArray:
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, eye
    return m


def render_contact_sheet(
    vertices: NDArray,
    faces: NDArray,
    shapes: dict[str, NDArray],
    *,
    centre: NDArray,
    up: NDArray,
    forward: NDArray,
    face_size: float,
    tile: int = 256,
    columns: int = 10,
    labels: dict[str, str] | None = None,
    over: dict[str, str] | None = None,
) -> NDArray[np.uint8]:
    """Render the neutral head and every shape; returns the sheet as (h, w, 3) uint8.

    Parameters
    ----------
    vertices : (n, 3) float
        Rest vertices, file space.
    faces : (m, 3) int
    shapes : dict[str, (n, 3) float]
        Displacements per shape name, file space (rendered in dict order after the neutral).
    centre, up, forward : (3,) float
        Face centre and unit face axes (file space).
    face_size : float
        Face size, file units (sets the camera distance).
    tile : int
        Tile edge, pixels.
    columns : int
        Tiles per row.
    labels : dict[str, str], optional
        Extra text under a tile's name (e.g. the support level).
    over : dict[str, str], optional
        Per corrective shape, the shape it corrects: its tile shows the two together, the way it
        is used (``mouthClose`` over ``jawOpen``), and says so.
    """
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender
    import trimesh
    from PIL import Image, ImageDraw

    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    up = np.asarray(up, float) / np.linalg.norm(up)
    fwd = np.asarray(forward, float) / np.linalg.norm(forward)
    eye = np.asarray(centre, float) + fwd * 4.2 * face_size
    pose = _look_at(eye, np.asarray(centre, float) - 0.1 * face_size * up, up)
    names = ["neutral"] + list(shapes)
    from usd_autorig.render.offscreen import offscreen_renderer

    renderer = offscreen_renderer(tile, tile)
    material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(0.78, 0.74, 0.7, 1.0), metallicFactor=0.0,
                                                  roughnessFactor=0.9)
    rows = (len(names) + columns - 1) // columns
    label_h = 28
    sheet = Image.new("RGB", (columns * tile, rows * (tile + label_h)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for k, name in enumerate(names):
        pts = v if name == "neutral" else v + np.asarray(shapes[name], float)
        base = (over or {}).get(name)
        if base in shapes:
            pts = pts + np.asarray(shapes[base], float)
        mesh = trimesh.Trimesh(pts, f, process=False)
        scene = pyrender.Scene(bg_color=(1.0, 1.0, 1.0, 1.0), ambient_light=(0.25, 0.25, 0.25))
        scene.add(pyrender.Mesh.from_trimesh(mesh, material=material, smooth=True))
        cam = pyrender.PerspectiveCamera(yfov=np.radians(18.0), aspectRatio=1.0, znear=0.05 * face_size,
                                         zfar=20 * face_size)
        scene.add(cam, pose=pose)
        key = _look_at(eye + 1.5 * face_size * up, np.asarray(centre, float), up)
        scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=3.0), pose=key)
        color, _ = renderer.render(scene)
        r, c = divmod(k, columns)
        x0, y0 = c * tile, r * (tile + label_h)
        sheet.paste(Image.fromarray(color[:, :, :3]), (x0, y0))
        draw.text((x0 + 4, y0 + tile + 2), name, fill=(0, 0, 0))
        extra = "; ".join(t for t in ((labels or {}).get(name, ""), f"over {base}" if base in shapes else "") if t)
        if extra:
            draw.text((x0 + 4, y0 + tile + 14), extra, fill=(160, 40, 40))
    return np.asarray(sheet)
