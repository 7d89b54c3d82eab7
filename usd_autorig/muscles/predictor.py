"""
predictor.py
------------

A fitted muscle predictor as it is saved: its ``.npz`` file and its inference,
without scikit-learn.

:class:`usd_autorig.training.estimator.MusclePredictor` is the scikit-learn estimator that
fits, cross-validates and saves predictors; reading one back and predicting
needs only the arrays it saved (PCA bases, the CCA / kernel-CCA state, the
Procrustes mean shape) and NumPy. The rig reads the shipped predictor through
:func:`read_predictor`, so that it never imports scikit-learn and SciPy's
statistics (half a second of imports, every run); the estimator uses the same
reader and the same :func:`infer`. The fitting of the canonical-correlation states is
training code (:mod:`usd_autorig.training.canonical`); applying one (:func:`apply_model`) is here.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.distance import cdist

from usd_autorig.errors import InputError
from usd_autorig.geometry.align import fit_similarity

__all__ = ["FORMAT", "FORMAT_VERSION", "METHODS", "FittedPredictor", "apply_model", "default_predictor_path", "infer",
           "rbf", "read_predictor"]

#: identifier and version of the saved file layout
FORMAT = "usd_autorig.MusclePredictor"
FORMAT_VERSION = 1
#: the predictor's methods (``"mean"`` is the template reference)
METHODS = ("cca", "kcca", "mean")


def rbf(a: NDArray[np.float64], b: NDArray[np.float64], gamma: float) -> NDArray[np.float64]:
    """RBF kernel ``exp(-gamma |a_i - b_j|^2)``, shape (len(a), len(b))."""
    return np.exp(-gamma * cdist(a, b, "sqeuclidean"))


def _kernel_map(state: dict[str, NDArray[np.float64]], prefix: str, z: NDArray[np.float64]) -> NDArray[np.float64]:
    k = rbf(z, state[prefix + "fit"], float(state[prefix + "gamma"]))
    kc = k - state[prefix + "rows"][None, :] - k.mean(axis=1, keepdims=True) + float(state[prefix + "all"])
    return kc @ state[prefix + "project"]


def apply_model(state: dict[str, NDArray[np.float64]], zx: NDArray[np.float64]) -> NDArray[np.float64]:
    """Predicted output scores (m, ky) for input scores ``zx`` (m, kx)."""
    kind = int(state["kind"])
    if kind == 0:
        return np.broadcast_to(state["y_mean"], (len(zx), len(state["y_mean"]))).copy()
    if kind == 1:
        v = ((zx - state["x_mean"]) @ state["x_weights"]) * state["slopes"]
        return v @ state["back"] + state["zy_mean"]
    if kind == 2:
        f = _kernel_map(state, "kx_", zx)
        v = ((f - state["x_mean"]) @ state["x_weights"]) * state["slopes"]
        k = rbf(v, state["pre_fit"], float(state["pre_gamma"]))
        return k @ state["pre_dual"] + state["zy_mean"]
    raise ValueError(f"unknown model kind {kind}")


def default_predictor_path() -> Path:
    """Where the packaged default predictor lives (``usd_autorig/_data/predictor_default.npz``)."""
    return Path(__file__).resolve().parents[1] / "_data" / "predictor_default.npz"


def infer(model: dict[str, NDArray], method: str, mean_shape: NDArray | None, X: NDArray) -> NDArray[np.float64]:
    """Predicted outputs (m, outputs) of a fitted state for inputs ``X`` (m, features) float64.

    ``mean_shape`` (L, 3): the Procrustes mean of the training landmarks when the
    predictor aligns (each input is moved onto it by a similarity, its prediction
    moved back by the inverse); None without alignment.
    """
    m = X.shape[0]
    if mean_shape is not None:
        sim = fit_similarity(X.reshape(m, -1, 3), mean_shape)
        xc = sim.apply(X.reshape(m, -1, 3)).reshape(m, -1)
    else:
        sim, xc = None, X
    if method == "mean":
        yc = apply_model(model, xc)
    else:
        zx = (xc - model["pca_x_mean"]) @ model["pca_x_components"].T
        yc = apply_model(model, zx) @ model["pca_y_components"] + model["pca_y_mean"]
    if sim is not None:
        yc = sim.invert(yc.reshape(m, -1, 3)).reshape(m, -1)
    return yc


@dataclass(frozen=True, slots=True, eq=False)
class FittedPredictor:
    """A predictor read from its file (:func:`read_predictor`).

    Attributes
    ----------
    path : Path
        The file it was read from.
    meta : dict
        The file's metadata: ``method``, ``params`` (the estimator's parameters),
        ``hyperparameters``, ``cv_error``, ``n_features_in``, ``n_outputs``,
        ``y_1d``, ``muscle_names``, ``landmark_names``, ``training_set`` and more.
    model : dict of str to ndarray
        PCA bases and the CCA / KCCA state.
    mean_shape : (L, 3) float64
        Procrustes mean landmarks (canonical frame); ``(0, 3)`` without alignment.
    """

    path: Path
    meta: dict[str, Any]
    model: dict[str, NDArray[np.float64]] = field(repr=False)
    mean_shape: NDArray[np.float64] = field(repr=False)

    @property
    def method(self) -> str:
        return str(self.meta["method"])

    @property
    def align(self) -> str | None:
        return self.meta["params"].get("align", "procrustes")

    @property
    def name(self) -> str:
        """What placed the muscles, as the rig records it: the estimator and its method."""
        return f"MusclePredictor({self.method})"

    def predict(self, X) -> NDArray[np.float64]:
        """The endpoints (m, P*3) float64 of heads ``X`` (m, L*3) or (m, L, 3), exactly as
        :meth:`usd_autorig.training.estimator.MusclePredictor.predict` gives them (its parameters and results)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 3:
            X = X.reshape(X.shape[0], -1)
        width = int(self.meta["n_features_in"])
        if X.ndim != 2 or X.shape[1] != width:
            raise ValueError(f"{self.path.name}: expects (m, {width}) inputs, got shape {X.shape}")
        if not np.isfinite(X).all():
            raise ValueError(f"{self.path.name}: inputs hold NaN or infinity")
        out = infer(self.model, self.method, self.mean_shape if self.align is not None else None, X)
        return out.ravel() if self.meta["y_1d"] else out


def read_predictor(path) -> FittedPredictor:
    """Read a predictor file written by :meth:`usd_autorig.training.estimator.MusclePredictor.save`.

    Raises
    ------
    InputError
        If the file is missing, not a predictor, corrupt, or from a newer format.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such predictor file", path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as error:
        raise InputError(f"not a readable predictor file (.npz): {error}", path) from None
    if "meta" not in arrays:
        raise InputError("not a usd_autorig predictor: no metadata", path)
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except json.JSONDecodeError as error:
        raise InputError(f"corrupt predictor metadata: {error}", path) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise InputError(f"not a usd_autorig predictor (format {meta.get('format')!r})", path)
    version = meta.get("format_version")
    if not isinstance(version, int):
        raise InputError("corrupt predictor metadata: no format_version", path)
    if version > FORMAT_VERSION:
        raise InputError(
            f"written by a newer usd_autorig (predictor format {version}, this version reads up to "
            f"{FORMAT_VERSION}, package {meta.get('package_version')}): upgrade usd_autorig",
            path,
        )
    try:
        model = {name: arrays[f"model.{name}"] for name in meta["arrays"]}
        mean_shape = arrays["mean_shape"]
        for key in ("params", "hyperparameters", "training_set"):
            if not isinstance(meta[key], dict):
                raise TypeError(f"{key} is not a mapping")
        for key in ("cv_error", "n_features_in", "n_outputs", "y_1d", "muscle_names", "landmark_names"):
            meta[key]  # noqa: B018 - every field must be present
        int(meta["n_features_in"]), int(meta["n_outputs"])
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(f"corrupt predictor file: {type(error).__name__}: {error}", path) from None
    if meta.get("method") not in METHODS:
        raise InputError(f"corrupt predictor file: method {meta.get('method')!r} is not one of {METHODS}", path)
    align = meta["params"].get("align", "procrustes")
    if align not in ("procrustes", None):
        raise InputError(f"corrupt predictor file: align {align!r}", path)
    if align is not None and mean_shape.shape != (int(meta["n_features_in"]) // 3, 3):
        raise InputError("corrupt predictor file: mean shape does not match the landmark count", path)
    return FittedPredictor(path=path, meta=meta, model=model, mean_shape=mean_shape)
