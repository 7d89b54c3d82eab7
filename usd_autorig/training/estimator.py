"""
estimator.py
------------

Muscle endpoints from landmarks: the CCA / kernel-CCA predictor of Gao et al.
(CAVW 2010, Eqs. 2-5), as a scikit-learn estimator that saves to a small
versioned ``.npz``.

Pipeline inside :class:`MusclePredictor`:

1. **Canonical frame.** Each head's landmarks are aligned by a similarity
   transform onto the generalised-Procrustes mean shape of the training heads
   (:mod:`usd_autorig.geometry.align`); its muscle endpoints are moved by the same
   transform, and predictions are moved back, so the predictor is equivariant
   to rotation, uniform scale and translation of the input.
2. **PCA** (Eq. 2) of the aligned landmarks and of the aligned endpoints
   (scikit-learn ``PCA``, full SVD, deterministic signs), keeping the fewest
   components that explain a given fraction of the variance.
3. **CCA** (``method="cca"``, Eqs. 3-5) or **kernel CCA** (``method="kcca"``,
   RBF kernels on both views) between the two score sets, regression in the
   canonical space, and reconstruction of the endpoint scores
   (:mod:`usd_autorig.training.canonical`); ``method="mean"`` is the reference that
   always predicts the mean aligned template.

Choices and why:

* The CCA maths comes from cca-zoo's ``RidgeCCA`` (canonical ridge), the
  kernel parts from scikit-learn (``KernelCenterer``, ``KernelRidge``, ``PCA``,
  ``KFold``). scikit-learn's own ``CCA`` is an iterative NIPALS without a
  ridge term, which degenerates when features outnumber heads (every
  canonical correlation tends to 1); ``RidgeCCA``'s shrinkage is exactly the
  regularisation this problem needs, and its closed-form whitening + SVD is
  deterministic. cca-zoo has no X -> Y predictor, so the regression in the
  canonical space and the back-projection are ours (a few lines of least
  squares).
* Regularisation is mandatory with ~50 heads and 111 landmark coordinates;
  the ridge shrinkage, the PCA sizes, the kernel widths (as multiples of the
  median heuristic) and the pre-image ridge are all chosen inside ``fit`` by
  K-fold cross-validation with fixed, shuffled folds (``random_state=0``),
  scoring the mean endpoint distance in the canonical frame. Ties go to the
  first grid point, so ``fit`` is deterministic. The default grids were pruned
  to the values that won on development runs (ICT and MakeHuman seeds 0-60:
  shrinkage 0.01 and kernel width 0.1 x the median heuristic won most folds),
  which keeps a KCCA fit on 50 heads to a few seconds.
* The kernel-CCA output side is reconstructed honestly: predicted output
  canonical variates are mapped to endpoint PCA scores by a kernel ridge
  pre-image fitted on the training heads, never by looking up a training
  example.
* The saved file holds only arrays and a JSON string (``allow_pickle=False``
  on load); zip entries carry a fixed timestamp so the same fit writes the
  same bytes.
"""

from __future__ import annotations

import io
import json
import logging
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from usd_autorig import __version__
from usd_autorig.errors import InputError
from usd_autorig.geometry.align import fit_similarity, generalized_procrustes
from usd_autorig.muscles.predictor import (
    FORMAT,
    FORMAT_VERSION,
    METHODS,
    apply_model,
    default_predictor_path,
    infer,
    read_predictor,
)
from usd_autorig.training.canonical import (
    _kcca_canonical,
    _kcca_preimages,
    _kernel_features,
    fit_cca,
    fit_kcca,
    fit_mean,
    median_gamma,
)

__all__ = ["FORMAT", "FORMAT_VERSION", "METHODS", "MusclePredictor", "default_predictor_path"]

log = logging.getLogger(__name__)

#: fewest heads ``fit`` accepts (cross-validation needs a few per fold)
MIN_HEADS = 4


def _n_for_variance(ratio: NDArray[np.float64], fraction: float) -> int:
    """Fewest leading components whose explained variance reaches ``fraction``."""
    cum = np.cumsum(ratio)
    return int(min(len(ratio), np.searchsorted(cum, fraction - 1e-12) + 1))


class _Pca:
    """PCA of one view fitted once; truncated views share the SVD (sklearn ``PCA``)."""

    def __init__(self, data: NDArray[np.float64]):
        from sklearn.decomposition import PCA

        n_max = max(1, min(data.shape[0] - 1, data.shape[1]))
        pca = PCA(n_components=n_max, svd_solver="full").fit(data)
        self.mean = pca.mean_
        self.components = pca.components_
        ratio = pca.explained_variance_ratio_
        self.ratio = np.nan_to_num(ratio, nan=0.0)
        self.scores = (data - self.mean) @ self.components.T

    def size(self, fraction: float) -> int:
        return _n_for_variance(self.ratio, fraction) if self.ratio.sum() > 0 else 1


def _point_error(pred: NDArray[np.float64], true: NDArray[np.float64], dim: int) -> float:
    """Mean distance per point (``dim`` coordinates per point) between two row sets."""
    diff = (pred - true).reshape(len(pred), -1, dim)
    return float(np.mean(np.linalg.norm(diff, axis=2)))


class MusclePredictor(RegressorMixin, BaseEstimator):
    """Predict muscle endpoints from facial landmarks (CCA or kernel CCA).

    Parameters
    ----------
    method : {"kcca", "cca", "mean"}
        Kernel CCA, linear CCA, or the mean aligned template (a reference).
    align : {"procrustes", None}
        ``"procrustes"``: inputs are 3D landmark sets ``(n, L*3)`` or
        ``(n, L, 3)`` and outputs 3D points ``(n, P*3)`` or ``(n, P, 3)``,
        learned in the similarity-aligned canonical frame and mapped back.
        ``None``: plain feature vectors, no alignment (any widths).
    landmark_variance : tuple of float
        Candidate fractions of landmark variance kept by the input PCA.
    endpoint_variance : tuple of float
        Candidate fractions of endpoint variance kept by the output PCA.
    shrinkage : tuple of float
        Candidate ridge shrinkages in [0, 1] (0 = CCA, 1 = PLS).
    gamma_scale : tuple of float
        KCCA: candidate RBF widths, as multiples of the median heuristic.
    preimage_alpha : tuple of float
        KCCA: candidate ridge penalties of the pre-image regression.
    preimage_gamma_scale : tuple of float
        KCCA: candidate RBF widths of the pre-image, as multiples of the
        median heuristic on the output canonical variates.
    cv : int
        Folds of the cross-validation that picks the hyper-parameters.

    Attributes
    ----------
    hyperparameters_ : dict
        The grid point cross-validation chose.
    cv_error_ : float
        Its mean validation error (mean endpoint distance, canonical units).
    mean_shape_ : (L, 3) float64
        Procrustes mean landmarks (canonical frame); ``(0, 3)`` without alignment.
    model_ : dict of str to ndarray
        PCA bases and the CCA / KCCA state.
    n_features_in_ : int
        Input width (``L * 3`` when aligned).
    n_outputs_ : int
        Output width (``P * 3`` when aligned).
    muscle_names_, landmark_names_ : list of str
        As passed to :meth:`fit` (empty if not given).
    training_set_ : dict
        Description of the training data, as passed to :meth:`fit`.
    """

    def __init__(
        self,
        method: str = "kcca",
        *,
        align: str | None = "procrustes",
        landmark_variance: tuple[float, ...] = (0.99, 0.999),
        endpoint_variance: tuple[float, ...] = (0.999,),
        shrinkage: tuple[float, ...] = (0.01, 0.1, 0.9),
        gamma_scale: tuple[float, ...] = (0.03, 0.1, 0.3),
        preimage_alpha: tuple[float, ...] = (1e-3, 1e-2, 1e-1),
        preimage_gamma_scale: tuple[float, ...] = (0.01, 0.1, 1.0),
        cv: int = 5,
    ):
        self.method = method
        self.align = align
        self.landmark_variance = landmark_variance
        self.endpoint_variance = endpoint_variance
        self.shrinkage = shrinkage
        self.gamma_scale = gamma_scale
        self.preimage_alpha = preimage_alpha
        self.preimage_gamma_scale = preimage_gamma_scale
        self.cv = cv

    # ------------------------------------------------------------------ validation

    def _check_params(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.align not in ("procrustes", None):
            raise ValueError(f"align must be 'procrustes' or None, got {self.align!r}")
        for name in ("landmark_variance", "endpoint_variance"):
            values = tuple(getattr(self, name))
            if not values or any(not 0.0 < v <= 1.0 for v in values):
                raise ValueError(f"{name} must be a non-empty sequence of fractions in (0, 1], got {values}")
        values = tuple(self.shrinkage)
        if not values or any(not 0.0 <= v <= 1.0 for v in values):
            raise ValueError(f"shrinkage must be a non-empty sequence in [0, 1], got {values}")
        for name in ("gamma_scale", "preimage_alpha", "preimage_gamma_scale"):
            values = tuple(getattr(self, name))
            if not values or any(not v > 0 for v in values):
                raise ValueError(f"{name} must be a non-empty sequence of positive numbers, got {values}")
        if int(self.cv) < 2:
            raise ValueError(f"cv must be at least 2, got {self.cv}")

    @staticmethod
    def _flatten(a: Any) -> Any:
        arr = a if hasattr(a, "ndim") else np.asarray(a)
        if getattr(arr, "ndim", 0) == 3:
            if arr.shape[2] != 3:
                raise ValueError(f"3D landmark arrays must be (n, L, 3), got shape {arr.shape}")
            return np.asarray(arr, dtype=np.float64).reshape(arr.shape[0], -1)
        return a

    def _check_points(self, width: int, what: str) -> None:
        if self.align is not None and (width % 3 or width < 9):
            raise ValueError(
                f"{what} must hold 3D points (n, P*3) with P >= 3 for align='procrustes', got {width} columns"
            )

    # ------------------------------------------------------------------ fit

    def fit(self, X, y, *, muscle_names=None, landmark_names=None, training_set=None):
        """Fit on training heads, choosing the hyper-parameters by cross-validation.

        Parameters
        ----------
        X : (n, L*3) or (n, L, 3) array_like
            Landmarks of each training head, each head in its own space.
        y : (n, P*3) or (n, P, 3) array_like
            Muscle endpoints (origin, insertion per muscle) in the same space.
        muscle_names, landmark_names : sequence of str, optional
            Stored with the model and in the saved file.
        training_set : dict, optional
            JSON-serialisable description of the training data.

        Returns
        -------
        MusclePredictor
            self.
        """
        self._check_params()
        X = self._flatten(X)
        y = self._flatten(y)
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        n = X.shape[0]
        if n < MIN_HEADS:
            raise ValueError(
                f"MusclePredictor needs at least {MIN_HEADS} heads (samples) to fit, got n_samples = {n}"
            )
        self._y_1d_ = y.ndim == 1
        y2 = y.reshape(n, -1)
        self.n_outputs_ = y2.shape[1]
        self._check_points(X.shape[1], "X (landmarks)")
        self._check_points(y2.shape[1], "y (muscle endpoints)")
        if self.align is not None:
            self.mean_shape_ = generalized_procrustes(X.reshape(n, -1, 3))
            xc, yc = self._to_canonical(X, y2)
        else:
            self.mean_shape_ = np.zeros((0, 3))
            xc, yc = X, y2
        self.hyperparameters_, self.cv_error_ = self._select(xc, yc)
        # C-ordered float64 copies, as a saved file reads back: the same BLAS paths, so a loaded
        # predictor predicts bit for bit what the fitted one does
        state = self._fit_state(xc, yc, self.hyperparameters_)
        self.model_ = {k: np.array(v, dtype=np.float64, order="C") for k, v in state.items()}
        self.mean_shape_ = np.array(self.mean_shape_, dtype=np.float64, order="C")
        self.muscle_names_ = [str(s) for s in (muscle_names or [])]
        self.landmark_names_ = [str(s) for s in (landmark_names or [])]
        self.training_set_ = dict(training_set or {})
        self.training_set_.setdefault("n_heads", int(n))
        log.debug("MusclePredictor(%s): %s, cv error %.4g", self.method, self.hyperparameters_, self.cv_error_)
        return self

    def _to_canonical(self, X, y2=None):
        n = X.shape[0]
        sim = fit_similarity(X.reshape(n, -1, 3), self.mean_shape_)
        xc = sim.apply(X.reshape(n, -1, 3)).reshape(n, -1)
        if y2 is None:
            return xc, sim
        return xc, sim.apply(y2.reshape(n, -1, 3)).reshape(n, -1)

    @property
    def _dim(self) -> int:
        return 3 if self.align is not None else 1

    def _grid(self) -> list[dict[str, float]]:
        grid = []
        for lv in self.landmark_variance:
            for ev in self.endpoint_variance:
                if self.method == "mean":
                    return [{}]
                for c in self.shrinkage:
                    if self.method == "cca":
                        grid.append({"landmark_variance": float(lv), "endpoint_variance": float(ev),
                                     "shrinkage": float(c)})
                        continue
                    for g in self.gamma_scale:
                        for pg in self.preimage_gamma_scale:
                            for a in self.preimage_alpha:
                                grid.append({"landmark_variance": float(lv), "endpoint_variance": float(ev),
                                             "shrinkage": float(c), "gamma_scale": float(g),
                                             "preimage_gamma_scale": float(pg), "preimage_alpha": float(a)})
        return grid

    def _select(self, xc, yc) -> tuple[dict[str, float], float]:
        """Grid point with the lowest K-fold validation error (first one on ties)."""
        from sklearn.model_selection import KFold

        grid = self._grid()
        if len(grid) == 1 and not grid[0]:
            return {}, float("nan")
        folds = KFold(n_splits=min(int(self.cv), len(xc)), shuffle=True, random_state=0)
        errors = np.zeros(len(grid))
        for train, test in folds.split(xc):
            errors += self._fold_errors(xc[train], yc[train], xc[test], yc[test], grid)
        errors /= folds.get_n_splits()
        best = int(np.argmin(errors))
        return grid[best], float(errors[best])

    def _fold_errors(self, xtr, ytr, xte, yte, grid) -> NDArray[np.float64]:
        px, py = _Pca(xtr), _Pca(ytr)
        errors = np.full(len(grid), np.inf)
        cache: dict[tuple, Any] = {}
        for i, hp in enumerate(grid):
            kx, ky = px.size(hp["landmark_variance"]), py.size(hp["endpoint_variance"])
            zx, zy = px.scores[:, :kx], py.scores[:, :ky]
            zx_te = (xte - px.mean) @ px.components[:kx].T
            if self.method == "cca":
                state = fit_cca(zx, zy, shrinkage=hp["shrinkage"])
                pred_scores = apply_model(state, zx_te)
            else:
                g = hp["gamma_scale"]
                if ("x", kx, g) not in cache:
                    cache["x", kx, g] = _kernel_features(zx, g * median_gamma(zx))
                if ("y", ky, g) not in cache:
                    cache["y", ky, g] = _kernel_features(zy, g * median_gamma(zy))[0]
                (fx, sx), fy = cache["x", kx, g], cache["y", ky, g]
                key = ("cca", kx, ky, g, hp["shrinkage"])
                if key not in cache:
                    cache[key] = _kcca_canonical(fx, fy, hp["shrinkage"])
                canon = dict(cache[key])
                v = canon.pop("v")
                pkey = ("pre", key, hp["preimage_gamma_scale"])
                if pkey not in cache:
                    alphas = tuple(self.preimage_alpha)
                    pres = _kcca_preimages(v, zy, alphas, hp["preimage_gamma_scale"] * median_gamma(v))
                    cache[pkey] = dict(zip(alphas, pres))
                pre = cache[pkey][hp["preimage_alpha"]]
                state = {"kind": np.array(2.0), **canon, **pre}
                state.update({"kx_" + k: val for k, val in sx.items()})
                pred_scores = apply_model(state, zx_te)
            pred = pred_scores @ py.components[:ky] + py.mean
            if np.all(np.isfinite(pred)):
                errors[i] = _point_error(pred, yte, self._dim)
        return errors

    def _fit_state(self, xc, yc, hp) -> dict[str, NDArray[np.float64]]:
        if self.method == "mean":
            return {k: np.asarray(v, np.float64) for k, v in fit_mean(xc, yc).items()}
        px, py = _Pca(xc), _Pca(yc)
        kx, ky = px.size(hp["landmark_variance"]), py.size(hp["endpoint_variance"])
        zx, zy = px.scores[:, :kx], py.scores[:, :ky]
        if self.method == "cca":
            state = fit_cca(zx, zy, shrinkage=hp["shrinkage"])
        else:
            g = hp["gamma_scale"]
            state = fit_kcca(zx, zy, shrinkage=hp["shrinkage"], gamma_x=g * median_gamma(zx),
                             gamma_y=g * median_gamma(zy), preimage_alpha=hp["preimage_alpha"],
                             preimage_gamma_scale=hp["preimage_gamma_scale"])
        state = {k: np.asarray(v, np.float64) for k, v in state.items()}
        state.update({"pca_x_mean": px.mean, "pca_x_components": px.components[:kx],
                      "pca_y_mean": py.mean, "pca_y_components": py.components[:ky]})
        return state

    # ------------------------------------------------------------------ predict

    def predict(self, X):
        """Muscle endpoints for new heads.

        Parameters
        ----------
        X : (m, L*3) or (m, L, 3) array_like
            Landmarks of each head, each in its own space and units.

        Returns
        -------
        (m, P*3) float64
            Endpoints in each head's own space (``(m,)`` if fitted on a 1D ``y``).
        """
        check_is_fitted(self, "model_")
        X = self._flatten(X)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        yc = infer(self.model_, self.method, self.mean_shape_ if self.align is not None else None, X)
        return yc.ravel() if self._y_1d_ else yc

    def predict_points(self, X) -> NDArray[np.float64]:
        """:meth:`predict` reshaped to points, (m, P, 3); needs ``align='procrustes'``."""
        if self.align is None:
            raise ValueError("predict_points needs align='procrustes' (3D outputs)")
        out = self.predict(X)
        return out.reshape(len(out), -1, 3)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = self.align is None
        tags.regressor_tags.poor_score = True
        return tags

    # ------------------------------------------------------------------ saving

    def _metadata(self) -> dict[str, Any]:
        params = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.get_params().items()}
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "package": "usd_autorig",
            "package_version": __version__,
            "method": self.method,
            "params": params,
            "hyperparameters": self.hyperparameters_,
            "cv_error": None if not np.isfinite(self.cv_error_) else self.cv_error_,
            "n_features_in": int(self.n_features_in_),
            "n_outputs": int(self.n_outputs_),
            "y_1d": bool(self._y_1d_),
            "muscle_names": self.muscle_names_,
            "landmark_names": self.landmark_names_,
            "training_set": self.training_set_,
            "arrays": sorted(self.model_),
        }

    def save(self, path) -> Path:
        """Write the fitted predictor to ``path`` (``.npz``: arrays + JSON metadata), atomically.

        The same fitted predictor always writes the same bytes.
        """
        from usd_autorig.io.atomic import staged

        check_is_fitted(self, "model_")
        meta = json.dumps(self._metadata(), sort_keys=True, allow_nan=False)
        arrays = {"meta": np.array(meta), "mean_shape": np.array(self.mean_shape_, dtype=np.float64, order="C")}
        arrays.update({f"model.{k}": np.array(v, dtype=np.float64, order="C") for k, v in sorted(self.model_.items())})
        with staged(path) as tmp, open(tmp, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            for name in sorted(arrays):
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                buf = io.BytesIO()
                np.lib.format.write_array(buf, arrays[name], allow_pickle=False)
                zf.writestr(info, buf.getvalue())
        return Path(path)

    @classmethod
    def load(cls, path) -> MusclePredictor:
        """Read a predictor written by :meth:`save`.

        Raises
        ------
        InputError
            If the file is missing, not a predictor, corrupt, or from a newer format.
        """
        fitted = read_predictor(path)
        meta = fitted.meta
        try:
            params = {k: (tuple(v) if isinstance(v, list) else v) for k, v in meta["params"].items()}
            model = cls(**params)
            model._check_params()
        except (TypeError, ValueError) as error:
            raise InputError(f"corrupt predictor file: {type(error).__name__}: {error}", fitted.path) from None
        model.model_ = dict(fitted.model)
        model.mean_shape_ = fitted.mean_shape
        model.hyperparameters_ = dict(meta["hyperparameters"])
        model.cv_error_ = float("nan") if meta["cv_error"] is None else float(meta["cv_error"])
        model.n_features_in_ = int(meta["n_features_in"])
        model.n_outputs_ = int(meta["n_outputs"])
        model._y_1d_ = bool(meta["y_1d"])
        model.muscle_names_ = list(meta["muscle_names"])
        model.landmark_names_ = list(meta["landmark_names"])
        model.training_set_ = dict(meta["training_set"])
        return model

    @classmethod
    def load_default(cls) -> MusclePredictor:
        """The predictor shipped with the package (see ``docs/predictor.md``)."""
        path = default_predictor_path()
        if not path.is_file():
            raise InputError(
                "the default predictor is not installed; train one with `usdautorig train` "
                "(docs/predictor.md) and pass it with --predictor",
                path,
            )
        return cls.load(path)
