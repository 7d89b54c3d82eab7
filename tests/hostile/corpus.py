"""
corpus.py
---------

The hostile-input corpus, generated on the fly (no binary fixtures; huge files are sparse).

Each :class:`Case` builds, under a fresh root, an ``input/`` folder (the file handed to the
command and its siblings), an empty ``out/`` folder for outputs and an ``outside/`` folder of
canary files that the input names but must never be read (each holds :data:`CANARY`). ``make``
returns the command line (``usdautorig`` arguments); ``exit`` is the exit code the command must
return; ``warn`` a text the error or warning output must contain.
"""

from __future__ import annotations

import base64
import io
import json
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "samples" / "meshmonk_face" / "face.ply"

#: the bytes every canary file holds: an output containing them leaked a file from outside
CANARY = b"CANARY-7f3a9c-outside-the-input-folder"


@dataclass(frozen=True)
class Case:
    name: str
    make: Callable[[Path], list[str]]
    exit: int
    warn: str | None = None
    slow: bool = False


# ---------------------------------------------------------------------------
# building blocks
# ---------------------------------------------------------------------------


def _png(color=(200, 150, 120), extra: bytes = b"") -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (8, 8), color).save(buf, format="PNG")
    return buf.getvalue() + extra


def outside(root: Path) -> Path:
    """The canary folder: a material library, a texture, a buffer, a 'passwd' and two layers."""
    out = root / "outside"
    out.mkdir(parents=True, exist_ok=True)
    (out / "secret.mtl").write_bytes(b"# " + CANARY + b"\nnewmtl skin\nmap_Kd secret.png\n")
    (out / "secret.png").write_bytes(_png((1, 2, 3), CANARY))
    (out / "secret.bin").write_bytes(CANARY * 64)
    (out / "passwd").write_bytes(CANARY + b"\nroot:x:0:0:root:/root:/bin/sh\n")
    (out / "sub.usda").write_text(f'#usda 1.0\n(\n    doc = "{CANARY.decode()}"\n)\n'
                                  'def Xform "Extra"\n{\n}\n')
    (out / "ref.usda").write_text(f'#usda 1.0\n(\n    defaultPrim = "R"\n    doc = "{CANARY.decode()}"\n)\n'
                                  'def Xform "R"\n{\n}\n')
    return out


def _grid(n: int = 6):
    """A bumpy (n+1)^2-point grid: points (k, 3), triangles (m, 3)."""
    xs, ys = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1))
    points = np.stack([xs.ravel(), ys.ravel(), 0.2 * np.cos(2 * xs.ravel()) * np.cos(2 * ys.ravel())], axis=1)
    a = (np.arange(n)[None, :] + (n + 1) * np.arange(n)[:, None]).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)])
    return points, tris


def _face():
    """The bundled sample face: points (k, 3), triangles (m, 3)."""
    from usd_autorig.io.load import load

    head = load(SAMPLE)
    return head.vertices, head.faces


def obj_text(points, tris, *, mtllib: str | None = None, uv: bool = False) -> str:
    lines = [f"mtllib {mtllib}", "usemtl skin"] if mtllib else []
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in points]
    if uv:
        span = np.ptp(points[:, :2], axis=0)
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in (points[:, :2] - points[:, :2].min(0)) / span]
        lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in t) for t in tris]
    else:
        lines += ["f " + " ".join(str(i + 1) for i in t) for t in tris]
    return "\n".join(lines) + "\n"


def _obj(root: Path, name="head.obj", mtllib=None, mtl=None, face=False, texture=None) -> Path:
    """An OBJ in input/ (the grid or the sample face), optionally with a material library."""
    folder = root / "input"
    folder.mkdir(parents=True, exist_ok=True)
    points, tris = _face() if face else _grid()
    path = folder / name
    path.write_text(obj_text(points, tris, mtllib=mtllib, uv=mtl is not None or texture is not None))
    if mtl is not None:
        (folder / mtllib).write_text(f"newmtl skin\nKd 1 1 1\nmap_Kd {mtl}\n")
    if texture is not None:
        (folder / texture).write_bytes(_png())
    return path


def _gltf_doc(points, tris, *, buffer_uri: str | None = None, image_uri: str | None = None,
              count: int | None = None) -> dict:
    blob = points.astype("<f4").tobytes() + tris.astype("<u4").tobytes()
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(blob),
                     "uri": buffer_uri or "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 12 * len(points)},
                        {"buffer": 0, "byteOffset": 12 * len(points), "byteLength": 12 * len(tris)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": count or len(points), "type": "VEC3",
                       "min": points.min(0).tolist(), "max": points.max(0).tolist()},
                      {"bufferView": 1, "componentType": 5125, "count": 3 * len(tris), "type": "SCALAR"}],
    }
    if image_uri is not None:
        span = np.ptp(points[:, :2], axis=0)
        uv = ((points[:, :2] - points[:, :2].min(0)) / span).astype("<f4").tobytes()
        doc["buffers"].append({"byteLength": len(uv),
                               "uri": "data:application/octet-stream;base64," + base64.b64encode(uv).decode()})
        doc["bufferViews"].append({"buffer": 1, "byteOffset": 0, "byteLength": len(uv)})
        doc["accessors"].append({"bufferView": 2, "componentType": 5126, "count": len(points), "type": "VEC2"})
        doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = 2
        doc["meshes"][0]["primitives"][0]["material"] = 0
        doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        doc["textures"] = [{"source": 0}]
        doc["images"] = [{"uri": image_uri}]
    return doc


def _gltf(root: Path, **kw) -> Path:
    folder = root / "input"
    folder.mkdir(parents=True, exist_ok=True)
    points, tris = _grid()
    path = folder / "head.gltf"
    path.write_text(json.dumps(_gltf_doc(points, tris, **kw)))
    return path


def usda_text(points, tris, *, sublayer=None, reference=None, asset=None) -> str:
    meta = ['    defaultPrim = "Head"', "    metersPerUnit = 0.01", '    upAxis = "Y"']
    if sublayer:
        meta.append(f"    subLayers = [@{sublayer}@]")
    pts = ", ".join(f"({x:.7g}, {y:.7g}, {z:.7g})" for x, y, z in points)
    body = [
        f"        int[] faceVertexCounts = [{', '.join('3' * 1 for _ in tris)}]",
        f"        int[] faceVertexIndices = [{', '.join(str(int(i)) for i in tris.ravel())}]",
        f"        point3f[] points = [{pts}]",
    ]
    extra = []
    if asset:
        extra.append(f"    asset custom:leak = @{asset}@")
    if reference:
        extra.append(f'    def Xform "Ref" (\n        references = @{reference}@\n    )\n    {{\n    }}')
    return ("#usda 1.0\n(\n" + "\n".join(meta) + "\n)\n\n"
            'def Xform "Head" (\n    kind = "component"\n)\n{\n'
            + "\n".join(extra) + '\n    def Mesh "skin"\n    {\n' + "\n".join(body) + "\n    }\n}\n")


def _usda(root: Path, name="head.usda", face=False, **kw) -> Path:
    folder = root / "input"
    folder.mkdir(parents=True, exist_ok=True)
    points, tris = _face() if face else _grid()
    path = folder / name
    path.write_text(usda_text(points, tris, **kw))
    return path


def _file(root: Path, name: str, data: bytes = b"", sparse: int = 0) -> Path:
    folder = root / "input"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    with open(path, "wb") as handle:
        handle.write(data)
        if sparse:
            handle.truncate(sparse)  # a hole: no disk used
    return path


def _out(root: Path, name: str) -> str:
    return str(root / "out" / name)


# ---------------------------------------------------------------------------
# the cases
# ---------------------------------------------------------------------------


def _c_mtllib_absolute(r):
    return ["info", str(_obj(r, mtllib=str(outside(r) / "secret.mtl")))]


def _c_mtllib_dotdot(r):
    outside(r)
    return ["info", str(_obj(r, mtllib="../outside/secret.mtl"))]


def _c_mtllib_symlink(r):
    o = outside(r)
    path = _obj(r, mtllib="link.mtl")
    os.symlink(o / "secret.mtl", path.parent / "link.mtl")
    return ["info", str(path)]


def _c_mtllib_strict(r):
    return ["info", "--strict", str(_obj(r, mtllib=str(outside(r) / "secret.mtl")))]


def _c_map_kd_absolute(r):
    return ["info", str(_obj(r, mtllib="m.mtl", mtl=str(outside(r) / "secret.png")))]


def _c_map_kd_symlink(r):
    o = outside(r)
    path = _obj(r, mtllib="m.mtl", mtl="link.png")
    os.symlink(o / "secret.png", path.parent / "link.png")
    return ["info", str(path)]


def _c_gltf_image_dotdot(r):
    outside(r)
    return ["info", str(_gltf(r, image_uri="../outside/secret.png"))]


def _c_gltf_buffer_absolute(r):
    return ["info", str(_gltf(r, buffer_uri=str(outside(r) / "secret.bin")))]


def _c_usd_sublayer(r):
    outside(r)
    return ["info", str(_usda(r, sublayer="../outside/sub.usda"))]


def _c_usd_reference(r):
    return ["info", str(_usda(r, reference=str(outside(r) / "ref.usda")))]


def _c_usd_asset(r):
    return ["info", str(_usda(r, asset=str(outside(r) / "passwd")))]


def _c_usd_strict(r):
    outside(r)
    return ["info", "--strict", str(_usda(r, sublayer="../outside/sub.usda"))]


def _c_rig_obj_texture_outside(r):
    outside(r)
    path = _obj(r, mtllib="m.mtl", mtl="../outside/secret.png", face=True)
    return ["rig", str(path), "-o", _out(r, "r.usda"), "--gltf", _out(r, "r.glb"), "--shapes", "jawOpen"]


def _c_rig_usdz_outside(r):
    o = outside(r)
    path = _usda(r, face=True, sublayer="../outside/sub.usda", asset=str(o / "passwd"))
    return ["rig", str(path), "-o", _out(r, "r.usdz"), "--shapes", "jawOpen"]


def _c_rig_output_is_input(r):
    path = _usda(r)
    return ["rig", str(path), "-o", str(path)]


def _c_rig_gltf_is_input(r):
    from meshes import write_glb

    folder = r / "input"
    folder.mkdir(parents=True)
    points, tris = _grid()
    path = write_glb(folder / "head.glb", [(points, tris, np.eye(4))])
    return ["rig", str(path), "-o", _out(r, "r.usda"), "--gltf", str(path)]


def _c_landmarks_json_is_input(r):
    path = _obj(r)
    return ["landmarks", str(path), "-o", str(path)]


def _c_landmarks_usd_is_input(r):
    path = _usda(r)
    return ["landmarks", str(path), "-o", str(path)]


def _c_preview_is_texture(r):
    path = _obj(r, mtllib="m.mtl", mtl="tex.png", texture="tex.png")
    return ["rig", str(path), "-o", _out(r, "r.usda"), "--preview", str(path.parent / "tex.png")]


def _c_two_outputs_one_path(r):
    return ["landmarks", str(_obj(r)), "-o", _out(r, "a.json"), "--overlay", _out(r, "a.json")]


def _c_output_hardlink(r):
    path = _obj(r)
    (r / "out").mkdir(exist_ok=True)
    os.link(path, r / "out" / "h.json")
    return ["landmarks", str(path), "-o", _out(r, "h.json")]


def _c_output_symlink(r):
    path = _obj(r)
    (r / "out").mkdir(exist_ok=True)
    os.symlink(path, r / "out" / "l.json")
    return ["landmarks", str(path), "-o", _out(r, "l.json")]


def _c_gltf_accessor_50m(r):
    return ["info", str(_gltf(r, count=50_000_000))]


def _c_gltf_accessor_2e31(r):
    return ["info", str(_gltf(r, count=2**31))]


def _c_ply_ascii_2e31(r):
    head = (b"ply\nformat ascii 1.0\nelement vertex 2147483648\nproperty float x\nproperty float y\n"
            b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
    return ["info", str(_file(r, "big.ply", head + b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"))]


def _c_ply_binary_overrun(r):
    head = (b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000\nproperty float x\nproperty float y\n"
            b"property float z\nelement face 10\nproperty list uchar int vertex_indices\nend_header\n")
    return ["info", str(_file(r, "short.ply", head + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)))]


def _c_sparse_ply(r):
    head = (b"ply\nformat binary_little_endian 1.0\nelement vertex 8000000000\nproperty float x\nproperty float y\n"
            b"property float z\nend_header\n")
    return ["info", str(_file(r, "huge.ply", head, sparse=100 << 30))]


def _c_sparse_obj(r):
    return ["info", str(_file(r, "huge.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", sparse=100 << 30))]


def _c_max_triangles(r):
    return ["info", "--max-triangles", "10", str(_obj(r))]


def _c_coincident(r):
    return ["info", str(_file(r, "dot.obj", b"v 1 1 1\nv 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\nf 1 3 4\n"))]


def _c_collinear(r):
    return ["info", str(_file(r, "line.obj", b"v 0 0 0\nv 1 1 1\nv 2 2 2\nv 3 3 3\nf 1 2 3\nf 2 3 4\n"))]


def _c_zero_area(r):
    return ["info", str(_file(r, "flat.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nf 2 2 3\n"))]


def _c_soup(r):
    points, tris = _grid()
    soup = points[tris].reshape(-1, 3)
    return ["landmarks", str(_file(r, "soup.obj", obj_text(soup, np.arange(len(soup)).reshape(-1, 3)).encode())),
            "-o", _out(r, "l.json")]


def _c_empty(r):
    return ["info", str(_file(r, "empty.obj"))]


def _c_truncated_glb(r):
    from meshes import write_glb

    folder = r / "input"
    folder.mkdir(parents=True)
    points, tris = _grid()
    path = write_glb(folder / "cut.glb", [(points, tris, np.eye(4))])
    path.write_bytes(path.read_bytes()[:200])
    return ["info", str(path)]


def _c_mislabelled(r):
    return ["info", str(_file(r, "image.ply", _png()))]


def _c_usd_garbage(r):
    return ["info", str(_file(r, "junk.usda", b"#usda 1.0\n(\n" + b"\xff\xfe garbage {{{ " * 400))]


def _c_long_garbage_line(r):
    return ["info", str(_file(r, "junk.obj", b"v 0 0 0\nv " + b"x" * 100_000 + b" 1 2\nf 1 2 3\n"))]


def _c_torus(r):
    import trimesh

    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=96, minor_sections=48)
    path = _file(r, "torus.obj", obj_text(np.asarray(torus.vertices), np.asarray(torus.faces)).encode())
    return ["landmarks", str(path), "-o", _out(r, "l.json")]


def _c_sphere(r):
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=5)
    path = _file(r, "sphere.obj", obj_text(np.asarray(sphere.vertices), np.asarray(sphere.faces)).encode())
    return ["landmarks", str(path), "-o", _out(r, "l.json")]


def _c_cube(r):
    import trimesh

    cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).subdivide().subdivide().subdivide()
    path = _file(r, "cube.obj", obj_text(np.asarray(cube.vertices), np.asarray(cube.faces)).encode())
    return ["landmarks", str(path), "-o", _out(r, "l.json")]


def _c_face_picture(r):
    """A flat plane whose texture is a frontal picture of the sample face (a poster, a photo card)."""
    from PIL import Image

    from usd_autorig.io.load import load
    from usd_autorig.render.offscreen import Scene, render

    scene = Scene(load(SAMPLE))
    picture = render(scene, scene.view_around(np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), pixels=512)).color
    folder = r / "input"
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(picture)).save(folder / "face.png")
    xs, ys = np.meshgrid(np.linspace(-1, 1, 25), np.linspace(-1, 1, 25))
    points = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    a = (np.arange(24)[None, :] + 25 * np.arange(24)[:, None]).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + 26], 1), np.stack([a, a + 26, a + 25], 1)])
    (folder / "poster.mtl").write_text("newmtl skin\nKd 1 1 1\nmap_Kd face.png\n")
    path = folder / "poster.obj"
    path.write_text(obj_text(points, tris, mtllib="poster.mtl", uv=True))
    return ["landmarks", str(path), "-o", _out(r, "l.json")]


def _turned_face(r, name: str, matrix, flip: bool):
    points, tris = _face()
    centre = (points.min(axis=0) + points.max(axis=0)) / 2.0
    turned = (np.asarray(points) - centre) @ np.asarray(matrix, dtype=np.float64).T + centre
    tris = np.asarray(tris)[:, ::-1] if flip else tris  # a mirror keeps the skin's outside out
    path = _file(r, name, obj_text(turned, tris).encode())
    return ["landmarks", str(path), "-o", _out(r, "l.json")]


def _c_upside_down(r):
    return _turned_face(r, "upside_down.obj", np.diag([-1.0, -1.0, 1.0]), False)


def _c_mirrored(r):
    return _turned_face(r, "mirrored.obj", np.diag([-1.0, 1.0, 1.0]), True)


CASES = [
    Case("obj mtllib absolute path outside", _c_mtllib_absolute, 0, "outside the input's folder"),
    Case("obj mtllib ../ outside", _c_mtllib_dotdot, 0, "outside the input's folder"),
    Case("obj mtllib symlink to outside", _c_mtllib_symlink, 0, "outside the input's folder"),
    Case("obj mtllib outside --strict", _c_mtllib_strict, 2, "--strict"),
    Case("obj map_Kd absolute path outside", _c_map_kd_absolute, 0, "outside the input's folder"),
    Case("obj map_Kd symlink to outside", _c_map_kd_symlink, 0, "outside the input's folder"),
    Case("gltf image URI ../ outside", _c_gltf_image_dotdot, 0, "outside the input's folder"),
    Case("gltf buffer URI absolute outside", _c_gltf_buffer_absolute, 2, "buffer 0"),
    Case("usd sublayer outside", _c_usd_sublayer, 0, "outside the input's folder"),
    Case("usd reference outside", _c_usd_reference, 0, "outside the input's folder"),
    Case("usd asset attribute /etc/passwd-like", _c_usd_asset, 0, "outside the input's folder"),
    Case("usd sublayer outside --strict", _c_usd_strict, 2, "--strict"),
    Case("rig obj, texture outside: not in outputs", _c_rig_obj_texture_outside, 0, "outside", slow=True),
    Case("rig usd -> usdz, foreign files not packed", _c_rig_usdz_outside, 0, "outside", slow=True),
    Case("rig -o the input", _c_rig_output_is_input, 4, "overwrite the input"),
    Case("rig --gltf the input", _c_rig_gltf_is_input, 4, "overwrite the input"),
    Case("landmarks -o the input (OBJ, not an output type)", _c_landmarks_json_is_input, 4, "unsupported output type"),
    Case("landmarks -o the input (USD)", _c_landmarks_usd_is_input, 4, "overwrite the input"),
    Case("rig --preview the input's texture", _c_preview_is_texture, 4, "a file the input reads"),
    Case("two outputs on one path", _c_two_outputs_one_path, 4, "two outputs are one file"),
    Case("output is a hard link of the input", _c_output_hardlink, 4, "overwrite the input"),
    Case("output is a symlink to the input", _c_output_symlink, 4, "overwrite the input"),
    Case("gltf accessor claims 50 M vertices", _c_gltf_accessor_50m, 2, "declares 50000000"),
    Case("gltf accessor claims 2^31 vertices", _c_gltf_accessor_2e31, 2, "declares 2147483648"),
    Case("ply ascii header claims 2^31 vertices", _c_ply_ascii_2e31, 2, "declares 2147483648"),
    Case("ply binary header overruns the body", _c_ply_binary_overrun, 2, "declares 1000000"),
    Case("sparse 100 GB ply", _c_sparse_ply, 2, "--max-triangles"),
    Case("sparse 100 GB obj", _c_sparse_obj, 2, "--max-triangles"),
    Case("--max-triangles 10", _c_max_triangles, 2, "exceed the limit of 10"),
    Case("all points coincident", _c_coincident, 2, "coincide"),
    Case("all points collinear", _c_collinear, 2, "one line"),
    Case("every triangle zero area", _c_zero_area, 2, "zero area"),
    Case("unwelded triangle soup", _c_soup, 2, "soup.obj: is an unwelded triangle soup"),
    Case("empty file", _c_empty, 2, "empty"),
    Case("truncated glb", _c_truncated_glb, 2, "truncated"),
    Case("png named .ply", _c_mislabelled, 2, "PLY"),
    Case("usda garbage (USD parser error)", _c_usd_garbage, 2, "cannot be opened as USD"),
    Case("100 kB garbage line", _c_long_garbage_line, 2, "not numeric"),
    Case("a torus is not a face", _c_torus, 3, "not face-shaped in 3D (landmark rays hitting the skin", slow=True),
    Case("a sphere is not a face", _c_sphere, 3, "not face-shaped in 3D (nose tip", slow=True),
    Case("a cube is not a face", _c_cube, 3, "no face found", slow=True),
    Case("a face picture on a plane is not a face", _c_face_picture, 3, "not face-shaped in 3D", slow=True),
    Case("an upside-down head is a face", _c_upside_down, 0, slow=True),
    Case("a mirrored head is a face", _c_mirrored, 0, slow=True),
]
