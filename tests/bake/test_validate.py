"""Tests for usd_autorig.bake.validate and ``usdautorig validate``: clean rigs pass, each defect is named."""

from __future__ import annotations

import hashlib

import numpy as np
import pygltflib
import pytest
from _synth import bump_shapes, head_stage, require_gltf_validator, two_part_head

import usd_autorig  # noqa: F401
from pxr import Sdf, Vt

from usd_autorig.bake import validate as validate_module
from usd_autorig.bake.gltf import bake_gltf
from usd_autorig.bake.usd import bake_usd
from usd_autorig.cli import main
from usd_autorig.errors import InputError, ValidationError
from usd_autorig.expressions.shape_names import EMOTIONS
from usd_autorig.bake.validate import validate, validate_gltf, validate_usd


@pytest.fixture(scope="module")
def head():
    return two_part_head()


@pytest.fixture(scope="module")
def shapes(head):
    return bump_shapes(head, ("jawOpen", "eyeBlinkLeft") + EMOTIONS)


def _rig_stage(head, shapes):
    stage, paths = head_stage(head)
    bake_usd(stage, head, paths, shapes)
    return stage, paths


@pytest.fixture
def usd_file(head, shapes, tmp_path):
    stage, _ = _rig_stage(head, shapes)
    out = tmp_path / "rig.usda"
    stage.GetRootLayer().Export(str(out))
    return out


@pytest.fixture
def glb_file(head, shapes, tmp_path):
    out = tmp_path / "rig.glb"
    bake_gltf(head, shapes, out)
    return out


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_clean_usd_passes_and_file_is_untouched(usd_file):
    before = _digest(usd_file)
    report = validate(usd_file)
    assert report.ok, report.problems
    assert report.kind == "usd" and any("UsdValidation" in c for c in report.checks)
    assert _digest(usd_file) == before


def test_clean_glb_passes_khronos_and_ours(glb_file):
    require_gltf_validator()
    before = _digest(glb_file)
    report = validate(glb_file)
    assert report.ok, report.problems
    assert "Khronos glTF-Validator" in report.checks
    assert _digest(glb_file) == before


# ---- USD defects -------------------------------------------------------------------------------


def _broken_usd(head, shapes, tmp_path, edit):
    stage, paths = _rig_stage(head, shapes)
    edit(stage, paths)
    out = tmp_path / "bad.usda"
    stage.GetRootLayer().Export(str(out))
    return validate_usd(out)


def _drop_target(stage, paths):
    rel = stage.GetPrimAtPath(paths[0]).GetRelationship("skel:blendShapeTargets")
    rel.SetTargets(rel.GetTargets()[:-1])


def _short_offsets(stage, paths):
    attr = stage.GetPrimAtPath(paths[0] + "/joy").GetAttribute("offsets")
    attr.Set(attr.Get()[:-1])


def _bad_indices(stage, paths):
    attr = stage.GetPrimAtPath(paths[0] + "/joy").GetAttribute("pointIndices")
    idx = list(attr.Get())
    idx[-1] = 10_000
    attr.Set(Vt.IntArray(idx))


def _wrong_target_type(stage, paths):
    stage.DefinePrim(paths[0] + "/notAShape", "Xform")
    rel = stage.GetPrimAtPath(paths[0]).GetRelationship("skel:blendShapeTargets")
    rel.SetTargets(rel.GetTargets()[:-1] + [Sdf.Path(paths[0] + "/notAShape")])


def _no_skel_root(stage, paths):
    stage.GetPrimAtPath("/Head").SetTypeName("Xform")


def _bad_animation(stage, paths):
    attr = stage.GetPrimAtPath("/Head/Skel/Emotions").GetAttribute("blendShapeWeights")
    attr.Set(Vt.FloatArray([0.0]), 3)


def _unknown_autorig_type(stage, paths):
    stage.DefinePrim("/Head/Rig/Thing", "AutorigBogus")


def _mistyped_landmarks(stage, paths):
    stage.DefinePrim("/Head/Rig/Landmarks", "AutorigLandmarks")
    spec = stage.GetRootLayer().GetPrimAtPath("/Head/Rig/Landmarks")
    Sdf.AttributeSpec(spec, "names", Sdf.ValueTypeNames.StringArray).default = Vt.StringArray(["a"])


def _rig_props_without_api(stage, paths):
    stage.GetPrimAtPath(paths[0]).CreateAttribute("autorig:version", Sdf.ValueTypeNames.String).Set("x")


@pytest.mark.parametrize(
    "edit, expect",
    [
        (_drop_target, "skel:blendShapeTargets"),
        (_short_offsets, "offsets for"),
        (_bad_indices, "pointIndices outside"),
        (_wrong_target_type, "not a BlendShape"),
        (_no_skel_root, "outside any SkelRoot"),
        (_bad_animation, "blendShapeWeights"),
        (_unknown_autorig_type, "AutorigBogus"),
        (_mistyped_landmarks, "the schema says"),
        (_rig_props_without_api, "AutorigRigAPI"),
    ],
)
def test_usd_defects_are_named(head, shapes, tmp_path, edit, expect):
    report = _broken_usd(head, shapes, tmp_path, edit)
    assert not report.ok
    assert any(expect in p for p in report.problems), report.problems


def test_usd_validation_validators_run(head, shapes, tmp_path):
    def no_metadata(stage, paths):
        stage.GetRootLayer().ClearDefaultPrim()

    report = _broken_usd(head, shapes, tmp_path, no_metadata)
    assert any("StageMetadataChecker" in p for p in report.problems), report.problems


# ---- glTF defects ------------------------------------------------------------------------------


def _broken_glb(glb_file, tmp_path, edit):
    g = pygltflib.GLTF2().load(str(glb_file))
    edit(g)
    out = tmp_path / "bad.glb"
    g.save_binary(str(out))
    return validate_gltf(out, khronos=False), out


@pytest.mark.parametrize(
    "edit, expect, khronos_code",
    [
        (lambda g: g.meshes[0].primitives[1].targets.pop(), "different morph target counts",
         "MESH_PRIMITIVES_UNEQUAL_TARGETS_COUNT"),
        (lambda g: g.meshes[0].weights.pop(), "mesh.weights", "MESH_INVALID_WEIGHTS_COUNT"),
        (lambda g: g.meshes[0].extras["targetNames"].pop(), "targetNames for", None),
        (lambda g: g.meshes[0].extras["targetNames"].__setitem__(1, "jawOpen"), "duplicate targetNames", None),
        (lambda g: setattr(g.accessors[g.meshes[0].primitives[0].targets[0]["POSITION"]], "max", [9.0, 9.0, 9.0]),
         "min/max differ", "ACCESSOR_MAX_MISMATCH"),
        (lambda g: g.accessors[g.meshes[0].primitives[0].targets[0]["POSITION"]].__dict__.update(min=None, max=None),
         "no min/max", None),
    ],
)
def test_glb_defects_are_named(glb_file, tmp_path, edit, expect, khronos_code):
    report, out = _broken_glb(glb_file, tmp_path, edit)
    assert not report.ok and any(expect in p for p in report.problems), report.problems
    if khronos_code:  # the Khronos validator sees the same defect
        require_gltf_validator()
        full = validate_gltf(out)
        assert any(khronos_code in p for p in full.problems), full.problems


def test_missing_validator_says_how_to_install(glb_file, monkeypatch):
    monkeypatch.setattr(validate_module, "find_gltf_validator", lambda: ("node", None))
    with pytest.raises(ValidationError) as info:
        validate(glb_file)
    text = str(info.value)
    assert "consumers.sh" in text and "npm install" in text and "USD_AUTORIG_GLTF_VALIDATOR" in text


def test_validator_found_through_env(monkeypatch, tmp_path):
    pkg = tmp_path / "node_modules" / "gltf-validator"
    pkg.mkdir(parents=True)
    (pkg / "package.json").write_text("{}")
    monkeypatch.setenv("USD_AUTORIG_GLTF_VALIDATOR", str(tmp_path))
    assert validate_module.find_gltf_validator()[1] == pkg


# ---- CLI ---------------------------------------------------------------------------------------


def test_cli_exit_codes(usd_file, head, shapes, tmp_path, capsys):
    assert main(["validate", str(usd_file)]) == 0
    assert "ok" in capsys.readouterr().out
    bad = _broken_usd(head, shapes, tmp_path, _drop_target)
    assert main(["validate", bad.path]) == 1
    out = capsys.readouterr().out
    assert "problem" in out and "skel:blendShapeTargets" in out
    garbage = tmp_path / "garbage.usda"
    garbage.write_text("#usda 1.0\n(\n this is not usd\n")
    assert main(["validate", str(garbage)]) == 2
    assert str(garbage) in capsys.readouterr().err
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a glb at all")
    assert main(["validate", "--no-khronos", str(junk)]) == 2
    assert main(["validate", str(tmp_path / "missing.usdc")]) == 2
    other = tmp_path / "head.obj"
    other.write_text("v 0 0 0\n")
    assert main(["validate", str(other)]) == 2


def test_unreadable_raises_input_error(tmp_path):
    with pytest.raises(InputError):
        validate(tmp_path / "nothing.glb")


# ---- real heads --------------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["lee_perry_smith", "ict_facekit", "makehuman", "meshmonk_template"])
def test_shared_heads_bake_and_validate(heads, source, tmp_path):
    from usd_autorig.usd.asset import create_asset, save_asset
    from usd_autorig.io.load import load

    head = load(heads[source])
    size = float(np.ptp(head.vertices[:, 0]))
    shapes = bump_shapes(head, ("jawOpen", "mouthSmileLeft") + EMOTIONS, radius=0.1 * size, amplitude=0.03 * size)
    out = tmp_path / f"{source}.usdc"
    asset = create_asset(head, out)
    bake_usd(asset.stage, head, [str(p) for p in asset.mesh_paths], shapes)
    save_asset(asset, out)
    glb = tmp_path / f"{source}.glb"
    bake_gltf(head, shapes, glb)
    report = validate_usd(out)
    assert report.ok, report.problems
    require_gltf_validator()
    report = validate_gltf(glb)
    assert report.ok, report.problems


def test_gltf_with_external_buffer(glb_file, tmp_path):
    import json
    import struct

    data = glb_file.read_bytes()
    json_len = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + json_len])
    bin_len = struct.unpack_from("<I", data, 20 + json_len)[0]
    blob = data[28 + json_len : 28 + json_len + bin_len]
    (tmp_path / "split.bin").write_bytes(blob)
    doc["buffers"][0]["uri"] = "split.bin"
    (tmp_path / "split.gltf").write_text(json.dumps(doc))
    report = validate_gltf(tmp_path / "split.gltf", khronos=False)
    assert report.ok, report.problems
    require_gltf_validator()
    report = validate_gltf(tmp_path / "split.gltf")
    assert report.ok, report.problems


def test_cli_missing_validator_exit_1_with_hint(glb_file, monkeypatch, capsys):
    monkeypatch.setattr(validate_module, "find_gltf_validator", lambda: (None, None))
    assert main(["validate", str(glb_file)]) == 1
    err = capsys.readouterr().err
    assert str(glb_file) in err and "Node.js" in err and "consumers.sh" in err
    assert main(["validate", "--no-khronos", str(glb_file)]) == 0
