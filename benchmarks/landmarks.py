"""
landmarks.py (benchmark)
------------------------

Accuracy, robustness and speed of ``usd_autorig.landmarks.stage.detect_landmarks``.

Accuracy is measured on ICT-FaceKit identities against each sample's 68
Multi-PIE landmark vertices, over the points whose definitions match ours:

=====================  ==========  ===========================================
ours                   Multi-PIE   why they match
=====================  ==========  ===========================================
FP11 / FP12            36 / 45     outer eye corners (exocanthion)
FP09 / FP10            39 / 42     inner eye corners (endocanthion)
FP04                   30          nose tip (pronasale)
FP07 / FP08            48 / 54     outer mouth corners (cheilion)
CP08                   8           chin bottom (menton)
=====================  ==========  ===========================================

These nine make up the "matching" score (the issue's target). Per group we
also report looser correspondences, whose definitions differ by a few mm by
construction: brows FP21/FP22 <-> 21/22 (medial brow ends), FP17/FP18 <->
19/24 (mid-brow); nose FP03 <-> 27 (top of the nasal bridge vs nasion);
mouth FP05/FP06 <-> 51/57 (lip midpoints), FP13/FP14 <-> 50/52 (Cupid's-bow
peaks); jaw CP08 <-> 8 only (Multi-PIE's jaw points follow the 3D jaw line,
ours the frontal silhouette). Multi-PIE's left/right are the subject's, as
ours (36 is the subject's right outer eye corner).

Errors are in % of the ground-truth outer-eye-corner distance and in mm (ICT
is in cm). Perturbed runs (full method only): random rotations (any yaw,
pitch within 30 degrees, roll within 15), unit changes x0.01..x100, Z-up
exports, decimation to 30 % of the triangles, and a clutter scene (the head
beside a sphere, a box and a torus); errors are measured after mapping back.

Usage::

    PYTHONPATH=. python benchmarks/landmarks.py [--heads 10] [--quick] [-o OUT.json]

``--quick``: 2 heads, 1 perturbed, timing at 10k triangles only. ``-o``: the results in the schema
of ``benchmarks/harness.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import Recorder, add_options

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usd_autorig.errors import AutorigError  # noqa: E402
from usd_autorig.landmarks.scheme import GAO37, landmark_index  # noqa: E402
from usd_autorig.landmarks.stage import detect_landmarks

MATCHING = {
    "FP11_eye_outer_corner_right": 36,
    "FP12_eye_outer_corner_left": 45,
    "FP09_eye_inner_corner_right": 39,
    "FP10_eye_inner_corner_left": 42,
    "FP04_nose_tip": 30,
    "FP07_mouth_corner_right": 48,
    "FP08_mouth_corner_left": 54,
    "CP08_menton": 8,
}
LOOSE = {
    "FP21_brow_inner_right": 21,
    "FP22_brow_inner_left": 22,
    "FP17_brow_mid_right": 19,
    "FP18_brow_mid_left": 24,
    "FP03_nasion": 27,
    "FP05_upper_lip_mid": 51,
    "FP06_lower_lip_mid": 57,
    "FP13_upper_lip_peak_right": 50,
    "FP14_upper_lip_peak_left": 52,
}
PAIRS = {**MATCHING, **LOOSE}
GROUP = {n: GAO37[landmark_index(n)].group for n in PAIRS}
GROUP["CP08_menton"] = "jaw"
GROUPS = ("eyes", "brows", "nose", "mouth", "jaw")

VARIANTS = {
    "frontal": dict(refine=False, iterations=1, search=False),
    "refined": dict(refine=True, iterations=1, search=False),
    "full": dict(refine=True, iterations=2, search=True),
}


def shared_data() -> Path:
    for base in (ROOT.parent, ROOT.parents[1]):
        if (base / "shared" / "data").is_dir():
            return base / "shared"
    raise SystemExit("../shared/data not found")


def ict_heads(count: int, workdir: Path) -> list[Path]:
    shared = shared_data()
    public = sorted((shared / "data/heads/ict_facekit/samples_public").glob("ict_id_seed*.obj"))
    paths = public[:count]
    if count > len(public):
        subprocess.run(
            [sys.executable, str(shared / "tools/sample_ict.py"), str(workdir), str(len(public)), str(count - len(public))],
            check=True, capture_output=True,
        )
        paths += sorted(workdir.glob("ict_id_seed*.obj"))[: count - len(public)]
    return paths


def truth(path: Path) -> np.ndarray:
    return np.asarray(json.loads(path.with_suffix(".json").read_text())["landmarks_multipie68_xyz"], dtype=np.float64)


def errors(points: dict[str, np.ndarray], gt: np.ndarray) -> dict[str, float]:
    iod = float(np.linalg.norm(gt[36] - gt[45]))
    return {n: float(np.linalg.norm(points[n] - gt[k]) / iod * 100.0) for n, k in PAIRS.items()}


def moved(head, matrix: np.ndarray, up_axis=None):
    verts = head.vertices @ matrix[:3, :3].T + matrix[:3, 3]
    meshes = tuple(dataclasses.replace(m, transform=matrix @ m.transform) for m in head.meshes)
    return dataclasses.replace(head, vertices=verts, meshes=meshes, up_axis=up_axis)


def rotation(rng) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    yaw, pitch, roll = rng.uniform(-180, 180), rng.uniform(-30, 30), rng.uniform(-15, 15)
    m[:3, :3] = Rotation.from_euler("yxz", [yaw, pitch, roll], degrees=True).as_matrix()
    m[:3, 3] = rng.normal(0, 20, 3)
    return m


def rebuilt(head, vertices, faces, path_suffix):
    """A one-mesh Head over new geometry (decimated, subdivided, cluttered)."""
    from usd_autorig.head import Head, SourceMesh

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    src = SourceMesh("mesh", v, np.full(len(f), 3, np.int32), f.ravel().astype(np.int32), np.eye(4), 0, 0)
    return Head(head.path + path_suffix, "obj", (src,), v, f, np.zeros(len(f), np.int32), np.arange(len(f)))


def clutter(head, rng):
    import trimesh

    size = float(np.linalg.norm(np.ptp(head.vertices, axis=0)))
    c = head.vertices.mean(axis=0)
    parts = [trimesh.Trimesh(head.vertices, head.faces, process=False)]
    sphere = trimesh.creation.icosphere(3, radius=0.35 * size)
    sphere.apply_translation(c + [0.9 * size, 0.0, 0.1 * size])
    box = trimesh.creation.box([0.5 * size] * 3)
    box.apply_translation(c + [-0.9 * size, -0.2 * size, 0.0])
    torus = trimesh.creation.torus(0.3 * size, 0.08 * size)
    torus.apply_translation(c + [0.0, -0.9 * size, 0.3 * size])
    scene = trimesh.util.concatenate(parts + [sphere, box, torus])
    return rebuilt(head, scene.vertices, scene.faces, "#clutter")


def decimated(head, keep: float):
    import trimesh

    mesh = trimesh.Trimesh(head.vertices, head.faces, process=False)
    out = mesh.simplify_quadric_decimation(percent=1.0 - keep)
    return rebuilt(head, out.vertices, out.faces, f"#decimated{keep:.2f}")


def at_triangles(head, target: int):
    import trimesh

    mesh = trimesh.Trimesh(head.vertices, head.faces, process=False)
    while len(mesh.faces) < target:
        mesh = mesh.subdivide()
    if len(mesh.faces) > target * 1.05:
        mesh = mesh.simplify_quadric_decimation(face_count=target)
    return rebuilt(head, mesh.vertices, mesh.faces, f"#{len(mesh.faces)}tri")


def run(head, variant: str):
    t = time.perf_counter()
    lm = detect_landmarks(head, **VARIANTS[variant])
    return lm, time.perf_counter() - t


def summarise(rows: list[dict[str, float]]) -> dict:
    out = {}
    names = list(PAIRS)
    arr = np.array([[r[n] for n in names] for r in rows])
    match = [names.index(n) for n in MATCHING]
    out["matching_mean_pct"] = float(arr[:, match].mean())
    out["matching_worst_head_pct"] = float(arr[:, match].mean(axis=1).max())
    out["matching_worst_point_pct"] = float(arr[:, match].max())
    for g in GROUPS:
        cols = [i for i, n in enumerate(names) if GROUP[n] == g]
        out[f"{g}_pct"] = float(arr[:, cols].mean())
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--heads", type=int, default=10, help="ICT identities (the 10 public samples, then generated seeds)")
    ap.add_argument("--perturbed", type=int, default=None, help="heads used for perturbed inputs (default: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-timing", action="store_true")
    add_options(ap)
    args = ap.parse_args(argv)
    if args.quick:
        args.heads, args.perturbed = min(args.heads, 2), 1
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.detect import detector

    rng = np.random.default_rng(args.seed)
    result: dict = {"heads": args.heads, "variants": {}, "perturbed": {}, "timing": {}}
    t = time.perf_counter()
    detector()
    result["timing"]["model_load_s"] = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        paths = ict_heads(args.heads, Path(tmp))
        loaded = [(p, load(p)) for p in paths]
        cm = 10.0  # ICT is in centimetres
        per_point: dict[str, list] = {}
        for variant in VARIANTS:
            rows, secs, fails = [], [], 0
            for p, head in loaded:
                try:
                    lm, s = run(head, variant)
                except AutorigError:
                    fails += 1
                    continue
                rows.append(errors(lm.named, truth(p)))
                secs.append(s)
            summary = summarise(rows) if rows else {}
            iods = [np.linalg.norm(truth(p)[36] - truth(p)[45]) for p, _ in loaded]
            summary["matching_mean_mm"] = summary.get("matching_mean_pct", np.nan) / 100.0 * float(np.mean(iods)) * cm
            summary["failures"] = fails
            summary["seconds_per_head"] = float(np.mean(secs)) if secs else float("nan")
            result["variants"][variant] = summary
            per_point[variant] = {n: float(np.mean([r[n] for r in rows])) for n in PAIRS} if rows else {}
        result["per_point_pct"] = per_point

        sets = {"rotated": [], "units": [], "z_up": [], "decimated_30pct": [], "clutter": []}
        subset = loaded[: args.perturbed] if args.perturbed else loaded
        for p, head in subset:
            gt = truth(p)
            m = rotation(rng)
            sets["rotated"].append((moved(head, m), m, gt))
            s = 10.0 ** rng.uniform(-2, 2)
            ms = np.diag([s, s, s, 1.0])
            sets["units"].append((moved(head, ms), ms, gt))
            mz = np.eye(4)
            mz[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
            sets["z_up"].append((moved(head, mz, up_axis="Z"), mz, gt))
            sets["decimated_30pct"].append((decimated(head, 0.3), np.eye(4), gt))
            sets["clutter"].append((clutter(head, rng), np.eye(4), gt))
        for name, items in sets.items():
            rows, fails = [], 0
            for h, m, gt in items:
                try:
                    lm, _ = run(h, "full")
                except AutorigError:
                    fails += 1
                    continue
                back = (lm.points - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
                rows.append(errors(dict(zip(lm.names, back)), gt))
            summary = summarise(rows) if rows else {}
            summary["failures"] = fails
            summary["count"] = len(items)
            result["perturbed"][name] = summary

        if not args.no_timing:
            head = loaded[0][1]
            for target in (10_000,) if args.quick else (10_000, 50_000, 200_000):
                h = at_triangles(head, target)
                run(h, "full")  # warm
                s = []
                for _ in range(2):
                    lm, sec = run(h, "full")
                    s.append(sec)
                result["timing"][f"{target // 1000}k"] = {"triangles": h.n_faces, "seconds": float(min(s)),
                                                           "steps": lm.seconds}
    print_table(result)
    rec = Recorder("landmarks")
    for group, rows in (("", result["variants"]), ("full/", result["perturbed"])):
        for name, s in rows.items():
            for key, value in s.items():
                unit = ("%" if key.endswith("_pct") else "mm" if key.endswith("_mm") else
                        "s" if key.startswith("seconds") else "count")
                rec.add(group + name, key, value, unit)
    timing = dict(result["timing"])
    rec.add("model", "load", timing.pop("model_load_s"), "s")
    for size, t in timing.items():
        rec.add(f"full {size} ({t['triangles']} triangles)", "seconds", t["seconds"], "s")
    rec.write(args.output)
    return 0


def print_table(r: dict) -> None:
    cols = ["matching_mean_pct", "matching_worst_head_pct"] + [f"{g}_pct" for g in GROUPS]
    head = f"{'variant':<16}" + "".join(f"{c.replace('_pct', '').replace('matching_', 'match ')[:14]:>15}" for c in cols)
    print(f"ICT heads: {r['heads']}   (errors in % of the outer-eye-corner distance)")
    print(head + f"{'mm':>8}{'fail':>6}{'s/head':>8}")
    for name, s in r["variants"].items():
        print(f"{name:<16}" + "".join(f"{s.get(c, float('nan')):>15.2f}" for c in cols)
              + f"{s.get('matching_mean_mm', float('nan')):>8.2f}{s['failures']:>6}{s['seconds_per_head']:>8.2f}")
    for name, s in r["perturbed"].items():
        print(f"{'full/' + name:<16}" + "".join(f"{s.get(c, float('nan')):>15.2f}" for c in cols)
              + f"{'':>8}{str(s['failures']) + '/' + str(s['count']):>6}")
    if r.get("per_point_pct"):
        print("\nper point (% of outer-eye distance):")
        names = list(PAIRS)
        print(f"{'point':<30}" + "".join(f"{v:>10}" for v in r["per_point_pct"]))
        for n in names:
            print(f"{n:<30}" + "".join(f"{r['per_point_pct'][v].get(n, float('nan')):>10.2f}" for v in r["per_point_pct"]))
    t = r["timing"]
    print(f"\nmodel load: {t['model_load_s']:.2f} s")
    for k in ("10k", "50k", "200k"):
        if k in t:
            steps = ", ".join(f"{a} {b:.2f}" for a, b in t[k]["steps"].items() if a != "total")
            print(f"{t[k]['triangles']:>8} triangles: {t[k]['seconds']:.2f} s per head ({steps})")


if __name__ == "__main__":
    raise SystemExit(main())
