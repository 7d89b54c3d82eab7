"""
model.py
--------

The muscle layer's data: muscles, skull and the assembled rig description
that the deformation stage consumes. Positions are in **file** space (the
space of :attr:`usd_autorig.head.Head.vertices`), lengths in file units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Muscle", "Skull", "MUSCLE_KINDS"]

MUSCLE_KINDS = ("linear", "sheet", "sphincter")


@dataclass(frozen=True, slots=True, eq=False)
class Muscle:
    """One muscle actuator (see ``docs/muscles.md``).

    Attributes
    ----------
    name : str
        Stable id, e.g. ``"zyg_major_L"``, ``"orb_oris"``, ``"orb_oculi_R"``.
    kind : str
        ``"linear"``, ``"sheet"`` or ``"sphincter"``.
    side : str
        ``"left"``, ``"right"`` or ``"midline"`` (the subject's own).
    action_units : tuple of int
        FACS AUs the muscle produces.
    origin : (3,) float64
        Fixed end on the skull (file space). Sphincter: subject-right end of the major axis.
    insertion : (3,) float64
        Moving end on the skin (file space). Sphincter: subject-left end of the major axis.
    insertion_face : int
        Triangle of :attr:`Head.faces` holding the insertion, -1 if unanchored.
    insertion_barycentric : (3,) float64
        Barycentric weights of the insertion in that triangle.
    contraction_limit : float
        K_max / L: largest displacement at full activation as a fraction of the
        length (sphincter: of the semi-minor axis).
    influence_angle : float
        Linear: half-angle Omega of the cone, degrees.
    start_radius, falloff_radius : float
        Linear: Rs and Rf, file units.
    zone_length, zone_width, zone_margin : float
        Sheet: Lz, W, Lm, file units.
    center : (3,) float64 or None
        Sphincter: ellipse centre.
    major_axis, minor_axis : (3,) float64 or None
        Sphincter: unit axes (right-to-left, upward).
    semi_axes : (2,) float64 or None
        Sphincter: (a, b), file units.
    depth : float
        Sphincter: third semi-axis c, file units.
    influence_scale : float
        Sphincter: s.
    stiffness : (3,) float64 or None
        Sphincter: (kx, ky, kz).
    origin_face : int
        Skull triangle holding the origin, -1 if unanchored.
    origin_barycentric : (3,) float64 or None
        Barycentric weights of the origin on the skull.
    """

    name: str
    kind: str
    side: str
    action_units: tuple[int, ...]
    origin: NDArray[np.float64]
    insertion: NDArray[np.float64]
    insertion_face: int = -1
    insertion_barycentric: NDArray[np.float64] | None = None
    contraction_limit: float = 0.25
    influence_angle: float = 35.0
    start_radius: float = 0.0
    falloff_radius: float = 0.0
    zone_length: float = 0.0
    zone_width: float = 0.0
    zone_margin: float = 0.0
    center: NDArray[np.float64] | None = None
    major_axis: NDArray[np.float64] | None = None
    minor_axis: NDArray[np.float64] | None = None
    semi_axes: NDArray[np.float64] | None = None
    depth: float = 0.0
    influence_scale: float = 1.6
    stiffness: NDArray[np.float64] | None = None
    origin_face: int = -1
    origin_barycentric: NDArray[np.float64] | None = None

    @property
    def length(self) -> float:
        """|insertion - origin| in file units."""
        return float(np.linalg.norm(np.asarray(self.insertion) - np.asarray(self.origin)))


@dataclass(frozen=True, slots=True, eq=False)
class Skull:
    """The skull surface fitted inside the skin.

    Attributes
    ----------
    vertices : (s, 3) float64
        File space.
    faces : (t, 3) int64
        Triangles, outward-facing.
    tissue_depth : (s,) float64
        Skin-to-skull distance at each vertex, file units.
    skin_vertex : (s,) int64 or None
        For an offset-skin fit, the Head vertex each skull vertex came from.
    method : str
        ``"offsetSkin"`` or ``"warpedTemplate"``.
    source : str
        The depth table or template used, with its citation.
    units_per_mm : float
        File units per millimetre of the face the skull was fitted to (1 when unknown, e.g. a
        skull read back from USD).
    target_depth : (s,) float64 or None
        The tissue depth the fit aimed for at each vertex, file units (None when unknown).
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    tissue_depth: NDArray[np.float64]
    skin_vertex: NDArray[np.int64] | None = None
    method: str = "offsetSkin"
    source: str = ""
    units_per_mm: float = 1.0
    target_depth: NDArray[np.float64] | None = None
