"""``usdautorig rig`` end to end: seconds per stage, peak memory and output sizes.

Runs on the bundled sample, every shared head source (when ``../shared/data`` is there) and on
about 10k, 50k and 200k-triangle versions of the ICT-FaceKit identity 0 head (Loop-subdivided and
decimated with trimesh / fast-simplification when available), plus a 50k version full of slivers
(midpoint subdivision, then decimation) as a badly meshed case, each in a fresh process so the peak
resident memory is that run's own. Target: <= 10 s total for a 50k-triangle head on 2 cores.

    python benchmarks/rig.py [-o OUT.json] [--data ../shared/data] [--quick]

``--quick``: the sample and the shared heads only. ``-o``: the results in the schema of
``benchmarks/harness.py``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from harness import Recorder, add_options, shared_data

ROOT = Path(__file__).resolve().parents[1]

_RUN = r"""
import json, os, resource, sys, time
from usd_autorig.pipeline import rig
src, out = sys.argv[1], sys.argv[2]
t = time.perf_counter()
result = rig(src, out + ".usdc", gltf=out + ".glb", preload=True)
total = time.perf_counter() - t
rep = result.report
print(json.dumps({"seconds": rep["seconds"], "total": total,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "usdc_bytes": os.path.getsize(out + ".usdc"), "glb_bytes": os.path.getsize(out + ".glb"),
                  "triangles": rep["head"]["triangles"], "points": rep["head"]["points"],
                  "shapes": rep["shapes"]["count"], "factor_seconds": rep["simulation"]["factor_seconds"],
                  "solve_seconds": rep["simulation"]["solve_seconds"]}))
"""


def _resized(data: Path, folder: Path, target: int, midpoint: bool = False) -> Path:
    """The ICT identity-0 skin at about ``target`` triangles, as OBJ.

    Loop subdivision (smooth, so the decimation that follows keeps well-shaped triangles:
    0.4 % with an angle under 5 degrees at 50k, as in the original), then quadric decimation.
    ``midpoint``: midpoint subdivision instead, whose flat quadruples the decimation turns into
    slivers (11 % under 5 degrees at 50k): a robustness case for badly meshed input.
    """
    import numpy as np
    import trimesh

    src = data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj"
    mesh = trimesh.load(src, process=False, force="mesh")
    while len(mesh.faces) < target * 0.7:
        mesh = mesh.subdivide() if midpoint else mesh.subdivide_loop(1)
    if len(mesh.faces) > target * 1.3:
        try:
            mesh = mesh.simplify_quadric_decimation(face_count=target)
        except Exception as error:  # no decimation backend: keep the nearest subdivision level
            print(f"note: decimation unavailable ({error}); using {len(mesh.faces)} triangles", file=sys.stderr)
    path = folder / f"ict_{target // 1000}k{'_slivers' if midpoint else ''}.obj"
    with open(path, "w") as f:
        np.savetxt(f, mesh.vertices, fmt="v %.6f %.6f %.6f")
        np.savetxt(f, mesh.faces + 1, fmt="f %d %d %d")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=shared_data())
    add_options(parser)
    args = parser.parse_args(argv)
    heads = args.data / "heads"
    cases = {
        "sample": ROOT / "samples" / "meshmonk_face" / "face.ply",
        "lee_perry_smith": heads / "lee_perry_smith" / "LeePerrySmith_textured.glb",
        "ict_facekit": heads / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj",
        "makehuman": heads / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj",
        "meshmonk_template": heads / "meshmonk_template" / "template.ply",
    }
    cases = {name: path for name, path in cases.items() if path.is_file()}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if not args.quick and (heads / "ict_facekit").is_dir():
            for target in (10_000, 50_000, 200_000):
                cases[f"ict_{target // 1000}k"] = _resized(args.data, tmp, target)
            cases["ict_50k_slivers"] = _resized(args.data, tmp, 50_000, midpoint=True)
        for name, path in cases.items():
            proc = subprocess.run([sys.executable, "-c", _RUN, str(path), str(tmp / name)],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
                rows.append({"case": name, "error": f"exit {proc.returncode}: {tail}"})
                continue
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            row["case"] = name
            rows.append(row)
    stages = ("load", "landmarks", "muscles", "expressions", "bake", "write")
    print(f"{'case':20} {'tris':>8} " + " ".join(f"{s:>11}" for s in stages)
          + f" {'factor':>7} {'solves':>7} {'total s':>8} {'peak MB':>8} {'usdc MB':>8} {'glb MB':>7}")
    for r in rows:
        if "error" in r:
            print(f"{r['case']:20} FAILED: {r['error']}")
            continue
        print(f"{r['case']:20} {r['triangles']:>8} " + " ".join(f"{r['seconds'].get(s, 0):>11.2f}" for s in stages)
              + f" {r['factor_seconds']:>7.2f} {r['solve_seconds']:>7.2f} {r['total']:>8.2f} {r['peak_rss_mb']:>8.0f}"
              + f" {r['usdc_bytes'] / 1e6:>8.2f} {r['glb_bytes'] / 1e6:>7.2f}")
    rec = Recorder("rig")
    for r in rows:
        if "error" in r:
            continue
        for s in stages:
            rec.add(r["case"], s, r["seconds"].get(s), "s")
        for key in ("total", "factor_seconds", "solve_seconds"):
            rec.add(r["case"], key.removesuffix("_seconds"), r[key], "s")
        rec.add(r["case"], "peak_rss", r["peak_rss_mb"], "MB")
        rec.add(r["case"], "usdc_bytes", r["usdc_bytes"], "bytes")
        rec.add(r["case"], "glb_bytes", r["glb_bytes"], "bytes")
        rec.add(r["case"], "shapes", r["shapes"], "count")
    rec.write(args.output)
    return 0 if all("error" not in r for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
