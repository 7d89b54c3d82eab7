"""Tests of the CCA / kernel-CCA muscle predictor (usd_autorig.training.estimator)."""

from __future__ import annotations

import json
import pickle
import zipfile

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from sklearn.base import clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from usd_autorig.errors import InputError
from usd_autorig.geometry.align import fit_similarity, generalized_procrustes
from usd_autorig.muscles.predictor import FORMAT_VERSION
from usd_autorig.training.estimator import MusclePredictor

# Small grids keep the tests fast; the learning code is the same as with the defaults.
SMALL = {"landmark_variance": (0.99, 0.999), "shrinkage": (0.01, 0.3)}
SMALL_KCCA = {**SMALL, "gamma_scale": (0.1,), "preimage_gamma_scale": (0.01, 0.1), "preimage_alpha": (1e-6, 1e-3)}


def _params(method):
    return {"mean": {}, "cca": SMALL, "kcca": SMALL_KCCA}[method]


# scikit-learn's generic checks feed random 2-10 column tables, not 3D landmark
# sets, so they run on align=None: the same PCA / CCA / KCCA / cross-validation
# code without the Procrustes frame. The Procrustes-specific contracts
# (clone, pickle, idempotent fit, sample-order invariance) are tested below on
# landmark data. Two checks skip themselves here: check_array_api_input (needs
# SCIPY_ARRAY_API) and check_regressor_data_not_an_array (needs pandas).
@parametrize_with_checks(
    [
        MusclePredictor("cca", align=None, **SMALL),
        MusclePredictor("kcca", align=None, **SMALL_KCCA),
        MusclePredictor("mean", align=None),
    ]
)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


def _heads(n, rng, *, points=37, outputs=46, noise=0.0, pose=True):
    """Synthetic heads: landmarks from a few shape modes, endpoints a known affine map of them.

    Returns the posed landmarks (n, points, 3), posed endpoints (n, outputs, 3),
    and the pose (rotation, scale, translation) of each head.
    """
    base = rng.normal(size=(points, 3))
    modes = rng.normal(size=(5, points, 3)) * 0.15
    shape = base + np.einsum("nk,kpi->npi", rng.normal(size=(n, 5)), modes)
    affine = rng.normal(size=(points * 3, outputs * 3)) / np.sqrt(points * 3)
    offset = rng.normal(size=outputs * 3)
    ends = (shape.reshape(n, -1) @ affine + offset).reshape(n, outputs, 3)
    if pose:
        rot = Rotation.random(n, random_state=int(rng.integers(1 << 30))).as_matrix()
        scale = rng.uniform(0.5, 3.0, n)
        shift = rng.normal(size=(n, 3)) * 5
    else:
        rot, scale, shift = np.broadcast_to(np.eye(3), (n, 3, 3)), np.ones(n), np.zeros((n, 3))

    def posed(p):
        return np.einsum("nij,npj->npi", rot, p) * scale[:, None, None] + shift[:, None, :]

    lm = posed(shape)
    lm = lm + noise * scale[:, None, None] * rng.normal(size=lm.shape)
    return lm, posed(ends), (rot, scale, shift)


def test_procrustes_mean_shape_is_pose_free(rng):
    lm, _, _ = _heads(12, rng)
    mean = generalized_procrustes(lm)
    assert np.isclose(np.linalg.norm(mean), 1.0)
    assert np.allclose(mean.mean(axis=0), 0.0, atol=1e-12)
    # same mean shape whatever the order and pose of the heads
    again = generalized_procrustes(lm[::-1] * 3.0 + 1.0)
    assert np.allclose(mean, again, atol=1e-9)
    sim = fit_similarity(lm, mean)
    assert np.allclose(np.linalg.det(sim.rotation), 1.0)
    assert np.allclose(sim.invert(sim.apply(lm)), lm, atol=1e-9)


@pytest.mark.parametrize("method", ["cca", "kcca"])
def test_recovers_known_linear_map(method, rng):
    # the map is affine in the unposed frame; every head is posed randomly
    lm, ends, (_, scale, _) = _heads(60, rng, noise=0.001)
    est = MusclePredictor(method, **_params(method)).fit(lm[:50], ends[:50])
    pred = est.predict_points(lm[50:])
    err = np.linalg.norm(pred - ends[50:], axis=2).mean(axis=1) / scale[50:]
    baseline = MusclePredictor("mean").fit(lm[:50], ends[:50]).predict_points(lm[50:])
    base_err = np.linalg.norm(baseline - ends[50:], axis=2).mean(axis=1) / scale[50:]
    spread = np.linalg.norm(ends[50:] - ends[50:].mean(axis=0), axis=2).mean()
    assert err.mean() < 0.15 * base_err.mean()
    assert err.mean() < 0.1 * spread / scale[50:].mean()


@pytest.mark.parametrize("method", ["mean", "cca", "kcca"])
def test_prediction_follows_rotation_scale_translation(method, rng):
    lm, ends, _ = _heads(30, rng, noise=0.002)
    est = MusclePredictor(method, **_params(method)).fit(lm[:25], ends[:25])
    test = lm[25:]
    pred = est.predict_points(test)
    rot = Rotation.from_euler("xyz", [30, -70, 110], degrees=True).as_matrix()
    moved = 2.5 * test @ rot.T + np.array([10.0, -3.0, 7.0])
    pred_moved = est.predict_points(moved)
    assert np.allclose(pred_moved, 2.5 * pred @ rot.T + np.array([10.0, -3.0, 7.0]), atol=1e-8)


def test_accepts_flat_and_point_arrays(rng):
    lm, ends, _ = _heads(12, rng)
    a = MusclePredictor("cca", **SMALL).fit(lm, ends)
    b = MusclePredictor("cca", **SMALL).fit(lm.reshape(12, -1), ends.reshape(12, -1))
    assert a.n_features_in_ == 111 and a.n_outputs_ == 138
    assert np.array_equal(a.predict(lm), b.predict(lm.reshape(12, -1)))
    assert a.predict(lm).shape == (12, 138)


def test_fit_is_deterministic_and_order_free_in_prediction(rng):
    lm, ends, _ = _heads(20, rng)
    a = MusclePredictor("kcca", **SMALL_KCCA).fit(lm, ends)
    b = clone(a).fit(lm, ends)
    assert a.hyperparameters_ == b.hyperparameters_
    assert np.array_equal(a.predict(lm), b.predict(lm))
    order = rng.permutation(20)
    assert np.allclose(a.predict(lm[order]), a.predict(lm)[order], atol=1e-12)
    assert np.allclose(pickle.loads(pickle.dumps(a)).predict(lm), a.predict(lm))


def test_hyperparameters_come_from_the_grid(rng):
    lm, ends, _ = _heads(20, rng, noise=0.01)
    est = MusclePredictor("kcca", **SMALL_KCCA).fit(lm, ends)
    hp = est.hyperparameters_
    assert hp["shrinkage"] in SMALL_KCCA["shrinkage"]
    assert hp["landmark_variance"] in SMALL_KCCA["landmark_variance"]
    assert hp["preimage_alpha"] in SMALL_KCCA["preimage_alpha"]
    assert np.isfinite(est.cv_error_)


def test_own_kcca_matches_cca_zoo(rng):
    """Our assembly of kernel CCA has cca-zoo KCCA's canonical correlations."""
    from cca_zoo.nonparametric import KCCA

    from usd_autorig.training.canonical import _kcca_canonical, _kernel_features

    zx, zy = rng.normal(size=(30, 6)), rng.normal(size=(30, 4))
    zy[:, 0] += zx[:, 0] ** 2
    fx, _ = _kernel_features(zx, 0.2)
    fy, _ = _kernel_features(zy, 0.3)
    canon = _kcca_canonical(fx, fy, 0.3)
    u = (fx - canon["x_mean"]) @ canon["x_weights"]
    ours = [np.corrcoef(u[:, j], canon["v"][:, j])[0, 1] for j in range(5)]
    ref = KCCA(n_components=5, kernel="rbf", gamma=[0.2, 0.3], shrinkage=[0.3, 0.3]).fit([zx, zy])
    a, b = ref.transform([zx, zy])
    theirs = [np.corrcoef(a[:, j], b[:, j])[0, 1] for j in range(5)]
    assert np.allclose(np.abs(ours), np.abs(theirs), atol=1e-6)


def test_preimage_matches_kernel_ridge(rng):
    from sklearn.kernel_ridge import KernelRidge

    from usd_autorig.training.canonical import _kcca_preimages

    v, z = rng.normal(size=(25, 5)), rng.normal(size=(25, 3))
    (pre,) = _kcca_preimages(v, z, (0.01,), 0.4)
    ref = KernelRidge(alpha=0.01, kernel="rbf", gamma=0.4).fit(v, z - z.mean(axis=0))
    assert np.allclose(pre["pre_dual"], ref.dual_coef_, atol=1e-8)


@pytest.mark.parametrize("method", ["mean", "cca", "kcca"])
def test_save_load_round_trip_exact(method, rng, tmp_path):
    lm, ends, _ = _heads(15, rng)
    names = [f"m{i}_{end}" for i in range(23) for end in ("origin", "insertion")][:46]
    est = MusclePredictor(method, **_params(method)).fit(
        lm, ends, muscle_names=[f"muscle{i}" for i in range(23)], landmark_names=[f"FP{i}" for i in range(37)],
        training_set={"source": "synthetic", "seeds": [0, 15]},
    )
    path = est.save(tmp_path / "p.npz")
    loaded = MusclePredictor.load(path)
    assert loaded.get_params() == est.get_params()
    assert loaded.hyperparameters_ == est.hyperparameters_
    assert loaded.muscle_names_ == est.muscle_names_ and loaded.landmark_names_ == est.landmark_names_
    assert loaded.training_set_ == {"source": "synthetic", "seeds": [0, 15], "n_heads": 15}
    assert np.array_equal(loaded.predict(lm), est.predict(lm))
    # same fit, same bytes
    assert est.save(tmp_path / "q.npz").read_bytes() == path.read_bytes()
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
    assert meta["format_version"] == FORMAT_VERSION and meta["method"] == method
    assert {"package_version", "params", "hyperparameters", "muscle_names", "landmark_names", "training_set"} <= set(meta)
    del names


def test_load_errors(rng, tmp_path):
    lm, ends, _ = _heads(10, rng)
    path = MusclePredictor("cca", **SMALL).fit(lm, ends).save(tmp_path / "p.npz")
    with pytest.raises(InputError, match="no such predictor"):
        MusclePredictor.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file at all")
    with pytest.raises(InputError, match="not a readable predictor"):
        MusclePredictor.load(junk)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[:200])
    with pytest.raises(InputError):
        MusclePredictor.load(truncated)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(InputError, match="no metadata"):
        MusclePredictor.load(other)

    def rewrite(target, change):
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays["meta"]))
        change(meta, arrays)
        arrays["meta"] = np.array(json.dumps(meta))
        np.savez(target, **arrays)
        return target

    newer = rewrite(tmp_path / "newer.npz", lambda m, a: m.update(format_version=FORMAT_VERSION + 1))
    with pytest.raises(InputError, match="newer"):
        MusclePredictor.load(newer)
    wrong = rewrite(tmp_path / "wrong.npz", lambda m, a: m.update(format="something.else"))
    with pytest.raises(InputError, match="not a usd_autorig predictor"):
        MusclePredictor.load(wrong)
    broken = rewrite(tmp_path / "broken.npz", lambda m, a: a.pop("model.x_weights"))
    with pytest.raises(InputError, match="corrupt"):
        MusclePredictor.load(broken)


def test_save_is_atomic_and_unfitted_save_fails(rng, tmp_path):
    from sklearn.exceptions import NotFittedError

    from usd_autorig.errors import OutputError

    with pytest.raises(NotFittedError):
        MusclePredictor().save(tmp_path / "p.npz")
    lm, ends, _ = _heads(10, rng)
    est = MusclePredictor("cca", **SMALL).fit(lm, ends)
    with pytest.raises(OutputError):
        est.save(tmp_path / "no_such_folder" / "p.npz")
    assert list(tmp_path.iterdir()) == []
    with zipfile.ZipFile(est.save(tmp_path / "p.npz")) as zf:
        assert all(info.date_time == (1980, 1, 1, 0, 0, 0) for info in zf.infolist())


def test_bad_inputs(rng):
    lm, ends, _ = _heads(10, rng)
    est = MusclePredictor("cca", **SMALL)
    with pytest.raises(ValueError, match="at least 4 heads"):
        est.fit(lm[:3], ends[:3])
    with pytest.raises(ValueError, match="3D points"):
        est.fit(lm.reshape(10, -1)[:, :110], ends)
    with pytest.raises(ValueError, match="3D points"):
        est.fit(lm, ends.reshape(10, -1)[:, :7])
    with pytest.raises(ValueError, match=r"\(n, L, 3\)"):
        est.fit(lm[..., :2], ends)
    bad = lm.copy()
    bad[2, 5, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        est.fit(bad, ends)
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        est.fit(lm, ends[:9])
    with pytest.raises(ValueError, match="method"):
        MusclePredictor("pls").fit(lm, ends)
    with pytest.raises(ValueError, match="shrinkage"):
        MusclePredictor("cca", shrinkage=(2.0,)).fit(lm, ends)
    est.fit(lm, ends)
    with pytest.raises(ValueError, match="features"):
        est.predict(lm[:, :30])
    with pytest.raises(ValueError, match="NaN"):
        est.predict(bad)
    degenerate = np.zeros_like(lm)
    with pytest.raises(ValueError, match="coincide"):
        est.predict(degenerate)


def test_load_default_reports_missing_or_loads():
    from usd_autorig.muscles.predictor import default_predictor_path

    if default_predictor_path().is_file():
        model = MusclePredictor.load_default()
        assert model.n_features_in_ == 111 and model.n_outputs_ == 138
        assert len(model.muscle_names_) == 23
    else:
        with pytest.raises(InputError, match="default predictor"):
            MusclePredictor.load_default()


@pytest.mark.parametrize("method", ["mean", "cca", "kcca"])
def test_fitted_predictor_reads_and_predicts_as_the_estimator(method, rng, tmp_path):
    """The scikit-learn-free reader gives the estimator's predictions exactly, checks its inputs,
    and refuses the same broken files."""
    from usd_autorig.muscles.predictor import read_predictor

    lm, ends, _ = _heads(15, rng)
    est = MusclePredictor(method, **_params(method)).fit(lm, ends)
    path = est.save(tmp_path / "p.npz")
    fitted = read_predictor(path)
    assert fitted.method == method and fitted.name == f"MusclePredictor({method})"
    assert np.array_equal(fitted.predict(lm), est.predict(lm))
    assert np.array_equal(fitted.predict(lm.reshape(len(lm), -1, 3)), est.predict(lm))
    with pytest.raises(ValueError, match="expects"):
        fitted.predict(lm[:, :30])
    bad = lm.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fitted.predict(bad)
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.pop("model.pca_x_mean" if method != "mean" else "model.y_mean")
    np.savez(tmp_path / "broken.npz", **arrays)
    with pytest.raises(InputError, match="corrupt"):
        read_predictor(tmp_path / "broken.npz")
    with pytest.raises(InputError, match="no such predictor"):
        read_predictor(tmp_path / "missing.npz")


def test_reading_and_applying_the_default_predictor_never_imports_sklearn():
    """The rig reads the shipped predictor without scikit-learn (half a second of imports)."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from usd_autorig.muscles.predictor import default_predictor_path, read_predictor\n"
            "import usd_autorig.muscles.layer, usd_autorig.pipeline\n"
            "p = default_predictor_path()\n"
            "if p.is_file():\n"
            "    f = read_predictor(p)\n"
            "    assert f.predict(f.mean_shape[None]).shape == (1, 138)\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('sklearn', 'cca_zoo')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
