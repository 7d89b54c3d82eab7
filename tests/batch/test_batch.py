"""``rig_many`` on a real LocalCluster of two workers: results, failure isolation, the summary,
outputs byte for byte those of single ``usdautorig rig`` runs, and ``--resume``."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from conftest import SHAPES
from usd_autorig.batch import rig_many
from usd_autorig.batch.inputs import HeadJob
from usd_autorig.batch.run import up_to_date

ROOT = Path(__file__).resolve().parents[2]
TIMINGS = ("seconds", "factor_seconds", "solve_seconds")


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMINGS}
    return value


def assert_same_outputs(batch_folder: Path, reference_folder: Path) -> None:
    """Every file of a head (its folders' too) equal byte for byte to the single run's; the report equal but for its
    timings (and the folder it names)."""
    names = sorted(str(p.relative_to(reference_folder)) for p in reference_folder.rglob("*") if p.is_file())
    assert sorted(str(p.relative_to(batch_folder)) for p in batch_folder.rglob("*") if p.is_file()) == names
    for name in names:  # the rig, glb, sheets, report and the textures folder beside the rig
        ours, theirs = batch_folder / name, reference_folder / name
        if name.endswith("_report.json"):
            text = theirs.read_text().replace(str(reference_folder.parent), str(batch_folder.parent))
            assert _without_timings(json.loads(ours.read_text())) == _without_timings(json.loads(text)), name
        else:
            assert ours.read_bytes() == theirs.read_bytes(), name


def test_results_and_failure_isolation(batch, cast):
    result, _, seen = batch
    by_name = {h.name: h for h in result.heads}
    assert [h.name for h in result.heads] == [Path(p).stem for p in cast.values()]
    assert result.exit_code == 1 and result.workers == 2
    for key in ("ict_facekit", "makehuman", "meshmonk_template"):
        head = by_name[Path(cast[key]).stem]
        assert (head.status, head.exit_code, head.stage, head.message) == ("ok", 0, None, "")
        assert set(head.files) == {"usd", "gltf", "preview", "hero", "report"}
        assert all(Path(p).is_file() for p in head.files.values())
        assert 50 < head.peak_rss_mb < 8000
        assert head.threads == max(1, os.cpu_count() // 2)  # two workers share the cores
        assert set(head.seconds) >= {"load", "landmarks", "muscles", "expressions", "bake", "write"}
    broken, plane = by_name["broken"], by_name["plane"]
    assert (broken.status, broken.exit_code, broken.stage) == ("failed", 2, "load")
    assert str(cast["broken"]) in broken.message and "missing points" in broken.message
    assert (plane.status, plane.exit_code, plane.stage) == ("failed", 3, "landmarks")
    assert "no face" in plane.message
    # a failed head leaves no rig, glb or sheet: only its failure report, which says why
    for head, stage in ((broken, "load"), (plane, "landmarks")):
        folder = result.outdir / head.name
        assert sorted(p.name for p in folder.iterdir()) == [f"{head.name}_report.json"]
        assert head.files == {"report": str(folder / f"{head.name}_report.json")}
        report = json.loads((folder / f"{head.name}_report.json").read_text())
        assert (report["ok"], report["exit_code"], report["stage"]) == (False, head.exit_code, stage)
        assert report["error"] and "usd" not in report.get("outputs", {})
    # both workers took part, and on_head saw every head once
    assert len({h.worker for h in result.heads}) == 2
    assert sorted(h.name for h in seen) == sorted(by_name)


def test_outputs_equal_single_rig_runs(batch, reference):
    result, _, _ = batch
    for folder in sorted(reference.iterdir()):
        assert_same_outputs(result.outdir / folder.name, folder)


def test_summary_json_csv_and_log(batch):
    result, log, _ = batch
    summary = json.loads((result.outdir / "summary.json").read_text())
    assert summary["finished"] is True
    assert summary["counts"] == {"ok": 3, "failed": 2}
    assert summary["options"]["shapes"] == SHAPES
    assert summary["cluster"]["threads"] == {socket.gethostname(): max(1, os.cpu_count() // 2)}
    assert len(summary["cluster"]["workers"]) == 2
    rows = {r["name"]: r for r in summary["heads"]}
    for head in result.heads:
        row = rows[head.name]
        assert (row["status"], row["exit_code"], row["stage"], row["message"]) == \
            (head.status, head.exit_code, head.stage, head.message)
        assert row["peak_rss_mb"] == head.peak_rss_mb and row["files"] == head.files
        assert row["wall_seconds"] == head.wall > 0 and row["threads"] == head.threads
        if head.ok:
            report = json.loads(Path(head.files["report"]).read_text())
            # the report is written during the write stage: it has every stage's seconds but that one
            assert row["stage_seconds"] == dict(report["seconds"], write=row["stage_seconds"]["write"])
            assert row["warnings"] == report["warnings"]
    # failed heads: the seconds of the stages they finished, and their time on the worker
    assert rows["broken"]["seconds"] is None and rows["broken"]["stage_seconds"] == {}
    assert list(rows["plane"]["stage_seconds"]) == ["load"] and rows["plane"]["seconds"] > 0
    with open(result.outdir / "summary.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert [r["name"] for r in table] == [h.name for h in result.heads]
    assert {r["name"]: r["exit_code"] for r in table} == {h.name: str(h.exit_code) for h in result.heads}
    lines = log.read_text().splitlines()
    assert len(lines) == len(result.heads)
    assert sorted(line.split("\t")[1] for line in lines) == sorted(h.name for h in result.heads)
    assert any("\tfailed\texit=3\tstage=landmarks\t" in line for line in lines)


def test_up_to_date_checks_hash_options_and_outputs(batch, cast, tmp_path):
    result, _, _ = batch
    name = Path(cast["makehuman"]).stem

    def job(**changes) -> HeadJob:  # the batch's head, with some options changed
        return HeadJob(**dict(dict(name=name, input=Path(cast["makehuman"]), shapes=SHAPES, gltf=True, hero=True),
                              **changes))

    assert up_to_date(job(), result.outdir).status == "skipped"
    assert up_to_date(job(shapes="jawOpen,eyeBlink_L"), result.outdir) is not None  # the same names, aliased
    # other shapes, predictor or set of outputs: not up to date
    for changes in ({"shapes": "jawOpen"}, {"predictor": "none"}, {"gltf": False}, {"hero": False},
                    {"profile": "game"}, {"jaw": "joint"}, {"mouth_bag": False}, {"units": "cm"}):
        assert up_to_date(job(**changes), result.outdir) is None, changes
    changed = tmp_path / Path(cast["makehuman"]).name
    changed.write_bytes(Path(cast["makehuman"]).read_bytes() + b"# touched\n")
    copy = tmp_path / "out"
    shutil.copytree(result.outdir / name, copy / name)
    report = copy / name / f"{name}_report.json"
    report.write_text(report.read_text().replace(str(result.outdir), str(copy)))
    assert up_to_date(job(), copy) is not None
    assert up_to_date(job(input=changed), copy) is None  # another input content
    (copy / name / f"{name}.glb").unlink()
    assert up_to_date(job(), copy) is None  # an output is missing


def test_arkit_profile_sidecar_and_resume(client, cast, tmp_path):
    """``--profile arkit``: the head's rig is a .usdz with its ``_rig.usda`` rig layer beside it, as
    the report lists; --resume skips it only while that sidecar is there too."""
    source = Path(cast["makehuman"])
    name, out = source.stem, tmp_path / "out"
    (head,) = rig_many([str(source)], out, client=client, shapes=SHAPES, preview=False, profile="arkit").heads
    assert (head.status, set(head.files)) == ("ok", {"usd", "rig_layer", "report"})
    assert Path(head.files["usd"]) == out / name / f"{name}.usdz"
    assert Path(head.files["rig_layer"]) == out / name / f"{name}_rig.usda"
    report = json.loads(Path(head.files["report"]).read_text())
    assert report["outputs"]["rig_layer"] == head.files["rig_layer"] and report["options"]["profile"] == "arkit"
    job = HeadJob(name, source, shapes=SHAPES, preview=False, profile="arkit")
    assert up_to_date(job, out).status == "skipped"
    Path(head.files["rig_layer"]).unlink()
    assert up_to_date(job, out) is None  # the sidecar is one of the head's outputs


def test_resume_after_an_interrupted_batch(client, cast, reference, tmp_path):
    """A batch killed (SIGKILL, client and workers) after its first head; --resume keeps that head
    untouched and rigs the rest; a second --resume has nothing to do."""
    keys = ("makehuman", "meshmonk_template", "ict_facekit")
    inputs = [str(cast[k]) for k in keys]
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.Popen([sys.executable, "-m", "usd_autorig", "-q", "batch", *inputs, "-o", str(out),
                            "--jobs", "1", "--memory-limit", "3GiB", "--shapes", SHAPES, "--gltf", "--hero"], env=env,
                           start_new_session=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = out / Path(inputs[0]).stem / f"{Path(inputs[0]).stem}_report.json"

    def recorded() -> int:  # heads the batch has recorded as done (the summary is written atomically)
        path = out / "summary.json"
        return json.loads(path.read_text())["counts"].get("ok", 0) if path.exists() else 0

    try:
        deadline = time.monotonic() + 300
        while not recorded() and run.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert recorded(), run.stderr.read().decode() if run.poll() is not None else "no head finished"
    finally:
        os.killpg(run.pid, signal.SIGKILL)
        run.wait()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finished"] is False and summary["counts"]["ok"] == 1 and first.is_file()
    (worker,) = summary["cluster"]["workers"].values()
    assert worker["memory_limit"] == 3 * 2**30  # --memory-limit, per worker
    assert summary["cluster"]["threads"] == {socket.gethostname(): os.cpu_count()}  # one worker: every core
    done = {p: p.stat().st_mtime_ns for p in first.parent.iterdir()}
    result = rig_many(inputs, out, client=client, shapes=SHAPES, gltf=True, hero=True, resume=True)
    assert [h.status for h in result.heads] == ["skipped", "ok", "ok"]
    assert result.exit_code == 0
    assert {p: p.stat().st_mtime_ns for p in first.parent.iterdir()} == done
    for k in keys:
        name = Path(cast[k]).stem
        assert_same_outputs(out / name, reference / name)
        assert not list((out / name).glob(".*"))  # no temporary file of the killed attempt is left
    again = rig_many(inputs, out, client=client, shapes=SHAPES, gltf=True, hero=True, resume=True)
    assert [h.status for h in again.heads] == ["skipped"] * 3
    assert json.loads((out / "summary.json").read_text())["counts"] == {"skipped": 3}


def test_resume_redoes_a_head_whose_texture_changed_or_went(batch, cast, tmp_path):
    """The meshmonk template's rig references the texture baked from its vertex colours, in a
    folder beside the rig: --resume redoes the head when that texture is missing or changed."""
    result, _, _ = batch
    name = Path(cast["meshmonk_template"]).stem
    job = HeadJob(name, Path(cast["meshmonk_template"]), shapes=SHAPES, gltf=True, hero=True)
    copy = tmp_path / "out"
    shutil.copytree(result.outdir / name, copy / name)
    report = copy / name / f"{name}_report.json"
    report.write_text(report.read_text().replace(str(result.outdir), str(copy)))
    textures = [p for p in (copy / name).rglob("*") if p.is_file() and p.parent != copy / name]
    assert textures, "the rig should reference a texture folder beside it"
    recorded = json.loads(report.read_text())["files_sha256"]
    assert {str(p) for p in textures} <= set(recorded)  # the report names every file written with it
    assert up_to_date(job, copy).status == "skipped"
    texture = textures[0]
    original = texture.read_bytes()
    texture.write_bytes(original[:-1] + bytes([original[-1] ^ 1]))  # same size, other content
    assert up_to_date(job, copy) is None
    texture.write_bytes(original)
    assert up_to_date(job, copy).status == "skipped"
    texture.unlink()
    assert up_to_date(job, copy) is None
    texture.write_bytes(original)
    old = json.loads(report.read_text())
    del old["files_sha256"]  # a report that does not say what it was written with: redo
    report.write_text(json.dumps(old))
    assert up_to_date(job, copy) is None


def test_strict_and_max_triangles_reach_each_head(client, cast, tmp_path):
    """Per head from a manifest, or for every head from the options: a head over its triangle
    limit fails at load with exit 2 naming the limit; --strict refuses a head whose material
    lies outside its folder (exit 2), which without it loads with a warning (then: no face, 3)."""
    from meshes import quad_grid, write_obj

    heads = tmp_path / "heads"
    heads.mkdir()
    (tmp_path / "outside.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    points, counts, indices = quad_grid(8, 8)
    plane = write_obj(heads / "plane.obj", points, counts, indices)
    plane.write_text(f"mtllib {tmp_path / 'outside.mtl'}\n" + plane.read_text())
    (tmp_path / "outside.mtl").write_text("newmtl skin\nmap_Kd outside.png\n")
    manifest = tmp_path / "cast.csv"
    manifest.write_text("input,name,strict,max_triangles\n"
                        f"{cast['makehuman']},small,,1000\n"
                        f"{plane},strict_plane,yes,\n"
                        f"{plane},lax_plane,no,\n")
    result = rig_many([str(manifest)], tmp_path / "out", client=client, shapes=SHAPES, preview=False)
    by = {h.name: h for h in result.heads}
    assert (by["small"].exit_code, by["small"].stage) == (2, "load")
    assert "1000" in by["small"].message and "triangles" in by["small"].message
    assert by["strict_plane"].exit_code == 2 and "outside" in by["strict_plane"].message
    assert by["lax_plane"].exit_code == 3  # loaded with a warning; no face
    # the same from the command line's options, for every head
    again = rig_many([str(cast["makehuman"])], tmp_path / "out2", client=client, shapes=SHAPES, preview=False,
                     max_triangles=1000)
    assert again.heads[0].exit_code == 2 and "1000" in again.heads[0].message
    summary = json.loads((tmp_path / "out2" / "summary.json").read_text())
    assert summary["options"]["max_triangles"] == 1000 and summary["options"]["strict"] is False


def test_dashboard_address_is_printed_and_answers_and_can_be_off(cast, tmp_path):
    import urllib.request

    import bokeh  # noqa: F401 - the batch extra's dashboard dependency: its absence is a failure here

    answers = []

    def probe(_head):  # while the cluster is up: the address the summary gives answers over HTTP
        link = json.loads((tmp_path / "on" / "summary.json").read_text())["dashboard"]
        with urllib.request.urlopen(link, timeout=30) as response:
            answers.append((link, response.status))

    result = rig_many([str(cast["broken"])], tmp_path / "on", jobs=1, shapes=SHAPES, dashboard="127.0.0.1:0",
                      on_head=probe)
    assert result.dashboard and result.dashboard.startswith("http://127.0.0.1:")
    assert answers == [(result.dashboard, 200)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for flag, shown in (("127.0.0.1:0", True), ("off", False)):
        out = tmp_path / f"cli_{flag.replace(':', '_')}"
        run = subprocess.run([sys.executable, "-m", "usd_autorig", "batch", str(cast["broken"]), "-o", str(out),
                              "--jobs", "1", "--shapes", SHAPES, "--dashboard", flag], env=env, capture_output=True,
                             text=True, timeout=600, check=False)
        assert run.returncode == 1, run.stderr  # the broken head failed
        printed = [line for line in run.stderr.splitlines() if "dask dashboard: http://127.0.0.1:" in line]
        assert bool(printed) == shown, run.stderr
        assert (json.loads((out / "summary.json").read_text())["dashboard"] is not None) == shown
