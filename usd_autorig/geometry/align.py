"""
align.py
--------

Similarity (Procrustes) alignment of landmark sets to a canonical face frame.

The muscle predictor learns in a frame where every head has the same position,
orientation and size: each head's landmarks are moved by a similarity transform
``x -> scale * (x - centroid) @ rotation.T`` onto a mean shape found by
generalised Procrustes analysis, and predictions are mapped back with the
inverse transform, so a rotated, scaled or moved input gives an equally
rotated, scaled and moved prediction. The mean shape has unit centroid size
(the root of the summed squared distances to its centroid is 1) and is turned
into the shape's own principal axes, with signs fixed by the data, so the
canonical frame does not depend on the order of the training heads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["nearest_rotation", "Similarity", "fit_similarity", "generalized_procrustes", "kabsch_rotations"]


@dataclass(frozen=True, slots=True, eq=False)
class Similarity:
    """Similarity transforms of a batch of point sets into the canonical frame.

    ``canonical = scale * (points - centroid) @ rotation.T``.

    Attributes
    ----------
    centroid : (n, 3) float64
        Centroid of each head's landmarks, in the head's own space.
    rotation : (n, 3, 3) float64
        Proper rotations (determinant +1), head space -> canonical.
    scale : (n,) float64
        Positive scale factors, head units -> canonical units.
    """

    centroid: NDArray[np.float64]
    rotation: NDArray[np.float64]
    scale: NDArray[np.float64]

    def apply(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map ``points`` (n, p, 3) of each head into the canonical frame."""
        centred = points - self.centroid[:, None, :]
        return self.scale[:, None, None] * np.einsum("npj,nij->npi", centred, self.rotation)

    def invert(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map canonical ``points`` (n, p, 3) back into each head's own space."""
        unscaled = points / self.scale[:, None, None]
        return np.einsum("npi,nij->npj", unscaled, self.rotation) + self.centroid[:, None, :]


def kabsch_rotations(source: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotations (n, 3, 3) best turning centred ``source`` (n, p, 3) onto ``target`` (p, 3)."""
    cov = np.einsum("npi,pj->nij", source, target)  # sum_p s_p t_p^T
    u, _, vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", u, vt)))
    d[d == 0] = 1.0
    fix = np.ones((len(source), 3))
    fix[:, 2] = d
    # R = V diag(1,1,d) U^T maps source onto target: R s ~ t
    return np.einsum("nji,nj,nkj->nik", vt, fix, u)


def fit_similarity(points: NDArray[np.float64], reference: NDArray[np.float64]) -> Similarity:
    """Ordinary Procrustes with scaling of each head onto ``reference``.

    Parameters
    ----------
    points : (n, p, 3) float64
        Landmarks of each head, any space and units.
    reference : (p, 3) float64
        The target shape, centred at the origin.

    Returns
    -------
    Similarity
        Transforms minimising ``|scale * R (x - c) - reference|`` per head.
    """
    points = np.asarray(points, dtype=np.float64)
    centroid = points.mean(axis=1)
    centred = points - centroid[:, None, :]
    rotation = kabsch_rotations(centred, reference)
    rotated = np.einsum("npj,nij->npi", centred, rotation)
    norm2 = np.einsum("npi,npi->n", centred, centred)
    if np.any(norm2 <= np.finfo(np.float64).tiny):
        raise ValueError("a head's landmarks all coincide: it has no size to align")
    scale = np.einsum("npi,pi->n", rotated, reference) / norm2
    if np.any(scale <= 0):
        raise ValueError("a head's landmarks cannot be aligned to the mean shape (degenerate configuration)")
    return Similarity(centroid=centroid, rotation=rotation, scale=scale)


def _principal_frame(shape: NDArray[np.float64]) -> NDArray[np.float64]:
    """``shape`` (p, 3), centred, turned into its principal axes with data-fixed signs."""
    _, _, vt = np.linalg.svd(shape, full_matrices=False)
    turned = shape @ vt.T
    # sign of each axis: the skewness of the coordinates (third moment), else +
    signs = np.sign(np.sum(turned**3, axis=0))
    signs[signs == 0] = 1.0
    turned = turned * signs
    if np.linalg.det(vt.T * signs) < 0:  # keep a proper rotation: flip the least-determined axis
        turned[:, 2] = -turned[:, 2]
    return turned


def generalized_procrustes(
    points: NDArray[np.float64], *, iterations: int = 50, tolerance: float = 1.0e-12
) -> NDArray[np.float64]:
    """The mean shape of a set of landmark sets under similarity transforms.

    Parameters
    ----------
    points : (n, p, 3) float64
        Landmarks of each head.
    iterations : int
        Most alignment rounds.
    tolerance : float
        Stop when the mean shape moves less than this (canonical units).

    Returns
    -------
    (p, 3) float64
        Mean shape, centred, unit centroid size, in its principal axes.
    """
    points = np.asarray(points, dtype=np.float64)
    centred = points - points.mean(axis=1, keepdims=True)
    sizes = np.sqrt(np.einsum("npi,npi->n", centred, centred))
    if np.any(sizes <= np.finfo(np.float64).tiny):
        raise ValueError("a head's landmarks all coincide: it has no size to align")
    unit = centred / sizes[:, None, None]
    mean = _principal_frame(unit.mean(axis=0))
    mean /= np.linalg.norm(mean)
    for _ in range(iterations):
        aligned = fit_similarity(unit, mean).apply(unit)
        new = _principal_frame(aligned.mean(axis=0))
        new /= np.linalg.norm(new)
        moved = np.linalg.norm(new - mean)
        mean = new
        if moved < tolerance:
            break
    return mean


def nearest_rotation(transform: NDArray[np.float64]) -> NDArray[np.float64]:
    """The nearest rotation to the linear part of a 4x4 matrix (SVD)."""
    u, _, vt = np.linalg.svd(np.asarray(transform, dtype=np.float64)[:3, :3])
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return r
