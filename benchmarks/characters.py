"""``usdautorig rig`` on whole characters, each beside its head alone: found, rigged, only the head moving.

Characters (made on the fly by ``tests/characters.py``, nothing stored): the MakeHuman base mesh
as shipped (every helper), its body alone, with its eyes (eyeballs, lashes, teeth, tongue), with a
flat skin texture, with a ball and a box beside it; the ICT-FaceKit identity-0 head on a simple
body (capsules) arms down, arms spread, hands raised, lying down in metres, and with a finely meshed
body (86k triangles in all); and each head
alone (the MakeHuman head cut as ``build_mh.py`` cuts it, the ICT head as stored). Each run is a
fresh process, one after the other in this run. Per character: triangles, seconds (end to end,
in the process), face score, views rendered, how the head was found, points below the neck that
any shape moves (from the written USD; must be 0), the physical size (bounding-box diagonal in
metres) of the USD (``metersPerUnit``) and of the glb, and the seconds of its head alone beside
it. Target: a 30k-100k-triangle character within 1.5x the time of its head alone.

    python benchmarks/characters.py [--json OUT.json] [--data ../shared/data] [--quick]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from characters import makehuman_character, obj_polygons, on_body, rotation  # noqa: E402

_RUN = r"""
import json, sys, time
import numpy as np
from usd_autorig.pipeline import rig
src, out, below, tests = sys.argv[1:5]
t = time.perf_counter()
result = rig(src, out + ".usdc", gltf=out + ".glb", preload=True)
total = time.perf_counter() - t
rep = result.report

import trimesh
sys.path.append(tests)
from characters import usd_moved_points
moved, _counts, usd_m = usd_moved_points(out + ".usdc")
below = np.load(below)
glb_m = float(np.linalg.norm(np.ptp(trimesh.load(out + ".glb", force="scene").bounds, axis=0)))
print(json.dumps({"seconds": total, "stages": rep["seconds"], "triangles": rep["head"]["triangles"],
                  "score": rep["detector"]["confidence"], "views": rep["view"]["views_tried"],
                  "method": rep["view"]["method"], "units": rep["units"],
                  "moved_below_neck": len(moved & set(below.tolist())), "moved": len(moved),
                  "usd_m": usd_m, "glb_m": glb_m}))
"""


def _cases(data: Path, tmp: Path, quick: bool) -> list[tuple[str, Path, np.ndarray, str]]:
    """(name, file, points below the neck, name of its head-alone case)."""
    base = data / "heads" / "makehuman" / "base_hm08.obj"
    ict = data / "heads" / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj"
    out = []
    head, _ = makehuman_character(base, tmp / "mh_head.obj", "head")
    out.append(("mh_head", head, np.zeros(0, np.int64), "mh_head"))
    variants = ("eyes",) if quick else ("body", "eyes", "flat", "clutter")
    for v in variants:
        path, below = makehuman_character(base, tmp / f"mh_{v}.obj", v)
        out.append((f"mh_{v}", path, below, "mh_head"))
    if not quick:
        from characters import makehuman_neck, read_obj_groups

        points, _, _ = read_obj_groups(base)
        out.append(("mh_as_shipped", base, np.flatnonzero(points[:, 1] < makehuman_neck(points)), "mh_head"))
    out.append(("ict_head", ict, np.zeros(0, np.int64), "ict_head"))
    points, polys = obj_polygons(ict)
    poses = [("down", 1.0, None, 48)] if quick else [
        ("down", 1.0, None, 48), ("t", 1.0, None, 48), ("up", 1.0, None, 48),
        ("down", 0.01, rotation("x", -90.0), 48), ("down", 1.0, None, 80)]
    for pose, scale, turn, detail in poses:
        name = f"ict_body_{pose}" + ("_lying_m" if turn is not None else "") + ("_dense" if detail > 48 else "")
        path, below = on_body(points, polys, tmp / f"{name}.obj", pose=pose, scale=scale, turn=turn, detail=detail)
        out.append((name, path, below, "ict_head"))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path)
    # ../shared/data from the project root (one more up from a worktree)
    data = next((p / "shared" / "data" for p in (ROOT.parent, ROOT.parent.parent) if (p / "shared" / "data").is_dir()),
                ROOT.parent / "shared" / "data")
    parser.add_argument("--data", type=Path, default=data)
    parser.add_argument("--quick", action="store_true", help="one character of each kind")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, path, below, alone in _cases(args.data, tmp, args.quick):
            np.save(tmp / f"{name}_below.npy", below)
            proc = subprocess.run([sys.executable, "-c", _RUN, str(path), str(tmp / name), str(tmp / f"{name}_below.npy"),
                                   str(ROOT / "tests")], capture_output=True, text=True)
            if proc.returncode != 0:
                tail = " | ".join(proc.stderr.strip().splitlines()[-2:])
                rows.append({"case": name, "alone": alone, "error": f"exit {proc.returncode}: {tail}"})
                continue
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            row.update(case=name, alone=alone, below_neck=int(len(below)))
            rows.append(row)
    alone = {r["case"]: r.get("seconds") for r in rows}
    print(f"{'character':18} {'tris':>7} {'s':>6} {'head s':>7} {'ratio':>6} {'score':>6} {'views':>6} "
          f"{'moved<neck':>10} {'usd m':>7} {'glb m':>7} {'units':>12}  found by")
    for r in rows:
        if "error" in r:
            print(f"{r['case']:18} FAILED: {r['error']}")
            continue
        head_s = alone.get(r["alone"])
        r["head_alone_seconds"] = head_s
        r["ratio"] = None if not head_s else r["seconds"] / head_s
        units = f"{r['units']['name'] or r['units']['meters_per_unit']} ({r['units']['source']})"
        print(f"{r['case']:18} {r['triangles']:>7} {r['seconds']:>6.2f} {head_s or 0:>7.2f} {r['ratio'] or 0:>6.2f} "
              f"{r['score']:>6.3f} {r['views']:>6} {r['moved_below_neck']:>10} {r['usd_m']:>7.3f} {r['glb_m']:>7.3f} "
              f"{units:>12}  {r['method']}")
    if args.json:
        args.json.write_text(json.dumps({"benchmark": "characters", "results": rows}, indent=2) + "\n")
    ok = all("error" not in r and r["moved_below_neck"] == 0 and abs(r["usd_m"] / r["glb_m"] - 1) < 1e-3 for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
