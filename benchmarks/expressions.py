"""Expression library: agreement with ICT-FaceKit's artist shapes, quality on shared heads, speed.

1. **Agreement** on ICT-FaceKit identities outside the fitting set (default
   seeds 1000:1005; the shipped recipes were fitted on seeds from 0-999): per
   ARKit name the relative error ``|ours - theirs| / |theirs|`` over the face
   (ICT vertices 0:9409) and the cosine between the two fields; medians over
   identities, then the median and the worst names.
2. **Quality**: every shared head (Lee Perry-Smith, ICT-FaceKit sample 0,
   MakeHuman sample 0, the MeshMonk template) and the bundled sample through
   the stages of ``usdautorig rig`` (detected landmarks, the default predictor's
   muscles, the fitted skull, every library shape): folded (inverted) triangles
   over all shapes (target 0), skin points pushed inside the skull (target 0),
   left/right asymmetry of mirrored ARKit pairs on the symmetric ICT generic
   neutral, largest displacement / face size.
3. **Speed**: factorisation and solve seconds for every library shape (52 ARKit
   + 6 emotions + one per muscle) on the rigged sample face (14k triangles) and
   its midpoint subdivisions (56k, 225k triangles), with its skull.
4. **Fold repair**: solve seconds and folded triangles for several repair settings, side by
   side on the rigged sample subdivided once.
7. **Mouth** (``--only mouth``, not in the default set): the jawOpen lip gap, folds and creases of
   the mouth shapes on held-out identities, against ICT's artist shapes (``benchmarks/mouth.py``).
6. **Reading** (``--only reading``, not in the default set): does an independent reader, MediaPipe's
   blendshape head, recognise each shape on renders of held-out identities (``benchmarks/reading.py``)?
5. **Factor**: SuperLU against the CHOLMOD Cholesky factor on the solve's matrix, side by side:
   factorisation and 24-right-hand-side solve seconds.
7. **Lids** (``--only lids``, not in the default set): eyeBlink on held-out ICT identities, ours
   and ICT's artist shape side by side per eye: the gap closed at the Multi-PIE lid points and
   along the whole margin, skin points that enter the identity's own eyeball (ICT's sclera,
   fitted by a sphere), also at eyeLookDown + eyeBlink, edges bent by more than 20 degrees and
   folded triangles.

    PYTHONPATH=. python benchmarks/expressions.py [--only agreement,quality,speed,repair,factor,reading,lids,mouth]
        [--seeds 1000:1005] [-o OUT.json] [--quick]

``-o``: the results in the schema of ``benchmarks/harness.py``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from harness import Recorder, add_options

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import trimesh  # noqa: E402

from usd_autorig.cli.seeds import parse_seeds  # noqa: E402
from usd_autorig.expressions.controls import controls_from_multipie68  # noqa: E402
from usd_autorig.expressions.recipes import ARKIT_52, library  # noqa: E402
from usd_autorig.geometry.folds import inverted_triangles  # noqa: E402
from usd_autorig.simulation.model import build_model  # noqa: E402
from usd_autorig.training.calibrate import evaluate, ict_heads  # noqa: E402
from usd_autorig.training.templates import ict_muscles  # noqa: E402

SHARED = ROOT.parent / "shared" / "data"
if not SHARED.is_dir():
    SHARED = Path("/work/shared/data")
NPZ = SHARED / "heads" / "ict_facekit" / "ict_facekit_model.npz"


def agreement(seeds) -> dict:
    heads = ict_heads(str(NPZ), seeds)
    recipes = [r for r in library([m.name for m in heads[0].muscles]) if r.category == "arkit"]
    t0 = time.perf_counter()
    ev = evaluate(heads, recipes)
    per = {n: {"relative_error": float(np.median(v["relative_error"])), "cosine": float(np.median(v["cosine"]))}
           for n, v in ev.items()}
    rel = np.array([p["relative_error"] for p in per.values()])
    cos = np.array([p["cosine"] for p in per.values()])
    worst = sorted(per, key=lambda n: -per[n]["relative_error"])[:8]
    # fraction of the lid gap eyeBlink closes (Multi-PIE lid points), ours and ICT's
    lids = {n: {"ours": float(np.median(ev[n]["lid_closure"])), "ict": float(np.median(ev[n]["reference_lid_closure"])),
                "ours_per_head": [float(x) for x in ev[n]["lid_closure"]],
                "ict_per_head": [float(x) for x in ev[n]["reference_lid_closure"]]}
            for n in ("eyeBlinkLeft", "eyeBlinkRight") if "lid_closure" in ev.get(n, {})}
    return {"seeds": list(seeds), "names": len(per), "median_relative_error": float(np.median(rel)),
            "median_cosine": float(np.median(cos)), "worst": {n: per[n] for n in worst}, "per_name": per,
            "lid_closure": lids, "seconds": time.perf_counter() - t0}


def _sphere(points):
    """Least-squares sphere through (k, 3) points: centre (3,) and radius."""
    a = np.c_[2.0 * points, np.ones(len(points))]
    x = np.linalg.lstsq(a, (points * points).sum(axis=1), rcond=None)[0]
    return x[:3], float(np.sqrt(x[3] + x[:3] @ x[:3]))


def _bent_edges(vertices, faces, displacement, keep) -> int:
    """Edges between two triangles of ``keep`` (m,) bool whose dihedral angle changes by more than 20 degrees."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    t = np.tile(np.arange(len(faces)), 3)
    o = np.lexsort((e[:, 1], e[:, 0]))
    e, t = e[o], t[o]
    same = (e[1:] == e[:-1]).all(axis=1)
    a, b = t[:-1][same], t[1:][same]
    a, b = a[keep[a] & keep[b]], b[keep[a] & keep[b]]

    def normals(v):
        n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)

    def angle(n):
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n[a], n[b]), -1.0, 1.0)))

    return int((np.abs(angle(normals(vertices + displacement)) - angle(normals(vertices))) > 20.0).sum())


def _margin_closure(vertices, margins, displacement) -> float:
    """Median over the upper-margin vertices of the opening (not its corners: a rest gap over 0.3
    of the largest) of the share of their gap to the lower margin's polyline a shape closes."""
    from scipy.spatial import cKDTree

    s = np.linspace(0.0, 1.0, 20)[None, :, None]

    def gaps(v):
        lo = v[margins.lower]
        return cKDTree((lo[:-1, None] * (1 - s) + lo[1:, None] * s).reshape(-1, 3)).query(v[margins.upper])[0]

    rest, now = gaps(vertices), gaps(vertices + displacement)
    inner = rest > 0.3 * rest.max()
    return float(np.median(1.0 - now[inner] / rest[inner]))


#: heads from outside ICT for the lid check: MakeHuman identities (real lids around an opening) and
#: Lee Perry-Smith (a scan whose lids are one fused surface: no opening to close)
LID_HEADS = {**{f"makehuman {k}": f"heads/makehuman/samples_public/mh_head_seed{k:04d}.obj" for k in range(5)},
             "lee_perry_smith": "heads/lee_perry_smith/LeePerrySmith_textured.glb"}


def shared_lids() -> list[dict]:
    """eyeBlink on the heads of :data:`LID_HEADS` rigged as ``usdautorig rig`` does: per eye the gap
    closed along the margin and the folded triangles (no margins: the lids are fused)."""
    rows = []
    for name, rel in LID_HEADS.items():
        v, f, muscles, skull, controls = _rig_inputs(str(SHARED / rel))
        lib = {r.name: r for r in library([m.name for m in muscles])}
        names = ["eyeBlinkRight", "eyeBlinkLeft"]
        model = build_model(v, f, muscles, skull, controls)
        shapes = dict(zip(names, model.solve([lib[n] for n in names])))
        for side, n in enumerate(names):
            m = model.bones.margins[side]
            rows.append({"head": name, "eye": n.removeprefix("eyeBlink"), "separate": m is not None,
                         "closure_margin": None if m is None else _margin_closure(v, m, shapes[n]),
                         "folded": int(model.folded[n])})
    return rows


def lids(seeds) -> list[dict]:
    """eyeBlink per held-out ICT identity and eye, ours and ICT's (see the module docstring, 7)."""
    from usd_autorig.training.calibrate import lid_closure

    data = np.load(NPZ)
    names = list(data["expression_names"])
    # sclera vertices (README: sclera right 23021:23790, left 21451:22220)
    sclera = {"Right": slice(23021, 23791), "Left": slice(21451, 22221)}
    rows = []
    for seed in seeds:
        h = ict_heads(str(NPZ), [seed])[0]
        lib = {r.name: r for r in library([m.name for m in h.muscles])}
        wanted = [f"{k}{e}" for e in ("Left", "Right") for k in ("eyeBlink", "eyeLookDown")]
        model = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls)
        shapes = dict(zip(wanted, model.solve([lib[n] for n in wanted])))
        w = np.random.default_rng(seed).standard_normal(len(data["identity_names"])).astype(np.float32)
        full = (data["neutral"] + np.tensordot(w, data["identity_modes"], 1)).astype(np.float64)
        face = (h.faces < 9409).all(axis=1)
        for side, eye in enumerate(("Right", "Left")):
            m = model.bones.margins[side]
            if m is None:
                continue
            centre, radius = _sphere(full[sclera[eye]])
            suffix = "_R" if eye == "Right" else "_L"
            ict = {k: data["expression_modes"][names.index(k + suffix)][: len(h.vertices)].astype(np.float64)
                   for k in ("eyeBlink", "eyeLookDown")}
            ball_down = data["expression_modes"][names.index("eyeLookDown" + suffix)][sclera[eye]].astype(np.float64)
            c_down, _ = _sphere(full[sclera[eye]] + ball_down)

            def margin_closure(d):
                return _margin_closure(h.vertices, m, d)

            def entered(d, c=centre):
                r0 = np.linalg.norm(h.vertices - centre, axis=1)
                r1 = np.linalg.norm(h.vertices + d - c, axis=1)
                return int(((r1 < radius) & (r0 >= radius)).sum())

            ours = shapes["eyeBlink" + eye]
            combo = ours + shapes["eyeLookDown" + eye]
            rows.append({
                "seed": seed, "eye": eye,
                "closure_landmarks": lid_closure(h, ours)[eye], "closure_landmarks_ict": lid_closure(h, ict["eyeBlink"])[eye],
                "closure_margin": margin_closure(ours), "closure_margin_ict": margin_closure(ict["eyeBlink"]),
                "entered_eyeball": entered(ours), "entered_eyeball_ict": entered(ict["eyeBlink"]),
                "entered_eyeball_look_down": entered(combo, c_down),
                "entered_eyeball_look_down_ict": entered(ict["eyeBlink"] + ict["eyeLookDown"], c_down),
                "bent_edges": _bent_edges(h.vertices, h.faces, ours, face),
                "bent_edges_ict": _bent_edges(h.vertices, h.faces, ict["eyeBlink"], face),
                "folded": int(model.folded["eyeBlink" + eye]),
            })
    return rows


SHARED_HEADS = {
    "lee_perry_smith": "heads/lee_perry_smith/LeePerrySmith_textured.glb",
    "ict_facekit": "heads/ict_facekit/samples_public/ict_id_seed0000.obj",
    "makehuman": "heads/makehuman/samples_public/mh_head_seed0000_neutral.obj",
    "meshmonk_template": "heads/meshmonk_template/template.ply",
}


def _rig_inputs(path):
    """What ``usdautorig rig`` solves on: detected landmarks, predicted muscles, fitted skull, controls."""
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.training.estimator import MusclePredictor

    head = load(path)
    lm = detect_landmarks(head)
    layer = build_muscles(head, lm, predictor=MusclePredictor.load_default())
    return head.vertices, head.faces, list(layer.muscles), layer.skull, controls_from_mediapipe(lm.dense)


def _as_used(recipes, shapes: dict) -> dict:
    """Per name (recipe, displacement) as the shape is used: a corrective on top of its base."""
    by_name = {r.name: r for r in recipes}
    out = {}
    for n, d in shapes.items():
        base = by_name[n].corrective_of
        out[n] = (by_name[base].plus(by_name[n]), d + shapes[base]) if base in shapes else (by_name[n], d)
    return out


def quality(quick: bool) -> dict:
    """Every shared head (and the bundled sample) through the rig's own stages, every library shape."""
    out = {}
    heads = {name: SHARED / rel for name, rel in SHARED_HEADS.items()}
    heads["samples/meshmonk_face"] = ROOT / "samples" / "meshmonk_face" / "face.ply"
    for name, path in heads.items():
        v, f, ms, skull, c = _rig_inputs(path)
        recipes = library([m.name for m in ms])
        if quick:
            recipes = recipes[::6]
        model = build_model(v, f, ms, skull, c)
        shapes = dict(zip([r.name for r in recipes], model.solve(recipes)))
        used = _as_used(recipes, shapes)
        inv = {n: inverted_triangles(v, f, d) for n, (_r, d) in used.items()}
        rep = model.report()
        behind = [0, 0, 0]
        if skull is not None:
            check = SkullCheck(model, skull, v)
            for r, d in used.values():
                b = check(r, d)
                behind = [x + y for x, y in zip(behind, b)]
        out[name] = {
            "triangles": int(len(f)), "shapes": len(shapes),
            "inverted_triangles": int(sum(k[0] for k in inv.values())),
            "turned_over_90deg": int(sum(k[1] for k in inv.values())),
            "shapes_with_inversions": {n: k[0] for n, k in sorted(inv.items()) if k[0]},
            "relaxed_vertices": int(sum(rep.relaxed.values())),
            "settled_vertices": int(sum(rep.settled.values())),
            "guarded_points": int(sum(rep.guarded.values())),
            "inside_skull": behind[0] if skull is not None else None,
            "inside_skull_all_skin": behind[1] if skull is not None else None,
            "slid_under_skull_edge": behind[2] if skull is not None else None,
            "largest_displacement_over_face_size": max(float(np.linalg.norm(d, axis=1).max()) for d in shapes.values())
            / c.face_size,
            "lips_separate": rep.lips_separate, "eyes_separate": list(rep.eyes_separate),
        }
    out["ict_facekit"]["asymmetry"] = asymmetry(quick)
    return out


class SkullCheck:
    """Skin points a shape pushes behind the skull.

    The skull moves as two rigid pieces, the way the solver's guard sees it: the
    cranium stays and the mandible (``model.guard.mandible``: the skull under skin
    that moves with the jaw) turns and shifts with the recipe's jaw; triangles
    joining the pieces are dropped. A skin point is behind a piece when its
    signed distance to it (libigl, pseudonormal sign; an implementation
    independent of the solver's) is negative and its closest point is not on the
    piece's rim (off the footprint nothing is behind it). It was pushed through
    the piece when it was on the piece's front side at rest (positive distance);
    counted separately on the skin points the model backs with bone and on all
    skin points. A point that was on the back side of the piece's plane at rest,
    off its footprint (the nose over the nasal aperture, lower-lip skin below the
    upper jaw's edge, the orbits), and ends behind one of its faces is counted
    apart, as slid under the piece's edge. Points behind a face at rest (the inner
    mouth) are not counted.
    """

    def __init__(self, model, skull, vertices):
        self.model = model
        self.v = np.asarray(vertices, float)
        self.sv = np.ascontiguousarray(skull.vertices, dtype=np.float64)
        self.mand = model.guard.mandible
        self.pieces = [(p.moves_with_jaw, p.faces, p.rim) for p in model.guard.pieces]
        self.skin = np.flatnonzero(model.parts.skin)
        self.backed = np.isin(self.skin, model.backing.index)
        self.rest = [self._side(self.sv, faces, rim, self.v[self.skin]) for _jaw, faces, rim in self.pieces]

    @staticmethod
    def _side(sv, faces, rim, points):
        """Per point: (behind a face of the piece, not a rim one; on the piece's back side at all)."""
        import igl

        s, tri, _c, _n = igl.signed_distance(np.ascontiguousarray(points), np.ascontiguousarray(sv), faces,
                                             igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
        return (s < 0) & ~rim[tri], s < 0

    def __call__(self, recipe, displacement) -> tuple[int, int, int]:
        """(bone-backed skin points, all skin points) pushed through the moved skull by the shape, and the
        points slid under its edge."""
        from usd_autorig.expressions.controls import move_with_jaw

        moved = self.sv.copy()
        moved[self.mand] = move_with_jaw(moved[self.mand], self.model.controls, recipe)
        pts = (self.v + displacement)[self.skin]
        through = np.zeros(len(pts), bool)
        under = np.zeros(len(pts), bool)
        for (jaw, faces, rim), (rest_behind, rest_back) in zip(self.pieces, self.rest):
            now, _back = self._side(moved if jaw else self.sv, faces, rim, pts)
            through |= now & ~rest_back
            under |= now & rest_back & ~rest_behind
        under &= ~through
        return int(np.sum(through & self.backed)), int(np.sum(through)), int(np.sum(under))


_RIG = {}


def _sample_rig():
    """(vertices, faces, muscles, skull, controls) of the bundled sample, through the rig's stages."""
    if "rig" not in _RIG:
        _RIG["rig"] = _rig_inputs(ROOT / "samples" / "meshmonk_face" / "face.ply")
    return _RIG["rig"]


def asymmetry(quick: bool) -> dict:
    """Mirrored ARKit pairs on ICT's generic neutral (symmetric head): |L - mirror(R)| / |L| over the face."""
    from scipy.spatial import cKDTree

    data = np.load(NPZ)
    nv, nf = 11248, 11144
    v = data["neutral"][:nv].astype(np.float64)
    q = data["quads"][:nf]
    f = np.concatenate([q[:, [0, 1, 2]], q[q[:, 3] >= 0][:, [0, 2, 3]]]).astype(np.int64)
    lm = v[data["landmarks_multipie68"]]
    ms = list(ict_muscles(v))
    c = controls_from_multipie68(lm)
    dist, mirror = cKDTree(v).query(v * [-1, 1, 1])
    face = np.zeros(nv, bool)
    face[:9409] = True
    sym = face & (dist < 1e-3)
    by = {r.name: r for r in library([m.name for m in ms])}
    pairs = [n for n in ARKIT_52 if n.endswith("Left") and n not in ("jawLeft", "mouthLeft")]
    if quick:
        pairs = pairs[::4]
    recipes = [by[n] for n in pairs] + [by[n.replace("Left", "Right")] for n in pairs]
    model = build_model(v, f, ms, None, c)
    sol = dict(zip([r.name for r in recipes], model.solve(recipes)))
    res = {}
    for n in pairs:
        a, b = sol[n], sol[n.replace("Left", "Right")]
        mb = b[mirror] * [-1, 1, 1]
        res[n[:-4]] = float(np.linalg.norm((a - mb)[sym]) / max(np.linalg.norm(a[sym]), 1e-12))
    return {"head_symmetry_residual": float(dist[face].max()), "median": float(np.median(list(res.values()))),
            "worst": max(res.values()), "per_pair": res}


def _subdivide(v, f, times):
    for _ in range(times):
        v, f = trimesh.remesh.subdivide(v, f)
    return np.asarray(v, float), np.asarray(f, np.int64)


def speed(quick: bool) -> list[dict]:
    """Seconds for every library shape on the rigged sample (14k triangles) and its subdivisions (56k, 225k)."""
    rows = []
    v0, f0, ms, skull, c = _sample_rig()
    for times in (0, 1) if quick else (0, 1, 2):
        v, f = _subdivide(v0, f0, times)  # midpoint subdivision keeps the original points first
        recipes = library([m.name for m in ms])
        t0 = time.perf_counter()
        model = build_model(v, f, ms, skull, c)
        t1 = time.perf_counter()
        model.solve(recipes)
        t2 = time.perf_counter()
        rows.append({"head": "meshmonk_face", "subdivisions": times, "triangles": int(len(f)), "vertices": int(len(v)),
                     "region_vertices": int(model.local.region.sum()), "shapes": len(recipes),
                     "factor_seconds": t1 - t0, "solve_seconds": t2 - t1})
    return rows


def repair(quick: bool) -> list[dict]:
    """The fold repair's cost and effect, side by side in one process: every library shape on the
    rigged sample subdivided once (56k triangles), for several repair settings."""
    from dataclasses import replace

    from usd_autorig.simulation.settings import SolverSettings

    v0, f0, ms, skull, c = _sample_rig()
    v, f = _subdivide(v0, f0, 0 if quick else 1)
    recipes = library([m.name for m in ms])
    rows = []
    for rounds, sweeps in ((0, 0), (3, 4), (6, 4), (6, 10)):
        settings = replace(SolverSettings(), untangle_rounds=rounds, untangle_smoothing=sweeps)
        model = build_model(v, f, ms, skull, c, settings=settings)
        t0 = time.perf_counter()
        shapes = dict(zip([r.name for r in recipes], model.solve(recipes)))
        seconds = time.perf_counter() - t0
        used = _as_used(recipes, shapes)
        rows.append({"rounds": rounds, "sweeps": sweeps, "triangles": int(len(f)), "solve_seconds": seconds,
                     "folded": int(sum(inverted_triangles(v, f, d)[0] for _r, d in used.values()))})
    for r in rows:
        r["ratio"] = r["solve_seconds"] / rows[0]["solve_seconds"]
    return rows


def factor(quick: bool) -> list[dict]:
    """The solve's factor side by side in one process: SuperLU (``splu``, symmetric mode, minimum
    degree, what the solve used before) against the CHOLMOD Cholesky factor it uses (``cholespy``),
    on the system matrix of the rigged sample and its subdivision: factorisation seconds and the
    seconds of one 24-right-hand-side solve (a batch of 8 shapes, 3 components; median of 15)."""
    from scipy.sparse.linalg import splu

    from usd_autorig.simulation.system import Cholesky

    v0, f0, ms, skull, c = _sample_rig()
    rows = []
    for times in (0,) if quick else (0, 1):
        v, f = _subdivide(v0, f0, times)
        a = build_model(v, f, ms, skull, c).system.matrix
        b = np.random.default_rng(0).normal(size=(a.shape[0], 24))
        row = {"triangles": int(len(f)), "free_vertices": int(a.shape[0]), "nonzeros": int(a.nnz)}
        for name, make in (("superlu", lambda: splu(a.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                                        options={"SymmetricMode": True})),
                           ("cholmod", lambda: Cholesky(a))):
            t0 = time.perf_counter()
            fac = make()
            row[f"{name}_factor_seconds"] = time.perf_counter() - t0
            times_ = []
            for _ in range(15):
                t0 = time.perf_counter()
                x = fac.solve(b)
                times_.append(time.perf_counter() - t0)
            row[f"{name}_solve_seconds"] = float(np.median(times_))
            row[f"{name}_residual"] = float(np.abs(a @ x - b).max() / np.abs(b).max())
        row["factor_ratio"] = row["superlu_factor_seconds"] / row["cholmod_factor_seconds"]
        row["solve_ratio"] = row["superlu_solve_seconds"] / row["cholmod_solve_seconds"]
        rows.append(row)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1000:1005", help="held-out ICT identity seeds (A:B or N, comma-separated)")
    add_options(ap)
    ap.add_argument("--only", default="agreement,quality,speed,repair,factor", help="comma-separated sections to run")
    ap.add_argument("--names", default="", help="comma-separated ARKit names whose agreement rows to print too")
    args = ap.parse_args(argv)
    parts = set(args.only.split(","))
    seeds = list(parse_seeds(args.seeds))
    if args.quick:
        seeds = seeds[:1]
    res = {}
    if "agreement" in parts:
        res["agreement"] = a = agreement(seeds)
        print(f"## Agreement with ICT-FaceKit on held-out identities (seeds {args.seeds}, {a['names']} ARKit names)")
        print(f"median over names: relative error {a['median_relative_error']:.3f}, cosine {a['median_cosine']:.3f}")
        print("| worst names | relative error | cosine |\n|---|---|---|")
        for n, p in a["worst"].items():
            print(f"| {n} | {p['relative_error']:.3f} | {p['cosine']:.3f} |")
        shown = [n for n in args.names.split(",") if n in a["per_name"]]
        if shown:
            print("| name | relative error | cosine |\n|---|---|---|")
            for n in shown:
                print(f"| {n} | {a['per_name'][n]['relative_error']:.3f} | {a['per_name'][n]['cosine']:.3f} |")
        for n, c in a["lid_closure"].items():
            print(f"{n}: lid gap closed {c['ours']:.2f} (ICT's shape: {c['ict']:.2f}); per head "
                  + ", ".join(f"{o:.2f}/{t:.2f}" for o, t in zip(c["ours_per_head"], c["ict_per_head"])))
    if "lids" in parts:
        res["lids"] = rows = lids(seeds)
        print(f"\n## eyeBlink lids on held-out ICT identities (seeds {args.seeds}), ours / ICT's artist shape")
        print("| seed | eye | closed at landmarks | closed along margin | skin into eyeball | same at lookDown+blink | "
              "edges bent > 20 deg | folded |\n|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['seed']} | {r['eye']} | {r['closure_landmarks']:.2f} / {r['closure_landmarks_ict']:.2f} | "
                  f"{r['closure_margin']:.2f} / {r['closure_margin_ict']:.2f} | {r['entered_eyeball']} / "
                  f"{r['entered_eyeball_ict']} | {r['entered_eyeball_look_down']} / {r['entered_eyeball_look_down_ict']} | "
                  f"{r['bent_edges']} / {r['bent_edges_ict']} | {r['folded']} |")
        med = {k: float(np.median([r[k] for r in rows])) for k in rows[0] if k not in ("seed", "eye")} if rows else {}
        print("median: " + ", ".join(f"{k} {v:.2f}" for k, v in med.items()))
        if not args.quick:
            res["lids_shared"] = shared = shared_lids()
            print("\n| head | eye | closed along margin | folded |\n|---|---|---|---|")
            for r in shared:
                closed = "no margins (lids analysed as fused)" if r["closure_margin"] is None else f"{r['closure_margin']:.2f}"
                print(f"| {r['head']} | {r['eye']} | {closed} | {r['folded']} |")
    if "quality" in parts:
        res["quality"] = quality(args.quick)
        print("\n## Quality on the shared heads (stages of usdautorig rig, every library shape)")
        print("| head | triangles | shapes | folded (inverted) triangles | shapes with folds | turned > 90 deg | "
              "pushed through skull (bone-backed / all skin) | slid under skull edge | largest disp / face | lips |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for n, q in res["quality"].items():
            inside = ("n/a (no skull) | n/a" if q["inside_skull"] is None else
                      f"{q['inside_skull']} / {q['inside_skull_all_skin']} | {q['slid_under_skull_edge']}")
            lips = "separate" if q["lips_separate"] else "fused"
            print(f"| {n} | {q['triangles']} | {q['shapes']} | {q['inverted_triangles']} | "
                  f"{len(q['shapes_with_inversions'])} | {q['turned_over_90deg']} | {inside} | "
                  f"{q['largest_displacement_over_face_size']:.3f} | {lips} |")
        asym = res["quality"]["ict_facekit"]["asymmetry"]
        print(f"\nL/R asymmetry of mirrored pairs on the ICT generic neutral: median {asym['median']:.2e}, "
              f"worst {asym['worst']:.2e} (head symmetry residual {asym['head_symmetry_residual']:.1e})")
    if "speed" in parts:
        res["speed"] = speed(args.quick)
        print("\n## Speed (all library shapes)")
        print("| head | triangles | vertices | region vertices | shapes | factorise s | solve s | solve s per 1k triangles |")
        print("|---|---|---|---|---|---|---|---|")
        for r in res["speed"]:
            print(f"| {r['head']} x{4 ** r['subdivisions']} | {r['triangles']} | {r['vertices']} | {r['region_vertices']} | "
                  f"{r['shapes']} | {r['factor_seconds']:.2f} | {r['solve_seconds']:.2f} | "
                  f"{1000 * r['solve_seconds'] / r['triangles']:.3f} |")
    if "repair" in parts:
        res["repair"] = repair(args.quick)
        print("\n## Fold repair, side by side (all library shapes)")
        print("| rounds x sweeps | triangles | solve s | vs no repair | folded triangles |\n|---|---|---|---|---|")
        for r in res["repair"]:
            print(f"| {r['rounds']} x {r['sweeps']} | {r['triangles']} | {r['solve_seconds']:.2f} | "
                  f"{r['ratio']:.2f}x | {r['folded']} |")
    if "factor" in parts:
        res["factor"] = factor(args.quick)
        print("\n## The solve's factor, side by side (SuperLU minimum degree vs CHOLMOD Cholesky)")
        print("| triangles | free vertices | SuperLU factor s | CHOLMOD factor s | ratio | SuperLU 24-RHS solve ms | "
              "CHOLMOD 24-RHS solve ms | ratio |\n|---|---|---|---|---|---|---|---|")
        for r in res["factor"]:
            print(f"| {r['triangles']} | {r['free_vertices']} | {r['superlu_factor_seconds']:.3f} | "
                  f"{r['cholmod_factor_seconds']:.3f} | {r['factor_ratio']:.1f}x | {1e3 * r['superlu_solve_seconds']:.1f} | "
                  f"{1e3 * r['cholmod_solve_seconds']:.1f} | {r['solve_ratio']:.1f}x |")
    if "mouth" in parts:
        import mouth as mouth_bench  # benchmarks/mouth.py, beside this file

        res["mouth"] = mouth_bench.mouth(seeds)
        mouth_bench.print_table(res["mouth"])
    if "reading" in parts:
        import reading as reader  # benchmarks/reading.py, beside this file

        res["reading"] = reader.reading(seeds)
        print("\n## Reading: MediaPipe's blendshape head on renders of each shape (benchmarks/reading.py)")
        reader.print_table(res["reading"])
    rec = Recorder("expressions")
    if "agreement" in res:
        a = res["agreement"]
        rec.add("ict held out", "median relative error", a["median_relative_error"], "1")
        rec.add("ict held out", "median cosine", a["median_cosine"], "1")
    for name, q in res.get("quality", {}).items():
        rec.add(name, "folded triangles", q["inverted_triangles"], "count")
        rec.add(name, "pushed through skull", q["inside_skull"], "count")
        rec.add(name, "largest displacement / face", q["largest_displacement_over_face_size"], "1")
    for r in res.get("speed", []):
        case = f"{r['head']} x{4 ** r['subdivisions']} ({r['triangles']} triangles)"
        rec.add(case, "factor", r["factor_seconds"], "s")
        rec.add(case, "solve", r["solve_seconds"], "s")
    for r in res.get("repair", []):
        case = f"repair {r['rounds']}x{r['sweeps']} ({r['triangles']} triangles)"
        rec.add(case, "solve", r["solve_seconds"], "s")
        rec.add(case, "folded triangles", r["folded"], "count")
    for r in res.get("factor", []):
        case = f"factor ({r['triangles']} triangles)"
        for k in ("superlu_factor_seconds", "cholmod_factor_seconds", "superlu_solve_seconds", "cholmod_solve_seconds"):
            rec.add(case, k.removesuffix("_seconds"), r[k], "s")
    if "reading" in res:
        reader.record(rec, res["reading"])
    for r in res.get("lids_shared", []):
        if r["closure_margin"] is not None:
            rec.add(f"{r['head']} eyeBlink{r['eye']}", "closure_margin", r["closure_margin"], "1")
    for r in res.get("lids", []):
        case = f"ict {r['seed']} eyeBlink{r['eye']}"
        for k in ("closure_landmarks", "closure_margin"):
            rec.add(case, k, r[k], "1")
        for k in ("entered_eyeball", "entered_eyeball_look_down", "bent_edges", "folded"):
            rec.add(case, k, r[k], "count")
    if "mouth" in res:
        mouth_bench.record(rec, res["mouth"])
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
