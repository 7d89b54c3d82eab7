"""The mouth on held-out ICT identities: does jawOpen part the lips, what folds, what creases.

Per ICT-FaceKit identity calibration never used (default seeds 1000-1004), rigged as
``usdautorig rig`` does (detected landmarks, the default predictor's muscles, the fitted skull):

* **lip gap**: the inner-lip gap at jawOpen = 1, the mean distance of the Multi-PIE inner-lip
  pairs 61-67, 62-66 and 63-65 (ICT's own landmark vertices) over the eye distance (between the
  means of the Multi-PIE eye points); ours and ICT's artist jawOpen (target: >= 0.3 on every head
  whose lips the analysis finds separate), and whether the lip analysis found them separate;
* **folds**: per mouth shape the triangles it folds over (unit normal more than 90 degrees from
  the mean normal of its one-ring, :class:`usd_autorig.geometry.folds.FoldTest`, every triangle of
  the head; a corrective on top of its base), ours and ICT's (target: 0);
* **creases**: per mouth shape the face edges (ICT vertices 0:9409) whose dihedral angle changes
  by more than 20 degrees (:func:`usd_autorig.geometry.folds.bent_edges`), ours over ICT's
  artist shape of the same name (target <= 1). ``--all``: every ARKit shape ICT has an artist
  shape for (brows, lids, cheeks and nose too), not only the mouth's.

    PYTHONPATH=. python benchmarks/expressions.py --only mouth [--seeds 1000:1005] [-o OUT.json]
    PYTHONPATH=. python benchmarks/mouth.py [--seeds 1000:1005] [--all] [-o OUT.json]
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
from pathlib import Path

import numpy as np
from harness import Recorder, add_options
from reading import NPZ, ict_artist_shapes, write_ict_identity

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usd_autorig.cli.seeds import parse_seeds  # noqa: E402

log = logging.getLogger("mouth")

#: the mouth shapes measured (ARKit names ICT has)
MOUTH = ("jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthRollLower", "mouthRollUpper",
         "mouthShrugLower", "mouthShrugUpper", "mouthLeft", "mouthRight", "mouthPressLeft", "mouthPressRight",
         "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight", "mouthLowerDownLeft",
         "mouthUpperUpLeft", "mouthStretchLeft", "mouthDimpleLeft")
#: Multi-PIE 68 inner-lip pairs (upper, lower) across the mouth
LIP_PAIRS = ((61, 67), (62, 66), (63, 65))
#: a crease: an edge whose dihedral angle changes by more than this, degrees
CREASE_DEGREES = 20.0
FACE_VERTICES = 9409


def lip_gap(vertices: np.ndarray, displacement: np.ndarray, landmarks68: np.ndarray) -> float:
    """Mean inner-lip gap of ``vertices + displacement`` (n, 3) at the Multi-PIE pairs, in eye distances."""
    x = vertices + displacement
    eyes = np.linalg.norm(vertices[landmarks68[36:42]].mean(axis=0) - vertices[landmarks68[42:48]].mean(axis=0))
    return float(np.mean([np.linalg.norm(x[landmarks68[a]] - x[landmarks68[b]]) for a, b in LIP_PAIRS]) / eyes)


def head_figures(seed: int, folder: Path, artist: dict, shapes=MOUTH) -> dict:
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.expressions.recipes import library
    from usd_autorig.geometry.folds import FoldTest, bent_edges
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.muscles.predictor import default_predictor_path, read_predictor
    from usd_autorig.simulation.model import build_model

    path, _ = write_ict_identity(seed, folder)
    head = load(path)
    marks = detect_landmarks(head)
    layer = build_muscles(head, marks, predictor=read_predictor(default_predictor_path()))
    by = {r.name: r for r in library([m.name for m in layer.muscles])}
    model = build_model(head.vertices, head.faces, layer.muscles, layer.skull, controls_from_mediapipe(marks.dense))
    names = [n for n in dict.fromkeys(("jawOpen",) + tuple(shapes)) if n in by]
    solved = dict(zip(names, model.solve([by[n] for n in names])))
    v, f = head.vertices, head.faces
    lm = np.load(NPZ)["landmarks_multipie68"]
    test = FoldTest(v, f)
    face = np.zeros(len(v), bool)
    face[:FACE_VERTICES] = True
    shapes = {}
    for n in names:
        base = by[n].corrective_of
        ours = solved[n] + (solved[base] if base in solved else 0.0)
        theirs = artist.get(n)
        if theirs is not None and base in artist:
            theirs = theirs + artist[base]
        row = {"folds": int(len(test.folds(ours))), "bent": bent_edges(v, f, ours, CREASE_DEGREES, face),
               "relaxed": int(model.relaxed.get(n, 0)), "settled": int(model.settled.get(n, 0))}
        if theirs is not None:
            row["ict_folds"] = int(len(test.folds(theirs)))
            row["ict_bent"] = bent_edges(v, f, theirs, CREASE_DEGREES, face)
        shapes[n] = row
    return {"head": f"ict{seed}", "lips_separate": bool(model.report().lips_separate),
            "lip_gap": lip_gap(v, solved["jawOpen"], lm), "ict_lip_gap": lip_gap(v, artist["jawOpen"], lm),
            "shapes": shapes}


def mouth(seeds, shapes=MOUTH) -> dict:
    artist = ict_artist_shapes(set(shapes) | {"jawOpen"})
    heads = []
    with tempfile.TemporaryDirectory(prefix="usd_autorig_mouth_") as tmp:
        for seed in seeds:
            log.info("mouth: ict%d", seed)
            heads.append(head_figures(seed, Path(tmp), artist, shapes))
    return {"seeds": list(seeds), "crease_degrees": CREASE_DEGREES, "heads": heads}


def crease_ratio(row: dict) -> float | None:
    """Ours over ICT's bent edges (None where ICT bends none)."""
    return row["bent"] / row["ict_bent"] if row.get("ict_bent") else None


def print_table(out: dict) -> None:
    heads = out["heads"]
    print("\n## Mouth on held-out ICT identities (benchmarks/mouth.py)")
    print("| head | lips | jawOpen lip gap (eye distances) | ICT's | folded triangles, mouth shapes | "
          "median crease ratio (edges bent > 20 deg, ours / ICT) |\n|---|---|---|---|---|---|")
    for h in heads:
        ratios = [r for r in (crease_ratio(s) for s in h["shapes"].values()) if r is not None]
        folds = sum(s["folds"] for s in h["shapes"].values())
        print(f"| {h['head']} | {'separate' if h['lips_separate'] else 'fused'} | {h['lip_gap']:.3f} | "
              f"{h['ict_lip_gap']:.3f} | {folds} | {np.median(ratios):.2f} |")
    names = list(heads[0]["shapes"]) if heads else []
    print("\n| shape | folds per head | edges bent > 20 deg per head, ours / ICT | vertices relaxed / settled by "
          "the fold repair |\n|---|---|---|---|")
    for n in names:
        rows = [h["shapes"][n] for h in heads]
        print(f"| {n} | {', '.join(str(r['folds']) for r in rows)} | "
              + ", ".join(f"{r['bent']}/{r.get('ict_bent', '-')}" for r in rows) + " | "
              + ", ".join(f"{r['relaxed']}/{r['settled']}" for r in rows) + " |")


def record(rec: Recorder, out: dict) -> None:
    """The figures of :func:`mouth`'s result, in the harness schema."""
    for h in out["heads"]:
        rec.add(h["head"], "jawOpen lip gap", h["lip_gap"], "eye distances")
        rec.add(h["head"], "folded triangles (mouth shapes)", sum(s["folds"] for s in h["shapes"].values()), "count")
        ratios = [r for r in (crease_ratio(s) for s in h["shapes"].values()) if r is not None]
        if ratios:
            rec.add(h["head"], "median crease ratio", float(np.median(ratios)), "1")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1000:1005", help="ICT identity seeds, A:B or N, comma-separated")
    ap.add_argument("--all", action="store_true", help="every ARKit shape ICT has, not only the mouth's")
    add_options(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    seeds = list(parse_seeds(args.seeds))
    if args.all:
        from usd_autorig.expressions.recipes import ARKIT_52
        shapes = tuple(n for n in ARKIT_52 if n in ict_artist_shapes(ARKIT_52))
    else:
        shapes = MOUTH
    out = mouth(seeds[:1] if args.quick else seeds, shapes)
    print_table(out)
    rec = Recorder("mouth")
    record(rec, out)
    rec.write(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
