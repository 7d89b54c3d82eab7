"""Tests of usd_autorig.render.offscreen: orthographic views, offscreen renders of simple shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import usd_autorig  # noqa: F401
from usd_autorig.head import Head, SourceMesh
from usd_autorig.render.offscreen import Scene, View, gl_platform, look_at, render, shading_mode, texture_contrast


def make_head(vertices, faces, colors=None, texture=None, corner_uv=None, path="shape.obj") -> Head:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    src = SourceMesh("mesh", v, np.full(len(f), 3, np.int32), f.ravel().astype(np.int32), np.eye(4), 0, 0,
                     colors=colors, texture=texture)
    return Head(path, "obj", (src,), v, f, np.zeros(len(f), np.int32), np.arange(len(f), dtype=np.int64),
                corner_uv=corner_uv)


def sphere(radius=1.0, subdivisions=4, colors=None) -> Head:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return make_head(m.vertices, m.faces, colors=colors)


@pytest.fixture(scope="module")
def sphere_scene():
    return Scene(sphere())


def test_platform_is_known():
    assert gl_platform() in ("egl", "osmesa")


unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(st.tuples(unit, unit, unit), st.tuples(unit, unit, unit), st.floats(0.1, 100.0))
def test_project_inverts_rays(direction, point, half):
    if np.linalg.norm(direction) < 1e-3:
        direction = (0.0, 0.0, 1.0)
    d, u = look_at(direction, (0.0, 1.0, 0.0))
    assert abs(np.dot(d, u)) < 1e-9 and np.isclose(np.linalg.norm(u), 1.0)
    view = View(d, u, np.array([0.3, -0.2, 5.0]), float(half), 256, 10.0 * half)
    p = np.array([point]) * half
    px = view.project(p)
    origins, dirs = view.rays(px[:, :2])
    # the point lies on its own ray
    t = (p - origins) @ dirs[0]
    assert np.allclose(origins + dirs * t[:, None], p, atol=1e-9 * half)
    assert np.allclose(dirs, -d)


def test_sphere_silhouette_and_lambert(sphere_scene):
    view = sphere_scene.view_around((0, 0, 1), (0, 1, 0), center=np.zeros(3), half_size=2.0, pixels=256)
    r = render(sphere_scene, view)
    assert r.color.shape == (256, 256, 3) and r.color.dtype == np.uint8
    # the unit sphere covers pi r^2 of the (2 * 2)^2 image
    assert abs(r.mask.mean() - np.pi / 16.0) < 0.01
    # Lambert from the camera: bright at the centre, dark toward the rim, background elsewhere
    centre = r.color[128, 128].astype(int)
    rim = r.color[128, 128 + 60].astype(int)
    corner = r.color[2, 2].astype(int)
    assert centre.mean() > rim.mean() + 40 and rim.mean() > corner.mean()


def test_view_direction_and_up(sphere_scene):
    # an off-centre ball marks where +x and +y go in the image
    import trimesh

    a = trimesh.creation.icosphere(2, radius=0.2)
    a.apply_translation((1.0, 0.0, 0.0))
    b = trimesh.creation.icosphere(2, radius=0.2)
    b.apply_translation((0.0, 1.0, 0.0))
    m = trimesh.util.concatenate([a, b])
    scene = Scene(make_head(m.vertices, m.faces))
    view = scene.view_around((0, 0, 1), (0, 1, 0), center=np.zeros(3), half_size=1.5, pixels=128)
    mask = render(scene, view).mask
    ys, xs = np.nonzero(mask)
    px = view.project(np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    assert mask[int(px[0, 1]), int(px[0, 0])] and mask[int(px[1, 1]), int(px[1, 0])]
    assert px[0, 0] > 64 and px[1, 1] < 64  # +x to the right, +y up
    # from behind (+x looking at -z... camera on -z), +x appears on the left
    back = scene.view_around((0, 0, -1), (0, 1, 0), center=np.zeros(3), half_size=1.5, pixels=128)
    assert back.project(np.array([[1.0, 0, 0]]))[0, 0] < 64


def test_vertex_colors_render_unlit():
    n = len(sphere().vertices)
    colors = np.tile(np.array([[0.9, 0.1, 0.1, 1.0]], dtype=np.float32), (n, 1))
    colors[: n // 2, 1] = 0.6  # some variation, so they are used as they are
    head = sphere(colors=colors)
    assert shading_mode(head, 0) == "colors"
    scene = Scene(head)
    r = render(scene, scene.view_around((0, 0, 1), (0, 1, 0), pixels=128))
    pix = r.color[r.mask].astype(int)
    assert (pix[:, 0] > 200).mean() > 0.95  # red everywhere, no shading falloff


def test_uniform_colors_are_shaded():
    n = len(sphere().vertices)
    head = sphere(colors=np.full((n, 4), 0.6, dtype=np.float32))
    assert shading_mode(head, 0) == "shaded"


def test_texture_orientation():
    # a square facing +Z whose texture is red on top (v = 1) and blue at the bottom
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    image = np.zeros((8, 8, 3), dtype=np.uint8)
    image[:4] = (255, 0, 0)  # row 0 is the image top
    image[4:] = (0, 0, 255)
    head = make_head(v, f, texture=image, corner_uv=uv[f])
    assert shading_mode(head, 0) == "texture"
    scene = Scene(head)
    r = render(scene, scene.view_around((0, 0, 1), (0, 1, 0), center=np.zeros(3), half_size=1.2, pixels=64))
    top, bottom = r.color[16, 32].astype(int), r.color[48, 32].astype(int)
    assert top[0] > 200 and top[2] < 60
    assert bottom[2] > 200 and bottom[0] < 60


def _sphere_camera(pixels=64):
    import trimesh

    from usd_autorig.render.contact_sheet import FaceCamera

    sphere = trimesh.creation.icosphere(subdivisions=3)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    cam = FaceCamera(v, f, centre=np.zeros(3), up=np.array([0.0, 1.0, 0.0]), forward=np.array([0.0, 0.0, 1.0]),
                     face_size=1.0, pixels=pixels)
    return v, f, cam


def test_tiles_drawn_together_are_the_tiles_drawn_alone():
    """Batching tiles into one image (each head moved across the view, a gutter between them)
    gives the same pictures as one render per tile: nothing bleeds from a neighbour."""
    v, _, cam = _sphere_camera()
    rng = np.random.default_rng(0)
    sets = [v + 0.15 * rng.standard_normal(3) * (v[:, 2:3] > 0.3) for _ in range(7)]
    together = cam.images(sets)
    alone = [cam.images([s])[0] for s in sets]
    assert len(together) == 7
    for a, b in zip(together, alone):
        assert a.shape == (64, 64, 3)
        # the same picture up to float32 rounding of the moved copy (a level or two on a pixel
        # or so at the silhouette); anything bled from a neighbour would be a block of skin
        assert np.abs(a.astype(int) - b.astype(int)).max() <= 2
    assert not np.array_equal(together[0], together[1])  # the shapes differ, so do their pictures


def test_the_frame_shows_the_frame_points():
    """With frame points given, the tile is framed on them: points on a small patch of a large
    sphere fill the tile (no background left), without them the whole sphere shows."""
    import trimesh

    from usd_autorig.render.contact_sheet import FaceCamera

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    patch = v[(v[:, 2] > 9.5)]
    kw = dict(centre=np.array([0.0, 0.0, 10.0]), up=np.array([0.0, 1.0, 0.0]), forward=np.array([0.0, 0.0, 1.0]),
              face_size=10.0, pixels=64)
    framed = FaceCamera(v, f, frame_points=patch, **kw).images([v])[0]
    whole = FaceCamera(v, f, **kw).images([v])[0]
    background = (framed == 255).all(axis=2).mean(), (whole == 255).all(axis=2).mean()
    assert background[0] == 0.0 and background[1] > 0.1


def test_hero_sheet_sums_both_sides():
    """The hero sheet's eyeBlink tile is eyeBlinkLeft + eyeBlinkRight together; tiles whose shapes
    are missing are left out."""
    from usd_autorig.render.contact_sheet import render_hero_sheet

    v, f, cam = _sphere_camera()
    left = np.where(v[:, 0:1] > 0.3, [0.0, 0.0, 0.3], 0.0)
    right = np.where(v[:, 0:1] < -0.3, [0.0, 0.0, 0.3], 0.0)
    kw = dict(centre=np.zeros(3), up=np.array([0.0, 1.0, 0.0]), forward=np.array([0.0, 0.0, 1.0]), face_size=1.0,
              tile=64, columns=4)
    sheet = render_hero_sheet(v, f, {"eyeBlinkLeft": left, "eyeBlinkRight": right, "jawOpen": left}, **kw)
    label = 44
    assert sheet.shape == (64 + label, 3 * 64, 3)  # neutral, jawOpen, eyeBlink
    blink = sheet[:64, 2 * 64:3 * 64]
    assert np.abs(blink.astype(int) - cam.images([v + left + right])[0].astype(int)).max() <= 2


def _textured_sphere(image):
    import trimesh

    m = trimesh.creation.uv_sphere(radius=1.0, count=[24, 24])
    v = np.asarray(m.vertices)
    uv = np.column_stack([np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi) + 0.5, v[:, 1] * 0.5 + 0.5])
    f = np.asarray(m.faces)
    return make_head(v, f, texture=image, corner_uv=uv[f])


@pytest.mark.parametrize("image", [np.full((16, 16, 3), (224, 180, 160), np.uint8),  # a uniform skin colour
                                   np.full((2, 2, 3), 128, np.uint8)],  # trimesh's default grey
                         ids=["skin", "grey2x2"])
def test_flat_textures_are_shaded_as_untextured(image):
    head = _textured_sphere(image)
    assert texture_contrast(head, 0) < 0.02
    assert shading_mode(head, 0) == "shaded"
    scene = Scene(head)
    r = render(scene, scene.view_around((0, 0, 1), (0, 1, 0), pixels=128))
    # shaded: the rim is darker than the centre, as on an untextured mesh (unlit, it would be one flat colour)
    centre, rim = r.color[64, 64].astype(int).sum(), r.color[64, 10].astype(int).sum()
    assert centre > rim + 60


def test_weak_texture_is_drawn_with_shading_and_detailed_texture_unlit(rng):
    base = np.full((64, 64, 3), 180.0)
    weak = np.clip(base + rng.normal(0.0, 8.0, (64, 64, 1)), 0, 255).astype(np.uint8)
    strong = np.clip(base + rng.normal(0.0, 40.0, (64, 64, 1)), 0, 255).astype(np.uint8)
    head = _textured_sphere(weak)
    assert 0.02 <= texture_contrast(head, 0) < 0.045
    assert shading_mode(head, 0) == "texture+shading"
    scene = Scene(head)
    r = render(scene, scene.view_around((0, 0, 1), (0, 1, 0), pixels=128))
    centre, rim = r.color[60:68, 60:68].astype(int).mean(), r.color[60:68, 8:14].astype(int).mean()
    assert centre > rim + 20  # relief shows through the texture
    assert shading_mode(_textured_sphere(strong), 0) == "texture"


def test_texture_contrast_measures_only_where_the_mesh_samples():
    # detail outside the mesh's UV island does not count
    image = np.full((64, 64, 3), 150, np.uint8)
    image[:, 32:] = np.indices((64, 32)).sum(axis=0)[..., None] % 2 * 255
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0.05, 0.05], [0.45, 0.05], [0.45, 0.95], [0.05, 0.95]])
    assert texture_contrast(make_head(v, f, texture=image, corner_uv=uv[f]), 0) < 1e-9
    assert texture_contrast(make_head(v, f, texture=image, corner_uv=(uv + [0.5, 0])[f]), 0) > 0.3
