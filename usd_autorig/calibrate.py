"""
calibrate.py
------------

Fit expression recipes to artist-made reference shapes (ICT-FaceKit).

For every training head the skin model is factored once and solved for a
basis of unit recipes (one per actuator token and per control); because the
quasi-static response is close to linear in the activations, each ARKit
recipe is then a bounded non-negative least-squares fit of the reference
displacement (stacked over all training heads) by that basis. The fitted
recipes are checked by solving them for real on held-out heads.

Run ``python -m usd_autorig.calibrate --help`` for the driver that
regenerates ``usd_autorig/_data/expressions.json``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import lsq_linear

from .expressions import ARKIT_52, Recipe, default_recipes, recipes_to_json

__all__ = [
    "BasisTerm",
    "CalibrationHead",
    "basis_terms",
    "ict_reference_name",
    "fit_recipes",
    "evaluate",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class BasisTerm:
    """One column of the fit: a unit recipe and how its coefficient maps back to a recipe.

    Attributes
    ----------
    key : str
        ``"m:<token>"`` for an actuator, ``"c:<control>"`` for a control.
    unit : Recipe
        The recipe solved at coefficient 1.
    upper : float
        Upper bound of the coefficient.
    """

    key: str
    unit: Recipe
    upper: float


@dataclass(frozen=True, slots=True, eq=False)
class CalibrationHead:
    """A head with its model inputs and reference shapes.

    Attributes
    ----------
    vertices, faces : (n, 3) float, (m, 3) int
    muscles : list of Muscle
    skull : Skull or None
    controls : FaceControls
    references : dict[str, (n, 3) float]
        ARKit name -> reference displacement (file space).
    mask : (n,) bool
        Vertices the comparison runs on (the face).
    """

    vertices: NDArray
    faces: NDArray
    muscles: list
    skull: object
    controls: object
    references: dict
    mask: NDArray


#: largest activation the fit may use before it is folded into a muscle's contraction gain
MAX_GAIN = 3.0

_CONTROL_UNITS = {
    "jaw_open": (dict(jaw_open=10.0), 4.0),
    "jaw_forward": (dict(jaw_forward=0.05), 2.0),
    "jaw_left": (dict(jaw_sideways=0.05), 2.0),
    "jaw_right": (dict(jaw_sideways=-0.05), 2.0),
    "lid_close_R": (dict(eyelid_upper=(1.0, 0.0)), 1.0),
    "lid_close_L": (dict(eyelid_upper=(0.0, 1.0)), 1.0),
    "lid_open_R": (dict(eyelid_upper=(-1.0, 0.0)), 1.0),
    "lid_open_L": (dict(eyelid_upper=(0.0, -1.0)), 1.0),
    "lid_raise_R": (dict(eyelid_lower=(1.0, 0.0)), 1.0),
    "lid_raise_L": (dict(eyelid_lower=(0.0, 1.0)), 1.0),
}


def _control_recipe(recipe: Recipe, key: str, coef: float) -> Recipe:
    """Add ``coef`` times a control unit to a recipe."""
    unit, _ = _CONTROL_UNITS[key]
    kw = {}
    for f, val in unit.items():
        cur = getattr(recipe, f)
        if isinstance(val, tuple):
            kw[f] = tuple(float(c + coef * v) for c, v in zip(cur, val))
        else:
            kw[f] = float(cur + coef * val)
    return replace(recipe, **kw)


def basis_terms(default: Recipe, muscle_names) -> list[BasisTerm]:
    """Candidate terms for one ARKit name: the default recipe's tokens, same-side muscles and controls."""
    name = default.name
    side = "_L" if name.endswith("Left") else "_R" if name.endswith("Right") else None
    if name in ("jawLeft", "jawRight"):
        side = None
    if name in ("mouthLeft", "mouthRight"):  # the mouth moves toward that side: muscles of that side pull
        side = "_L" if name == "mouthLeft" else "_R"
    tokens = set(default.muscles)
    for m in muscle_names:
        if side is None or m.endswith(side) or not (m.endswith("_L") or m.endswith("_R")):
            tokens.add(m)
    terms = [BasisTerm("m:" + t, Recipe("unit", "custom", (t,), (1.0,)), 1.0 if t.startswith("pseudo:") else MAX_GAIN)
             for t in sorted(tokens)]
    controls = ["jaw_open", "jaw_forward"]
    if name.startswith("jaw") or name.startswith("mouth"):
        controls += ["jaw_left", "jaw_right"]
    sides = ["R", "L"] if side is None else [side[1]]
    if name.startswith(("eye", "cheek", "brow")) or name in ("browInnerUp",):
        for s in sides:
            controls += [f"lid_close_{s}", f"lid_open_{s}", f"lid_raise_{s}"]
    for c in controls:
        unit, upper = _CONTROL_UNITS[c]
        terms.append(BasisTerm("c:" + c, _control_recipe(Recipe("unit"), c, 1.0), upper))
    return terms


def ict_reference_name(arkit: str) -> list[str]:
    """ICT-FaceKit expression names whose sum is the ARKit shape (``mouthSmileLeft`` -> ``mouthSmile_L``)."""
    if arkit in ("browInnerUp", "cheekPuff"):
        return [arkit + "_L", arkit + "_R"]
    if arkit in ("jawLeft", "jawRight", "mouthLeft", "mouthRight"):  # directions, not sides
        return [arkit]
    if arkit.endswith("Left"):
        return [arkit[:-4] + "_L"]
    if arkit.endswith("Right"):
        return [arkit[:-5] + "_R"]
    return [arkit]


def _recipe_from_coefficients(default: Recipe, terms: list[BasisTerm], coef: NDArray, rounding: int = 4) -> Recipe:
    acts: dict[str, float] = {}
    out = replace(default, muscles=(), activations=(), jaw_open=0.0, jaw_forward=0.0, jaw_sideways=0.0,
                  eyelid_upper=(0.0, 0.0), eyelid_lower=(0.0, 0.0))
    for t, a in zip(terms, coef):
        a = round(float(a), rounding)
        if a <= 1e-3:
            continue
        if t.key.startswith("m:"):
            acts[t.key[2:]] = a
        else:
            out = _control_recipe(out, t.key[2:], a)
    keys = tuple(sorted(acts))
    # gaze is not fitted (ICT's eye looks move eyeballs): keep the default's
    out = replace(out, muscles=keys, activations=tuple(acts[k] for k in keys), eye_yaw=default.eye_yaw,
                  eye_pitch=default.eye_pitch)
    return out


def fit_recipes(heads: list[CalibrationHead], names=None, settings=None) -> tuple[list[Recipe], dict]:
    """Fit ARKit recipes on training heads.

    Parameters
    ----------
    heads : list of CalibrationHead
    names : iterable of str, optional
        ARKit names to fit (default: every one the heads have references for).
    settings : SolverSettings, optional

    Returns
    -------
    recipes : list of Recipe
        Fitted recipes (defaults for names without references).
    info : dict
        Per name the training relative error.
    """
    from .simulate import build_model

    muscle_names = sorted({m.name for h in heads for m in h.muscles})
    defaults = {r.name: r for r in default_recipes(muscle_names) if r.category == "arkit"}
    names = [n for n in (names or ARKIT_52) if all(n in h.references for h in heads)]
    term_sets = {n: basis_terms(defaults[n], muscle_names) for n in names}
    all_units: dict[str, Recipe] = {}
    for terms in term_sets.values():
        for t in terms:
            all_units.setdefault(t.key, t.unit)
    keys = sorted(all_units)
    columns: dict[str, list[NDArray]] = {k: [] for k in keys}
    targets: dict[str, list[NDArray]] = {n: [] for n in names}
    for h in heads:
        t0 = time.perf_counter()
        model = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls, settings=settings, gains={})
        sols = model.solve([replace(all_units[k], name=k) for k in keys])
        scale = h.controls.face_size
        for k, d in zip(keys, sols):
            columns[k].append((d[h.mask] / scale).ravel())
        for n in names:
            targets[n].append((h.references[n][h.mask] / scale).ravel())
        log.info("basis of %d terms on a head: %.1fs", len(keys), time.perf_counter() - t0)
    out, info = [], {}
    for n in names:
        terms = term_sets[n]
        a = np.stack([np.concatenate(columns[t.key]) for t in terms], axis=1)
        b = np.concatenate(targets[n])
        res = lsq_linear(a, b, bounds=(np.zeros(len(terms)), np.array([t.upper for t in terms])), method="bvls")
        rec = _recipe_from_coefficients(defaults[n], terms, res.x)
        rec = replace(rec, extra={**rec.extra, "calibrated": True})
        err = float(np.linalg.norm(a @ res.x - b) / max(np.linalg.norm(b), 1e-12))
        info[n] = {"train_relative_error": round(err, 4)}
        out.append(rec)
    # one contraction gain per muscle shared by all recipes: the largest activation any recipe needs
    from .actuators import parse_token

    gains: dict[str, float] = {}
    for r in out:
        for t, a in zip(r.muscles, r.activations):
            if not t.startswith("pseudo:"):
                base = parse_token(t)[0]
                gains[base] = max(gains.get(base, 1.0), float(a))
    scaled = []
    for r in out:
        acts = tuple(round(float(a) / (1.0 if t.startswith("pseudo:") else gains.get(parse_token(t)[0], 1.0)), 4)
                     for t, a in zip(r.muscles, r.activations))
        scaled.append(replace(r, activations=tuple(min(a, 1.0) for a in acts)))
    info["_gains"] = {k: round(v, 4) for k, v in sorted(gains.items())}
    return scaled, info


def evaluate(heads: list[CalibrationHead], recipes, settings=None, gains=None) -> dict[str, dict]:
    """Solve recipes on (held-out) heads; per name the relative error and cosine to the references.

    Returns
    -------
    dict[str, dict]
        ``{name: {"relative_error": [..per head..], "cosine": [...]}}``; the
        relative error is ``|ours - theirs| / |theirs|`` over the head's mask.
    """
    from .simulate import simulate_expressions

    recipes = [r for r in recipes if all(r.name in h.references for h in heads)]
    out: dict[str, dict] = {r.name: {"relative_error": [], "cosine": []} for r in recipes}
    for h in heads:
        shapes, _ = simulate_expressions(h.vertices, h.faces, h.muscles, h.skull, h.controls, recipes, settings,
                                         gains=gains)
        for r in recipes:
            ours, theirs = shapes[r.name][h.mask].ravel(), h.references[r.name][h.mask].ravel()
            nt = max(float(np.linalg.norm(theirs)), 1e-12)
            out[r.name]["relative_error"].append(float(np.linalg.norm(ours - theirs) / nt))
            no = float(np.linalg.norm(ours))
            out[r.name]["cosine"].append(float(ours @ theirs / (no * nt)) if no > 0 else 0.0)
    return out


# ----------------------------------------------------------------------------- ICT driver


def ict_template(vertices, faces, landmarks68):
    """The ICT muscle template (:func:`usd_autorig.anatomy.ict_muscles`) and Multi-PIE-68 face controls."""
    from .anatomy import ict_muscles
    from .controls import controls_from_multipie68

    return list(ict_muscles(vertices)), controls_from_multipie68(landmarks68)


def ict_heads(npz_path: str, seeds, muscle_factory=None) -> list[CalibrationHead]:
    """ICT-FaceKit identities (head skin only) with their ARKit reference shapes.

    Parameters
    ----------
    npz_path : str
        ``ict_facekit_model.npz``.
    seeds : iterable of int
        Identity seeds: weights ``default_rng(seed).standard_normal(100)``.
    muscle_factory : callable(vertices, faces, landmarks68) -> (muscles, controls), optional
        Builds the muscle set and face controls of a head (default
        :func:`ict_template`: the project's ICT muscle template).
    """
    data = np.load(npz_path)
    nv, nf = 11248, 11144  # head skin: vertices 0:11248, polygons 0:11144 (README)
    quads = data["quads"][:nf]
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[quads[:, 3] >= 0][:, [0, 2, 3]]]).astype(np.int64)
    names = list(data["expression_names"])
    modes = data["expression_modes"][:, :nv].astype(np.float64)
    mask = np.zeros(nv, bool)
    mask[:9409] = True  # the face region (README: Face [0:9408])
    heads = []
    for seed in seeds:
        w = np.random.default_rng(seed).standard_normal(len(data["identity_names"])).astype(np.float32)
        v = (data["neutral"] + np.tensordot(w, data["identity_modes"], 1))[:nv].astype(np.float64)
        muscles, controls = (muscle_factory or ict_template)(v, faces, v[data["landmarks_multipie68"]])
        refs = {}
        for arkit in ARKIT_52:
            parts = ict_reference_name(arkit)
            if all(p in names for p in parts):
                refs[arkit] = sum(modes[names.index(p)] for p in parts)
        heads.append(CalibrationHead(v, faces, muscles, None, controls, refs, mask))
    return heads


def _factory(spec: str):
    """``module:function`` or ``path.py:function`` returning (muscles, controls) for (vertices, faces)."""
    target, _, func = spec.rpartition(":")
    if target.endswith(".py"):
        import importlib.util

        s = importlib.util.spec_from_file_location("_muscle_factory", target)
        mod = importlib.util.module_from_spec(s)
        s.loader.exec_module(mod)
    else:
        mod = importlib.import_module(target)
    return getattr(mod, func)


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m usd_autorig.calibrate", description=__doc__.split("\n\n")[0])
    p.add_argument("--ict", required=True, help="ict_facekit_model.npz")
    p.add_argument("--muscles", help="module:function or file.py:function giving (muscles, controls) for "
                   "(vertices, faces, landmarks68); default: the ICT muscle template")
    p.add_argument("--train", default="0-29", help="training seeds, e.g. 0-29")
    p.add_argument("--test", default="900-909", help="held-out seeds")
    p.add_argument("-o", "--out", required=True, help="recipes JSON to write")
    p.add_argument("--report", help="fit report JSON to write")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from .atomic import write_text

    factory = _factory(args.muscles) if args.muscles else None
    train = ict_heads(args.ict, _seeds(args.train), factory)
    recipes, info = fit_recipes(train)
    gains = info.pop("_gains")
    test = ict_heads(args.ict, _seeds(args.test), factory)
    ev = evaluate(test, recipes, gains=gains)
    summary = {n: {"median_relative_error": float(np.median(v["relative_error"])),
                   "median_cosine": float(np.median(v["cosine"])), **info.get(n, {})} for n, v in ev.items()}
    meta = {"fitted_on": f"ICT-FaceKit identities, seeds {args.train}", "held_out": f"seeds {args.test}",
            "muscle_gains": gains,
            "muscles": args.muscles or "usd_autorig.anatomy.ict_muscles", "method": "bounded NNLS over solved unit fields"}
    fitted = {r.name for r in recipes}
    others = [r for r in default_recipes() if r.category == "arkit" and r.name not in fitted]
    write_text(args.out, recipes_to_json(recipes + others, meta))
    if args.report:
        write_text(args.report, json.dumps(summary, indent=1, sort_keys=True) + "\n")
    for n, s in summary.items():
        print(f"{n:22s} rel {s['median_relative_error']:.3f} cos {s['median_cosine']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
