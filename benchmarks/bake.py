"""Bake speed and sizes: a synthetic head of N vertices (two meshes) with 52 sparse ARKit shapes + 6 emotions.

usage: PYTHONPATH=. python benchmarks/bake.py [--vertices 50000] [--quick] [-o OUT.json]

Prints a table: seconds to compute deltas and author the UsdSkel rig, to write
.usda / .usdc, to build the .glb, to validate each; file sizes; blendshape and
morph payloads sparse vs dense (dense = 52 x N x 24 bytes of float32 position
+ normal deltas). ``--quick``: 20,000 vertices. ``-o``: the results in the
schema of ``benchmarks/harness.py``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from harness import Recorder, add_options

import usd_autorig  # noqa: E402,F401
from _synth import _grid, _rotation, _sphere, _texture, bump_shapes, head_stage, make_head  # noqa: E402
from usd_autorig.bake.gltf import bake_gltf  # noqa: E402
from usd_autorig.bake.sizes import dense_delta_bytes, size_report  # noqa: E402
from usd_autorig.bake.usd import bake_usd  # noqa: E402
from usd_autorig.bake.validate import validate  # noqa: E402
from usd_autorig.expressions.shape_names import ARKIT_52, EMOTIONS  # noqa: E402


def synthetic_head(n_vertices: int):
    n_lon = int(np.sqrt(n_vertices * 2))
    n_lat = max(4, n_vertices // n_lon)
    s = _sphere(n_lat, n_lon)
    g = _grid(60, 40)
    xf = np.eye(4)
    xf[:3, :3] = _rotation((1, 2, 0.5), 0.7) @ np.diag([2.0, 0.5, 1.0])
    xf[:3, 3] = (0.3, -0.2, 1.4)
    return make_head([("Skin", *s, np.eye(4), _texture(256, 256)), ("Patch", *g, xf, None)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=None, help="default 50,000 (--quick: 20,000)")
    ap.add_argument("--arkit-only", action="store_true", help="the 52 ARKit shapes without the 6 emotions")
    add_options(ap)
    args = ap.parse_args(argv)
    head = synthetic_head(args.vertices or (20_000 if args.quick else 50_000))
    names = ARKIT_52 if args.arkit_only else ARKIT_52 + EMOTIONS
    # a face-sized bump per shape: radius 8% of the head, like a local expression
    shapes = bump_shapes(head, names, radius=0.08, amplitude=0.05)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t = time.perf_counter()
        stage, paths = head_stage(head)
        rows["stage with meshes (s)"] = time.perf_counter() - t
        t = time.perf_counter()
        usd = bake_usd(stage, head, paths, shapes)
        rows["bake_usd (s)"] = time.perf_counter() - t
        for ext in ("usdc", "usda"):
            t = time.perf_counter()
            stage.GetRootLayer().Export(str(tmp / f"rig.{ext}"))
            rows[f"write .{ext} (s)"] = time.perf_counter() - t
        t = time.perf_counter()
        glb = bake_gltf(head, shapes, tmp / "rig.glb")
        rows["bake_gltf + write (s)"] = time.perf_counter() - t
        for f in ("rig.usdc", "rig.glb"):
            t = time.perf_counter()
            ok = validate(tmp / f).ok
            rows[f"validate {f} (s)"] = time.perf_counter() - t
            rows[f"validate {f} ok"] = ok
        sizes = size_report([tmp / "rig.usdc", tmp / "rig.usda", tmp / "rig.glb"], usd=usd, gltf=glb)
    sizes["files"] = {Path(k).name: v for k, v in sizes["files"].items()}
    out = {
        "vertices": head.n_vertices,
        "shapes": len(names),
        "dense_deltas_bytes_52": dense_delta_bytes(head.n_vertices, 52),
        "dense_deltas_bytes": dense_delta_bytes(head.n_vertices, len(names)),
        "timings": rows,
        "sizes": sizes,
    }
    print(f"head: {head.n_vertices} vertices, {head.n_faces} triangles, {len(names)} shapes")
    for k, v in rows.items():
        print(f"  {k:28s} {v:.3f}" if isinstance(v, float) else f"  {k:28s} {v}")
    for k, v in sizes["files"].items():
        print(f"  {k:28s} {v / 1e6:.2f} MB")
    for key in ("usd", "gltf"):
        s = sizes[key]
        print(f"  {key} deltas sparse/dense       {s['sparse_bytes'] / 1e6:.2f} / {s['dense_bytes'] / 1e6:.2f} MB"
              f" ({100 * s['ratio']:.1f} %)")
    print(f"  dense 52-shape pos+normal     {out['dense_deltas_bytes_52'] / 1e6:.2f} MB")
    rec = Recorder("bake")
    case = f"{head.n_vertices // 1000}k vertices, {len(names)} shapes"
    for k, v in rows.items():
        if isinstance(v, bool):
            rec.add(case, k, v, "1")
        else:
            rec.add(case, k.removesuffix(" (s)"), v, "s")
    for k, v in sizes["files"].items():
        rec.add(case, k, v, "bytes")
    for key in ("usd", "gltf"):
        rec.add(case, f"{key} sparse/dense", sizes[key]["ratio"], "ratio")
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
