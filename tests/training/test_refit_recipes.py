"""Tests of scripts/refit_recipes.py: fitted recipes merged into a library without touching the rest."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from usd_autorig.expressions.recipes import Recipe, recipes_from_json, recipes_to_json

_SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "refit_recipes.py"


def _merge():
    spec = importlib.util.spec_from_file_location("refit_recipes", _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.merge


def test_refitted_recipes_replace_their_names_and_keep_every_other_recipe_and_gain(caplog):
    merge = _merge()
    library = [Recipe("browInnerUp", "arkit", ("frontalis_med_L",), (1.0,)),
               Recipe("eyeWideLeft", "arkit", ("frontalis_med_L", "orb_oculi_L:upper"), (0.01, 0.2)),
               Recipe("jawOpen", "arkit", (), (), jaw_open=20.0)]
    text = recipes_to_json(library, {"muscle_gains": {"frontalis_med_L": 4.0, "orb_oculi_L": 2.0}})
    # fitted with gains 2 and 1.5: raw activations 0.5 * 2 = 1 and 1.0 * 1.5 = 1.5
    fitted = [Recipe("browInnerUp", "arkit", ("frontalis_med_L", "orb_oculi_L:upper"), (0.5, 1.0))]
    gains = {"frontalis_med_L": 2.0, "orb_oculi_L": 1.5}
    out = json.loads(merge(text, fitted, gains, {"names": ["browInnerUp"]}))
    by = {r["name"]: r for r in out["recipes"]}
    # re-expressed over the library's gains: 1 / 4 and 1.5 / 2
    assert by["browInnerUp"]["activations"] == {"frontalis_med_L": 0.25, "orb_oculi_L:upper": 0.75}
    before = {r["name"]: r for r in json.loads(text)["recipes"]}
    assert by["eyeWideLeft"] == before["eyeWideLeft"] and by["jawOpen"] == before["jawOpen"]
    assert out["meta"]["muscle_gains"] == {"frontalis_med_L": 4.0, "orb_oculi_L": 2.0}
    assert out["meta"]["refits"] == [{"names": ["browInnerUp"]}]
    # a muscle whose gain the fit sets: the refitted recipe is over the new gain, the others keep
    # their activations; an activation above 1 over a kept gain is clipped and logged
    with caplog.at_level("WARNING"):
        out = json.loads(merge(text, fitted, {"frontalis_med_L": 2.0, "orb_oculi_L": 3.0}, {}, ("frontalis_med_L",)))
    by = {r["name"]: r for r in out["recipes"]}
    assert by["browInnerUp"]["activations"] == {"frontalis_med_L": 0.5, "orb_oculi_L:upper": 1.0}
    assert "clipped" in caplog.text
    assert out["meta"]["muscle_gains"]["frontalis_med_L"] == 2.0
    assert by["eyeWideLeft"]["activations"] == before["eyeWideLeft"]["activations"]
    assert [r.name for r in recipes_from_json(json.dumps(out))] == ["browInnerUp", "eyeWideLeft", "jawOpen"]
