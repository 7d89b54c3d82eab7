"""
contact_sheet.py
----------------

Render a head and its expression shapes into labelled sheets: the contact sheet (one tile per
shape) and the hero sheet (the shapes an animator judges a face rig by, larger).

Every tile is framed on the whole face — brows, lids, nose, lips and chin, from the landmarks
when they are given — through one orthographic camera looking along the face's forward axis,
under a key and a fill light, so a face mask and a full head are framed alike. The scene is
built once: each batch of tiles only swaps the mesh's positions and normals (computed here),
and the tiles are drawn twenty to an image, cut apart after.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import NDArray

from usd_autorig.geometry.surface import vertex_normals

__all__ = ["HERO", "FaceCamera", "render_contact_sheet", "render_hero_sheet"]

log = logging.getLogger(__name__)

#: the hero sheet: (tile title, the shapes it sums), in order after the neutral head
HERO: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("jawOpen", ("jawOpen",)),
    ("eyeBlink", ("eyeBlinkLeft", "eyeBlinkRight")),
    ("mouthSmile", ("mouthSmileLeft", "mouthSmileRight")),
    ("browInnerUp", ("browInnerUp",)),
    ("mouthPucker", ("mouthPucker",)),
    ("joy", ("joy",)),
    ("sadness", ("sadness",)),
    ("surprise", ("surprise",)),
    ("fear", ("fear",)),
    ("anger", ("anger",)),
    ("disgust", ("disgust",)),
)

_SKIN = np.array([0.80, 0.72, 0.66])
_BACKGROUND = (1.0, 1.0, 1.0, 1.0)
_AMBIENT = 0.28
#: (pitch above the view, yaw toward the subject's right, both degrees; intensity)
_LIGHTS = ((30.0, 20.0, 0.72), (5.0, -45.0, 0.25))


class FaceCamera:
    """An orthographic camera framed on the face, and a scene whose mesh is swapped per tile.

    Parameters
    ----------
    vertices : (n, 3) float
        Rest points, file space and units.
    faces : (m, 3) int
        Triangles into ``vertices``.
    centre, up, forward : (3,) float
        A face centre and the unit face axes (file space): the camera looks along ``-forward``.
    face_size : float
        Face size, file units (frames the face when ``frame_points`` is not given).
    frame_points : (k, 3) float, optional
        Points every tile must show (the landmarks: brows, eye corners, lips, chin); the frame is
        their extent across the view, raised to include the forehead above the brows, padded.
    pixels : int
        Tile edge, pixels.
    """

    def __init__(self, vertices, faces, *, centre, up, forward, face_size: float, frame_points=None,
                 pixels: int = 256):
        import pyrender

        from usd_autorig.render.offscreen import offscreen_renderer

        self.faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        self.indices = self.faces.astype(np.uint32)
        v = np.asarray(vertices, dtype=np.float64)
        up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        fwd = np.asarray(forward, dtype=np.float64)
        fwd = fwd - up * float(fwd @ up)
        fwd /= np.linalg.norm(fwd)
        right = np.cross(up, fwd)
        centre = np.asarray(centre, dtype=np.float64)
        if frame_points is not None and len(frame_points):
            pts = np.asarray(frame_points, dtype=np.float64)
            pts = pts[np.isfinite(pts).all(axis=1)]
        else:
            pts = np.empty((0, 3))
        if len(pts) >= 3:
            rel = (pts - centre) @ np.stack([right, up]).T
            lo, hi = rel.min(axis=0), rel.max(axis=0)
            hi[1] += 0.35 * (hi[1] - lo[1])  # the forehead above the brows
            mid = 0.5 * (lo + hi)
            half = 0.56 * float(max(hi - lo))
            self.centre = centre + mid[0] * right + mid[1] * up
        else:
            half = 1.15 * float(face_size)
            self.centre = centre + 0.1 * float(face_size) * up
        self.half = half
        self.pixels = int(pixels)
        diag = float(np.linalg.norm(np.ptp(v, axis=0))) if len(v) else 1.0
        depth = 2.0 * diag
        pose = np.eye(4)
        pose[:3, :3] = np.stack([right, up, fwd]).T
        pose[:3, 3] = self.centre + fwd * depth
        self.scene = pyrender.Scene(bg_color=_BACKGROUND)
        self.camera = pyrender.OrthographicCamera(xmag=half, ymag=half, znear=1e-3 * depth, zfar=depth + 2.0 * diag)
        self.scene.add(self.camera, pose=pose)
        # a key light from above the camera and to the subject's right, a weaker fill from the left;
        # shaded per vertex here (Lambert) and drawn unlit, so a tile costs a rasterisation only
        lights = []
        for pitch, yaw, intensity in _LIGHTS:
            p, y = np.radians(pitch), np.radians(yaw)
            toward = np.cos(p) * (np.cos(y) * fwd + np.sin(y) * right) + np.sin(p) * up
            lights.append(intensity * toward / np.linalg.norm(toward))
        self.lights = np.stack(lights)
        self.node = None
        self.axes = np.stack([right, up])
        self.renderer = offscreen_renderer

    #: triangles drawn in a tile: those with every corner within this many half-frames of its centre
    MARGIN = 1.3
    #: tiles rendered together in one image (one framebuffer read instead of one per tile)
    BATCH = (5, 4)

    def shade(self, normals: NDArray[np.float64]) -> NDArray[np.uint8]:
        """(n, 4) uint8 RGBA per vertex: the skin colour under the ambient, key and fill lights."""
        light = _AMBIENT + np.clip(normals @ self.lights.T, 0.0, None).sum(axis=1)
        rgb = np.clip(_SKIN[None, :] * light[:, None], 0.0, 1.0)
        return np.column_stack([np.round(255 * rgb), np.full(len(rgb), 255)]).astype(np.uint8)

    def images(self, points: list[NDArray[np.float64]]) -> list[NDArray[np.uint8]]:
        """One (pixels, pixels, 3) uint8 tile per (n, 3) file-space point set, in order.

        Tiles are drawn side by side into one image per :data:`BATCH` (each copy of the head
        moved across the view, cut to the triangles near its frame, with a gutter between
        frames that takes what overhangs), then cut apart: the same pictures as one render
        per tile, for a fraction of the framebuffer reads.
        """
        import pyrender

        cols, rows = self.BATCH
        step_px = int(round(self.pixels * self.MARGIN))  # frame centre to frame centre, pixels ...
        step = step_px * 2.0 * self.half / self.pixels  # ... and file units: every tile on the same pixel grid
        out = []
        for start in range(0, len(points), cols * rows):
            chunk = points[start:start + cols * rows]
            n_rows = (len(chunk) + cols - 1) // cols
            n_cols = min(cols, len(chunk))
            width, height = n_cols * step_px, n_rows * step_px
            positions, colours, indices, base = [], [], [], 0
            for k, pts in enumerate(chunk):
                pts = np.asarray(pts, dtype=np.float64)
                rel = (pts - self.centre) @ self.axes.T
                inside = (np.abs(rel) <= self.MARGIN * self.half).all(axis=1)
                tris = self.faces[inside[self.faces].all(axis=1)]
                used = np.unique(tris)
                remap = np.full(len(pts), -1, dtype=np.int64)
                remap[used] = np.arange(len(used))
                r, c = divmod(k, cols)
                # tile (r, c)'s frame centre, relative to the image centre
                shift = ((c - (n_cols - 1) / 2.0) * step) * self.axes[0] - ((r - (n_rows - 1) / 2.0) * step) * self.axes[1]
                positions.append(pts[used] + shift)
                colours.append(self.shade(vertex_normals(pts, self.faces)[used]))
                indices.append(remap[tris] + base)
                base += len(used)
            primitive = pyrender.Primitive(positions=np.concatenate(positions).astype(np.float32),
                                           color_0=np.concatenate(colours),
                                           indices=np.concatenate(indices).astype(np.uint32))
            if self.node is not None:
                self.scene.remove_node(self.node)
            self.node = self.scene.add(pyrender.Mesh([primitive]))
            self.camera.xmag = 0.5 * step * n_cols
            self.camera.ymag = 0.5 * step * n_rows
            color, _ = self.renderer(width, height).render(self.scene, flags=pyrender.RenderFlags.FLAT)
            inset = (step_px - self.pixels) // 2
            for k in range(len(chunk)):
                r, c = divmod(k, cols)
                y0, x0 = r * step_px + inset, c * step_px + inset
                out.append(np.ascontiguousarray(color[y0:y0 + self.pixels, x0:x0 + self.pixels, :3]))
        return out


def _sheet(camera: FaceCamera, tiles: list[tuple[str, NDArray, str]], columns: int, label_h: int, font_size: int):
    from PIL import Image, ImageDraw, ImageFont

    tile = camera.pixels
    columns = max(1, min(columns, len(tiles)))
    rows = (len(tiles) + columns - 1) // columns
    sheet = Image.new("RGB", (columns * tile, rows * (tile + label_h)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=font_size)
    except TypeError:  # Pillow < 10.1 has one size
        font = ImageFont.load_default()
    images = camera.images([points for _, points, _ in tiles])
    for k, ((name, _, note), image) in enumerate(zip(tiles, images)):
        r, c = divmod(k, columns)
        x0, y0 = c * tile, r * (tile + label_h)
        sheet.paste(Image.fromarray(image), (x0, y0))
        draw.text((x0 + 4, y0 + tile + 2), name, fill=(0, 0, 0), font=font)
        if note:
            draw.text((x0 + 4, y0 + tile + 2 + font_size + 1), note, fill=(160, 40, 40), font=font)
    return np.asarray(sheet)


def _neutral_camera(vertices: NDArray, faces: NDArray, centre: NDArray, up: NDArray, forward: NDArray,
                    face_size: float, frame_points: NDArray | None, tile: int) -> tuple[NDArray[np.float64], FaceCamera]:
    """The rest vertices (n, 3) float64 and the camera of a sheet's ``tile``-pixel tiles (the parameters of
    :func:`render_contact_sheet`)."""
    v = np.asarray(vertices, dtype=np.float64)
    return v, FaceCamera(v, faces, centre=centre, up=up, forward=forward, face_size=face_size,
                         frame_points=frame_points, pixels=tile)


def render_contact_sheet(
    vertices: NDArray,
    faces: NDArray,
    shapes: dict[str, NDArray],
    *,
    centre: NDArray,
    up: NDArray,
    forward: NDArray,
    face_size: float,
    frame_points: NDArray | None = None,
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
        Face size, file units (frames the tiles when ``frame_points`` is not given).
    frame_points : (k, 3) float, optional
        Points every tile shows (the 37 landmarks): see :class:`FaceCamera`.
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
    v, camera = _neutral_camera(vertices, faces, centre, up, forward, face_size, frame_points, tile)
    tiles = [("neutral", v, "")]
    for name, delta in shapes.items():
        pts = v + np.asarray(delta, dtype=np.float64)
        base = (over or {}).get(name)
        if base in shapes:
            pts = pts + np.asarray(shapes[base], dtype=np.float64)
        note = "; ".join(t for t in ((labels or {}).get(name, ""), f"over {base}" if base in shapes else "") if t)
        tiles.append((name, pts, note))
    return _sheet(camera, tiles, columns, label_h=28, font_size=11)


def render_hero_sheet(
    vertices: NDArray,
    faces: NDArray,
    shapes: dict[str, NDArray],
    *,
    centre: NDArray,
    up: NDArray,
    forward: NDArray,
    face_size: float,
    frame_points: NDArray | None = None,
    tile: int = 512,
    columns: int = 4,
) -> NDArray[np.uint8]:
    """The hero sheet: the neutral head and :data:`HERO` (both sides together where a shape has two),
    large; returns (h, w, 3) uint8. A hero tile whose shapes are not all in ``shapes`` is left out.

    Parameters are those of :func:`render_contact_sheet`.
    """
    v, camera = _neutral_camera(vertices, faces, centre, up, forward, face_size, frame_points, tile)
    tiles = [("neutral", v, "")]
    for title, parts in HERO:
        if all(p in shapes for p in parts):
            tiles.append((title, v + sum(np.asarray(shapes[p], dtype=np.float64) for p in parts),
                          " + ".join(parts) if len(parts) > 1 else ""))
    return _sheet(camera, tiles, columns, label_h=44, font_size=20)
