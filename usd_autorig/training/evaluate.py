"""
evaluate.py
-----------

Relative error of predicted muscles (Gao et al. 2010, Eqs. 7-9): leave-one-out
curves for CCA and kernel CCA, held-out scores of a trained predictor, the two
references (muscles placed straight from the 478 detected landmarks; the mean
template scaled to the head), and a Fig. 7-style plot.

For muscle ``i`` of a head with true endpoints ``P_2i-1`` (origin) and
``P_2i`` (insertion) and predictions ``Q``::

    RE_i = (|Q_2i-1 - P_2i-1| + |Q_2i - P_2i|) / 2 / |P_2i - P_2i-1|

i.e. the mean endpoint error in units of the muscle's true length, so it is
free of the head's units. A result summarises RE over the evaluated heads:
``per_muscle[name] = {"mean", "std"}`` over heads, ``mean_re`` the mean over
heads and muscles, ``std_re`` the standard deviation over heads of each head's
mean RE.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import InputError
from usd_autorig.training.dataset import Dataset

__all__ = [
    "RESULT_KEYS",
    "evaluate_predictor",
    "leave_one_out",
    "load_training_set",
    "loo_sizes",
    "plot_results",
    "reference_landmarks478",
    "relative_errors",
    "summarise",
]

log = logging.getLogger(__name__)

#: the keys of every entry of ``results``, exactly
RESULT_KEYS = ("method", "mode", "n_train", "mean_re", "std_re", "per_muscle")


def load_training_set(path: str | Path) -> Dataset:
    """Read a dataset folder (:func:`usd_autorig.training.dataset.read_dataset`) for training or evaluation.

    Raises
    ------
    InputError
        If the folder is not a usable dataset (``DatasetError``), or holds non-finite values.
    """
    from usd_autorig.training.dataset import read_dataset  # looked up per call: tests substitute it

    path = Path(path)
    data = read_dataset(path)
    for what, arr in (("landmarks", data.landmarks), ("muscle endpoints", data.endpoints)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"the dataset's {what} hold NaN or infinite values", path)
    return data


def relative_errors(predicted: NDArray[np.float64], true: NDArray[np.float64]) -> NDArray[np.float64]:
    """RE per head and muscle (Eqs. 7-9).

    Parameters
    ----------
    predicted, true : (n, M, 2, 3) float64
        (origin, insertion) of each muscle, same space and units.

    Returns
    -------
    (n, M) float64
        Mean endpoint error over the two endpoints / true muscle length.
    """
    predicted = np.asarray(predicted, dtype=np.float64)
    true = np.asarray(true, dtype=np.float64)
    if predicted.shape != true.shape or true.shape[-2:] != (2, 3):
        raise ValueError(f"shapes differ or are not (n, M, 2, 3): {predicted.shape} vs {true.shape}")
    err = np.linalg.norm(predicted - true, axis=-1).mean(axis=-1)
    length = np.linalg.norm(true[..., 1, :] - true[..., 0, :], axis=-1)
    if np.any(length <= 0):
        raise ValueError("a ground-truth muscle has zero length")
    return err / length


def summarise(method: str, mode: str, n_train: int, re: NDArray[np.float64], muscle_names: Sequence[str]) -> dict:
    """One ``results`` entry (exactly :data:`RESULT_KEYS`) from RE per head and muscle (h, M)."""
    re = np.asarray(re, dtype=np.float64)
    per_head = re.mean(axis=1)
    return {
        "method": method,
        "mode": mode,
        "n_train": int(n_train),
        "mean_re": float(re.mean()),
        "std_re": float(per_head.std()),
        "per_muscle": {name: {"mean": float(re[:, j].mean()), "std": float(re[:, j].std())}
                       for j, name in enumerate(muscle_names)},
    }


def _predictor(method: str, **params):
    from usd_autorig.training.estimator import MusclePredictor

    return MusclePredictor(method, **params)


def loo_sizes(n_heads: int, sizes: Sequence[int] = (10, 30, 50), *, extend: bool = True) -> list[int]:
    """Training sizes for leave-one-out: those of ``sizes`` below ``n_heads``, and
    (``extend``) ``n_heads - 1`` if larger than all of them."""
    out = sorted({int(s) for s in sizes if 0 < s < n_heads})
    if extend and n_heads - 1 > max(out, default=0) and n_heads - 1 >= 4:
        out.append(n_heads - 1)
    return out


def leave_one_out(
    data: Dataset,
    *,
    methods: Sequence[str] = ("cca", "kcca", "mean"),
    sizes: Sequence[int] = (10, 30, 50),
    extend: bool = True,
    params: dict[str, dict] | None = None,
    timings: dict | None = None,
) -> list[dict]:
    """Leave-one-out RE at several training-set sizes.

    For each size ``n``, the pool is the first ``n + 1`` heads; each pool head
    is predicted by a model trained on the other ``n``.

    Parameters
    ----------
    data : Dataset
    methods : sequence of str
        :class:`~usd_autorig.training.estimator.MusclePredictor` methods.
    sizes : sequence of int
        Training sizes; see :func:`loo_sizes`.
    extend : bool
        Also train on all heads but one when that is more than every size.
    params : dict, optional
        Extra estimator parameters per method.
    timings : dict, optional
        Filled with ``{(method, n): {"fit": s, "predict": s}}`` mean seconds per head.

    Returns
    -------
    list of dict
        ``results`` entries, mode ``"loo"``.
    """
    import time

    params = params or {}
    results = []
    for n in loo_sizes(len(data), sizes, extend=extend):
        pool = np.arange(n + 1)
        for method in methods:
            re = np.zeros((len(pool), len(data.muscle_names)))
            fit_s = predict_s = 0.0
            for i in pool:
                train = data.subset(np.delete(pool, i))
                t0 = time.perf_counter()
                model = _predictor(method, **params.get(method, {})).fit(
                    train.landmarks, train.endpoints.reshape(n, -1, 3))
                t1 = time.perf_counter()
                pred = model.predict_points(data.landmarks[i : i + 1]).reshape(1, -1, 2, 3)
                t2 = time.perf_counter()
                fit_s += t1 - t0
                predict_s += t2 - t1
                re[i] = relative_errors(pred, data.endpoints[i : i + 1])[0]
            results.append(summarise(method, "loo", n, re, data.muscle_names))
            if timings is not None:
                timings[method, n] = {"fit": fit_s / len(pool), "predict": predict_s / len(pool)}
            log.info("loo %s n=%d: mean RE %.4f", method, n, results[-1]["mean_re"])
    return results


def evaluate_predictor(model, data: Dataset, *, method: str | None = None) -> dict:
    """Held-out RE of a fitted predictor on every head of ``data`` (mode ``"heldout"``)."""
    if model.n_features_in_ != data.landmarks.shape[1] * 3:
        raise InputError(
            f"the predictor reads {model.n_features_in_ // 3} landmarks, the dataset has {data.landmarks.shape[1]}")
    if model.n_outputs_ != data.endpoints.shape[1] * 6:
        raise InputError(
            f"the predictor predicts {model.n_outputs_ // 6} muscles, the dataset has {data.endpoints.shape[1]}")
    if model.muscle_names_ and tuple(model.muscle_names_) != tuple(data.muscle_names):
        raise InputError("the predictor's muscles differ from the dataset's (names or order)")
    pred = model.predict_points(data.landmarks).reshape(data.endpoints.shape)
    re = relative_errors(pred, data.endpoints)
    n_train = int((model.training_set_ or {}).get("n_heads", 0))
    return summarise(method or model.method, "heldout", n_train, re, data.muscle_names)


def reference_landmarks478(data: Dataset, place: Callable | None = None) -> dict | None:
    """The reference that places muscles straight from the 478 detected landmarks.

    Muscles sit on the MediaPipe anchors of ``usd_autorig.muscles.specs.MUSCLE_SPECS``.

    Parameters
    ----------
    data : Dataset
        Needs ``dense_landmarks``.
    place : callable, optional
        ``place(dense478 (478, 3)) -> (M, 2, 3)``; default
        ``usd_autorig.muscles.specs.mediapipe_endpoints`` (skin anchors of origins and insertions).

    Returns
    -------
    dict or None
        A ``results`` entry (method ``"landmarks478"``, mode ``"heldout"``,
        ``n_train`` 0), or None when the dataset has no dense landmarks or no
        placement function is installed.
    """
    if data.dense_landmarks is None:
        log.warning("reference landmarks478: the dataset has no 478-point landmarks; reference not computed")
        return None
    if place is None:
        try:
            from usd_autorig.muscles.specs import mediapipe_endpoints as place
        except ImportError:
            log.warning("reference landmarks478: usd_autorig.muscles.specs is not installed; reference not computed")
            return None
    pred = np.stack([np.asarray(place(d), dtype=np.float64) for d in data.dense_landmarks])
    return summarise("landmarks478", "heldout", 0, relative_errors(pred, data.endpoints), data.muscle_names)


# ---------------------------------------------------------------------------- plot

_COLOURS = {"cca": (66, 133, 244), "kcca": (219, 68, 55), "mean": (160, 160, 160),
            "landmarks478": (15, 157, 88)}
_FALLBACK = [(244, 180, 0), (171, 71, 188), (0, 172, 193), (255, 112, 67)]


def plot_results(results: Sequence[dict], path: str | Path, *, title: str = "") -> None:
    """Fig. 7-style bar chart of RE per muscle (mean and std), one panel per (mode, n_train).

    Bars are grouped by muscle, one per method; references evaluated without
    training (``n_train`` 0) are drawn in every panel. Written with Pillow to
    ``path`` (PNG), atomically.
    """
    from PIL import Image, ImageDraw, ImageFont

    from usd_autorig.io.atomic import staged

    results = list(results)
    if not results:
        raise ValueError("nothing to plot")
    muscles = list(results[0]["per_muscle"])
    fixed = [r for r in results if r["n_train"] == 0]
    panels: dict[tuple, list[dict]] = {}
    for r in results:
        if r["n_train"] != 0:
            panels.setdefault((r["mode"], r["n_train"]), []).append(r)
    if not panels:
        panels[("heldout", 0)] = []
    keys = sorted(panels, key=lambda k: (k[0] != "loo", k[1]))
    methods = sorted({r["method"] for r in results}, key=lambda m: (list(_COLOURS).index(m) if m in _COLOURS else 99, m))
    colours = {m: _COLOURS.get(m, _FALLBACK[i % len(_FALLBACK)]) for i, m in enumerate(methods)}
    font = ImageFont.load_default()
    left, right, top, panel_h, gap, label_h = 60, 20, 40, 220, 30, 90
    group = 6 * len(methods) + 8
    width = left + right + group * len(muscles)
    height = top + len(keys) * (panel_h + gap) + label_h + 30
    ymax = max([r["per_muscle"][m]["mean"] + r["per_muscle"][m]["std"] for r in results for m in muscles] + [1e-6])
    ymax = float(np.ceil(ymax * 20) / 20)
    img = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(img)
    draw.text((left, 8), title or "Relative error per muscle (mean, std)", fill="black", font=font)
    for p, key in enumerate(keys):
        y0 = top + p * (panel_h + gap)
        y1 = y0 + panel_h
        draw.text((left, y0 - 14), f"{key[0]}, n_train = {key[1]}", fill="black", font=font)
        draw.line([(left, y0), (left, y1), (width - right, y1)], fill="black")
        for t in np.linspace(0, ymax, 5):
            yy = y1 - t / ymax * panel_h
            draw.line([(left - 4, yy), (left, yy)], fill="black")
            draw.line([(left + 1, yy), (width - right, yy)], fill=(230, 230, 230))
            draw.text((4, yy - 6), f"{t:.2f}", fill="black", font=font)
        entries = {r["method"]: r for r in panels[key] + fixed}
        for j, muscle in enumerate(muscles):
            gx = left + 4 + j * group
            for k, method in enumerate(methods):
                r = entries.get(method)
                if r is None:
                    continue
                mean, std = r["per_muscle"][muscle]["mean"], r["per_muscle"][muscle]["std"]
                bx = gx + k * 6
                top_y = y1 - min(mean, ymax) / ymax * panel_h
                draw.rectangle([bx, top_y, bx + 4, y1], fill=colours[method])
                hi = y1 - min(mean + std, ymax) / ymax * panel_h
                lo = y1 - max(mean - std, 0) / ymax * panel_h
                draw.line([(bx + 2, hi), (bx + 2, lo)], fill="black")
    # muscle labels, vertical, under the last panel
    base = top + len(keys) * (panel_h + gap) - gap + 4
    for j, muscle in enumerate(muscles):
        label = Image.new("RGB", (label_h, 12), "white")
        ImageDraw.Draw(label).text((0, 0), muscle, fill="black", font=font)
        img.paste(label.rotate(90, expand=True), (left + 4 + j * group + group // 2 - 6, base))
    lx = left
    for method in methods:
        draw.rectangle([lx, height - 20, lx + 10, height - 10], fill=colours[method])
        draw.text((lx + 14, height - 22), method, fill="black", font=font)
        lx += 20 + 8 * len(method) + 20
    with staged(path) as tmp:
        img.save(tmp, format="PNG")
