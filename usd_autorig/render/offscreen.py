"""
offscreen.py
------------

Offscreen orthographic renders of a head for the 2D face detector.

pyrender draws without a display: EGL by default, OSMesa when asked
(``platform="osmesa"`` or ``PYOPENGL_PLATFORM=osmesa``) or when no EGL library
is installed. What is drawn depends on what the head carries, per mesh:

* a texture with detail: the texture under uniform light (unlit), as in Gao et al. 2010;
* a texture with little detail (measured: :func:`texture_contrast`): the
  texture times the shading below, so the face's relief shows through;
* vertex colours: the colours, unlit;
* neither (or a texture or colours too uniform to show features, e.g. a
  uniform skin colour, a default 2 x 2 grey, an all-grey scan): grey Lambert
  shading from a light at the camera, darkened in creases by a cavity term
  (the mesh's discrete mean curvature), which gives a 2D detector eyes, lips
  and nostrils to see on a plain grey mesh.

Views are orthographic, so a pixel maps to a ray parallel to the view
direction: :meth:`View.rays` gives the rays, :meth:`View.project` the inverse.
"""

from __future__ import annotations

import atexit
import ctypes
import logging
import os
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import StageError
from usd_autorig.head import Head

__all__ = ["Render", "Scene", "View", "gl_platform", "look_at", "render", "shading_mode", "texture_contrast"]

log = logging.getLogger(__name__)

_GL_LOCK = threading.RLock()
_RENDERER = None  # the one pyrender.OffscreenRenderer of the process
_PLATFORM: str | None = None

#: grey albedo of untextured meshes, and the light the Lambert term leaves in shadow
_ALBEDO = 0.78
_AMBIENT = 0.25
#: vertex colours whose luminance varies less than this (std) show nothing unlit: shade them
_FLAT_COLORS = 0.03
#: textures (luminance std where the mesh samples them) under the first show nothing: shaded as if
#: untextured; under the second, too little unlit: drawn with shading on top (a photographed skin
#: texture measures 0.066 on the Lee Perry-Smith scan; a uniform colour 0)
_FLAT_TEXTURE, _WEAK_TEXTURE = 0.02, 0.045
#: modes whose look depends on the view (rebuilt for every render)
_LIT = ("shaded", "texture+shading")
#: background colour: a neutral mid-dark grey the detector does not mistake for skin
_BACKGROUND = (0.12, 0.12, 0.12, 1.0)


def _loadable(*sonames: str) -> bool:
    """Whether one of these shared libraries loads (``dlopen`` searches the linker cache itself;
    ``ctypes.util.find_library`` would spawn ldconfig, gcc and ld to find it)."""
    for name in sonames:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


def _no_shader_cache() -> None:
    """No shader cache written under the user's home: Mesa's and NVIDIA's disk caches are off
    unless the user names a cache folder (``MESA_SHADER_CACHE_DIR``, ``__GL_SHADER_DISK_CACHE_PATH``)."""
    if "MESA_SHADER_CACHE_DIR" not in os.environ:
        os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
    if "__GL_SHADER_DISK_CACHE_PATH" not in os.environ:
        os.environ.setdefault("__GL_SHADER_DISK_CACHE", "0")


def gl_platform(platform: str | None = None) -> str:
    """Choose the OpenGL platform for pyrender, once per process.

    Parameters
    ----------
    platform : {"egl", "osmesa"}, optional
        Asked-for platform. Default: ``PYOPENGL_PLATFORM`` if set, else EGL
        when ``libEGL`` is installed, else OSMesa.

    Returns
    -------
    str
        The platform in use. PyOpenGL binds its platform when first imported,
        so asking for another one afterwards raises :class:`StageError`.
    """
    global _PLATFORM
    if platform is not None and platform not in ("egl", "osmesa"):
        raise ValueError(f"platform must be 'egl' or 'osmesa', not {platform!r}")
    with _GL_LOCK:
        if _PLATFORM is None:
            chosen = platform or os.environ.get("PYOPENGL_PLATFORM")
            if not chosen:
                chosen = "egl" if _loadable("libEGL.so.1", "libEGL.so") else "osmesa"
            if chosen == "osmesa" and not _loadable("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"):
                raise StageError("OSMesa rendering asked for, but libOSMesa is not installed (apt-get install libosmesa6)")
            os.environ["PYOPENGL_PLATFORM"] = chosen
            _no_shader_cache()
            _PLATFORM = chosen
        elif platform is not None and platform != _PLATFORM:
            raise StageError(f"OpenGL already runs on {_PLATFORM}; cannot switch to {platform} in this process")
        return _PLATFORM


def look_at(direction: NDArray[np.float64], up: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """An orthonormal (direction, up) pair: ``up`` made orthogonal to ``direction``.

    Parameters
    ----------
    direction : (3,) float
        From the subject toward the camera.
    up : (3,) float
        Wanted image up; replaced by the most orthogonal axis when parallel.
    """
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    u = np.asarray(up, dtype=np.float64) - d * float(np.dot(up, d))
    if np.linalg.norm(u) < 1e-6:
        axis = np.eye(3)[int(np.argmin(np.abs(d)))]
        u = axis - d * float(np.dot(axis, d))
    return d, u / np.linalg.norm(u)


@dataclass(frozen=True, slots=True)
class View:
    """An orthographic camera in file space.

    Attributes
    ----------
    direction : (3,) float64
        Unit vector from the subject toward the camera (for a frontal view,
        the face's outward normal); the camera looks along ``-direction``.
    up : (3,) float64
        Unit image-up vector, orthogonal to ``direction``.
    center : (3,) float64
        The file-space point at the image centre.
    half_size : float
        Half the side of the (square) image, in file units.
    pixels : int
        Image side in pixels.
    depth : float
        Distance from ``center`` to the camera plane along ``direction``, in
        file units (rays start there).
    """

    direction: NDArray[np.float64]
    up: NDArray[np.float64]
    center: NDArray[np.float64]
    half_size: float
    pixels: int
    depth: float

    @property
    def right(self) -> NDArray[np.float64]:
        """(3,) image-right unit vector: ``up x direction``."""
        return np.cross(self.up, self.direction)

    @property
    def basis(self) -> NDArray[np.float64]:
        """(3, 3) rows right, up, direction: file -> camera axes."""
        return np.stack([self.right, self.up, self.direction])

    def pose(self) -> NDArray[np.float64]:
        """(4, 4) camera -> file matrix (OpenGL camera: looking along its -z)."""
        pose = np.eye(4)
        pose[:3, :3] = self.basis.T
        pose[:3, 3] = self.center + self.direction * self.depth
        return pose

    def project(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """File-space points to pixels.

        Parameters
        ----------
        points : (n, 3) float
            File space.

        Returns
        -------
        (n, 3) float64
            Pixel x (right), pixel y (down), and height along ``direction``
            above ``center`` (file units; larger is nearer the camera).
        """
        rel = (np.asarray(points, dtype=np.float64) - self.center) @ self.basis.T
        scale = self.pixels / (2.0 * self.half_size)
        x = rel[:, 0] * scale + self.pixels / 2.0
        y = self.pixels / 2.0 - rel[:, 1] * scale
        return np.column_stack([x, y, rel[:, 2]])

    def rays(self, pixels: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rays through pixel positions, from the camera plane into the scene.

        Parameters
        ----------
        pixels : (n, 2) float
            Pixel x (right), y (down).

        Returns
        -------
        origins, directions : (n, 3) float64
            File space; directions are all ``-direction``.
        """
        px = np.asarray(pixels, dtype=np.float64)
        scale = 2.0 * self.half_size / self.pixels
        a = (px[:, 0] - self.pixels / 2.0) * scale
        b = (self.pixels / 2.0 - px[:, 1]) * scale
        origins = self.center + np.outer(a, self.right) + np.outer(b, self.up) + self.direction * self.depth
        return origins, np.tile(-self.direction, (len(px), 1))

    def as_dict(self) -> dict:
        return {
            "direction": [float(v) for v in self.direction],
            "up": [float(v) for v in self.up],
            "center": [float(v) for v in self.center],
            "half_size": float(self.half_size),
            "pixels": int(self.pixels),
        }


@dataclass(frozen=True, slots=True, eq=False)
class Render:
    """One rendered image.

    Attributes
    ----------
    view : View
    color : (pixels, pixels, 3) uint8
        RGB, row 0 at the image top.
    mask : (pixels, pixels) bool
        Where the head covers the image.
    """

    view: View
    color: NDArray[np.uint8]
    mask: NDArray[np.bool_]


def texture_contrast(head: Head, mesh_index: int) -> float:
    """Luminance standard deviation (0-1) of a mesh's texture where its triangles sample it.

    Measured at every triangle corner and centre (nearest texel), so a texture
    whose painted detail lies outside the mesh's UV islands counts as flat.
    0 for a mesh without a texture or UVs.
    """
    m = head.meshes[mesh_index]
    if m.texture is None or head.corner_uv is None:
        return 0.0
    ids = np.flatnonzero(head.face_mesh == mesh_index)
    uv = head.corner_uv[ids]
    uv = np.concatenate([uv, uv.mean(axis=1, keepdims=True)], axis=1).reshape(-1, 2)
    uv = uv[np.isfinite(uv).all(axis=1)]
    if len(uv) == 0:
        return 0.0
    image = np.asarray(m.texture)
    h, w = image.shape[:2]
    x = np.clip((np.mod(uv[:, 0], 1.0) * w).astype(np.int64), 0, w - 1)
    y = np.clip(((1.0 - np.mod(uv[:, 1], 1.0)) * h).astype(np.int64), 0, h - 1)
    texels = image[y, x, :3].astype(np.float64) / 255.0
    return float(np.std(texels @ np.array([0.3, 0.59, 0.11])))


def shading_mode(head: Head, mesh_index: int) -> str:
    """How one mesh of ``head`` is drawn: ``"texture"``, ``"texture+shading"``, ``"colors"`` or ``"shaded"``.

    Chosen by measuring what the mesh carries (see the module docstring):
    a texture whose sampled luminance varies less than :data:`_FLAT_TEXTURE`
    (a uniform skin colour, a default grey) is not drawn at all; one under
    :data:`_WEAK_TEXTURE` is drawn with shading on top.
    """
    m = head.meshes[mesh_index]
    if m.texture is not None and head.corner_uv is not None:
        lo, hi = m.face_offset, m.face_offset + int(np.count_nonzero(head.face_mesh == mesh_index))
        if hi > lo and np.isfinite(head.corner_uv[lo:hi]).all():
            contrast = texture_contrast(head, mesh_index)
            if contrast >= _WEAK_TEXTURE:
                return "texture"
            if contrast >= _FLAT_TEXTURE:
                return "texture+shading"
    if m.colors is not None and float(np.std(m.colors[:, :3] @ np.array([0.3, 0.59, 0.11]))) > _FLAT_COLORS:
        return "colors"
    return "shaded"


def _cavity(vertices: NDArray, faces: NDArray, normals: NDArray) -> NDArray[np.float64]:
    """(n,) float64 in [0, 1]: 1 on flat or convex skin, toward 0 in creases.

    The umbrella Laplacian (mean of the neighbours minus the vertex) along the
    normal, relative to the local edge length, is a discrete mean curvature:
    positive in a crease (neighbours in front of the vertex).
    """
    from usd_autorig.geometry.surface import edge_adjacency

    n = len(vertices)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.concatenate([edges, edges[:, ::-1]])
    adj = edge_adjacency(n, faces)
    deg = np.asarray(adj.sum(axis=1)).ravel()
    deg[deg == 0] = 1.0
    mean = (adj @ vertices) / deg[:, None]
    lap = mean - vertices
    e = vertices[edges[:, 0]] - vertices[edges[:, 1]]
    elen = np.bincount(edges[:, 0], weights=np.linalg.norm(e, axis=1), minlength=n) / deg
    elen[elen <= 0] = 1.0
    concave = np.einsum("ij,ij->i", lap, normals) / elen
    return np.clip(1.0 - 1.5 * np.clip(concave, 0.0, None), 0.35, 1.0)


class Scene:
    """A head prepared for rendering (triangle soup per mesh, shading data).

    Parameters
    ----------
    head : Head
    cavity : bool
        Darken creases of untextured meshes (see the module docstring).
    """

    def __init__(self, head: Head, cavity: bool = True):
        import trimesh

        self.head = head
        self.cavity = bool(cavity)
        verts = np.asarray(head.vertices, dtype=np.float64)
        faces = np.asarray(head.faces, dtype=np.int64)
        mesh = trimesh.Trimesh(verts, faces, process=False, validate=False)
        self.vertex_normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
        self.face_normals = np.asarray(mesh.face_normals, dtype=np.float64)
        self.lo = verts.min(axis=0)
        self.hi = verts.max(axis=0)
        self.parts = []  # (mode, face ids, payload)
        for i in range(len(head.meshes)):
            ids = np.flatnonzero(head.face_mesh == i)
            if len(ids) == 0:
                continue
            mode = shading_mode(head, i)
            self.parts.append((mode, ids))
        self._colors = head.colors()
        self._shade = None
        if any(mode in ("shaded", "texture+shading") for mode, _ in self.parts):
            self._shade = _ALBEDO * (_cavity(verts, faces, self.vertex_normals) if self.cavity else np.ones(len(verts)))
        self._static = None  # pyrender meshes that do not depend on the view

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(self.hi - self.lo))

    def _primitive(self, mode: str, ids: NDArray[np.int64], view: View):
        import pyrender

        head = self.head
        corners = head.faces[ids]
        positions = head.vertices[corners].reshape(-1, 3).astype(np.float32)
        material_args = dict(metallicFactor=0.0, roughnessFactor=1.0, doubleSided=True)
        if mode in ("texture", "texture+shading"):
            mesh_index = int(head.face_mesh[ids[0]])
            image = head.meshes[mesh_index].texture
            uv = head.corner_uv[ids].reshape(-1, 2).astype(np.float32)
            texture = pyrender.Texture(source=np.ascontiguousarray(image), source_channels="RGB")
            material = pyrender.MetallicRoughnessMaterial(baseColorTexture=texture, **material_args)
            if mode == "texture":
                return pyrender.Primitive(positions=positions, texcoord_0=uv, material=material)
            # the texture modulated by the shading, through the vertex colours
            rgba = np.ones((len(ids), 3, 4), dtype=np.float32)
            rgba[..., :3] = self._shading(corners, ids, view)[..., None]
            return pyrender.Primitive(positions=positions, texcoord_0=uv, color_0=rgba.reshape(-1, 4),
                                      material=material)
        if mode == "colors":
            colors = self._colors[corners].reshape(-1, 4)
            material = pyrender.MetallicRoughnessMaterial(**material_args)
            return pyrender.Primitive(positions=positions, color_0=colors, material=material)
        rgba = np.ones((len(ids), 3, 4), dtype=np.float32)
        rgba[..., :3] = self._shading(corners, ids, view)[..., None]
        material = pyrender.MetallicRoughnessMaterial(**material_args)
        return pyrender.Primitive(positions=positions, color_0=rgba.reshape(-1, 4), material=material)

    def _shading(self, corners: NDArray[np.int64], ids: NDArray[np.int64], view: View) -> NDArray[np.float64]:
        """(t, 3) grey value at triangle corners: Lambert from a light at the camera, times cavity; back faces dark."""
        lambert = np.clip(self.vertex_normals[corners] @ view.direction, 0.0, 1.0)
        light = _AMBIENT + (1.0 - _AMBIENT) * lambert
        value = self._shade[corners] * light
        value[(self.face_normals[ids] @ view.direction) < 0.0] = 0.08
        return value

    def meshes(self, view: View) -> list:
        """pyrender meshes for one view (unlit parts are built once and kept)."""
        import pyrender

        if self._static is None:
            self._static = [
                pyrender.Mesh([self._primitive(mode, ids, view)]) for mode, ids in self.parts if mode not in _LIT
            ]
        shaded = [pyrender.Mesh([self._primitive(mode, ids, view)]) for mode, ids in self.parts if mode in _LIT]
        return self._static + shaded

    def view_around(self, direction, up, center=None, half_size=None, pixels: int = 512) -> View:
        """A view along ``direction`` framing the whole head (or the given box)."""
        d, u = look_at(direction, up)
        if center is None:
            center = (self.lo + self.hi) / 2.0
        if half_size is None:
            corners = np.array(np.meshgrid(*zip(self.lo, self.hi))).reshape(3, -1).T
            rel = (corners - center) @ np.stack([np.cross(u, d), u]).T
            half_size = 1.05 * float(np.abs(rel).max())
        return View(d, u, np.asarray(center, dtype=np.float64), float(half_size), int(pixels), 1.5 * self.diagonal)


def offscreen_renderer(width: int, height: int | None = None):
    """The process's one ``pyrender.OffscreenRenderer``, resized to ``width`` x ``height``.

    Every module that renders (landmarks, overlays, contact sheets) shares it
    and never deletes it: deleting an EGL renderer terminates the EGL display
    that every other renderer in the process uses.
    """
    global _RENDERER
    height = width if height is None else height
    gl_platform()
    import pyrender

    if _RENDERER is None:
        _RENDERER = pyrender.OffscreenRenderer(width, height)
        # torn down at exit while every module is still there: left to the interpreter's final
        # clean-up, PyOpenGL can print its handler table to stdout, which pipelines read
        atexit.register(_drop_renderer)
    elif (_RENDERER.viewport_width, _RENDERER.viewport_height) != (width, height):
        _RENDERER.viewport_width = width
        _RENDERER.viewport_height = height
    return _RENDERER


def _renderer(pixels: int):
    return offscreen_renderer(pixels, pixels)


def _pyrender_scene(scene: Scene, view: View):
    import pyrender

    pr = pyrender.Scene(bg_color=_BACKGROUND, ambient_light=(1.0, 1.0, 1.0))
    for mesh in scene.meshes(view):
        pr.add(mesh)
    camera = pyrender.OrthographicCamera(
        xmag=view.half_size, ymag=view.half_size, znear=1e-3 * scene.diagonal, zfar=view.depth + 2.0 * scene.diagonal
    )
    pr.add(camera, pose=view.pose())
    return pr


def _drop_renderer() -> None:
    global _RENDERER
    if _RENDERER is not None:
        try:
            _RENDERER.delete()
        except Exception:  # noqa: BLE001 - the context is already gone
            pass
    _RENDERER = None


def render(scene: Scene, view: View) -> Render:
    """Render ``scene`` through ``view``.

    Returns
    -------
    Render
        RGB image and coverage mask, ``view.pixels`` square.
    """
    gl_platform()
    import pyrender

    with _GL_LOCK:
        pr = _pyrender_scene(scene, view)
        try:
            color, depth = _renderer(view.pixels).render(pr, flags=pyrender.RenderFlags.FLAT)
        except Exception:  # noqa: BLE001
            # another OffscreenRenderer of the process may have terminated the shared EGL
            # display under ours: start a fresh context once before giving up
            log.debug("offscreen render failed; retrying with a new GL context", exc_info=True)
            _drop_renderer()
            scene._static = None  # meshes bound to the dead context must be rebuilt
            pr = _pyrender_scene(scene, view)
            try:
                color, depth = _renderer(view.pixels).render(pr, flags=pyrender.RenderFlags.FLAT)
            except Exception as error:  # GL context or driver failures
                _drop_renderer()
                raise StageError(f"offscreen rendering failed ({gl_platform()}): {error}", scene.head.path) from error
    return Render(view, np.ascontiguousarray(color[..., :3]), depth > 0)
