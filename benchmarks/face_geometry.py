"""
face_geometry.py (benchmark)
----------------------------

Where the bounds of ``usd_autorig.landmarks.search.FACE_CHECKS`` come from: the 3D measures of
cast landmarks (:func:`~usd_autorig.landmarks.search.face_geometry`) on real heads and on
face-like patterns on shapes that are not faces.

Real heads (every shared source: ICT-FaceKit identities and its full model, MakeHuman heads, the
Lee Perry-Smith scan, the MeshMonk template; each also turned by a random rotation, upside down
about its view axis, and mirrored left to right with its winding kept outward): the measures of
the detected face, per check the least and most value. Non-faces (a torus, a sphere, a cube, a
plane carrying a rendered face as its texture): every candidate the view search confirmed in 2D
and cast onto the mesh, with the checks it passes and the first it fails.

Usage::

    PYTHONPATH=. python benchmarks/face_geometry.py [--quick] [-o OUT.json]

``--quick``: one head per source, no turned copies. ``-o``: the results in the schema of
``benchmarks/harness.py``. A check's bounds are sound when every real head lies inside them with a
margin and every non-face candidate fails at least one.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import re
import sys
import tempfile
from pathlib import Path

import numpy as np
from harness import Recorder, add_options, shared_data

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usd_autorig.errors import NoFaceError  # noqa: E402
from usd_autorig.io.load import load  # noqa: E402
from usd_autorig.landmarks import search  # noqa: E402
from usd_autorig.landmarks.stage import detect_landmarks  # noqa: E402

_MEASURES = re.compile(r"(\w+)=(-?[\d.]+|nan)")


class _Candidates(logging.Handler):
    """Collects the measures every candidate face was checked with (the search's debug line)."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.rows: list[dict[str, float]] = []

    def emit(self, record):
        text = record.getMessage()
        if text.startswith("face geometry:"):
            self.rows.append({k: float(v) for k, v in _MEASURES.findall(text)})


def _obj(path: Path, vertices, faces, uv=None, texture: str | None = None) -> Path:
    lines = []
    if texture:
        path.with_suffix(".mtl").write_text(f"newmtl skin\nKd 1 1 1\nmap_Kd {texture}\n")
        lines += [f"mtllib {path.with_suffix('.mtl').name}", "usemtl skin"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    if uv is not None:
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in uv]
        lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def _rotation(seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=4)
    a, b, c, d = q / np.linalg.norm(q)
    return np.array([[a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
                     [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
                     [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d]])


@contextlib.contextmanager
def checks_off():
    """The search with every 3D check open: what the detector finds on real heads, unfiltered."""
    saved = dict(search.FACE_CHECKS)
    search.FACE_CHECKS.update({k: (-math.inf, math.inf, w) for k, (_, _, w) in saved.items()})
    try:
        yield
    finally:
        search.FACE_CHECKS.update(saved)


def real_heads(data: Path, quick: bool) -> list[tuple[str, Path]]:
    heads = data / "heads"
    ict = sorted((heads / "ict_facekit" / "samples_public").glob("*.obj"))
    mh = sorted((heads / "makehuman" / "samples_public").glob("*.obj"))
    out = [(f"ict/{p.stem}", p) for p in ict[: 1 if quick else 3]]
    out += [(f"makehuman/{p.stem}", p) for p in mh[: 1 if quick else 3]]
    if not quick:
        out.append(("ict/full_model", heads / "ict_facekit" / "generic_neutral_mesh.obj"))
    out.append(("lee_perry_smith", heads / "lee_perry_smith" / "LeePerrySmith_textured.glb"))
    out.append(("meshmonk_template", heads / "meshmonk_template" / "template.ply"))
    out.append(("sample", ROOT / "samples" / "meshmonk_face" / "face.ply"))
    return out


def turned(name: str, path: Path, folder: Path) -> list[tuple[str, Path]]:
    """A head's vertices turned (random rotation, upside down, mirrored), written as untextured OBJ."""
    head = load(path, textures=False)
    v, f = np.asarray(head.vertices, dtype=np.float64), np.asarray(head.faces, dtype=np.int64)
    centre = (v.min(axis=0) + v.max(axis=0)) / 2.0
    out = []
    for kind, matrix, flip in (("rotated", _rotation(len(name)), False),
                               ("upside_down", np.diag([-1.0, -1.0, 1.0]), False),
                               ("mirrored", np.diag([-1.0, 1.0, 1.0]), True)):
        w = (v - centre) @ matrix.T + centre
        faces = f[:, ::-1] if flip else f  # a mirror keeps the skin's outside out
        stem = name.replace("/", "_") + "_" + kind
        out.append((f"{name} {kind}", _obj(folder / f"{stem}.obj", w, faces)))
    return out


def non_faces(folder: Path, picture: Path) -> list[tuple[str, Path]]:
    import trimesh

    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=96, minor_sections=48)
    sphere = trimesh.creation.icosphere(subdivisions=5)
    cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).subdivide().subdivide().subdivide()
    n = 24
    g = np.linspace(-1.0, 1.0, n + 1)
    gx, gy = np.meshgrid(g, g)
    plane_v = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    plane_f = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    plane_uv = (plane_v[:, :2] + 1.0) / 2.0
    return [
        ("torus", _obj(folder / "torus.obj", torus.vertices, torus.faces)),
        ("sphere", _obj(folder / "sphere.obj", sphere.vertices, sphere.faces)),
        ("cube", _obj(folder / "cube.obj", cube.vertices, cube.faces)),
        ("face picture on a plane", _obj(folder / "plane.obj", plane_v, plane_f, plane_uv, picture.name)),
    ]


def face_picture(path: Path, folder: Path) -> Path:
    """A frontal render of a textured head, saved as PNG: the texture of the plane case."""
    from PIL import Image

    from usd_autorig.render.offscreen import Scene, render

    head = load(path)
    scene = Scene(head)
    image = render(scene, scene.view_around(np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), pixels=512)).color
    out = folder / "face_picture.png"
    Image.fromarray(np.ascontiguousarray(image)).save(out)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[1])
    parser.add_argument("--data", type=Path, default=None)
    add_options(parser)
    args = parser.parse_args(argv)
    data = args.data or shared_data()
    rec = Recorder("face_geometry")
    candidates = _Candidates()
    logging.getLogger("usd_autorig.landmarks.search").addHandler(candidates)
    logging.getLogger("usd_autorig.landmarks.search").setLevel(logging.DEBUG)
    checks = list(search.FACE_CHECKS)
    real: dict[str, list[float]] = {k: [] for k in checks}
    print(f"{'head':44s} " + " ".join(f"{k[:10]:>10s}" for k in checks))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        heads = real_heads(data, args.quick)
        if not args.quick:  # turned copies of two heads per source and of the full model
            ict = [h for h in heads if h[0].startswith("ict/ict_id")][:2]
            mh = [h for h in heads if h[0].startswith("makehuman/")][:2]
            rest = [h for h in heads if h[0] in ("ict/full_model", "meshmonk_template")]
            for name, path in ict + mh + rest:
                heads += turned(name, path, folder)
        for name, path in heads:
            try:
                with checks_off():
                    lm = detect_landmarks(load(path))
            except NoFaceError as error:
                print(f"{name:44s} REFUSED: {error}")
                rec.add(name, "refused", 1, "bool")
                continue
            m = search.face_geometry(lm.dense, lm.dense_confidence, lm.view_direction)
            for k in checks:
                real[k].append(m[k])
                rec.add(name, k, round(m[k], 4), "ratio")
            print(f"{name:44s} " + " ".join(f"{m[k]:10.3f}" for k in checks))
        print()
        print(f"{'real heads':44s} " + " ".join(f"{'least':>10s}" for _ in checks))
        print(f"{'':44s} " + " ".join(f"{min(real[k], default=math.nan):10.3f}" for k in checks))
        print(f"{'':44s} " + " ".join(f"{max(real[k], default=math.nan):10.3f}" for k in checks))
        print(f"{'bounds':44s} " + " ".join(f"{search.FACE_CHECKS[k][0]:10.3f}" for k in checks))
        print(f"{'':44s} " + " ".join(f"{search.FACE_CHECKS[k][1]:10.3f}" for k in checks))
        print()
        picture = face_picture(data / "heads" / "lee_perry_smith" / "LeePerrySmith_textured.glb", folder)
        for name, path in non_faces(folder, picture):
            candidates.rows.clear()
            try:
                detect_landmarks(load(path))
                verdict = "ACCEPTED AS A FACE"
            except NoFaceError as error:
                verdict = f"refused: {error}"
            print(f"{name}: {verdict}")
            rec.add(name, "refused", int(verdict.startswith("refused")), "bool")
            for row in candidates.rows:
                failed = [k for k in checks if not search.FACE_CHECKS[k][0] <= row.get(k, math.nan)
                          <= search.FACE_CHECKS[k][1]]
                print(f"  {'candidate':42s} " + " ".join(f"{row.get(k, math.nan):10.3f}" for k in checks)
                      + f"  fails: {', '.join(failed) or 'NONE'}")
    if args.output:
        rec.write(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
