"""
recipes.py
----------

Expression recipes: the muscle activations and jaw/eyelid/eye controls from
which one shape is solved, the default library (one shape per muscle, the
six basic emotions, Apple's 52 ARKit shapes) and their USD form
(``AutorigExpression`` prims, ``schemas/schema.usda``).

The calibrated library ships as ``usd_autorig/_data/expressions.json``
(fitted on ICT-FaceKit identities, see :mod:`usd_autorig.training.calibrate`); the
hand-written defaults of ``docs/expressions.md`` (recipes) are used for any name it lacks.
Muscle tokens may carry qualifiers (``orb_oris:pucker``,
``orb_oculi_L:lower``) and pseudo-actuators (``pseudo:puff_L``), see
:mod:`usd_autorig.expressions.actuators`.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field, replace
from importlib import resources

__all__ = [
    "Recipe",
    "ARKIT_52",
    "EMOTIONS",
    "default_recipes",
    "library",
    "muscle_gains",
    "muscle_recipes",
    "mirror_recipe",
    "recipes_to_json",
    "recipes_from_json",
]

log = logging.getLogger(__name__)

_SIDES = {"Left": "_L", "Right": "_R"}

#: Apple's 52 ARKit blendshapes, in Apple's order (ARFaceAnchor.BlendShapeLocation)
ARKIT_52: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft",
    "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight", "jawForward", "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel",
    "mouthPucker", "mouthLeft", "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft",
    "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft", "mouthPressRight",
    "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight", "browDownLeft",
    "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "cheekPuff", "cheekSquintLeft",
    "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut",
)  # fmt: skip

#: the six basic emotions
EMOTIONS: tuple[str, ...] = ("anger", "fear", "surprise", "sadness", "joy", "disgust")


@dataclass(frozen=True, slots=True)
class Recipe:
    """One expression: what to activate to make a shape (mirrors ``AutorigExpression``).

    Attributes
    ----------
    name : str
        Shape name (ARKit camelCase, an emotion, or a muscle id).
    category : str
        ``"arkit"``, ``"emotion"``, ``"muscle"`` or ``"custom"``.
    muscles : tuple of str
        Actuator tokens (muscle names, optionally ``:mode``/``:sector``, or ``pseudo:...``).
    activations : tuple of float
        Activation of each token, in [0, 1].
    jaw_open : float
        Degrees about the jaw-joint axis (positive opens).
    jaw_forward, jaw_sideways : float
        Fractions of the face width (forward; toward the subject's left).
    eyelid_upper, eyelid_lower : (float, float)
        (right, left) upper-lid closure / lower-lid raise in [-1, 1].
    eye_yaw, eye_pitch : (float, float)
        (right, left) gaze in degrees (toward the subject's left; up).
    support : str
        ``"full"``, ``"approximated"`` or ``"unsupported"``.
    note : str
        Why the shape is approximated or unsupported.
    corrective_of : str
        Name of the shape this one corrects (``mouthClose`` over ``jawOpen``), or
        empty. A corrective is solved together with that shape and baked as the
        difference, so both at weight 1 give the combined solve.
    needs_eyes : bool
        The shape moves the eyeballs (gaze): ``support`` and ``note`` say what it is without
        them, and it is fully supported on a head that has eyeballs.
    calibrated : bool
        The recipe was fitted by :mod:`usd_autorig.training.calibrate` (provenance only: not
        compared).
    """

    name: str
    category: str = "custom"
    muscles: tuple[str, ...] = ()
    activations: tuple[float, ...] = ()
    jaw_open: float = 0.0
    jaw_forward: float = 0.0
    jaw_sideways: float = 0.0
    eyelid_upper: tuple[float, float] = (0.0, 0.0)
    eyelid_lower: tuple[float, float] = (0.0, 0.0)
    eye_yaw: tuple[float, float] = (0.0, 0.0)
    eye_pitch: tuple[float, float] = (0.0, 0.0)
    support: str = "full"
    note: str = ""
    corrective_of: str = ""
    needs_eyes: bool = False
    calibrated: bool = field(default=False, compare=False)

    def __post_init__(self):
        if len(self.muscles) != len(self.activations):
            raise ValueError(f"recipe {self.name!r}: {len(self.muscles)} muscles but {len(self.activations)} activations")

    def activation_dict(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for m, a in zip(self.muscles, self.activations):
            out[m] = out.get(m, 0.0) + float(a)
        return out

    def plus(self, other: Recipe, name: str | None = None) -> Recipe:
        """The two recipes at once: activations and controls added (named ``name``, default this one's)."""
        acts = self.activation_dict()
        for t, a in other.activation_dict().items():
            acts[t] = acts.get(t, 0.0) + a
        keys = tuple(sorted(acts))

        def pair(f):
            return tuple(float(x + y) for x, y in zip(getattr(self, f), getattr(other, f)))

        return Recipe(
            name or self.name, self.category, keys, tuple(acts[k] for k in keys),
            jaw_open=self.jaw_open + other.jaw_open, jaw_forward=self.jaw_forward + other.jaw_forward,
            jaw_sideways=self.jaw_sideways + other.jaw_sideways, eyelid_upper=pair("eyelid_upper"),
            eyelid_lower=pair("eyelid_lower"), eye_yaw=pair("eye_yaw"), eye_pitch=pair("eye_pitch"),
            support=self.support, note=self.note, needs_eyes=self.needs_eyes or other.needs_eyes,
        )

    @property
    def is_zero(self) -> bool:
        return (
            not any(abs(a) > 0 for a in self.activations)
            and self.jaw_open == 0
            and self.jaw_forward == 0
            and self.jaw_sideways == 0
            and not any(self.eyelid_upper + self.eyelid_lower + self.eye_yaw + self.eye_pitch)
        )


def _r(name, category, acts=None, **kw) -> Recipe:
    acts = dict(acts or {})
    keys = tuple(sorted(acts))
    return Recipe(name, category, keys, tuple(float(acts[k]) for k in keys), **kw)


def _side(token: str, suffix: str) -> str:
    """Put a side suffix on a bilateral muscle token (``zyg_major`` -> ``zyg_major_L``)."""
    base, _, qual = token.partition(":")
    return base + suffix + (":" + qual if qual else "")


def _both(acts: dict[str, float]) -> dict[str, float]:
    out = {}
    for k, a in acts.items():
        if k in ("orb_oris", "mentalis") or k.startswith(("orb_oris:", "pseudo:", "mentalis")):
            out[k] = a
        else:
            out[_side(k, "_L")] = a
            out[_side(k, "_R")] = a
    return out


_GAZE = {"Down": (0.0, -30.0), "Up": (0.0, 25.0)}
_NO_EYES = "no separate eyeball meshes: only the eyelids follow the gaze (MUSCLES.md §1.4)"


def default_recipes(muscle_names=None) -> list[Recipe]:
    """The hand-written library of ``docs/expressions.md`` (recipes): ARKit 52, then the six emotions, then one per muscle.

    Parameters
    ----------
    muscle_names : iterable of str, optional
        Muscles of the rig, for the one-shape-per-muscle part (default: the
        26 actuators of ``docs/muscles.md`` (muscle set)).
    """
    out: list[Recipe] = []
    for side_word, sfx in _SIDES.items():
        i = 0 if sfx == "_R" else 1
        pair = lambda v: (v, 0.0) if i == 0 else (0.0, v)  # noqa: E731
        out += [
            _r(f"eyeBlink{side_word}", "arkit", {f"orb_oculi{sfx}": 0.2}, eyelid_upper=pair(1.0)),
            _r(f"eyeSquint{side_word}", "arkit", {f"orb_oculi{sfx}:lower": 0.3}, eyelid_lower=pair(0.8)),
            _r(f"eyeWide{side_word}", "arkit", {f"frontalis_med{sfx}": 0.1, f"frontalis_lat{sfx}": 0.1},
               eyelid_upper=pair(-1.0)),
        ]
        # gaze: yaw positive toward the subject's left; "In" = toward the nose
        toward_nose = -20.0 if sfx == "_L" else 20.0
        for look, (yaw, pitch) in {"Down": _GAZE["Down"], "Up": _GAZE["Up"], "In": (toward_nose, 0.0),
                                   "Out": (-toward_nose, 0.0)}.items():
            out.append(_r(f"eyeLook{look}{side_word}", "arkit", {}, eye_yaw=pair(yaw), eye_pitch=pair(pitch),
                          support="approximated", note=_NO_EYES, needs_eyes=True))
        out += [
            _r(f"mouthSmile{side_word}", "arkit", {f"zyg_major{sfx}": 1.0}),
            _r(f"mouthFrown{side_word}", "arkit", {f"dao{sfx}": 1.0}),
            _r(f"mouthDimple{side_word}", "arkit", {f"buccinator{sfx}": 1.0}),
            _r(f"mouthStretch{side_word}", "arkit", {f"risorius{sfx}": 1.0, f"dao{sfx}": 0.2}),
            _r(f"mouthPress{side_word}", "arkit", {f"orb_oris:press:{side_word.lower()}": 1.0}),
            _r(f"mouthLowerDown{side_word}", "arkit", {f"dli{sfx}": 1.0}),
            _r(f"mouthUpperUp{side_word}", "arkit", {f"lls{sfx}": 1.0}),
            _r(f"browDown{side_word}", "arkit", {f"corrugator{sfx}": 0.8, f"orb_oculi{sfx}:upper": 0.3,
                                                 f"pseudo:brow_lower{sfx}": 0.5}),
            _r(f"browOuterUp{side_word}", "arkit", {f"frontalis_lat{sfx}": 1.0}),
            _r(f"cheekSquint{side_word}", "arkit", {f"orb_oculi{sfx}:lower": 1.0, f"zyg_minor{sfx}": 0.1}),
            _r(f"noseSneer{side_word}", "arkit", {f"llsan{sfx}": 1.0, f"corrugator{sfx}": 0.2}),
        ]
    out += [
        _r("jawOpen", "arkit", {}, jaw_open=20.0),
        _r("jawForward", "arkit", {}, jaw_forward=0.05),
        _r("jawLeft", "arkit", {}, jaw_sideways=0.06),
        _r("jawRight", "arkit", {}, jaw_sideways=-0.06),
        _r("mouthClose", "arkit", {"orb_oris:press": 0.6, "mentalis": 0.3}, corrective_of="jawOpen",
           note="corrective: lips sealed over jawOpen; alone it presses the lips"),
        _r("mouthFunnel", "arkit", {"orb_oris:funnel": 1.0}, jaw_open=2.0),
        _r("mouthPucker", "arkit", {"orb_oris:pucker": 1.0}),
        _r("mouthLeft", "arkit", {"pseudo:lip_shift_L": 1.0, "zyg_major_L": 0.2, "risorius_L": 0.3},
           support="approximated", note="lateral lip shift has no muscle of its own: a lip-shift pseudo-actuator"),
        _r("mouthRight", "arkit", {"pseudo:lip_shift_R": 1.0, "zyg_major_R": 0.2, "risorius_R": 0.3},
           support="approximated", note="lateral lip shift has no muscle of its own: a lip-shift pseudo-actuator"),
        _r("mouthRollLower", "arkit", {"pseudo:lip_roll_lower": 1.0, "orb_oris:press": 0.3},
           support="approximated", note="lip roll: a lip-roll pseudo-actuator rotating the lower lip inward"),
        _r("mouthRollUpper", "arkit", {"pseudo:lip_roll_upper": 1.0, "orb_oris:press": 0.3},
           support="approximated", note="lip roll: a lip-roll pseudo-actuator rotating the upper lip inward"),
        _r("mouthShrugLower", "arkit", {"mentalis": 1.0}),
        _r("mouthShrugUpper", "arkit", {"lls_L": 0.3, "lls_R": 0.3, "orb_oris:pucker:upper": 0.5, "mentalis": 0.3}),
        _r("browInnerUp", "arkit", {"frontalis_med_L": 1.0, "frontalis_med_R": 1.0}),
        _r("cheekPuff", "arkit", {"pseudo:puff_L": 1.0, "pseudo:puff_R": 1.0, "orb_oris:press": 0.5},
           support="approximated", note="air pressure is not modelled: an outward cheek-pressure pseudo-actuator"),
        _r("tongueOut", "arkit", {"dli_L": 0.3, "dli_R": 0.3}, jaw_open=8.0, support="unsupported",
           note="no tongue mesh and joint chain: only the mouth opening a tongue would need"),
    ]
    order = {n: i for i, n in enumerate(ARKIT_52)}
    out.sort(key=lambda r: order[r.name])
    out += [
        _r("anger", "emotion", _both({"corrugator": 0.9, "orb_oculi:lower": 0.6, "orb_oris:tighten": 0.7,
                                      "mentalis": 0.3}), eyelid_upper=(-0.5, -0.5), eyelid_lower=(0.6, 0.6)),
        _r("fear", "emotion", _both({"frontalis_med": 0.8, "frontalis_lat": 0.5, "corrugator": 0.5,
                                     "risorius": 0.7, "dli": 0.2}), jaw_open=4.0, eyelid_upper=(-0.8, -0.8),
           eyelid_lower=(0.3, 0.3)),
        _r("surprise", "emotion", _both({"frontalis_med": 0.8, "frontalis_lat": 0.8}), jaw_open=6.0,
           eyelid_upper=(-0.4, -0.4)),
        _r("sadness", "emotion", _both({"frontalis_med": 0.7, "corrugator": 0.5, "dao": 0.6, "zyg_minor": 0.2,
                                        "mentalis": 0.3})),
        _r("joy", "emotion", _both({"zyg_major": 0.8, "orb_oculi:lower": 0.6, "zyg_minor": 0.1, "dli": 0.15}),
           jaw_open=1.0),
        _r("disgust", "emotion", _both({"llsan": 0.8, "lls": 0.4, "dao": 0.5, "dli": 0.4, "corrugator": 0.3,
                                        "orb_oculi:lower": 0.3}), jaw_open=1.0),
    ]
    out += muscle_recipes(muscle_names)
    return out


DEFAULT_MUSCLES = (
    "frontalis_med_R", "frontalis_med_L", "frontalis_lat_R", "frontalis_lat_L", "corrugator_R", "corrugator_L",
    "llsan_R", "llsan_L", "lls_R", "lls_L", "zyg_minor_R", "zyg_minor_L", "zyg_major_R", "zyg_major_L",
    "risorius_R", "risorius_L", "buccinator_R", "buccinator_L", "dao_R", "dao_L", "dli_R", "dli_L", "mentalis",
    "orb_oris", "orb_oculi_R", "orb_oculi_L",
)  # fmt: skip


def muscle_recipes(muscle_names=None) -> list[Recipe]:
    """One recipe per muscle at full contraction (category ``muscle``)."""
    names = list(muscle_names) if muscle_names is not None else list(DEFAULT_MUSCLES)
    return [_r(n, "muscle", {n: 1.0}) for n in names]


def mirror_recipe(recipe: Recipe, name: str | None = None) -> Recipe:
    """The left/right mirror of a recipe (``_L`` <-> ``_R`` tokens, sectors, side controls, yaw sign)."""
    def flip(t: str) -> str:
        parts = t.split(":")
        out = []
        for p in parts:
            if p.endswith("_L"):
                p = p[:-2] + "_R"
            elif p.endswith("_R"):
                p = p[:-2] + "_L"
            elif p == "left":
                p = "right"
            elif p == "right":
                p = "left"
            out.append(p)
        return ":".join(out)

    def sw(pair):
        return (pair[1], pair[0])

    return replace(
        recipe,
        name=name or recipe.name,
        muscles=tuple(flip(m) for m in recipe.muscles),
        jaw_sideways=-recipe.jaw_sideways,
        eyelid_upper=sw(recipe.eyelid_upper),
        eyelid_lower=sw(recipe.eyelid_lower),
        eye_yaw=(-recipe.eye_yaw[1], -recipe.eye_yaw[0]),
        eye_pitch=sw(recipe.eye_pitch),
    )


# ----------------------------------------------------------------------------- JSON


_FIELDS = ("jaw_open", "jaw_forward", "jaw_sideways")
_PAIRS = ("eyelid_upper", "eyelid_lower", "eye_yaw", "eye_pitch")


def recipes_to_json(recipes, meta: dict | None = None) -> str:
    """Serialise recipes (deterministic: sorted keys, rounded floats)."""
    items = []
    for r in recipes:
        d = {"name": r.name, "category": r.category,
             "activations": {m: round(float(a), 5) for m, a in zip(r.muscles, r.activations)}}
        for f in _FIELDS:
            d[f] = round(float(getattr(r, f)), 5)
        for f in _PAIRS:
            d[f] = [round(float(x), 5) for x in getattr(r, f)]
        d["support"], d["note"] = r.support, r.note
        if r.corrective_of:
            d["corrective_of"] = r.corrective_of
        extra: dict[str, object] = {}
        if r.calibrated:
            extra["calibrated"] = True
        if r.needs_eyes:
            extra["needs"] = "eyes"
        if extra:
            d["extra"] = extra
        items.append(d)
    return json.dumps({"meta": meta or {}, "recipes": items}, indent=1, sort_keys=True) + "\n"


def _extra_flags(name: str, extra) -> dict[str, bool]:
    """The typed fields that a JSON recipe's ``extra`` object gives (``{"calibrated": true, "needs": "eyes"}``,
    either key optional)."""
    extra = {} if extra is None else extra
    if (not isinstance(extra, dict) or set(extra) - {"calibrated", "needs"}
            or not isinstance(extra.get("calibrated", False), bool) or extra.get("needs", "eyes") != "eyes"):
        raise ValueError(f"recipe {name!r}: 'extra' takes only calibrated (true/false) and needs (\"eyes\"), "
                         f"not {json.dumps(extra, sort_keys=True)[:100]}")
    return {"calibrated": extra.get("calibrated", False), "needs_eyes": "needs" in extra}


def recipes_from_json(text: str) -> list[Recipe]:
    """Parse :func:`recipes_to_json` output (a recipe's ``extra`` object gives ``calibrated`` and
    ``needs_eyes``; any other key in it is an error)."""
    data = json.loads(text)
    out = []
    for d in data["recipes"]:
        acts = d.get("activations", {})
        keys = tuple(sorted(acts))
        out.append(Recipe(
            d["name"], d.get("category", "custom"), keys, tuple(float(acts[k]) for k in keys),
            **{f: float(d.get(f, 0.0)) for f in _FIELDS},
            **{f: tuple(float(x) for x in d.get(f, (0.0, 0.0))) for f in _PAIRS},
            support=d.get("support", "full"), note=d.get("note", ""), corrective_of=d.get("corrective_of", ""),
            **_extra_flags(d["name"], d.get("extra")),
        ))
    return out


def muscle_gains() -> dict[str, float]:
    """Calibrated contraction gains per muscle (multiply each muscle's K_max), from ``_data/expressions.json``.

    Calibration lets activations exceed 1 and folds the excess into one gain per
    muscle shared by every recipe, so recipes stay in [0, 1]. Empty when no
    calibrated data ships.
    """
    try:
        text = resources.files("usd_autorig").joinpath("_data/expressions.json").read_text()
    except FileNotFoundError:
        return {}
    gains = {str(k): float(v) for k, v in json.loads(text).get("meta", {}).get("muscle_gains", {}).items()}
    return symmetric_gains(gains)


def symmetric_gains(gains: dict[str, float]) -> dict[str, float]:
    """Each mirrored pair (``X_L`` / ``X_R``) at the mean of its two gains, so a symmetric head moves
    symmetrically (the calibration fits each side on its own, on shapes that are not quite mirror
    images); unpaired muscles as they are."""
    out = {}
    for name, g in gains.items():
        twin = name[:-2] + {"_L": "_R", "_R": "_L"}[name[-2:]] if name.endswith(("_L", "_R")) else None
        out[name] = round(0.5 * (g + gains[twin]), 6) if twin in gains else g
    return out


def symmetric_recipes(recipes) -> list[Recipe]:
    """Each ARKit ``...Left`` / ``...Right`` pair replaced by the mean of the recipe and the mirror of
    its twin (and that mean's mirror), so the two shapes of a pair are mirror images; the rest as is."""
    by = {r.name: r for r in recipes}
    out = []
    for r in recipes:
        side = "Left" if r.name.endswith("Left") else "Right" if r.name.endswith("Right") else None
        twin = by.get(r.name[: -len(side)] + {"Left": "Right", "Right": "Left"}[side]) if side else None
        if r.category != "arkit" or twin is None:
            out.append(r)
            continue
        m = mirror_recipe(twin, r.name)
        a, b = r.activation_dict(), m.activation_dict()
        keys = tuple(sorted(set(a) | set(b)))

        def mean(x, y):
            return round(0.5 * (float(x) + float(y)), 6)

        def pair(f):
            return tuple(mean(x, y) for x, y in zip(getattr(r, f), getattr(m, f)))

        out.append(replace(
            r, muscles=keys, activations=tuple(mean(a.get(k, 0.0), b.get(k, 0.0)) for k in keys),
            jaw_open=mean(r.jaw_open, m.jaw_open), jaw_forward=mean(r.jaw_forward, m.jaw_forward),
            jaw_sideways=mean(r.jaw_sideways, m.jaw_sideways), eyelid_upper=pair("eyelid_upper"),
            eyelid_lower=pair("eyelid_lower"), eye_yaw=pair("eye_yaw"), eye_pitch=pair("eye_pitch"),
        ))
    return out


def library(muscle_names=None) -> list[Recipe]:
    """The shipped library: calibrated recipes where ``_data/expressions.json`` has them, defaults elsewhere.

    Order: ARKit 52 (Apple's order), the six emotions, one per muscle. Left/right
    pairs are made mirror images of each other (:func:`symmetric_recipes`).
    """
    defaults = default_recipes(muscle_names)
    try:
        text = resources.files("usd_autorig").joinpath("_data/expressions.json").read_text()
        calibrated = {r.name: r for r in recipes_from_json(text)}
    except FileNotFoundError:
        log.debug("no calibrated expressions.json: using the default recipes")
        calibrated = {}
    return symmetric_recipes([calibrated.get(r.name, r) if r.category != "muscle" else r for r in defaults])


# ----------------------------------------------------------------------------- USD






