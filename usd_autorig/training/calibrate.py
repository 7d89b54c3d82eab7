"""
calibrate.py
------------

Fit expression recipes to artist-made reference shapes (ICT-FaceKit).

For every training head the skin model is factored once and solved for a
basis of unit recipes (one per actuator token and per control); each ARKit
recipe is then a bounded least-squares fit of the reference displacement
(over the face of every training head) by that basis. The fit runs on the
accumulated normal equations, so any number of heads costs one Gram matrix.
The quasi-static response is only close to linear in the activations (the
jaw and lids rotate, the skin stiffens under stretch), so the linear fit is
refined by defect correction: the fitted recipes are solved for real on a
subset of the training heads and the fit repeated against the target minus
the non-linear part of the mismatch (a round that makes a shape worse halves
that shape's step, from its best round). Activation bounds are physical: a muscle
may move the skin over it by at most :data:`MAX_SKIN_TRAVEL` of its length.
The fitted recipes are checked by solving them on held-out heads.

``usdautorig calibrate`` (:func:`calibrate`) regenerates
``usd_autorig/_data/expressions.json``.
"""

from __future__ import annotations

import importlib
import logging
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, solve_triangular
from scipy.optimize import lsq_linear

from usd_autorig.errors import InputError
from usd_autorig.expressions.actuators import LIP_LIFT, LIP_TURNS, SPHINCTER_MODES, parse_token
from usd_autorig.expressions.recipes import ARKIT_52, Recipe, default_recipes, recipes_to_json

__all__ = [
    "BasisTerm",
    "CalibrationHead",
    "MAX_SKIN_TRAVEL",
    "basis_terms",
    "calibrate",
    "evaluate",
    "fit_recipes",
    "fold_gains",
    "ict_reference_name",
    "lid_closure",
    "load_muscle_factory",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class BasisTerm:
    """One column of the fit: a unit recipe and how its coefficient maps back to a recipe.

    Attributes
    ----------
    key : str
        ``"m:<token>[+<token>]"`` for actuators (a ``+`` ties mirrored
        muscles of a midline shape to one coefficient), ``"c:<control>"`` for
        a control.
    unit : Recipe
        The recipe solved at coefficient 1.
    upper : float
        Upper bound of the coefficient (muscle terms: replaced by the
        physical limit of :func:`fit_recipes`).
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
    lids : dict[str, list of (int, int)], optional
        Per eye (``"Right"``, ``"Left"``) vertex pairs across the lid gap
        (upper, lower), for :func:`lid_closure`.
    """

    vertices: NDArray
    faces: NDArray
    muscles: list
    skull: object
    controls: object
    references: dict
    mask: NDArray
    lids: dict | None = None


#: largest skin travel a muscle may cause, as a fraction of its fibre length (linear and sheet
#: muscles) or of its semi-major axis (sphincters): skeletal muscle shortens by at most ~40 %
MAX_SKIN_TRAVEL = 0.4
#: cap on any muscle's contraction gain whatever its travel (a muscle that barely moves the skin)
MAX_GAIN = 12.0
#: pseudo-actuators have no gain: their activation stays in [0, 1]
_PSEUDO_UPPER = 1.0

# control unit recipes and their coefficient bounds (physical ranges: jaw opening <= 40 deg,
# protrusion and lateral excursion <= 0.1 face width, lids between fully open and closed)
_CONTROL_UNITS = {
    "jaw_open": (dict(jaw_open=10.0), 4.0),
    "jaw_close": (dict(jaw_open=-10.0), 2.0),
    "jaw_forward": (dict(jaw_forward=0.05), 2.0),
    "jaw_left": (dict(jaw_sideways=0.05), 2.0),
    "jaw_right": (dict(jaw_sideways=-0.05), 2.0),
}
for _s, _pair in (("R", lambda v: (v, 0.0)), ("L", lambda v: (0.0, v)), ("B", lambda v: (v, v))):
    _CONTROL_UNITS.update({
        f"lid_close_{_s}": (dict(eyelid_upper=_pair(1.0)), 1.0),
        f"lid_open_{_s}": (dict(eyelid_upper=_pair(-1.0)), 1.0),
        f"lid_raise_{_s}": (dict(eyelid_lower=_pair(1.0)), 1.0),
        f"lid_drop_{_s}": (dict(eyelid_lower=_pair(-1.0)), 1.0),
    })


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


def _mirror_name(m: str) -> str | None:
    return m[:-2] + "_R" if m.endswith("_L") else m[:-2] + "_L" if m.endswith("_R") else None


def basis_terms(default: Recipe, muscle_names, sphincters=()) -> list[BasisTerm]:
    """Candidate terms for one ARKit name.

    Parameters
    ----------
    default : Recipe
        The hand-written recipe of the name (its tokens are always candidates).
    muscle_names : iterable of str
        Muscles of the rig.
    sphincters : iterable of str
        Which of them are sphincters: their modes (``orb_oris:pucker``) and
        sectors (``:upper``, ``:lower``, the shape's own side) are candidates too.

    Returns
    -------
    list of BasisTerm
        A ``...Left``/``...Right`` shape uses the muscles of the subject's own
        side (``mouthLeft``/``mouthRight``: the side the mouth moves to) and
        midline muscles; a midline shape ties each mirrored pair to one
        coefficient, so its recipe is symmetric. Controls: jaw opening and
        protrusion everywhere, sideways jaw only toward a shape's own side,
        closing only for ``mouthClose`` (ICT's corrective, lips together over
        an open jaw), lids for eye, brow and cheek shapes.
    """
    name = default.name
    side = "_L" if name.endswith("Left") else "_R" if name.endswith("Right") else None
    names = sorted(set(muscle_names))
    sph = set(sphincters)
    tokens: set[str] = set()
    for t in default.muscles:
        if t.startswith("pseudo:") or parse_token(t)[0] in names:
            tokens.add(t)
    if name.startswith("mouth"):  # every lip shape may roll the lips in or out of the mouth
        tokens.update(("pseudo:lip_roll_lower", "pseudo:lip_roll_upper") + LIP_TURNS)
    if name.startswith("mouthShrug"):  # the lip pushed up with the chin (the mentalis' shrug)
        tokens.add(LIP_LIFT)
    for m in names:
        if side is not None and _mirror_name(m) is not None and not m.endswith(side):
            continue
        tokens.add(m)
        if m in sph:
            if m.startswith("orb_oris"):  # the lip ring: every mode, whole or one lip or this side
                sectors = [None, "upper", "lower"] + ([side and {"_L": "left", "_R": "right"}[side]] if side else [])
                for mode in sorted(SPHINCTER_MODES):
                    tokens.update(f"{m}:{mode}" + (f":{s}" if s else "") for s in sectors)
            else:  # a lid ring: upper and lower halves, in its own stiffness or any mode
                for mode in [None] + sorted(SPHINCTER_MODES):
                    tokens.update(f"{m}" + (f":{mode}" if mode else "") + (f":{s}" if s else "")
                                  for s in (None, "upper", "lower"))
    if side is None:
        tokens = {t for t in tokens if not (t.endswith(("left", "right")))}
    terms, done = [], set()
    for t in sorted(tokens):
        if t in done:
            continue
        upper = _PSEUDO_UPPER if t.startswith("pseudo:") else MAX_GAIN
        base = parse_token(t)[0]
        twin = _mirror_name(base) if side is None else None
        if twin is not None:
            t2 = twin + t[len(base):]
            done.update((t, t2))
            pair = tuple(sorted((t, t2)))
            terms.append(BasisTerm("m:" + "+".join(pair), Recipe("unit", "custom", pair, (1.0, 1.0)), upper))
        else:
            done.add(t)
            terms.append(BasisTerm("m:" + t, Recipe("unit", "custom", (t,), (1.0,)), upper))
    controls = ["jaw_open", "jaw_forward"]
    if name in ("jawLeft", "mouthLeft") or (name.startswith("mouth") and side == "_L"):
        controls.append("jaw_left")
    if name in ("jawRight", "mouthRight") or (name.startswith("mouth") and side == "_R"):
        controls.append("jaw_right")
    if name == "mouthClose":
        controls.append("jaw_close")
    if name.startswith(("eye", "cheek", "brow")):
        for s in ["B"] if side is None else [side[1]]:
            controls += [f"lid_close_{s}", f"lid_open_{s}", f"lid_raise_{s}", f"lid_drop_{s}"]
    for c in controls:
        _, upper = _CONTROL_UNITS[c]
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


def _gaze(default: Recipe) -> Recipe | None:
    """The default's gaze alone: kept as is (it turns separate eyeballs), its lid motion a fixed offset."""
    if not any(default.eye_yaw + default.eye_pitch):
        return None
    return Recipe("gaze", eye_yaw=default.eye_yaw, eye_pitch=default.eye_pitch)


def _recipe_from_coefficients(default: Recipe, terms: list[BasisTerm], coef: NDArray, rounding: int = 4) -> Recipe:
    """The recipe of fitted coefficients (muscle activations unscaled: they may exceed 1, see :func:`fold_gains`)."""
    acts: dict[str, float] = {}
    out = replace(default, muscles=(), activations=(), jaw_open=0.0, jaw_forward=0.0, jaw_sideways=0.0,
                  eyelid_upper=(0.0, 0.0), eyelid_lower=(0.0, 0.0))
    for t, a in zip(terms, coef):
        a = round(float(a), rounding)
        if a <= 1e-3:
            continue
        if t.key.startswith("m:"):
            for tok in t.key[2:].split("+"):
                acts[tok] = acts.get(tok, 0.0) + a
        else:
            out = _control_recipe(out, t.key[2:], a)
    keys = tuple(sorted(acts))
    r = 10**rounding
    out = replace(out, muscles=keys, activations=tuple(acts[k] for k in keys), eye_yaw=default.eye_yaw,
                  eye_pitch=default.eye_pitch, jaw_open=round(out.jaw_open * r) / r,
                  jaw_forward=round(out.jaw_forward * r) / r, jaw_sideways=round(out.jaw_sideways * r) / r,
                  eyelid_upper=tuple(round(x * r) / r for x in out.eyelid_upper),
                  eyelid_lower=tuple(round(x * r) / r for x in out.eyelid_lower))
    return out


def fold_gains(recipes, rounding: int = 4) -> tuple[list[Recipe], dict[str, float]]:
    """Fold activations above 1 into one contraction gain per muscle shared by every recipe.

    Returns
    -------
    recipes : list of Recipe
        Activations divided by their muscle's gain (in [0, 1]).
    gains : dict[str, float]
        Per muscle the largest activation any recipe gave it (at least 1).
    """
    gains: dict[str, float] = {}
    for r in recipes:
        for t, a in zip(r.muscles, r.activations):
            if not t.startswith("pseudo:"):
                base = parse_token(t)[0]
                gains[base] = max(gains.get(base, 1.0), float(a))
    out = []
    for r in recipes:
        acts = tuple(min(round(float(a) / (1.0 if t.startswith("pseudo:") else gains.get(parse_token(t)[0], 1.0)),
                               rounding), 1.0) for t, a in zip(r.muscles, r.activations))
        out.append(replace(r, activations=acts))
    return out, {k: round(v, rounding) for k, v in sorted(gains.items())}


def _bounded_fit(gram: NDArray, rhs: NDArray, upper: NDArray) -> NDArray:
    """argmin ``x'Gx - 2 c'x`` over ``0 <= x <= upper`` (BVLS on the Cholesky factor of G)."""
    k = len(rhs)
    g = gram + np.eye(k) * (1e-9 * max(float(np.trace(gram)) / max(k, 1), 1e-30))
    lower, _ = cho_factor(g, lower=True)
    lower = np.tril(lower)
    a = lower.T
    b = solve_triangular(lower, rhs, lower=True)
    return lsq_linear(a, b, bounds=(np.zeros(k), upper), method="bvls").x


#: per lip, the pseudo-actuators that turn it into the mouth and those that turn it out of it: a
#: fit may use one direction per lip, never both (a turn in and a turn out of the same lip sum to a
#: pull of the whole cross-section toward its pivot, which thins the lip instead of turning it)
LIP_DIRECTIONS = (
    (("m:pseudo:lip_roll_upper", "m:pseudo:lip_turn_upper"), ("m:pseudo:lip_turn_out_upper",)),
    (("m:pseudo:lip_roll_lower", "m:pseudo:lip_turn_lower"), ("m:pseudo:lip_turn_out_lower",)),
)


def _one_way_fit(gram: NDArray, rhs: NDArray, upper: NDArray, keys: list[str]) -> NDArray:
    """:func:`_bounded_fit` with each lip turned one way only (:data:`LIP_DIRECTIONS`).

    Where the free fit turns a lip both into and out of the mouth, the direction with the smaller
    summed coefficient is dropped and the fit repeated without it.

    Parameters
    ----------
    gram : (k, k) float64
    rhs : (k,) float64
    upper : (k,) float64
        Upper bounds of the coefficients.
    keys : list of str
        The k basis terms' keys (:attr:`BasisTerm.key`).

    Returns
    -------
    (k,) float64
        The coefficients, zero on dropped terms.
    """
    col = {k: i for i, k in enumerate(keys)}
    allowed = np.ones(len(keys), bool)
    for _ in range(len(LIP_DIRECTIONS) + 1):
        i = np.flatnonzero(allowed)
        x = np.zeros(len(keys))
        x[i] = _bounded_fit(gram[np.ix_(i, i)], rhs[i], upper[i])
        clash = False
        for into, out in LIP_DIRECTIONS:
            a = [col[k] for k in into if k in col]
            b = [col[k] for k in out if k in col]
            if x[a].sum() > 1e-3 and x[b].sum() > 1e-3:
                allowed[b if x[b].sum() < x[a].sum() else a] = False
                clash = True
        if not clash:
            break
    return x


def _travel_length(muscle) -> float:
    """Reference length for :data:`MAX_SKIN_TRAVEL` (file units)."""
    if muscle.kind == "sphincter":
        if muscle.semi_axes is not None:
            return float(np.max(muscle.semi_axes))
        return 0.5 * float(muscle.length)
    return float(muscle.length)


def fit_recipes(heads: list[CalibrationHead], names=None, settings=None, refine: int = 5,
                refine_heads: int = 12) -> tuple[list[Recipe], dict]:
    """Fit ARKit recipes on training heads.

    Parameters
    ----------
    heads : list of CalibrationHead
    names : iterable of str, optional
        ARKit names to fit (default: every one the heads have references for).
    settings : SolverSettings, optional
    refine : int
        Defect-correction rounds after the linear fit (0: linear fit only).
    refine_heads : int
        How many of the heads (the first ones) the rounds solve for real.

    Returns
    -------
    recipes : list of Recipe
        Fitted recipes with activations folded into gains (:func:`fold_gains`).
    info : dict
        Per name ``train_relative_error`` (linear fit, all heads),
        ``solved_relative_error`` (solved, refinement heads, per round) and
        ``at_bound`` (terms whose coefficient sits at its upper bound);
        ``"_gains"``: per muscle contraction gain; ``"_limits"``: per muscle
        activation limit from :data:`MAX_SKIN_TRAVEL`.
    """
    from usd_autorig.simulation.model import build_model

    muscles = {m.name: m for h in heads for m in h.muscles}
    muscle_names = sorted(muscles)
    sphincters = sorted(n for n, m in muscles.items() if m.kind == "sphincter")
    defaults = {r.name: r for r in default_recipes(muscle_names) if r.category == "arkit"}
    names = [n for n in (names or ARKIT_52) if all(n in h.references for h in heads)]
    term_sets = {n: basis_terms(defaults[n], muscle_names, sphincters) for n in names}
    units: dict[str, Recipe] = {"m:" + m: Recipe("unit", "custom", (m,), (1.0,)) for m in muscle_names}
    for terms in term_sets.values():
        for t in terms:
            units.setdefault(t.key, t.unit)
    gaze = {n: g for n in names if (g := _gaze(defaults[n])) is not None}
    keys = sorted(units)
    col = {k: i for i, k in enumerate(keys)}
    nk = len(keys)
    gram = np.zeros((nk, nk))
    rhs = {n: np.zeros(nk) for n in names}
    bb = dict.fromkeys(names, 0.0)  # |target|^2 (reference minus gaze offset)
    ref2 = dict.fromkeys(names, 0.0)  # |reference|^2
    travel: dict[str, list[float]] = {m: [] for m in muscle_names}
    kept = []  # (head, columns (p, K) float32, targets {name: (p,)}, offsets {name: (p,)})
    n_refine = min(refine_heads, len(heads)) if refine > 0 else 0
    for hi, h in enumerate(heads):
        t0 = time.perf_counter()
        model = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls, settings=settings, gains={})
        recipes = [replace(units[k], name=k) for k in keys] + [replace(g, name="g:" + n) for n, g in gaze.items()]
        sols = dict(zip([r.name for r in recipes], model.solve(recipes)))
        scale = h.controls.face_size
        for m in muscle_names:
            if m in {x.name for x in h.muscles}:
                own = next(x for x in h.muscles if x.name == m)
                peak = float(np.linalg.norm(sols["m:" + m], axis=1).max())
                travel[m].append(peak / max(_travel_length(own), 1e-12))
        cols = np.stack([(sols[k][h.mask] / scale).ravel() for k in keys], axis=1)
        gram += cols.T @ cols
        offs, tgts = {}, {}
        for n in names:
            off = (sols["g:" + n][h.mask] / scale).ravel() if n in gaze else 0.0
            b = (h.references[n][h.mask] / scale).ravel() - off
            rhs[n] += cols.T @ b
            bb[n] += float(b @ b)
            ref2[n] += float(np.sum((h.references[n][h.mask] / scale) ** 2))
            if hi < n_refine:
                offs[n], tgts[n] = off, b
        if hi < n_refine:
            kept.append((h, cols.astype(np.float32), tgts, offs))
        log.info("head %d/%d: basis of %d terms in %.1fs", hi + 1, len(heads), nk, time.perf_counter() - t0)
    limits = {m: float(min(MAX_GAIN, MAX_SKIN_TRAVEL / max(np.median(v), 1e-12))) if v else 1.0
              for m, v in travel.items()}

    def upper(t: BasisTerm) -> float:
        if t.key.startswith("m:") and not t.key.startswith("m:pseudo:"):
            return min(t.upper, *(limits.get(parse_token(tok)[0], 1.0) for tok in t.key[2:].split("+")))
        return t.upper

    bounds = {n: np.array([upper(t) for t in term_sets[n]]) for n in names}
    idx = {n: np.array([col[t.key] for t in term_sets[n]]) for n in names}
    keys_of = {n: [t.key for t in term_sets[n]] for n in names}
    correction = {n: np.zeros(nk) for n in names}
    step = dict.fromkeys(names, 1.0)
    scale_up = len(heads) / max(n_refine, 1)
    coefs = {}
    history: dict[str, list[float]] = {n: [] for n in names}
    best: dict[str, tuple] = {}  # per name: (solved error, coefficients, correction in, correction out)
    for rnd in range(refine + 1):
        for n in names:
            i = idx[n]
            coefs[n] = _one_way_fit(gram[np.ix_(i, i)], (rhs[n] - correction[n])[i], bounds[n], keys_of[n])
        if n_refine == 0:
            break
        # solve the fitted recipes for real (unscaled activations, no gains) on the refinement heads
        raw = [_recipe_from_coefficients(defaults[n], term_sets[n], coefs[n]) for n in names]
        err_num = dict.fromkeys(names, 0.0)
        err_den = dict.fromkeys(names, 0.0)
        new_corr = {n: np.zeros(nk) for n in names}
        for h, cols, tgts, offs in kept:
            model = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls, settings=settings, gains={})
            sols = model.solve(raw)
            scale = h.controls.face_size
            for n, d in zip(names, sols):
                real = (d[h.mask] / scale).ravel() - offs[n]
                i = idx[n]
                err_num[n] += float(np.sum((real - tgts[n]) ** 2))
                err_den[n] += float(np.sum((tgts[n] + offs[n]) ** 2))
                mismatch = real - cols[:, i].astype(np.float64) @ coefs[n]
                new_corr[n] += cols.T.astype(np.float64) @ mismatch
        for n in names:
            e = float(np.sqrt(err_num[n] / max(err_den[n], 1e-30)))
            history[n].append(round(e, 4))
            out_corr = scale_up * new_corr[n]
            # relaxed step, backtracking: a round that made the name worse halves its step, taken
            # again from the best round so far
            if n not in best or e < best[n][0]:
                best[n] = (e, coefs[n].copy(), correction[n], out_corr)
            else:
                step[n] *= 0.5
            _, _, c_in, c_out = best[n]
            correction[n] = c_in + step[n] * (c_out - c_in)
        log.info("round %d: median solved error %.4f", rnd, float(np.median([history[n][-1] for n in names])))
    out, info = [], {}
    for n in names:
        x = best[n][1] if n in best else coefs[n]
        i = idx[n]
        g, c = gram[np.ix_(i, i)], rhs[n][i]
        lin = float(np.sqrt(max(x @ g @ x - 2 * c @ x + bb[n], 0.0) / max(ref2[n], 1e-30)))
        rec = _recipe_from_coefficients(defaults[n], term_sets[n], x)
        out.append(replace(rec, calibrated=True))
        info[n] = {"train_relative_error": round(lin, 4), "solved_relative_error": history[n],
                   "at_bound": [t.key for t, a, u in zip(term_sets[n], x, bounds[n]) if a >= 0.999 * u]}
    scaled, gains = fold_gains(out)
    info["_gains"] = gains
    info["_limits"] = {k: round(v, 4) for k, v in sorted(limits.items())}
    return scaled, info


def lid_closure(head: CalibrationHead, displacement: NDArray) -> dict[str, float]:
    """Fraction of each eye's lid gap a shape closes (1: shut, 0: as at rest, < 0: wider).

    Parameters
    ----------
    head : CalibrationHead
        With ``lids`` (vertex pairs across each lid gap).
    displacement : (n, 3) float
        The shape, file space.
    """
    out = {}
    for eye, pairs in sorted((head.lids or {}).items()):
        a, b = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        rest = np.linalg.norm(head.vertices[a] - head.vertices[b], axis=1).mean()
        now = np.linalg.norm((head.vertices + displacement)[a] - (head.vertices + displacement)[b], axis=1).mean()
        out[eye] = float(1.0 - now / max(rest, 1e-12))
    return out


def evaluate(heads: list[CalibrationHead], recipes, settings=None, gains=None) -> dict[str, dict]:
    """Solve recipes on (held-out) heads; per name the relative error and cosine to the references.

    Returns
    -------
    dict[str, dict]
        ``{name: {"relative_error": [..per head..], "cosine": [...]}}``; the
        relative error is ``|ours - theirs| / |theirs|`` over the head's mask.
        ``eyeBlink*`` also get ``lid_closure`` and ``reference_lid_closure``
        (that eye's closure, :func:`lid_closure`) when the heads have lids.
    """
    from usd_autorig.simulation.model import simulate_expressions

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
            eye = "Left" if r.name == "eyeBlinkLeft" else "Right" if r.name == "eyeBlinkRight" else None
            if eye and h.lids and eye in h.lids:
                out[r.name].setdefault("lid_closure", []).append(lid_closure(h, shapes[r.name])[eye])
                out[r.name].setdefault("reference_lid_closure", []).append(lid_closure(h, h.references[r.name])[eye])
    return out


# ----------------------------------------------------------------------------- ICT driver


def ict_template(vertices, faces, landmarks68):
    """The ICT muscle template (:func:`usd_autorig.training.templates.ict_muscles`) and Multi-PIE-68 face controls."""
    from usd_autorig.expressions.controls import controls_from_multipie68
    from usd_autorig.training.templates import ict_muscles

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
    lm = data["landmarks_multipie68"]
    # Multi-PIE 68: upper lid 37, 38 over lower lid 41, 40 (subject's right eye), 43, 44 over 47, 46 (left)
    lids = {"Right": [(int(lm[37]), int(lm[41])), (int(lm[38]), int(lm[40]))],
            "Left": [(int(lm[43]), int(lm[47])), (int(lm[44]), int(lm[46]))]}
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
        heads.append(CalibrationHead(v, faces, muscles, None, controls, refs, mask, lids))
    return heads


def load_muscle_factory(spec: str):
    """The ``module:function`` an importable module names, returning (muscles, controls) for a head.

    Raises
    ------
    InputError
        When ``spec`` is not ``module:function`` or the function cannot be found.
    """
    module, _, func = spec.rpartition(":")
    if not module or not func or module.endswith(".py") or "/" in module:
        raise InputError(f"--muscles {spec!r}: expected module:function (an importable module, not a file path)")
    try:
        return getattr(importlib.import_module(module), func)
    except (ImportError, AttributeError) as error:
        raise InputError(f"--muscles {spec!r}: {error}") from None


def calibrate(ict, train_seeds, test_seeds, *, muscles: str | None = None, refine: int = 5,
              refine_heads: int = 12, train_label: str = "", test_label: str = "") -> tuple[str, dict, dict]:
    """Fit the ARKit recipes on ICT identities ``train_seeds`` and score them on ``test_seeds``.

    Parameters
    ----------
    ict : str or Path
        ``ict_facekit_model.npz``.
    train_seeds, test_seeds : sequence of int
        Identity seeds of the fit and of the held-out check (disjoint).
    muscles : str, optional
        ``module:function`` giving (muscles, controls) for (vertices, faces,
        landmarks68); default: the ICT muscle template.
    refine, refine_heads : int
        Defect-correction rounds after the linear fit, and training heads solved
        for real in each.
    train_label, test_label : str
        How the seeds were given, recorded in the outputs.

    Returns
    -------
    recipes_json : str
        The library (fitted ARKit recipes, the others as they were), as
        ``usd_autorig/_data/expressions.json`` holds it.
    report : dict
        Per shape scores on the held-out heads, gains, limits and seconds.
    summary : dict of str to dict
        Per shape median relative error and cosine (and lid closures).
    """
    if set(train_seeds) & set(test_seeds):
        raise InputError("training and held-out seeds overlap")
    factory = load_muscle_factory(muscles) if muscles else None
    t0 = time.perf_counter()
    train = ict_heads(ict, train_seeds, factory)
    recipes, info = fit_recipes(train, refine=refine, refine_heads=refine_heads)
    t1 = time.perf_counter()
    del train
    gains, limits = info.pop("_gains"), info.pop("_limits")
    test = ict_heads(ict, test_seeds, factory)
    ev = evaluate(test, recipes, gains=gains)
    t2 = time.perf_counter()
    summary = {}
    for n, v in ev.items():
        summary[n] = {"median_relative_error": round(float(np.median(v["relative_error"])), 4),
                      "median_cosine": round(float(np.median(v["cosine"])), 4), **info.get(n, {})}
        for k in ("lid_closure", "reference_lid_closure"):
            if k in v:
                summary[n]["median_" + k] = round(float(np.median(v[k])), 4)
    rel = [s["median_relative_error"] for s in summary.values()]
    cos = [s["median_cosine"] for s in summary.values()]
    meta = {"fitted_on": f"ICT-FaceKit identities, seeds {train_label}", "held_out": f"seeds {test_label}",
            "train_seeds": train_label, "test_seeds": test_label, "muscle_gains": gains, "activation_limits": limits,
            "max_skin_travel": MAX_SKIN_TRAVEL, "refine_rounds": refine, "refine_heads": refine_heads,
            "held_out_median_relative_error": round(float(np.median(rel)), 4),
            "held_out_median_cosine": round(float(np.median(cos)), 4),
            "muscles": muscles or "usd_autorig.training.templates.ict_muscles",
            "method": "bounded least squares over solved unit fields (normal equations), defect-corrected"}
    fitted = {r.name for r in recipes}
    others = [r for r in default_recipes() if r.category == "arkit" and r.name not in fitted]
    report = {"names": summary, "muscle_gains": gains, "activation_limits": limits,
              "seconds": {"fit": round(t1 - t0, 1), "evaluate": round(t2 - t1, 1)},
              "median_relative_error": meta["held_out_median_relative_error"],
              "median_cosine": meta["held_out_median_cosine"]}
    return recipes_to_json(recipes + others, meta), report, summary
