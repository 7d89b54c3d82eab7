"""The output asset: structure, validation, packaging, determinism, atomicity."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from meshes import quad_grid, write_obj, write_ply
from usd_autorig.errors import OutputError
from usd_autorig.io.atomic import staged_many
from usd_autorig.io.load import load
from usd_autorig.usd import schema
from usd_autorig.usd.asset import apply_rig_api, create_asset, save_asset


def _validation_errors(path):
    from pxr import Usd, UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


@pytest.fixture
def textured_obj(tmp_path):
    from PIL import Image

    points, counts, indices = quad_grid()
    Image.new("RGB", (4, 4), (90, 60, 30)).save(tmp_path / "tex.png")
    return write_obj(tmp_path / "face.obj", points, counts, indices, uv=points[:, :2] * 0.5 + 0.5,
                     uv_indices=indices, mtl="face.mtl", texture="tex.png")


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_converted_asset_is_a_valid_component(tmp_path, textured_obj, suffix):
    from pxr import Kind, Usd, UsdGeom

    head = load(textured_obj)
    out = tmp_path / f"rig{suffix}"
    asset = create_asset(head, out)
    apply_rig_api(asset, predictor="test")
    written = save_asset(asset, out)
    assert out in written
    assert _validation_errors(out) == []
    stage = Usd.Stage.Open(str(out))
    root = stage.GetDefaultPrim()
    assert root.GetName() == "face"
    assert Usd.ModelAPI(root).GetKind() == Kind.Tokens.component
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetRootLayer().HasDefaultPrim() and stage.HasAuthoredMetadata("metersPerUnit")
    mesh = stage.GetPrimAtPath(asset.skin_path)
    assert mesh.HasAPI(schema.RIG_API)
    assert mesh.GetAttribute("autorig:predictor").Get() == "test"
    if suffix == ".usdz":
        names = zipfile.ZipFile(out).namelist()
        # no clock in the package: the same input gives the same bytes at any time
        assert {i.date_time for i in zipfile.ZipFile(out).infolist()} == {(1980, 1, 1, 0, 0, 0)}
        assert names[0].endswith(".usdc") and any(n.endswith("skin.png") for n in names)
        assert not any(n.endswith(".obj") for n in names)
    else:
        assert [p.name for p in (tmp_path / "rig_textures").iterdir()] == ["skin.png"]


def test_usd_input_is_referenced_untouched(tmp_path, textured_obj):
    from pxr import Usd

    src = tmp_path / "source.usdc"
    save_asset(create_asset(load(textured_obj), src), src)
    before = src.read_bytes()
    head = load(src)
    out = tmp_path / "rig.usda"
    asset = create_asset(head, out)
    apply_rig_api(asset)
    save_asset(asset, out)
    assert src.read_bytes() == before
    text = out.read_text()
    assert "@./source.usdc@" in text  # relative reference: the asset relocates
    assert "points" not in text  # geometry is not copied
    assert _validation_errors(out) == []
    stage = Usd.Stage.Open(str(out))
    assert stage.GetPrimAtPath(asset.skin_path).HasAPI(schema.RIG_API)
    back = load(out)
    np.testing.assert_allclose(back.vertices, head.vertices)


def test_same_input_same_bytes(tmp_path, textured_obj):
    outputs = []
    for i in range(2):
        for suffix in (".usda", ".usdc", ".usdz"):
            out = tmp_path / f"run{i}" / f"rig{suffix}"
            out.parent.mkdir(exist_ok=True)
            asset = create_asset(load(textured_obj), out)
            apply_rig_api(asset)
            save_asset(asset, out)
            outputs.append(out.read_bytes())
    assert outputs[:3] == outputs[3:]


def test_vertex_colours_and_several_meshes(tmp_path):
    points, counts, indices = quad_grid(3, 3)
    head = load(write_ply(tmp_path / "c.ply", points, counts, indices, colors=np.tile([0.2, 0.4, 0.6], (len(points), 1))))
    out = tmp_path / "c.usda"
    asset = create_asset(head, out)
    save_asset(asset, out)
    assert _validation_errors(out) == []
    back = load(out)
    np.testing.assert_allclose(back.meshes[0].colors[:, :3], head.meshes[0].colors[:, :3], atol=1e-6)


def test_unwritable_output_is_reported_and_nothing_written(tmp_path, textured_obj):
    head = load(textured_obj)
    with pytest.raises(OutputError):
        save_asset(create_asset(head, tmp_path / "missing" / "rig.usda"), tmp_path / "missing" / "rig.usda")
    with pytest.raises(OutputError):
        create_asset(head, tmp_path / "rig.obj")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["face.obj", "face.mtl", "tex.png"])


def test_staged_outputs_vanish_on_failure(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    b.write_text("old")
    with pytest.raises(RuntimeError):
        with staged_many([a, b]) as (ta, tb):
            ta.write_text("new a")
            tb.write_text("new b")
            raise RuntimeError("stage failed")
    assert not a.exists() and b.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.txt"]
    with staged_many([a, b]) as (ta, tb):
        ta.write_text("new a")
        tb.write_text("new b")
    assert a.read_text() == "new a" and b.read_text() == "new b"
