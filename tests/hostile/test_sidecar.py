"""An output aimed at a texture sidecar the USD writer makes (``OUT_textures/<material>.png``) is
refused when the asset is saved (the sidecar names are known only then), and nothing is written."""

from __future__ import annotations

import pytest
from corpus import _obj

from usd_autorig.errors import OutputError
from usd_autorig.io.load import load
from usd_autorig.usd.asset import create_asset, save_asset


def test_an_output_on_the_texture_sidecar_is_refused(tmp_path):
    path = _obj(tmp_path, mtllib="m.mtl", mtl="tex.png", texture="tex.png")
    head = load(path)
    out = tmp_path / "out"
    (out / "r_textures").mkdir(parents=True)
    asset = create_asset(head, out / "r.usda")
    assert "r_textures/skin.png" in asset.sidecars
    with pytest.raises(OutputError, match="two outputs are one file"):
        save_asset(asset, out / "r.usda", extra={str(out / "r_textures" / "skin.png"): b"preview"})
    assert sorted(p.name for p in out.rglob("*")) == ["r_textures"]
    with pytest.raises(OutputError, match="a file the input reads"):
        save_asset(create_asset(head, tmp_path / "input" / "x.usda"), tmp_path / "input" / "x.usda",
                   extra={str(tmp_path / "input" / "tex.png"): b"preview"})
