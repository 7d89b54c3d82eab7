"""Tests of recipe calibration: basis terms, gain folding, lid closure, a fit that recovers known recipes."""

from __future__ import annotations

import json
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

from usd_autorig.expressions.recipes import ARKIT_52, DEFAULT_MUSCLES, Recipe, default_recipes, recipes_to_json
from usd_autorig.training.calibrate import (
    MAX_GAIN,
    CalibrationHead,
    basis_terms,
    fit_recipes,
    fold_gains,
    ict_heads,
    ict_reference_name,
    lid_closure,
)

SPHINCTERS = ("orb_oris", "orb_oculi_R", "orb_oculi_L")


def _terms(name):
    d = {r.name: r for r in default_recipes() if r.category == "arkit"}[name]
    return basis_terms(d, DEFAULT_MUSCLES, SPHINCTERS)


def _tokens(terms):
    return [tok for t in terms if t.key.startswith("m:") for tok in t.key[2:].split("+")]


def test_sided_shapes_use_their_own_side_only():
    for name, own, other in (("mouthSmileLeft", "_L", "_R"), ("browDownRight", "_R", "_L"),
                             ("mouthLeft", "_L", "_R")):
        terms = _terms(name)
        toks = _tokens(terms)
        assert any(t.split(":")[0].endswith(own) for t in toks)
        assert not any(t.split(":")[0].endswith(other) for t in toks if not t.startswith("pseudo:")), name
        assert "mentalis" in toks and "orb_oris" in toks  # midline muscles are candidates for every shape
    assert "orb_oris:press:left" in _tokens(_terms("mouthPressLeft"))
    assert not any(t.endswith(":right") for t in _tokens(_terms("mouthPressLeft")))
    keys = [t.key for t in _terms("jawLeft")]
    assert "c:jaw_left" in keys and "c:jaw_right" not in keys
    eye = [t.key for t in _terms("eyeBlinkLeft")]
    assert "c:lid_close_L" in eye and not any(k.endswith("_R") for k in eye)
    assert "c:jaw_close" in [t.key for t in _terms("mouthClose")]
    assert "c:jaw_close" not in [t.key for t in _terms("jawOpen")]


def test_midline_shapes_tie_mirrored_muscles():
    terms = _terms("mouthPucker")
    pairs = [t for t in terms if "+" in t.key]
    assert pairs, "bilateral muscles of a midline shape are tied"
    for t in pairs:
        a, b = t.key[2:].split("+")
        assert a.split(":")[0][:-2] == b.split(":")[0][:-2] and {a.split(":")[0][-2:], b.split(":")[0][-2:]} == {"_L", "_R"}
        assert t.unit.activations == (1.0, 1.0)
    # every bilateral muscle of the rig appears, each side exactly once
    toks = _tokens(terms)
    assert len(toks) == len(set(toks))
    assert {"zyg_major_L", "zyg_major_R", "orb_oris:pucker:upper"} <= set(toks)
    # ICT splits two midline shapes into halves
    assert ict_reference_name("browInnerUp") == ["browInnerUp_L", "browInnerUp_R"]
    assert ict_reference_name("mouthSmileLeft") == ["mouthSmile_L"]
    assert ict_reference_name("jawLeft") == ["jawLeft"]


def test_fold_gains_keeps_products_and_bounds_activations():
    recipes = [Recipe("a", "arkit", ("orb_oris:press", "zyg_major_L"), (2.5, 0.5)),
               Recipe("b", "arkit", ("orb_oris", "pseudo:puff_L", "zyg_major_L"), (1.0, 0.7, 1.6))]
    folded, gains = fold_gains(recipes)
    assert gains == {"orb_oris": 2.5, "zyg_major_L": 1.6}
    for r, f in zip(recipes, folded):
        assert all(0.0 <= a <= 1.0 for a in f.activations)
        for t, a0, a1 in zip(r.muscles, r.activations, f.activations):
            g = 1.0 if t.startswith("pseudo:") else gains[t.split(":")[0]]
            assert a1 * g == pytest.approx(a0, abs=1e-4)


def test_lid_closure_of_a_gap():
    v = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    h = CalibrationHead(v, np.zeros((0, 3), np.int64), [], None, None, {}, np.ones(4, bool),
                        {"Right": [(0, 1), (2, 3)]})
    d = np.zeros_like(v)
    assert lid_closure(h, d)["Right"] == pytest.approx(0.0)
    d[[0, 2], 1] = -0.75
    assert lid_closure(h, d)["Right"] == pytest.approx(0.75)
    d[[0, 2], 1] = 0.5
    assert lid_closure(h, d)["Right"] == pytest.approx(-0.5)


def test_shipped_calibration_records_disjoint_seeds_and_bounded_recipes():
    text = resources.files("usd_autorig").joinpath("_data/expressions.json").read_text()
    data = json.loads(text)
    meta = data["meta"]

    def seeds(s):
        out = set()
        for part in s.split(","):
            a, _, b = part.partition("-")
            out |= set(range(int(a), int(b) + 1)) if b else {int(a)}
        return out

    train, test = seeds(meta["train_seeds"]), seeds(meta["test_seeds"])
    assert len(train) >= 30 and test and not (train & test)
    assert all(1.0 <= g <= MAX_GAIN for g in meta["muscle_gains"].values())
    names = [r["name"] for r in data["recipes"]]
    assert [n for n in names if n in ARKIT_52] == list(ARKIT_52)
    for r in data["recipes"]:
        assert all(0.0 <= a <= 1.0 for a in r["activations"].values()), r["name"]
        assert all(-1.0 <= x <= 1.0 for x in r["eyelid_upper"] + r["eyelid_lower"]), r["name"]


@pytest.fixture(scope="module")
def ict_head(shared_data):
    return ict_heads(str(shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz"), [3])[0]


def test_fit_recovers_known_recipes_on_a_synthetic_target(ict_head):
    """References made by the model itself from known recipes: the fit finds them again (within the
    nonlinearity of the solve and of its fold repair, which settles part of this smile)."""
    from usd_autorig.simulation.model import build_model

    h = ict_head
    truth = [Recipe("mouthSmileLeft", "arkit", ("risorius_L", "zyg_major_L"), (0.4, 1.2)),
             Recipe("jawOpen", "arkit", (), (), jaw_open=15.0)]
    model = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls, gains={})
    refs = dict(zip([r.name for r in truth], model.solve(truth)))
    head = replace(h, references=refs)
    recipes, info = fit_recipes([head], names=[r.name for r in truth], refine=1, refine_heads=1)
    gains = info["_gains"]
    by = {r.name: r for r in recipes}
    smile = {t: a * gains.get(t.split(":")[0], 1.0) for t, a in zip(by["mouthSmileLeft"].muscles,
                                                                     by["mouthSmileLeft"].activations)}
    assert smile["zyg_major_L"] == pytest.approx(1.2, abs=0.2)
    assert smile.get("risorius_L", 0.0) == pytest.approx(0.4, abs=0.15)
    # correlated neighbours may stand in for a little of the motion, never for the main muscle
    assert max(smile, key=smile.get) == "zyg_major_L"
    assert max(a for t, a in smile.items() if t not in ("zyg_major_L", "risorius_L")) < 0.25
    assert by["jawOpen"].jaw_open == pytest.approx(15.0, abs=1.5)
    # (the fold repair and skull guard make the response less linear: small muscle terms absorb it)
    assert not by["jawOpen"].muscles or max(by["jawOpen"].activations) < 0.25
    for n in ("mouthSmileLeft", "jawOpen"):
        assert min(info[n]["solved_relative_error"]) < 0.1, info[n]
        assert by[n].calibrated is True
    # same inputs -> the same JSON bytes
    again, info2 = fit_recipes([head], names=[r.name for r in truth], refine=1, refine_heads=1)
    assert recipes_to_json(again, {"g": info2["_gains"]}) == recipes_to_json(recipes, {"g": gains})


def test_every_mouth_shape_may_roll_and_turn_its_lips_in_and_out():
    from usd_autorig.expressions.actuators import LIP_TURNS

    rolls = {"pseudo:lip_roll_lower", "pseudo:lip_roll_upper", *LIP_TURNS}
    for name in ("mouthFunnel", "mouthRollLower", "mouthShrugLower", "mouthPressLeft"):
        assert rolls <= set(_tokens(_terms(name))), name
    for name in ("jawOpen", "browDownLeft", "eyeBlinkRight"):
        assert not {t for t in _tokens(_terms(name)) if t.startswith("pseudo:lip_")}, name


def test_a_fit_turns_each_lip_one_way_only():
    from usd_autorig.training.calibrate import _bounded_fit, _one_way_fit

    # columns: turn the lower lip in, turn it out, one muscle; a target that the free fit matches
    # best by both turns at once (their sum is a third column's pull, not a turn either way)
    rng = np.random.default_rng(3)
    into, out, muscle = rng.normal(size=(3, 40))
    cols = np.stack([into, out, muscle], axis=1)
    target = 0.6 * into + 0.4 * out + 0.3 * muscle
    keys = ["m:pseudo:lip_turn_lower", "m:pseudo:lip_turn_out_lower", "m:mentalis"]
    gram, rhs, upper = cols.T @ cols, cols.T @ target, np.array([1.0, 1.0, 5.0])
    free = _bounded_fit(gram, rhs, upper)
    assert free[0] > 0.5 and free[1] > 0.3  # the free fit uses both directions
    x = _one_way_fit(gram, rhs, upper, keys)
    assert x[1] == 0.0 and x[0] > 0.5 and x[2] > 0.0  # the weaker direction dropped, the rest refitted
    # with the turns in opposite lips there is no clash: the free fit stands
    other = ["m:pseudo:lip_turn_lower", "m:pseudo:lip_turn_out_upper", "m:mentalis"]
    np.testing.assert_allclose(_one_way_fit(gram, rhs, upper, other), free)
