"""
canonical.py
------------

Canonical-correlation regression from one set of PCA scores to another:
linear CCA, kernel CCA and the mean baseline, fitted here as pure functions
``fit_* -> dict of arrays``; the inference of a fitted state,
:func:`usd_autorig.muscles.predictor.apply_model`, sits with the rig's predictor.

The fitted state is nothing but named ``float64`` arrays, so a model can be
saved to ``.npz`` without pickle and a loaded model predicts bit for bit what
the fitted one did.

Linear CCA (Gao et al. 2010, Eqs. 3-5): cca-zoo's ``RidgeCCA`` finds weights
``Wx, Wy`` maximising the correlation of ``u = Zx Wx`` and ``v = Zy Wy`` under
the ridge constraint ``w' ((1 - c) S + c I) w = 1``; a new head's ``u`` is
mapped to ``v`` by the per-pair regression ``v_j = b_j u_j`` (canonical pairs
are uncorrelated across pairs, so the regression in canonical space is
diagonal), and ``v`` back to ``Zy`` by the least-squares inverse of ``Wy``
fitted on the training pairs.

Kernel CCA: both views are kernelised (RBF). Each view's centred kernel
``Kc = E diag(lam) E'`` (sklearn's ``KernelCenterer``) gives the training
coordinates ``E sqrt(lam)`` of the kernel feature space, and a new point's
coordinates are its centred kernel row times ``E diag(lam)^-1/2``; ridge CCA
in these coordinates is kernel CCA with the same shrinkage (this is how
cca-zoo's ``nonparametric.KCCA`` is built). We assemble it from those parts
instead of calling ``KCCA`` because ``KCCA.fit`` also computes permutation
feature importances, about 60 ms per fit, which would dominate a
cross-validation of hundreds of fits; ``tests/training/test_estimator.py`` checks that the
canonical correlations equal ``KCCA``'s. The output side has no closed-form
inverse in feature space, so the dual reconstruction is a pre-image learned
on the training set: kernel ridge regression (sklearn ``KernelRidge``, RBF)
from the output canonical variates ``v`` back to the PCA scores ``Zy``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.distance import pdist

from usd_autorig.muscles.predictor import rbf

__all__ = [
    "fit_cca",
    "fit_kcca",
    "fit_mean",
    "median_gamma",
]

Array = NDArray[np.float64]


def median_gamma(z: Array) -> float:
    """``1 / median squared distance`` between the rows of ``z`` (the median heuristic)."""
    if len(z) < 2:
        return 1.0
    d2 = pdist(z, "sqeuclidean")
    med = float(np.median(d2))
    return 1.0 / med if med > 0 else 1.0


def _diagonal_regression(u: Array, v: Array) -> Array:
    """Per-pair slopes ``b_j`` of ``v_j ~ b_j u_j`` (both zero-mean), shape (k,)."""
    den = np.einsum("ij,ij->j", u, u)
    num = np.einsum("ij,ij->j", u, v)
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def _lstsq_map(v: Array, z: Array) -> Array:
    """Least-squares ``A`` with ``z ~ v A`` (minimum norm), shape (k, q)."""
    a, *_ = np.linalg.lstsq(v, z, rcond=None)
    return a


def _ridge_cca(fx: Array, fy: Array, shrinkage: float, n_components: int):
    from cca_zoo.linear import RidgeCCA

    k = max(1, min(n_components, fx.shape[1], fy.shape[1]))
    model = RidgeCCA(n_components=k, shrinkage=[shrinkage, shrinkage]).fit([fx, fy])
    (mx, my), (wx, wy) = model.means_, model.weights_
    return (np.asarray(mx, np.float64), np.asarray(wx, np.float64),
            np.asarray(my, np.float64), np.asarray(wy, np.float64))


def fit_mean(zx: Array, y: Array) -> dict[str, Array]:
    """The baseline that ignores the input: always the training mean of ``y`` (n, q)."""
    return {"kind": np.array(0.0), "y_mean": y.mean(axis=0)}


def fit_cca(zx: Array, zy: Array, *, shrinkage: float) -> dict[str, Array]:
    """Ridge CCA from input scores to output scores.

    Parameters
    ----------
    zx : (n, kx) float64
        Input PCA scores (landmarks).
    zy : (n, ky) float64
        Output PCA scores (muscle endpoints).
    shrinkage : float
        Ridge blend in [0, 1] of both views' covariances (0 = CCA, 1 = PLS).

    Returns
    -------
    dict of str to ndarray
        The model state for :func:`apply_model`.
    """
    mx, wx, my, wy = _ridge_cca(zx, zy, shrinkage, min(zx.shape[1], zy.shape[1]))
    u = (zx - mx) @ wx
    v = (zy - my) @ wy
    slopes = _diagonal_regression(u, v)
    zy_mean = zy.mean(axis=0)
    back = _lstsq_map(v, zy - zy_mean)
    return {"kind": np.array(1.0), "x_mean": mx, "x_weights": wx, "slopes": slopes,
            "back": back, "zy_mean": zy_mean}


def _kernel_features(z: Array, gamma: float) -> tuple[Array, dict[str, Array]]:
    """Training coordinates in the centred RBF feature space, and what maps new rows there."""
    from sklearn.preprocessing import KernelCenterer

    kernel = rbf(z, z, gamma)
    centerer = KernelCenterer().fit(kernel)
    lam, vec = np.linalg.eigh(centerer.transform(kernel))
    keep = lam > lam.max() * len(lam) * np.finfo(np.float64).eps
    lam, vec = lam[keep], vec[:, keep]
    features = vec * np.sqrt(lam)
    state = {
        "fit": np.array(z, dtype=np.float64),
        "gamma": np.array(float(gamma)),
        "rows": np.asarray(centerer.K_fit_rows_, dtype=np.float64),
        "all": np.array(float(centerer.K_fit_all_)),
        "project": vec / np.sqrt(lam),
    }
    return features, state


def fit_kcca(
    zx: Array, zy: Array, *, shrinkage: float, gamma_x: float, gamma_y: float,
    preimage_alpha: float, preimage_gamma_scale: float = 1.0,
) -> dict[str, Array]:
    """Kernel CCA (RBF on both views) with a kernel-ridge pre-image.

    Parameters
    ----------
    zx : (n, kx) float64
        Input PCA scores.
    zy : (n, ky) float64
        Output PCA scores.
    shrinkage : float
        Ridge blend in [0, 1] in both kernel feature spaces.
    gamma_x, gamma_y : float
        RBF widths of the input and output kernels (1 / squared distance).
    preimage_alpha : float
        Ridge penalty of the pre-image regression ``v -> zy``.
    preimage_gamma_scale : float
        RBF width of the pre-image kernel, as a multiple of the median
        heuristic on the training output canonical variates ``v``.

    Returns
    -------
    dict of str to ndarray
        The model state for :func:`apply_model`.
    """
    fx, sx = _kernel_features(zx, gamma_x)
    fy, sy = _kernel_features(zy, gamma_y)
    canon = _kcca_canonical(fx, fy, shrinkage)
    v = canon.pop("v")
    state = {"kind": np.array(2.0), **canon,
             **_kcca_preimage(v, zy, preimage_alpha, preimage_gamma_scale * median_gamma(v))}
    state.update({"kx_" + key: value for key, value in sx.items()})
    return state


def _kcca_canonical(fx: Array, fy: Array, shrinkage: float) -> dict[str, Array]:
    """Ridge CCA in the two kernel feature spaces: input weights, slopes and training ``v``."""
    mx, wx, my, wy = _ridge_cca(fx, fy, shrinkage, min(fx.shape[1], fy.shape[1]))
    u = (fx - mx) @ wx
    v = (fy - my) @ wy
    return {"x_mean": mx, "x_weights": wx, "slopes": _diagonal_regression(u, v), "v": v}


def _kcca_preimage(v: Array, zy: Array, alpha: float, gamma: float | None = None) -> dict[str, Array]:
    """Kernel ridge pre-image from output canonical variates ``v`` back to scores ``zy``."""
    return _kcca_preimages(v, zy, (alpha,), gamma)[0]


def _kcca_preimages(v: Array, zy: Array, alphas, gamma: float | None = None) -> list[dict[str, Array]]:
    """:func:`_kcca_preimage` for several ridge penalties sharing one kernel.

    The dual coefficients are those of sklearn's ``KernelRidge(kernel="rbf")``,
    ``(K + alpha I)^-1 (zy - mean)``, computed from one eigendecomposition of
    ``K`` for all penalties (a test checks them against ``KernelRidge``).
    """
    gamma_v = median_gamma(v) if gamma is None else gamma
    zy_mean = zy.mean(axis=0)
    kernel = rbf(v, v, gamma_v)
    lam, vec = np.linalg.eigh(kernel)
    lam = np.clip(lam, 0.0, None)
    proj = vec.T @ (zy - zy_mean)
    out = []
    for alpha in alphas:
        dual = vec @ (proj / (lam + alpha)[:, None])
        out.append({"pre_fit": np.array(v, dtype=np.float64), "pre_gamma": np.array(float(gamma_v)),
                    "pre_dual": dual, "zy_mean": zy_mean})
    return out
