"""Tests of the muscle evaluation (usd_autorig.training.evaluate) and the train / evaluate commands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from usd_autorig.cli import main
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.training.dataset import Dataset
from usd_autorig.training.estimator import MusclePredictor
from usd_autorig.training.evaluate import (
    RESULT_KEYS,
    evaluate_predictor,
    leave_one_out,
    loo_sizes,
    plot_results,
    reference_landmarks478,
    relative_errors,
    summarise,
)

MUSCLES = tuple(f"muscle{i:02d}" for i in range(23))
FAST = {"cca": {"landmark_variance": (0.999,), "shrinkage": (0.01, 0.3)},
        "kcca": {"landmark_variance": (0.999,), "shrinkage": (0.01,), "gamma_scale": (0.1,),
                 "preimage_gamma_scale": (0.01,), "preimage_alpha": (1e-6,)}}


def _dataset(n, seed=0):
    """Heads whose muscle endpoints are an affine map of their landmarks, randomly posed."""
    rng = np.random.default_rng(seed)
    base = np.random.default_rng(99).normal(size=(37, 3))
    modes = np.random.default_rng(98).normal(size=(4, 37, 3)) * 0.1
    shape = base + np.einsum("nk,kpi->npi", rng.normal(size=(n, 4)), modes)
    affine = np.random.default_rng(97).normal(size=(111, 138)) / 10
    ends = (shape.reshape(n, -1) @ affine).reshape(n, 23, 2, 3)
    ends[:, :, 1] += 1.0  # keep muscles long
    rot = Rotation.random(n, random_state=seed).as_matrix()
    scale = rng.uniform(0.5, 2.0, n)
    lm = np.einsum("nij,npj->npi", rot, shape) * scale[:, None, None] + 0.001 * rng.normal(size=shape.shape)
    ends = np.einsum("nij,nmej->nmei", rot, ends) * scale[:, None, None, None]
    dense = np.zeros((n, 478, 3))
    dense[:, :46] = ends.reshape(n, 46, 3) + 0.01  # a placement that is off by a constant
    return lm, ends, dense


def _training_set(n, seed=0):
    lm, ends, dense = _dataset(n, seed)
    return Dataset(landmarks=lm, endpoints=ends, muscle_names=MUSCLES,
                   heads=tuple({"name": f"h{i}"} for i in range(n)), dense=dense)


def test_relative_error_definition():
    true = np.zeros((1, 1, 2, 3))
    true[0, 0, 1] = [2.0, 0, 0]  # length 2
    pred = true.copy()
    pred[0, 0, 0] += [0, 0.2, 0]
    pred[0, 0, 1] += [0, 0, 0.6]
    assert np.allclose(relative_errors(pred, true), [[(0.2 + 0.6) / 2 / 2.0]])
    with pytest.raises(ValueError):
        relative_errors(pred[:, :, :1], true[:, :, :1])


def test_summary_has_exact_keys():
    re = np.array([[0.1, 0.3], [0.2, 0.4]])
    r = summarise("cca", "loo", 10, re, ("a", "b"))
    assert tuple(r) == RESULT_KEYS
    assert r["mean_re"] == pytest.approx(0.25) and r["std_re"] == pytest.approx(0.05)
    assert r["per_muscle"]["a"] == {"mean": pytest.approx(0.15), "std": pytest.approx(0.05)}
    json.dumps(r)


def test_loo_sizes():
    assert loo_sizes(51) == [10, 30, 50]
    assert loo_sizes(31) == [10, 30]
    assert loo_sizes(80) == [10, 30, 50, 79]
    assert loo_sizes(8) == [7]


def test_leave_one_out_cca_beats_mean_template():
    data = _training_set(16)
    timings = {}
    results = leave_one_out(data, methods=("cca", "mean"), sizes=(10,), params=FAST, timings=timings)
    by = {r["method"]: r for r in results if r["n_train"] == 10}
    assert set(by) == {"cca", "mean"} and all(r["mode"] == "loo" for r in results)
    assert by["cca"]["mean_re"] < 0.5 * by["mean"]["mean_re"]
    assert ("cca", 10) in timings and timings["cca", 10]["fit"] > 0


def test_heldout_and_reference():
    train, test = _training_set(20, seed=1), _training_set(6, seed=2)
    model = MusclePredictor("cca", **FAST["cca"]).fit(train.landmarks, train.endpoints.reshape(20, -1, 3),
                                                      muscle_names=MUSCLES)
    r = evaluate_predictor(model, test)
    assert tuple(r) == RESULT_KEYS and r["mode"] == "heldout" and r["n_train"] == 20
    ref = reference_landmarks478(test, place=lambda d: d[:46].reshape(23, 2, 3))
    assert ref["method"] == "landmarks478" and ref["mean_re"] > 0
    assert reference_landmarks478(Dataset(test.landmarks, test.endpoints, MUSCLES, heads=test.heads)) is None


def test_plot_is_written(tmp_path):
    data = _training_set(12)
    results = leave_one_out(data, methods=("cca", "mean"), sizes=(10,), params=FAST)
    results.append(reference_landmarks478(data, place=lambda d: d[:46].reshape(23, 2, 3)))
    plot_results(results, tmp_path / "fig7.png")
    img = Image.open(tmp_path / "fig7.png")
    assert img.format == "PNG" and img.size[0] > 200
    assert len(set(np.asarray(img.convert("RGB")).reshape(-1, 3).tolist().__iter__().__next__())) >= 1
    colours = {tuple(c) for c in np.asarray(img.convert("RGB")).reshape(-1, 3)[::7]}
    assert (66, 133, 244) in colours  # CCA bars drawn


@pytest.fixture
def fake_dataset_reader(monkeypatch):
    """``read_dataset`` over synthetic folders named ``<n>_<seed>`` (no USD needed)."""
    import usd_autorig.training.dataset as dataset

    def read_dataset(path, **kwargs):
        n, seed = (int(s) for s in Path(path).name.split("_"))
        if n < 3:
            raise dataset.DatasetError(f"{path}: {n} rigged head file(s), at least 3 are needed")
        lm, ends, dense = _dataset(n, seed)
        return dataset.Dataset(
            landmarks=lm, landmark_names=tuple(f"lm{i}" for i in range(37)), endpoints=ends, muscle_names=MUSCLES,
            dense=dense, heads=tuple({"name": f"h{i}", "source": "synthetic", "seed": seed + i} for i in range(n)),
            path=str(path), meta={"source": "synthetic"})

    monkeypatch.setattr(dataset, "read_dataset", read_dataset)
    monkeypatch.setattr("usd_autorig.muscles.specs.mediapipe_endpoints", lambda d: np.asarray(d)[:46].reshape(23, 2, 3))
    return read_dataset


def test_cli_train_and_evaluate_heldout(fake_dataset_reader, tmp_path, capsys):
    train_dir, test_dir = tmp_path / "20_1", tmp_path / "8_2"
    out = tmp_path / "p.npz"
    assert main(["-q", "train", str(train_dir), "-o", str(out), "--method", "cca", "--cv", "3"]) == 0
    model = MusclePredictor.load(out)
    assert model.method == "cca" and model.muscle_names_ == list(MUSCLES)
    assert model.training_set_["n_heads"] == 20
    js, png = tmp_path / "e.json", tmp_path / "e.png"
    assert main(["-q", "evaluate", str(test_dir), "--report", str(js), "--preview", str(png), "--predictor", str(out)]) == 0
    doc = json.loads(js.read_text())
    assert [r["method"] for r in doc["results"]] == ["cca", "landmarks478"]
    for r in doc["results"]:
        assert tuple(r) == RESULT_KEYS or set(r) == set(RESULT_KEYS)
        assert set(r["per_muscle"]) == set(MUSCLES)
        assert all(set(v) == {"mean", "std"} for v in r["per_muscle"].values())
    assert Image.open(png).format == "PNG"
    assert "cca" in capsys.readouterr().out


def test_cli_evaluate_loo(fake_dataset_reader, tmp_path, monkeypatch):
    import usd_autorig.training.evaluate as ev

    real = ev._predictor
    monkeypatch.setattr(ev, "_predictor", lambda method, **p: real(method, **{**FAST.get(method, {}), **p}))
    js = tmp_path / "loo.json"
    assert main(["-q", "evaluate", str(tmp_path / "12_0"), "--report", str(js), "--sizes", "5,10"]) == 0
    doc = json.loads(js.read_text())
    seen = {(r["method"], r["mode"], r["n_train"]) for r in doc["results"]}
    assert {("cca", "loo", 5), ("kcca", "loo", 10), ("mean", "loo", 10), ("landmarks478", "heldout", 0)} <= seen
    assert all(set(r) == set(RESULT_KEYS) for r in doc["results"])


def test_cli_errors(fake_dataset_reader, tmp_path):
    out = tmp_path / "p.npz"
    assert main(["-q", "train", str(tmp_path / "3_0"), "-o", str(out)]) == 2  # too few heads to train
    assert main(["-q", "train", str(tmp_path / "2_0"), "-o", str(out)]) == 2  # too few heads to read
    assert not out.exists()
    assert main(["-q", "train", str(tmp_path / "10_0"), "-o", str(tmp_path / "nofolder" / "p.npz")]) == 4
    js = tmp_path / "e.json"
    assert main(["-q", "evaluate", str(tmp_path / "8_0"), "--report", str(js), "--predictor",
                 str(tmp_path / "missing.npz")]) == 2
    assert not js.exists()
    assert main(["-q", "evaluate", str(tmp_path / "8_0"), "--methods", "pls"]) == 2


@pytest.mark.slow
def test_train_and_evaluate_on_a_built_dataset(tmp_path, shared_data):
    """End to end through the real dataset format: build ICT heads (stub detector), train, evaluate."""
    import usd_autorig.training.dataset as dataset

    def detect(head):  # fixed vertex ids: the same anatomical points on every ICT identity
        v = head.vertices
        return Landmarks(path=head.path, names=tuple(f"L{i:02d}" for i in range(37)),
                         points=v[np.linspace(0, 9000, 37).astype(int)],
                         dense=v[np.linspace(0, 9000, 478).astype(int)], detector="test double")

    folder = tmp_path / "ict"
    dataset.build_dataset("ict", range(0, 8), folder, shared=shared_data.parent, detect=detect)
    out, js = tmp_path / "p.npz", tmp_path / "e.json"
    assert main(["-q", "train", str(folder), "-o", str(out), "--method", "cca", "--cv", "3"]) == 0
    model = MusclePredictor.load(out)
    assert model.training_set_["source"] == "ict" and model.training_set_["n_heads"] == 8
    assert model.muscle_names_ == list(dataset.MUSCLE_NAMES)
    assert main(["-q", "evaluate", str(folder), "--report", str(js), "--predictor", str(out)]) == 0
    doc = json.loads(js.read_text())
    assert doc["results"][0]["method"] == "cca" and doc["results"][0]["mean_re"] < 0.2
    assert all(set(r) == set(RESULT_KEYS) for r in doc["results"])
