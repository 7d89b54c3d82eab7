"""
sphincters.py
-------------

The three sphincters as ellipses (Gao et al. 2010, Eq. 6; ``docs/muscles.md``, sphincters): orbicularis oris
and orbicularis oculi of each eye, measured from mouth and eye landmarks.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from usd_autorig.muscles.model import Muscle
from usd_autorig.muscles.specs import EYE_MP, MOUTH_MP

__all__ = ["orbicularis_oris", "orbicularis_oculi", "sphincters_from_mediapipe"]

#: FACS action units of each sphincter
_SPHINCTER_AUS = {"orb_oris": (8, 18, 22, 23, 24, 28), "orb_oculi_R": (6, 7), "orb_oculi_L": (6, 7)}


def _plane_axes(right: NDArray[np.float64], left: NDArray[np.float64], up) -> tuple[NDArray, NDArray, NDArray]:
    x = left - right
    x = x / np.linalg.norm(x)
    y = np.asarray(up, dtype=np.float64)
    y = y - x * (y @ x)
    norm = np.linalg.norm(y)
    if norm < 1e-12:
        raise ValueError("the up vector is parallel to the sphincter's major axis")
    y = y / norm
    return x, y, np.cross(x, y)


def orbicularis_oris(mouth, up, *, influence_scale: float = 1.6, stiffness=(1.0, 0.6, 0.3),
                     contraction_limit: float = 0.5) -> Muscle:
    """Orbicularis oris as the ellipse of Gao et al. 2010, Eq. (6).

    Centre C = mean of the eight mouth landmarks; a = (|C - FP7| + |C - FP8|) / 2 (to the
    corners); b = (|C - FP5| + |C - FP6|) / 2 (to the lip midpoints). The ellipse lies in the
    plane of the corner axis (right to left) and the face's up vector orthogonalised against it;
    depth c = b.

    Parameters
    ----------
    mouth : (8, 3) float
        FP7, FP8 (right, left corner), FP5, FP6 (upper, lower lip midpoint), FP13, FP14, FP15,
        FP16, i.e. MediaPipe :data:`MOUTH_MP` in that order.
    up : (3,) float
        The face's up direction (need not be unit or orthogonal).
    """
    m = np.asarray(mouth, dtype=np.float64)
    if m.shape != (8, 3):
        raise ValueError(f"mouth must be (8, 3), got {m.shape}")
    c = m.mean(axis=0)
    a = 0.5 * (np.linalg.norm(c - m[0]) + np.linalg.norm(c - m[1]))
    b = 0.5 * (np.linalg.norm(c - m[2]) + np.linalg.norm(c - m[3]))
    x, y, _z = _plane_axes(m[0], m[1], up)
    return Muscle(
        name="orb_oris", kind="sphincter", side="midline", action_units=_SPHINCTER_AUS["orb_oris"],
        origin=c - a * x, insertion=c + a * x, contraction_limit=contraction_limit,
        center=c, major_axis=x, minor_axis=y, semi_axes=np.array([a, b]), depth=float(b),
        influence_scale=influence_scale, stiffness=np.asarray(stiffness, dtype=np.float64),
    )


def orbicularis_oculi(eye, up, side: str, *, width_factor: float = 1.6, height_factor: float = 2.2,
                      influence_scale: float = 1.0, stiffness=(0.6, 1.0, 0.1), contraction_limit: float = 0.3) -> Muscle:
    """Orbicularis oculi of one eye (``docs/muscles.md``, sphincters): a = half eye width x 1.6, b = half eye
    height x 2.2, in the plane of the corner axis and the face's up vector. Width, height and centre
    (corner midpoint moved up to the lids' mid-height) are measured in that plane; the height is at
    least a quarter of the width (closed eyes).

    Parameters
    ----------
    eye : (4, 3) float
        Outer corner, inner corner, upper-lid middle, lower-lid middle (MediaPipe :data:`EYE_MP`).
    up : (3,) float
    side : {"R", "L"}
    """
    e = np.asarray(eye, dtype=np.float64)
    if e.shape != (4, 3):
        raise ValueError(f"eye must be (4, 3), got {e.shape}")
    if side not in ("R", "L"):
        raise ValueError("side must be 'R' or 'L'")
    right, left = (e[0], e[1]) if side == "R" else (e[1], e[0])
    x, y, _z = _plane_axes(right, left, up)
    # measured in the eye's plane: lid landmarks of open sockets often sit deep behind the lid margin
    corners = 0.5 * (e[0] + e[1])
    c = corners + y * float((0.5 * (e[2] + e[3]) - corners) @ y)
    width = abs(float((e[0] - e[1]) @ x))
    # a closed or narrow lid does not shrink the orbital muscle: floor the aperture at a quarter
    # of the eye width (open adult eyes: about a third)
    height = max(abs(float((e[2] - e[3]) @ y)), 0.25 * width)
    a = 0.5 * width * width_factor
    b = 0.5 * height * height_factor
    name = f"orb_oculi_{side}"
    return Muscle(
        name=name, kind="sphincter", side="right" if side == "R" else "left", action_units=_SPHINCTER_AUS[name],
        origin=c - a * x, insertion=c + a * x, contraction_limit=contraction_limit,
        center=c, major_axis=x, minor_axis=y, semi_axes=np.array([a, b]), depth=float(b),
        influence_scale=influence_scale, stiffness=np.asarray(stiffness, dtype=np.float64),
    )


def sphincters_from_mediapipe(dense478) -> tuple[Muscle, Muscle, Muscle]:
    """orb_oris, orb_oculi_R, orb_oculi_L from MediaPipe's 478 points (file space)."""
    p = np.asarray(dense478, dtype=np.float64)
    up = p[10] - p[152]
    return (
        orbicularis_oris(p[list(MOUTH_MP)], up),
        orbicularis_oculi(p[list(EYE_MP["R"])], up, "R"),
        orbicularis_oculi(p[list(EYE_MP["L"])], up, "L"),
    )
