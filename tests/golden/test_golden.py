"""Golden files: the USD layer and the glTF JSON of a small synthetic rig, against baselines.

As OpenUSD's ``testenv/<test>/baseline/`` files are diffed, the comparison is structural: prim paths,
prim types, applied schemas, property names and types, relationship targets, metadata and array
lengths must match exactly; numbers match within a tolerance (``np.allclose``), so a change of
rounding in the last float bit does not fail while any change of structure or of a value does.

The rig: the two-mesh synthetic head of ``tests/_synth.py`` (a textured UV sphere and a moved,
scaled grid) with one Gaussian bump per shape for five ARKit names, baked by ``bake_usd`` (SkelRoot,
Skeleton, BlendShapes, the emotion clip) with three ``AutorigExpression`` prims, and by ``bake_gltf``.

Regenerate the baselines after an intended change of the output, then review their diff::

    USD_AUTORIG_REGEN_GOLDEN=1 PYTHONPATH=. python -m pytest tests/golden

(the run rewrites ``tests/golden/baseline/`` and fails, so a regeneration is never silent).
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest

import usd_autorig  # registers the schema
from _synth import bump_shapes, head_stage, two_part_head
from usd_autorig.bake.gltf import bake_gltf
from usd_autorig.bake.usd import bake_usd
from usd_autorig.expressions.recipes import library
from usd_autorig.usd.expressions import author_expressions

BASELINE = Path(__file__).resolve().parent / "baseline"
REGENERATE = os.environ.get("USD_AUTORIG_REGEN_GOLDEN") == "1"
SHAPES = ("jawOpen", "eyeBlinkLeft", "eyeBlinkRight", "mouthSmileLeft", "browInnerUp")
RTOL, ATOL = 1e-6, 1e-6


def _rig():
    head = two_part_head(n_lat=6, n_lon=8)
    shapes = bump_shapes(head, SHAPES, radius=0.4, amplitude=0.1)
    stage, paths = head_stage(head)
    bake_usd(stage, head, paths, shapes)
    recipes = [r for r in library() if r.name in SHAPES[:3]]
    author_expressions(stage, "/Head/Expressions", recipes)
    glb = bake_gltf(head, shapes).glb
    return stage.GetRootLayer().ExportToString(), glb


def _glb_json(glb: bytes) -> dict:
    length, kind = struct.unpack_from("<II", glb, 12)
    assert kind == 0x4E4F534A  # "JSON"
    return json.loads(glb[20 : 20 + length])


# --------------------------------------------------------------------------- USD


def _value(value):
    """A USD value as plain data: ('array', shape, float64 numbers) or the value itself."""
    if value is None:
        return None
    if isinstance(value, str | bool | int):
        return value
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return str(value)
    return ("array", arr.shape, arr)


def _describe(usda: str) -> dict:
    from pxr import Sdf, Usd

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(usda)
    stage = Usd.Stage.Open(layer)
    out = {"/": {"defaultPrim": str(layer.defaultPrim), "metersPerUnit": stage.GetMetadata("metersPerUnit"),
                 "upAxis": str(stage.GetMetadata("upAxis")),
                 "time": (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond())}}
    for prim in stage.Traverse():
        props = {}
        for prop in prim.GetAuthoredProperties():
            if isinstance(prop, Usd.Relationship):
                props[prop.GetName()] = ("rel", tuple(str(t) for t in prop.GetTargets()))
                continue
            samples = prop.GetTimeSamples()
            values = [_value(prop.Get(t)) for t in samples] if samples else [_value(prop.Get())]
            props[prop.GetName()] = (str(prop.GetTypeName()), tuple(samples), values)
        out[str(prim.GetPath())] = {"type": str(prim.GetTypeName()), "schemas": tuple(prim.GetAppliedSchemas()),
                                    "kind": Usd.ModelAPI(prim).GetKind(), "properties": props}
    return out


def _compare(a, b, where: str, problems: list[str]) -> None:
    """Structure exactly, numbers within tolerance; appends one line per difference."""
    if isinstance(a, tuple) and len(a) == 3 and a[0] == "array":
        if not (isinstance(b, tuple) and len(b) == 3 and b[0] == "array"):
            problems.append(f"{where}: array vs {type(b).__name__}")
        elif a[1] != b[1]:
            problems.append(f"{where}: shape {a[1]} vs baseline {b[1]}")
        elif not np.allclose(a[2], b[2], rtol=RTOL, atol=ATOL, equal_nan=True):
            worst = float(np.nanmax(np.abs(a[2] - b[2]))) if a[2].size else 0.0
            problems.append(f"{where}: values differ (largest {worst:.3g})")
    elif isinstance(a, dict) and isinstance(b, dict):
        if sorted(a) != sorted(b):
            problems.append(f"{where}: keys {sorted(set(a) ^ set(b))} only on one side")
        for k in sorted(set(a) & set(b), key=str):
            _compare(a[k], b[k], f"{where}/{k}", problems)
    elif isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            problems.append(f"{where}: {len(a)} items vs baseline {len(b)}")
        for k, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{where}[{k}]", problems)
    elif isinstance(a, float | int) and isinstance(b, float | int) and not isinstance(a, bool) \
            and not isinstance(b, bool):
        if not np.isclose(a, b, rtol=RTOL, atol=ATOL):
            problems.append(f"{where}: {a!r} vs baseline {b!r}")
    elif a != b:
        problems.append(f"{where}: {a!r} vs baseline {b!r}")


def _check(name: str, fresh_text: str, describe) -> None:
    # the package version is written into both files; a release must not need new baselines
    fresh_text = fresh_text.replace(usd_autorig.__version__, "VERSION")
    path = BASELINE / name
    if REGENERATE:
        path.write_text(fresh_text, encoding="utf-8")
        pytest.fail(f"regenerated {path}: review its diff and run again without USD_AUTORIG_REGEN_GOLDEN")
    assert path.is_file(), f"{path} is missing: regenerate (see this module's docstring)"
    problems: list[str] = []
    _compare(describe(fresh_text), describe(path.read_text(encoding="utf-8")), name, problems)
    assert not problems, "\n".join(problems[:40])


def test_usd_layer_matches_its_baseline():
    usda, _ = _rig()
    _check("synthetic_rig.usda", usda, _describe)


def test_gltf_json_matches_its_baseline():
    _, glb = _rig()
    _check("synthetic_rig.gltf.json", json.dumps(_glb_json(glb), indent=1, sort_keys=True) + "\n", json.loads)


def test_the_comparison_catches_structure_and_values():
    """The differ is not blind: a renamed prim, a shorter array and a moved point are all reported."""
    usda, glb = _rig()
    base = _describe(usda)
    problems: list[str] = []
    _compare(_describe(usda.replace("jawOpen", "jawOpened")), base, "usd", problems)
    assert any("only on one side" in p for p in problems)
    doc = _glb_json(glb)
    moved = json.loads(json.dumps(doc))
    moved["accessors"][0]["max"][0] += 1e-3
    shorter = json.loads(json.dumps(doc))
    shorter["meshes"][0]["extras"]["targetNames"].pop()
    for changed, expect in ((moved, "vs baseline"), (shorter, "items vs baseline")):
        problems = []
        _compare(changed, doc, "gltf", problems)
        assert any(expect in p for p in problems), problems
    problems = []
    _compare(json.loads(json.dumps(doc)), doc, "gltf", problems)
    assert problems == []
