"""
frame.py
--------

The working frame of the solve: file space moved so that the face centre is the origin and
scaled so that the face size is 1, so that every stiffness and tolerance of
:class:`~usd_autorig.simulation.settings.SolverSettings` means the same on every head.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.expressions.controls import FaceControls
from usd_autorig.muscles.model import Muscle

__all__ = ["WorkingFrame"]


@dataclass(frozen=True, slots=True, eq=False)
class WorkingFrame:
    """File space to working frame: ``working = (file - centre) / scale``.

    Attributes
    ----------
    centre : (3,) float64
        The working origin, file space: the face centre, or the bounding-box centre of a bare surface.
    scale : float
        File units per working unit: the face size, or the bounding-box diagonal of a bare surface.
    """

    centre: NDArray[np.float64]
    scale: float

    @classmethod
    def of(cls, vertices: NDArray[np.float64], controls: FaceControls | None) -> WorkingFrame:
        """The frame of a head: ``vertices`` (n, 3) float64 file space; ``controls`` file space or None."""
        if controls is not None:
            return cls(controls.centre, float(controls.face_size))
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        return cls(0.5 * (lo + hi), float(np.linalg.norm(hi - lo)))

    def points(self, p) -> NDArray[np.float64]:
        """File-space points (..., 3) in the working frame."""
        return (np.asarray(p, float) - self.centre) / self.scale

    def to_file(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Working-frame points (..., 3) back in file space."""
        return x * self.scale + self.centre

    def controls(self, c: FaceControls) -> FaceControls:
        """The face controls in the working frame (directions unchanged, points and widths scaled)."""
        w = self.points
        return FaceControls(
            left=c.left, up=c.up, forward=c.forward, face_size=1.0, face_width=c.face_width / self.scale,
            jaw_pivot=w(c.jaw_pivot), mouth_corners=w(c.mouth_corners), lip_upper=w(c.lip_upper),
            lip_lower=w(c.lip_lower), chin=w(c.chin), eye_centres=w(c.eye_centres), eye_corners=w(c.eye_corners),
            lid_upper=w(c.lid_upper), lid_lower=w(c.lid_lower), cheeks=w(c.cheeks),
        )

    def muscle(self, m: Muscle) -> Muscle:
        """A muscle in the working frame: its points moved and scaled, its lengths scaled."""
        k = self.scale

        def pt(p):
            return None if p is None else self.points(p)

        def ln(x):
            return float(x) / k

        return replace(
            m, origin=pt(m.origin), insertion=pt(m.insertion), center=pt(m.center),
            start_radius=ln(m.start_radius), falloff_radius=ln(m.falloff_radius), zone_length=ln(m.zone_length),
            zone_width=ln(m.zone_width), zone_margin=ln(m.zone_margin), depth=ln(m.depth),
            semi_axes=None if m.semi_axes is None else np.asarray(m.semi_axes, float) / k,
        )
