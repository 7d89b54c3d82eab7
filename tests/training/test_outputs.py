"""The training commands' outputs against their inputs and each other: an output that would replace a
file of the dataset read, the predictor scored, the ICT model fitted or a generator's own data, or
two outputs on one file, is exit 4 before any work, and nothing is changed."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from usd_autorig.cli import main


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def dataset(tmp_path):
    """A folder shaped like a written dataset (what the clash check looks at: its files)."""
    folder = tmp_path / "set"
    (folder / ".landmark_cache").mkdir(parents=True)
    for name in ("ict_0000.usda", "ict_0001.usda", "dataset.json", ".landmark_cache/ab.landmarks.npz"):
        (folder / name).write_text(f"input {name}\n")
    return folder


def test_train_output_on_a_dataset_file_is_exit_4(dataset, capsys):
    before = _digest(dataset)
    for target in (dataset / "dataset.json", dataset / "ict_0001.usda"):
        assert main(["-q", "train", str(dataset), "-o", str(target)]) == 4
        assert "would overwrite" in capsys.readouterr().err
    assert _digest(dataset) == before


def test_train_output_hard_linked_to_a_dataset_file_is_exit_4(dataset, tmp_path, capsys):
    link = tmp_path / "p.npz"
    os.link(dataset / "ict_0000.usda", link)
    assert main(["-q", "train", str(dataset), "-o", str(link)]) == 4
    assert "a file the input reads" in capsys.readouterr().err
    assert (dataset / "ict_0000.usda").read_text() == "input ict_0000.usda\n"


def test_evaluate_outputs_on_inputs_or_on_each_other_are_exit_4(dataset, tmp_path, capsys):
    predictor = tmp_path / "p.npz"
    predictor.write_bytes(b"model")
    before = _digest(dataset)
    cases = [
        ["--report", str(dataset / "dataset.json")],
        ["--preview", str(dataset / ".landmark_cache" / "ab.landmarks.npz")],
        ["--report", str(predictor), "--predictor", str(predictor)],
        ["--report", str(tmp_path / "e.json"), "--preview", str(tmp_path / "e.json")],
    ]
    for extra in cases:
        assert main(["-q", "evaluate", str(dataset), *extra]) == 4, extra
        err = capsys.readouterr().err
        assert "would overwrite" in err or "two outputs are one file" in err, err
    assert _digest(dataset) == before and predictor.read_bytes() == b"model"
    assert not (tmp_path / "e.json").exists()


def test_calibrate_outputs_on_the_model_or_on_each_other_are_exit_4(tmp_path, capsys):
    model = tmp_path / "ict.npz"
    model.write_bytes(b"model")
    assert main(["-q", "calibrate", "--ict", str(model), "-o", str(model)]) == 4
    assert "would overwrite the input" in capsys.readouterr().err
    out = tmp_path / "r.json"
    assert main(["-q", "calibrate", "--ict", str(model), "-o", str(out), "--report", str(out)]) == 4
    assert "two outputs are one file" in capsys.readouterr().err
    assert model.read_bytes() == b"model" and not out.exists()


def test_dataset_never_writes_over_the_generator_inputs(tmp_path, capsys):
    shared = tmp_path / "shared"
    heads = shared / "data" / "heads" / "ict_facekit"
    heads.mkdir(parents=True)
    (shared / "tools").mkdir()
    (shared / "tools" / "sample_ict.py").write_text("raise SystemExit('must not run')\n")
    (heads / "ict_facekit_model.npz").write_bytes(b"model")
    out = tmp_path / "set"
    out.mkdir()
    # the first head's output is a symlink to the generator's model: writing it would replace the model
    os.symlink(heads / "ict_facekit_model.npz", out / "ict_0000.usda")
    assert main(["-q", "dataset", "ict", "--seeds", "0:2", "-o", str(out), "--shared", str(shared)]) == 4
    assert "a file the input reads" in capsys.readouterr().err
    assert (heads / "ict_facekit_model.npz").read_bytes() == b"model"
    assert sorted(p.name for p in out.iterdir()) == ["ict_0000.usda"]
