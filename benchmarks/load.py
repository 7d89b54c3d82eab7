"""Load time and peak memory of ``usdautorig info`` on every shared head and on a 2-million-triangle head.

Each measurement runs ``usdautorig info --json`` in a fresh process (so peak memory is the process's
own maximum resident set) and times it; the 2M-triangle head is the ICT-FaceKit neutral subdivided,
written once as OBJ and as binary PLY into a temporary folder.

    python benchmarks/load.py [-o OUT.json] [--data ../shared/data] [--quick]

The bundled sample is measured too. ``--quick``: no 2M-triangle head. ``-o``: the results in the
schema of ``benchmarks/harness.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import Recorder, add_options, shared_data

ROOT = Path(__file__).resolve().parents[1]


def _measure(path: Path) -> dict:
    code = (
        "import resource, sys, time; t = time.perf_counter(); "
        "from usd_autorig.cli import main; rc = main(['-q', 'info', '--json', sys.argv[1]]); "
        "sys.stderr.write(f'{time.perf_counter() - t} {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}\\n'); "
        "sys.exit(rc)"
    )
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{path}: info failed: {proc.stderr}")
    seconds, rss_kb = proc.stderr.strip().splitlines()[-1].split()
    info = json.loads(proc.stdout)
    return {
        "file": str(path),
        "triangles": info["totals"]["triangles"],
        "points": info["totals"]["points"],
        "seconds_in_process": round(float(seconds), 3),
        "seconds_wall": round(wall, 3),
        "peak_rss_mb": round(int(rss_kb) / 1024, 1),
    }


def _big_head(data: Path, folder: Path) -> list[Path]:
    import numpy as np
    import trimesh

    sys.path.insert(0, str(ROOT / "tests"))
    from meshes import write_ply  # noqa: E402

    model = np.load(data / "heads" / "ict_facekit" / "ict_facekit_model.npz")
    quads = model["quads"]
    tris = np.concatenate([quads[quads[:, 3] < 0][:, :3], quads[quads[:, 3] >= 0][:, [0, 1, 2]],
                           quads[quads[:, 3] >= 0][:, [0, 2, 3]]])
    mesh = trimesh.Trimesh(model["neutral"], tris, process=False)
    while len(mesh.faces) < 2_000_000:
        mesh = mesh.subdivide()
    obj = folder / "ict_2m.obj"
    with open(obj, "w") as f:
        np.savetxt(f, mesh.vertices, fmt="v %.6f %.6f %.6f")
        np.savetxt(f, mesh.faces + 1, fmt="f %d %d %d")
    ply = write_ply(folder / "ict_2m.ply", np.asarray(mesh.vertices), np.full(len(mesh.faces), 3),
                    np.asarray(mesh.faces).ravel())
    return [obj, ply]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=shared_data())
    add_options(parser)
    args = parser.parse_args(argv)
    heads = args.data / "heads"
    files = [
        ROOT / "samples" / "meshmonk_face" / "face.ply",
        heads / "lee_perry_smith" / "LeePerrySmith_textured.glb",
        heads / "lee_perry_smith" / "obj" / "LeePerrySmith.obj",
        heads / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj",
        heads / "ict_facekit" / "generic_neutral_mesh.obj",
        heads / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj",
        heads / "meshmonk_template" / "template.ply",
    ]
    rows = [_measure(f) for f in files if f.is_file()]
    if not args.quick and (heads / "ict_facekit" / "ict_facekit_model.npz").is_file():
        with tempfile.TemporaryDirectory() as tmp:
            rows += [_measure(f) for f in _big_head(args.data, Path(tmp))]
    print(f"{'file':48} {'triangles':>10} {'s (load+info)':>14} {'s wall':>8} {'peak MB':>8}")
    for r in rows:
        print(f"{os.path.basename(r['file']):48} {r['triangles']:>10} {r['seconds_in_process']:>14.2f} "
              f"{r['seconds_wall']:>8.2f} {r['peak_rss_mb']:>8.0f}")
    rec = Recorder("load")
    for r in rows:
        case = os.path.basename(r["file"])
        rec.add(case, "load+info in process", r["seconds_in_process"], "s")
        rec.add(case, "wall", r["seconds_wall"], "s")
        rec.add(case, "peak_rss", r["peak_rss_mb"], "MB")
        rec.add(case, "triangles", r["triangles"], "count")
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
