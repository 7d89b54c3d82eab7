"""
normalize.py
------------

The canonical working frame: a similarity transform from file space into a
frame that is centred, of unit scale, +Y up and (once the face is known) +Z
out of the face, and exactly back.

``x_working = s * R @ (x_file - c)``, with ``R`` a rotation (rows: the
working x, y, z axes expressed in file space), ``s > 0`` and ``c`` the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Frame", "working_frame", "rotation_from_axes", "UP_AXES"]

#: the file-space up vector for a stored up axis
UP_AXES = {"Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """A similarity transform file -> working.

    Attributes
    ----------
    rotation : (3, 3) float64
        Orthonormal, determinant +1; row i is working axis i in file space.
    scale : float
        Working units per file unit.
    center : (3,) float64
        The file-space point that maps to the working origin.
    """

    rotation: NDArray[np.float64]
    scale: float
    center: NDArray[np.float64]

    @property
    def matrix(self) -> NDArray[np.float64]:
        """(4, 4) float64: file -> working, column-vector convention."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = -self.scale * self.rotation @ self.center
        return m

    @property
    def inverse_matrix(self) -> NDArray[np.float64]:
        """(4, 4) float64: working -> file, computed in closed form (no inversion error)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T / self.scale
        m[:3, 3] = self.center
        return m

    def to_working(self, points: ArrayLike) -> NDArray[np.float64]:
        """(..., 3) file-space points -> working space."""
        p = np.asarray(points, dtype=np.float64)
        return self.scale * (p - self.center) @ self.rotation.T

    def to_file(self, points: ArrayLike) -> NDArray[np.float64]:
        """(..., 3) working-space points -> file space."""
        p = np.asarray(points, dtype=np.float64)
        return (p / self.scale) @ self.rotation + self.center

    def vectors_to_working(self, vectors: ArrayLike) -> NDArray[np.float64]:
        """(..., 3) file-space displacements -> working space (scaled, rotated, not moved)."""
        return self.scale * np.asarray(vectors, dtype=np.float64) @ self.rotation.T

    def vectors_to_file(self, vectors: ArrayLike) -> NDArray[np.float64]:
        """(..., 3) working-space displacements -> file space."""
        return (np.asarray(vectors, dtype=np.float64) / self.scale) @ self.rotation


def rotation_from_axes(up: ArrayLike, forward: ArrayLike | None = None) -> NDArray[np.float64]:
    """The rotation whose working +Y is ``up`` and +Z is ``forward``.

    Parameters
    ----------
    up : (3,) float
        File-space up direction (need not be unit).
    forward : (3,) float, optional
        File-space direction out of the face; it is made orthogonal to ``up``.
        When omitted, the file axis least aligned with ``up`` is used.

    Returns
    -------
    (3, 3) float64
        Rows are the working x, y, z axes in file space; right-handed.
    """
    y = np.asarray(up, dtype=np.float64)
    ny = np.linalg.norm(y)
    if not np.isfinite(ny) or ny == 0:
        raise ValueError("up must be a non-zero finite vector")
    y = y / ny
    if forward is None:
        # a canonical choice: the file axis least aligned with up, in Y-up files +Z
        candidates = np.eye(3)[[2, 1, 0]]
        forward = candidates[np.argmin(np.abs(candidates @ y))]
        if abs(y[2]) > 0.9:  # Z-up file: its faces usually look along -Y
            forward = np.array([0.0, -1.0, 0.0]) * np.sign(y[2])
    z = np.asarray(forward, dtype=np.float64)
    z = z - (z @ y) * y
    nz = np.linalg.norm(z)
    if nz < 1e-9:
        raise ValueError("forward must not be parallel to up")
    z = z / nz
    x = np.cross(y, z)
    return np.stack([x, y, z])


def working_frame(
    vertices: ArrayLike,
    *,
    up: ArrayLike | str | None = None,
    forward: ArrayLike | None = None,
    center: ArrayLike | None = None,
    size: float | None = None,
) -> Frame:
    """The working frame of a point set (e.g. ``Head.vertices``).

    Parameters
    ----------
    vertices : (n, 3) float
        File-space points.
    up : (3,) float or "Y" or "Z", optional
        File-space up; default +Y.
    forward : (3,) float, optional
        File-space direction out of the face, once known.
    center : (3,) float, optional
        File-space point mapped to the origin; default the bounding-box centre.
    size : float, optional
        File-space length mapped to 1; default the bounding-box diagonal.

    Returns
    -------
    Frame
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(v) == 0:
        raise ValueError("vertices must not be empty")
    lo, hi = v.min(axis=0), v.max(axis=0)
    c = (lo + hi) / 2 if center is None else np.asarray(center, dtype=np.float64)
    s = float(np.linalg.norm(hi - lo)) if size is None else float(size)
    if not np.isfinite(s) or s <= 0:
        raise ValueError("the points span no volume: cannot scale them")
    if isinstance(up, str):
        up = UP_AXES[up.upper()]
    r = rotation_from_axes(UP_AXES["Y"] if up is None else up, forward)
    return Frame(rotation=r, scale=1.0 / s, center=c)
