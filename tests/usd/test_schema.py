"""The Autorig schema: generated files up to date, registration, typed read-back."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import usd_autorig
from usd_autorig.usd import schema

ROOT = Path(__file__).resolve().parents[2]

TYPED = [schema.LANDMARKS, schema.LINEAR_MUSCLE, schema.SHEET_MUSCLE, schema.SPHINCTER_MUSCLE,
         schema.SKULL, schema.EXPRESSION]


def test_generated_files_match_schema_source():
    pytest.importorskip("jinja2", reason="usdGenSchema needs jinja2 (the test extra installs it)")
    result = subprocess.run([sys.executable, str(ROOT / "schemas" / "generate.py"), "--check"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_plugin_info_is_codeless_resource():
    info_text = (schema.plugin_path() / "plugInfo.json").read_text()
    info = json.loads(info_text[info_text.index("{"):])
    (plugin,) = info["Plugins"]
    assert plugin["Name"] == "usdAutorig"
    assert plugin["Type"] == "resource" and plugin["LibraryPath"] == "" and plugin["Root"] == "."
    assert "@PLUG_INFO" not in info_text
    assert set(TYPED + [schema.MUSCLE, schema.RIG_API]) <= set(plugin["Info"]["Types"])


def test_prim_definitions_registered():
    from pxr import Usd

    reg = Usd.SchemaRegistry()
    for name in TYPED:
        assert reg.FindConcretePrimDefinition(name) is not None, name
    assert reg.FindAppliedAPIPrimDefinition(schema.RIG_API) is not None
    assert reg.FindConcretePrimDefinition(schema.MUSCLE) is None  # abstract
    linear = reg.FindConcretePrimDefinition(schema.LINEAR_MUSCLE)
    assert {"origin", "insertion", "influenceAngle", "startRadius", "falloffRadius"} <= set(linear.GetPropertyNames())


def test_every_property_documents_itself():
    """Each property has a doc; array properties state their length, points their space."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(ROOT / "schemas" / "schema.usda"))
    checked = 0
    for prim in layer.rootPrims:
        if not prim.name.startswith("Autorig"):
            continue
        for prop in prim.properties:
            doc = prop.documentation.strip()
            assert doc, f"{prim.name}.{prop.name} has no doc"
            type_name = str(getattr(prop, "typeName", ""))
            if type_name.endswith("[]") and prim.name != schema.SKULL:
                assert "length" in doc.lower(), f"{prim.name}.{prop.name}"
            if type_name.startswith("point3f"):
                assert "space" in doc, f"{prim.name}.{prop.name} does not say its space"
            checked += 1
    assert checked >= 58


_FRESH = r"""
import sys
from pxr import Usd
stage = Usd.Stage.Open(sys.argv[1])
out = []
for path in sys.argv[2:]:
    prim = stage.GetPrimAtPath(path)
    out.append((path, prim.GetTypeName(), prim.IsA(Usd.Typed), bool(prim.GetPrimDefinition().GetPropertyNames())))
mesh = stage.GetPrimAtPath("/Head/Face")
out.append(("api", mesh.HasAPI("AutorigRigAPI")))
out.append(("fallback", stage.GetPrimAtPath("/Head/Rig/Zyg").GetAttribute("influenceAngle").Get()))
out.append(("loaded", "usd_autorig" in sys.modules))
print(repr(out))
"""


def test_fresh_process_sees_typed_prims_with_only_plugin_path(tmp_path):
    from pxr import Usd, UsdGeom

    path = tmp_path / "rig.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/Head")
    face = UsdGeom.Mesh.Define(stage, "/Head/Face").GetPrim()
    face.ApplyAPI(schema.RIG_API)
    prims = {
        "/Head/Rig/Landmarks": schema.LANDMARKS,
        "/Head/Rig/Zyg": schema.LINEAR_MUSCLE,
        "/Head/Rig/Frontalis": schema.SHEET_MUSCLE,
        "/Head/Rig/OrbOris": schema.SPHINCTER_MUSCLE,
        "/Head/Rig/Skull": schema.SKULL,
        "/Head/Rig/jawOpen": schema.EXPRESSION,
    }
    for p, t in prims.items():
        stage.DefinePrim(p, t)
    stage.GetRootLayer().Save()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PXR_") and k != "PYTHONPATH"}
    env["PXR_PLUGINPATH_NAME"] = str(usd_autorig.plugin_path())
    result = subprocess.run([sys.executable, "-c", _FRESH, str(path), *prims], capture_output=True, text=True,
                            env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    out = eval(result.stdout)  # noqa: S307 - our own repr
    for (p, type_name, typed, has_props), expected in zip(out[:-3], prims.values()):
        assert type_name == expected and typed and has_props, p
    assert out[-3] == ("api", True)
    assert out[-2] == ("fallback", 35.0)
    assert out[-1] == ("loaded", False)
