"""What a batch rigs: files, folders, globs, CSV and JSON manifests with per-head options, unique
names; bad usage is exit code 2 before any cluster starts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from usd_autorig.batch.inputs import HeadJob, collect, outputs
from usd_autorig.cli import main
from usd_autorig.errors import UsageError


def _touch(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("v 0 0 0\n")
    return path


def test_files_folders_and_globs(tmp_path):
    a = _touch(tmp_path / "cast" / "alice.obj")
    b = _touch(tmp_path / "cast" / "bob.ply")
    _touch(tmp_path / "cast" / "notes.txt")
    _touch(tmp_path / "cast" / "alice.json")  # a sidecar in a folder is not a manifest
    c = _touch(tmp_path / "extras" / "deep" / "carol.glb")
    jobs = collect([str(tmp_path / "cast"), str(tmp_path / "extras" / "**" / "*.glb")])
    assert [(j.name, j.input) for j in jobs] == [("alice", a), ("bob", b), ("carol", c)]
    assert all(j.input.is_absolute() and j.preview and not j.gltf for j in jobs)


def test_colliding_stems_take_their_folder(tmp_path):
    one, two = _touch(tmp_path / "bob" / "head.obj"), _touch(tmp_path / "alice" / "head.obj")
    other = _touch(tmp_path / "x" / "tom.obj")
    jobs = collect([one, two, other])
    assert [j.name for j in jobs] == ["bob_head", "alice_head", "tom"]


def test_csv_and_json_manifests_with_per_head_options(tmp_path):
    _touch(tmp_path / "heads" / "a.obj")
    _touch(tmp_path / "heads" / "b.obj")
    (tmp_path / "p.npz").write_bytes(b"")
    (tmp_path / "cast.csv").write_text("input,name,shapes,gltf,predictor\n"
                                       "heads/a.obj,hero,arkit,yes,\n"
                                       "heads/b.obj,,,0,p.npz\n")
    (tmp_path / "more.json").write_text(json.dumps({"heads": [{"input": str(tmp_path / "heads" / "a.obj"),
                                                               "name": "hero_usdz", "usdz": True,
                                                               "preview": False, "hero": "yes"}]}))
    defaults = HeadJob(name="", input=Path(), shapes="emotions", gltf=False)
    jobs = collect([tmp_path / "cast.csv", tmp_path / "more.json"], defaults)
    assert jobs[0] == HeadJob("hero", tmp_path / "heads" / "a.obj", shapes="arkit", gltf=True)
    assert jobs[1] == HeadJob("b", tmp_path / "heads" / "b.obj", shapes="emotions", predictor=str(tmp_path / "p.npz"))
    assert jobs[2] == HeadJob("hero_usdz", tmp_path / "heads" / "a.obj", shapes="emotions", usdz=True, preview=False,
                              hero=True)
    paths = outputs(jobs[2], tmp_path / "out")
    assert paths["usd"] == tmp_path / "out" / "hero_usdz" / "hero_usdz.usdz"
    assert paths["gltf"] is None and paths["preview"] is None
    assert paths["hero"] == tmp_path / "out" / "hero_usdz" / "hero_usdz_hero.png"
    assert paths["report"] == tmp_path / "out" / "hero_usdz" / "hero_usdz_report.json"


def test_profile_jaw_mouth_bag_and_units_columns(tmp_path):
    _touch(tmp_path / "heads" / "a.obj")
    _touch(tmp_path / "heads" / "b.obj")
    (tmp_path / "cast.csv").write_text("input,profile,jaw,mouth_bag,units\n"
                                       "heads/a.obj,arkit,joint,no,cm\n"
                                       "heads/b.obj,,,,\n")
    defaults = HeadJob(name="", input=Path(), profile="game", units="mm")
    arkit, game = collect([tmp_path / "cast.csv"], defaults)
    assert arkit == HeadJob("a", tmp_path / "heads" / "a.obj", profile="arkit", jaw="joint", mouth_bag=False,
                            units="cm")
    assert game == HeadJob("b", tmp_path / "heads" / "b.obj", profile="game", units="mm")
    # the arkit profile writes a .usdz with its rig layer beside it; the others have no sidecar
    paths = outputs(arkit, tmp_path / "out")
    assert paths["usd"] == tmp_path / "out" / "a" / "a.usdz"
    assert paths["rig_layer"] == tmp_path / "out" / "a" / "a_rig.usda"
    assert outputs(game, tmp_path / "out")["rig_layer"] is None
    assert outputs(game, tmp_path / "out")["usd"].suffix == ".usdc"


@pytest.mark.parametrize("manifest, message", [
    ("input,scale\nheads/a.obj,cm\n", "unknown column(s) scale"),
    ("input,name\n,x\n", "row 1: no input"),
    ("input,name\nheads/missing.obj,x\n", "no such head file"),
    ("input,name\nheads/a.obj,../up\n", "not a usable head name"),
    ("input,name\nheads/a.obj,x\nheads/a.obj,y\n", "listed twice"),
    ("input,gltf\nheads/a.obj,maybe\n", "expected true or false"),
    ("input,name\nheads/a.obj,index.html\n", "a file of the batch itself"),
])
def test_bad_manifests(tmp_path, manifest, message):
    _touch(tmp_path / "heads" / "a.obj")
    (tmp_path / "m.csv").write_text(manifest)
    with pytest.raises(UsageError, match=message.replace("(", r"\(").replace(")", r"\)")):
        collect([tmp_path / "m.csv"])


def test_usage_errors_exit_2_before_any_work(tmp_path, capsys):
    a = _touch(tmp_path / "x" / "a.obj")
    _touch(tmp_path / "y" / "a.obj")
    (tmp_path / "m.json").write_text(json.dumps([{"input": str(a), "name": "a"}, {"input": str(a), "name": "A",
                                                                                   "gltf": True}]))
    (tmp_path / "vr.json").write_text(json.dumps([{"input": str(a), "profile": "vr"}]))
    (tmp_path / "jaw.json").write_text(json.dumps([{"input": str(a), "jaw": "hinge"}]))
    out = tmp_path / "out"
    for argv, message in ([[str(tmp_path / "nothing.obj")], "no such file or folder"],
                          [[str(tmp_path / "*.ply")], "matches no head file"],
                          [[str(tmp_path / "m.json")], "two heads are named"],
                          [[str(a), "--jobs", "0"], "--jobs must be at least 1"],
                          [[str(a), "--threads", "0"], "--threads must be at least 1"],
                          [[str(a), "--shapes", "jawOpen,noSuchShape"], "noSuchShape"],
                          [[str(a), "--predictor", str(tmp_path / "gone.npz")], "no such predictor file"],
                          [[str(a), "--units", "furlong"], "unknown unit"],
                          [[str(tmp_path / "vr.json")], "--profile must be one of"],
                          [[str(tmp_path / "jaw.json")], "--jaw must be one of"]):
        assert main(["batch", *argv, "-o", str(out)]) == 2
        assert message in capsys.readouterr().err
    assert not out.exists()
    out.write_text("a file")
    assert main(["batch", str(a), "-o", str(out)]) == 4  # the batch's folder cannot be written
    assert "is not a folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exited:  # argparse: --jobs is for the local cluster only
        main(["batch", str(a), "-o", str(out), "--jobs", "1", "--scheduler", "tcp://127.0.0.1:1"])
    assert exited.value.code == 2


def test_strict_and_max_triangles_columns_and_options(tmp_path, capsys):
    _touch(tmp_path / "heads" / "a.obj")
    _touch(tmp_path / "heads" / "b.obj")
    (tmp_path / "cast.csv").write_text("input,strict,max_triangles\n"
                                       "heads/a.obj,yes,1000\n"
                                       "heads/b.obj,,\n")
    defaults = HeadJob(name="", input=Path(), max_triangles=20_000)
    a, b = collect([tmp_path / "cast.csv"], defaults)
    assert (a.strict, a.max_triangles) == (True, 1000)
    assert (b.strict, b.max_triangles) == (False, 20_000)  # the command line's
    assert HeadJob("x", Path()).max_triangles == 5_000_000 and not HeadJob("x", Path()).strict  # as `rig`'s
    for bad in ("many", "0", "-5", "1.5"):
        (tmp_path / "bad.csv").write_text(f"input,max_triangles\nheads/a.obj,{bad}\n")
        with pytest.raises(UsageError, match="max_triangles.*positive whole number"):
            collect([tmp_path / "bad.csv"])
    (tmp_path / "bad.csv").write_text("input,strict\nheads/a.obj,perhaps\n")
    with pytest.raises(UsageError, match="'strict': expected true or false"):
        collect([tmp_path / "bad.csv"])
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "heads" / "a.obj"), "-o", str(out), "--max-triangles", "0"]) == 2
    assert "--max-triangles must be at least 1" in capsys.readouterr().err
    assert not out.exists()
