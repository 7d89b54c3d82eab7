"""Refit some ARKit recipes of the shipped library, keeping every other recipe and every gain.

``usdautorig calibrate`` fits the whole library at once, and with it one contraction gain per
muscle shared by every recipe. When one part of the model changes (e.g. the forehead, for the
brow shapes), only the recipes of that part need a new fit: this fits the names given (the same
bounded least squares and defect correction, :func:`usd_autorig.training.calibrate.fit_recipes`,
on the ICT identities given) and writes them into the library. The library's gains are kept: a
refitted activation is the fitted raw activation (activation times the fit's gain) over the
library's gain of that muscle, so the other recipes, which share the gains, do not change; an
activation that would exceed 1 is clipped (and logged). ``--take-gains`` names muscles whose gain
the fit sets instead (muscles the refitted names alone drive). The meta records the refit.

usage:
    python scripts/refit_recipes.py --ict ../shared/data/heads/ict_facekit/ict_facekit_model.npz \
        --names browDownLeft,browDownRight,browInnerUp,browOuterUpLeft,browOuterUpRight \
        --take-gains frontalis_med_L,frontalis_med_R,frontalis_lat_L,frontalis_lat_R \
        --train 0:24 -o usd_autorig/_data/expressions.json
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usd_autorig.cli.seeds import parse_seeds  # noqa: E402
from usd_autorig.expressions.actuators import parse_token  # noqa: E402
from usd_autorig.expressions.recipes import recipes_from_json, recipes_to_json  # noqa: E402

log = logging.getLogger("refit_recipes")


def merge(library_text: str, fitted, fitted_gains: dict[str, float], record: dict, take_gains=()) -> str:
    """The library JSON with the ``fitted`` recipes (activations relative to ``fitted_gains``) in place
    of those of the same names, their activations re-expressed over the library's own gains; the
    muscles of ``take_gains`` get the fit's gain instead (muscles the refitted names alone use: the
    other recipes' activations of them are kept, so their motion scales with the new gain)."""
    data = json.loads(library_text)
    gains = dict(data["meta"].get("muscle_gains", {}))
    for m in take_gains:
        gains[m] = fitted_gains.get(m, 1.0)
    by_name = {}
    for r in fitted:
        acts = []
        for tok, a in zip(r.muscles, r.activations):
            if tok.startswith("pseudo:"):
                acts.append(float(a))
                continue
            base = parse_token(tok)[0]
            raw = float(a) * fitted_gains.get(base, 1.0)
            new = raw / gains.get(base, 1.0)
            if new > 1.0:
                log.warning("%s: %s would need activation %.3f over the library's gain %.3f; clipped to 1",
                            r.name, tok, new, gains.get(base, 1.0))
            acts.append(min(round(new, 4), 1.0))
        by_name[r.name] = replace(r, activations=tuple(acts))
    recipes = [by_name.get(r.name, r) for r in recipes_from_json(library_text)]
    meta = dict(data["meta"])
    meta["muscle_gains"] = dict(sorted(gains.items()))
    meta["refits"] = list(meta.get("refits", [])) + [record]
    return recipes_to_json(recipes, meta)


def main(argv=None) -> int:
    from usd_autorig.training.calibrate import fit_recipes, ict_heads

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ict", required=True, help="ict_facekit_model.npz")
    ap.add_argument("--names", required=True, help="comma-separated ARKit names to refit")
    ap.add_argument("--train", default="0:24", help="training seeds (A:B or N, comma-separated)")
    ap.add_argument("--refine", type=int, default=5)
    ap.add_argument("--refine-heads", type=int, default=12)
    ap.add_argument("--take-gains", default="", help="comma-separated muscles whose gain the fit sets "
                    "(muscles only the refitted names use); every other gain is kept")
    ap.add_argument("--library", type=Path, default=ROOT / "usd_autorig" / "_data" / "expressions.json")
    ap.add_argument("-o", "--output", type=Path, required=True, help="library JSON to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    names = [n for n in args.names.split(",") if n]
    take = [m for m in args.take_gains.split(",") if m]
    heads = ict_heads(args.ict, list(parse_seeds(args.train)))
    fitted, info = fit_recipes(heads, names=names, refine=args.refine, refine_heads=args.refine_heads)
    record = {"names": sorted(names), "train_seeds": args.train, "refine_rounds": args.refine,
              "refine_heads": args.refine_heads, "gains_from_fit": sorted(take),
              "train_relative_error": {n: info[n]["train_relative_error"] for n in names if n in info}}
    text = merge(args.library.read_text(), fitted, info["_gains"], record, take)
    tmp = args.output.with_suffix(args.output.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
