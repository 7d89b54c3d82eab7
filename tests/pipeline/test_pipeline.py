"""``usdautorig rig`` end to end: valid outputs on every shared head source, determinism, failures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from meshes import quad_grid, write_obj
from usd_autorig.bake.validate import validate
from usd_autorig.cli import main

SOURCES = ["lee_perry_smith", "ict_facekit", "makehuman", "meshmonk_template"]


@pytest.fixture(scope="module")
def rigged(heads, tmp_path_factory):
    """Each shared head rigged once, to USD and glTF, with a report."""
    out = {}
    for name in SOURCES:
        folder = tmp_path_factory.mktemp(name)
        usd, glb, rep = folder / "rig.usdc", folder / "rig.glb", folder / "report.json"
        code = main(["-q", "rig", str(heads[name]), "-o", str(usd), "--gltf", str(glb), "--report", str(rep)])
        assert code == 0, name
        out[name] = (usd, glb, json.loads(rep.read_text()))
    return out


@pytest.mark.parametrize("name", SOURCES)
def test_rig_validates_on_each_source(rigged, name):
    usd, glb, report = rigged[name]
    usd_report = validate(usd)
    assert usd_report.ok, usd_report.problems
    gltf_report = validate(glb, khronos=False)  # the Khronos validator runs in test_consumers
    assert gltf_report.ok, gltf_report.problems
    from usd_autorig.expressions.shape_names import ARKIT_52, EMOTIONS

    names = report["shapes"]["names"]
    assert report["shapes"]["count"] == len(names) >= 52 + 6 + 23  # ARKit, emotions, one per muscle
    assert names[:52] == list(ARKIT_52) and names[52:58] == list(EMOTIONS)
    assert set(report["seconds"]) >= {"load", "landmarks", "muscles", "expressions", "bake"}
    assert report["detector"]["confidence"] > 0.5
    assert "tongueOut" in report["shapes"]["approximated"] or "tongueOut" in report["shapes"]["unsupported"]
    sim = report["simulation"]
    assert sim["factor_seconds"] > 0 and sim["solve_seconds"] > 0 and sim["region_vertices"] > 0
    # no shape folds a triangle over (one-ring test, every triangle): none counted, none listed
    assert sim["folded_triangles"] == {} and sim["folded_faces"] == {}
    if name == "meshmonk_template":  # its lips are closed over: said in the report, not hidden
        assert sim["lips_separate"] is False
        assert any("fused" in w for w in report["warnings"])
    sizes = report["sizes"]["files"]
    assert sizes[str(usd)] == usd.stat().st_size and sizes[str(glb)] == glb.stat().st_size
    skeleton = report["skeleton"]
    assert skeleton["head_bound_vertices"] >= report["head"]["points"] and skeleton["jaw"] == "blendshape"
    if sim["has_eyeballs"]:  # eyeballs found by the solver are bound rigidly to the eye joints
        assert skeleton["eye_bound_vertices"]["left"] > 0 and skeleton["eye_bound_vertices"]["right"] > 0


def test_report_records_input_hash_and_options(rigged, heads, tmp_path):
    """What made the rig (for ``batch --resume``): the input's content hash and the options."""
    import hashlib

    from usd_autorig.errors import InputError, UsageError
    from usd_autorig.io.confine import DEFAULT_MAX_TRIANGLES
    from usd_autorig.pipeline import rig_options

    for name in SOURCES:
        report = rigged[name][2]
        assert report["input_sha256"] == hashlib.sha256(heads[name].read_bytes()).hexdigest()
        assert report["options"] == rig_options() == {
            "shapes": report["shapes"]["names"], "predictor": "default", "profile": "full", "jaw": "blendshape",
            "mouth_bag": True, "units": None, "strict": False, "max_triangles": DEFAULT_MAX_TRIANGLES}
    # aliases resolved, in the library's order: two spellings of one selection are the same options
    assert rig_options("jawOpen,eyeBlink_L", "none")["shapes"] == rig_options("eyeBlinkLeft,jawOpen", "none")["shapes"] \
        == ["eyeBlinkLeft", "jawOpen"]
    # a unit is recorded as metres per unit, however it is spelt
    assert rig_options(units="cm")["units"] == rig_options(units="0.01")["units"] == 0.01
    custom = rig_options(profile="game", jaw="joint", mouth_bag=False, strict=True, max_triangles=1000)
    assert {k: custom[k] for k in ("profile", "jaw", "mouth_bag", "strict", "max_triangles")} == \
        {"profile": "game", "jaw": "joint", "mouth_bag": False, "strict": True, "max_triangles": 1000}
    for bad, message in (({"profile": "vr"}, "--profile must be one of"), ({"jaw": "hinge"}, "--jaw must be one of"),
                         ({"shapes": "noSuchShape"}, "noSuchShape")):
        with pytest.raises(UsageError, match=message):
            rig_options(**bad)
    with pytest.raises(InputError, match="unknown unit"):
        rig_options(units="furlong")
    model = tmp_path / "p.npz"
    model.write_bytes(b"weights")
    assert rig_options("jawOpen", model)["predictor"] == {"path": str(model),
                                                          "sha256": hashlib.sha256(b"weights").hexdigest()}
    with pytest.raises(InputError, match="no such predictor file"):
        rig_options("jawOpen", tmp_path / "missing.npz")


def test_rig_shapes_move_the_face(rigged):
    from pxr import Usd, UsdSkel

    usd, _, _ = rigged["ict_facekit"]
    stage = Usd.Stage.Open(str(usd))
    shapes = [p for p in stage.Traverse() if p.IsA(UsdSkel.BlendShape)]
    by_name = {p.GetName(): np.asarray(UsdSkel.BlendShape(p).GetOffsetsAttr().Get()) for p in shapes}
    for name in ("jawOpen", "mouthSmileLeft", "eyeBlinkRight", "browInnerUp", "joy"):
        assert np.linalg.norm(by_name[name], axis=1).max() > 0.05, name  # cm: visibly moves


def test_same_input_same_bytes(heads, tmp_path):
    outs = []
    for i in range(2):
        usd, glb = tmp_path / f"a{i}.usda", tmp_path / f"a{i}.glb"
        assert main(["-q", "rig", str(heads["meshmonk_template"]), "-o", str(usd), "--gltf", str(glb),
                     "--shapes", "emotions,jawOpen"]) == 0
        outs.append((usd.read_text().replace(f"a{i}", "a"), glb.read_bytes()))
    assert outs[0] == outs[1]


def test_no_face_writes_only_the_failure_report(tmp_path, capsys):
    points, counts, indices = quad_grid(8, 8)
    src = write_obj(tmp_path / "plane.obj", points, counts, indices)
    out = tmp_path / "out"
    out.mkdir()
    code = main(["rig", str(src), "-o", str(out / "r.usda"), "--gltf", str(out / "r.glb"),
                 "--report", str(out / "r.json"), "--json"])
    assert code == 3
    captured = capsys.readouterr()
    assert "no face" in captured.err
    # automation reads why: one JSON object on stdout, and the report holds the same
    printed = json.loads(captured.out)
    assert printed["ok"] is False and printed["exit_code"] == 3 and printed["stage"] == "landmarks"
    assert "no face" in printed["error"]
    assert sorted(p.name for p in out.iterdir()) == ["r.json"]
    report = json.loads((out / "r.json").read_text())
    assert {k: report[k] for k in ("ok", "exit_code", "stage", "error")} == printed
    assert report["input"] == str(src) and "load" in report["seconds"]


def test_bad_input_and_unwritable_output(tmp_path, heads, capsys):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")
    assert main(["rig", str(bad), "-o", str(tmp_path / "r.usda")]) == 2
    assert str(bad) in capsys.readouterr().err
    # an unwritable output is reported before any work starts
    assert main(["rig", str(heads["meshmonk_template"]), "-o", str(tmp_path / "nodir" / "r.usda")]) == 4
    assert main(["rig", str(heads["meshmonk_template"]), "-o", str(tmp_path / "r.usda"),
                 "--gltf", str(tmp_path / "r.gltf")]) == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.obj"]


def test_bad_usage_exits_2_with_a_reason(tmp_path, capsys):
    src = str(tmp_path / "absent_but_never_read.obj")
    capsys.readouterr()
    assert main(["rig", src, "-o", str(tmp_path / "r.usda"), "--shapes", "arkit,notAShape", "--json",
                 "--report", str(tmp_path / "r.json")]) == 2
    captured = capsys.readouterr()
    printed = json.loads(captured.out)
    assert printed["exit_code"] == 2 and printed["stage"] == "options" and "notAShape" in printed["error"]
    assert "notAShape" in captured.err
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["exit_code"] == 2 and report["stage"] == "options" and report["ok"] is False
    # an ARKit package must be a .usdz; a bad choice is an argparse usage error
    assert main(["rig", src, "-o", str(tmp_path / "r.usdc"), "--profile", "arkit"]) == 2
    with pytest.raises(SystemExit) as info:
        main(["rig", src, "-o", str(tmp_path / "r.usdc"), "--jaw", "hinge"])
    assert info.value.code == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_preload_imports_on_a_thread_and_leaves_failures_to_the_stage(monkeypatch):
    """The later stages' modules are imported on a background thread; a module that fails to import
    stops the thread quietly (the stage's own import raises it, with its context)."""
    import sys
    import threading

    from usd_autorig.preload import MODULES, preload

    for name in ("colorsys", "wave"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    raised = []
    monkeypatch.setattr(threading, "excepthook", lambda args: raised.append(args.exc_value))
    thread = preload(("colorsys", "usd_autorig_no_such_module", "wave"))
    thread.join(60)
    assert not thread.is_alive() and raised == []
    assert "colorsys" in sys.modules and "wave" not in sys.modules
    # the list names what the stages after loading import, and each exists
    import importlib.util

    for entry in MODULES:
        module, _, call = entry.partition(":")
        assert importlib.util.find_spec(module) is not None, entry
        assert not call or callable(getattr(importlib.import_module(module), call)), entry


def test_preload_is_a_switch(monkeypatch):
    """The API does not preload unless asked; the environment can turn it off even when asked."""
    from usd_autorig.preload import enabled

    monkeypatch.delenv("USD_AUTORIG_PRELOAD", raising=False)
    assert enabled(True) and not enabled(False)
    monkeypatch.setenv("USD_AUTORIG_PRELOAD", "0")
    assert not enabled(True)


def test_the_command_exits_cleanly_on_a_textured_head(heads, tmp_path):
    """``usdautorig rig`` in its own process on the textured Lee Perry-Smith head: exit 0, the
    outputs written, stdout only the written files (a pipeline reads it), and no clean-up error
    at interpreter exit (the offscreen renderer is torn down last)."""
    import subprocess
    import sys

    usd, glb = tmp_path / "lps.usdc", tmp_path / "lps.glb"
    out = subprocess.run([sys.executable, "-m", "usd_autorig", "rig", str(heads["lee_perry_smith"]), "-o", str(usd),
                          "--gltf", str(glb), "--shapes", "emotions"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert usd.is_file() and glb.is_file()
    from pathlib import Path

    written = out.stdout.splitlines()
    assert str(usd) in written and str(glb) in written and all(Path(p).is_file() for p in written), out.stdout
    assert "Unable to import" not in out.stderr and "Traceback" not in out.stderr, out.stderr[-2000:]


def test_preview_and_hero_sheets_are_a_stage_of_their_own(tmp_path):
    """``rig --preview --hero`` on the bundled face mask: the contact sheet has a tile per shape
    (and the neutral), the hero sheet the neutral and its eleven tiles, and the time they took is
    booked as the ``preview`` stage, not under ``bake``."""
    from PIL import Image

    sample = Path(__file__).resolve().parents[2] / "samples" / "meshmonk_face" / "face.ply"
    usd, sheet, hero, rep = (tmp_path / n for n in ("r.usdc", "sheet.png", "hero.png", "report.json"))
    code = main(["-q", "rig", str(sample), "-o", str(usd), "--shapes", "arkit,emotions", "--preview", str(sheet),
                 "--hero", str(hero), "--report", str(rep)])
    assert code == 0
    report = json.loads(rep.read_text())
    assert "preview" in report["seconds"] and report["seconds"]["preview"] > 0
    assert report["outputs"]["hero"] == str(hero)
    tiles = 1 + report["shapes"]["count"]
    rows = (tiles + 9) // 10
    assert Image.open(sheet).size == (10 * 256, rows * (256 + 28))
    assert Image.open(hero).size == (4 * 512, 3 * (512 + 44))
    # every hero tile shows the face: no tile is blank background
    pixels = np.asarray(Image.open(hero).convert("L"))
    for r in range(3):
        for c in range(4):
            tile = pixels[r * 556:r * 556 + 512, c * 512:(c + 1) * 512]
            assert (tile < 250).mean() > 0.3, (r, c)
