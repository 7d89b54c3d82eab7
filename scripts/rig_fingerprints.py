"""Rig a set of heads and record what came out, to prove a refactor changed no output.

``python scripts/rig_fingerprints.py OUTDIR`` rigs every shared head (and the bundled sample) into
``OUTDIR/<name>/`` and writes ``OUTDIR/fingerprints.json``: the SHA-256 of every USD and glb file.

``python scripts/rig_fingerprints.py --compare BEFORE AFTER`` compares two such folders: files
whose bytes agree are reported as identical; for the others, the USD points, blendshape offsets
and glTF accessors are compared numerically and the largest absolute difference is printed
(a refactor that only changes rounding stays within ``--atol``, 1e-6 by default). Exit 0 when
every file is identical or within tolerance.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# ../shared/data from the project root; a git worktree one level deeper (e.g. wt/<branch>) looks one more up
SHARED = next((p / "shared" / "data" / "heads" for p in (ROOT.parent, ROOT.parent.parent)
               if (p / "shared" / "data").is_dir()), ROOT.parent / "shared" / "data" / "heads")

HEADS = {
    "sample": ROOT / "samples" / "meshmonk_face" / "face.ply",
    "lee_perry_smith": SHARED / "lee_perry_smith" / "LeePerrySmith_textured.glb",
    "lee_perry_smith_obj": SHARED / "lee_perry_smith" / "obj" / "LeePerrySmith.obj",
    "ict0": SHARED / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj",
    "ict3": SHARED / "ict_facekit" / "samples_public" / "ict_id_seed0003.obj",
    "makehuman": SHARED / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj",
    "meshmonk_template": SHARED / "meshmonk_template" / "template.ply",
}


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def rig_all(outdir: Path, names: list[str]) -> dict:
    from usd_autorig.pipeline import rig

    prints: dict[str, dict[str, str]] = {}
    for name in names:
        src = HEADS[name]
        if not src.exists():
            logging.warning("%s: %s is missing, skipped", name, src)
            continue
        out = outdir / name
        out.mkdir(parents=True, exist_ok=True)
        rig(src, out / "rig.usda", gltf=out / "rig.glb")
        prints[name] = {p.name: _sha(p) for p in sorted(out.iterdir()) if p.is_file()}
        logging.info("%s: %s", name, ", ".join(sorted(prints[name])))
    (outdir / "fingerprints.json").write_text(json.dumps(prints, indent=1, sort_keys=True))
    return prints


def _usd_arrays(path: Path) -> dict[str, np.ndarray]:
    from pxr import Usd

    import usd_autorig  # noqa: F401  (schema registered)

    stage = Usd.Stage.Open(str(path))
    arrays = {}
    for prim in stage.Traverse():
        for attr in prim.GetAttributes():
            value = attr.Get()
            if value is None or isinstance(value, (str, bool)):
                continue
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                continue
            arrays[str(attr.GetPath())] = arr
    return arrays


def _glb_arrays(path: Path) -> dict[str, np.ndarray]:
    import pygltflib

    from usd_autorig.bake.gltf import read_accessor

    gltf = pygltflib.GLTF2().load(str(path))
    return {f"accessor{i}": np.asarray(read_accessor(gltf, i), dtype=np.float64) for i in range(len(gltf.accessors))}


def compare(before: Path, after: Path, atol: float) -> int:
    a = json.loads((before / "fingerprints.json").read_text())
    b = json.loads((after / "fingerprints.json").read_text())
    worst_all = 0.0
    bad = 0
    for name in sorted(set(a) | set(b)):
        for fname in sorted(set(a.get(name, {})) | set(b.get(name, {}))):
            ha, hb = a.get(name, {}).get(fname), b.get(name, {}).get(fname)
            if ha == hb:
                print(f"{name}/{fname}: identical")
                continue
            if ha is None or hb is None:
                print(f"{name}/{fname}: only in {'after' if ha is None else 'before'}")
                bad += 1
                continue
            reader = _glb_arrays if fname.endswith(".glb") else _usd_arrays if fname.endswith((".usda", ".usdc")) else None
            if reader is None:
                print(f"{name}/{fname}: differs (not a numeric format)")
                bad += 1
                continue
            xa, xb = reader(before / name / fname), reader(after / name / fname)
            if set(xa) != set(xb):
                print(f"{name}/{fname}: different structure ({len(set(xa) ^ set(xb))} arrays differ)")
                bad += 1
                continue
            worst = 0.0
            for key in xa:
                if xa[key].shape != xb[key].shape:
                    worst = float("inf")
                    break
                if xa[key].size:
                    worst = max(worst, float(np.max(np.abs(xa[key] - xb[key]))))
            worst_all = max(worst_all, worst)
            verdict = "within tolerance" if worst <= atol else "DIFFERS"
            bad += worst > atol
            print(f"{name}/{fname}: bytes differ, largest difference {worst:.3g} ({verdict})")
    print(f"largest difference over all files: {worst_all:.3g}; {bad} file(s) out of tolerance")
    return 1 if bad else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("outdir", nargs="?", type=Path)
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    parser.add_argument("--atol", type=float, default=1e-6)
    parser.add_argument("--heads", default=",".join(HEADS))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.compare:
        return compare(*args.compare, args.atol)
    if args.outdir is None:
        parser.error("give OUTDIR or --compare BEFORE AFTER")
    rig_all(args.outdir, args.heads.split(","))
    return 0


if __name__ == "__main__":
    sys.exit(main())
