"""
settings.py
-----------

What the skin solve is told (:class:`SolverSettings`: stiffnesses, iteration counts, repair and
guard sizes) and what it reports back (:class:`SimulationReport`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["SolverSettings", "SimulationReport"]


@dataclass(frozen=True, slots=True)
class SolverSettings:
    """Stiffnesses (working frame: face size 1) and iteration counts.

    Attributes
    ----------
    membrane : float
        Soft co-rotational membrane weight (per unit area).
    strain_limit : float
        Principal stretch band ``[1 - c, 1 + c]`` beyond which skin stiffens.
    stiffening : float
        Weight of the stiff phase relative to ``membrane``.
    attachment : float
        Skull attachment weight per unit area at the reference depth.
    muscle : float
        Muscle-target weight per unit area at full influence.
    thickness : float
        Thickness-preservation weight per unit area.
    lid : float
        Extra attachment weight on eyelid vertices (the lids follow the control).
    smoothness : float
        Weight per unit area of the Dirichlet energy of the skin's motion beyond its control targets
        (``|grad (x - b)|^2``, b the jaw- and lid-moved rest; no rotation let free, unlike the
        membrane): spreads a bend the muscle targets put between neighbouring small triangles over
        the skin around them (a crease into a curve). 0 turns it off.
    iterations : int
        Most local/global iterations per shape.
    tolerance : float
        A shape stops iterating once no vertex moves more than this (face sizes).
    margin : float
        Region grown around actuated vertices, fraction of the face size.
    brow_margin : float
        Region grown around the vertices the brow muscles reach (frontalis with its galea,
        corrugator), fraction of the face size: the skin around the brows follows them.
    galea_slide : float
        How much the skull attachment is loosened where the skin lies over the frontalis and its
        galea (times the fields' weight there): the forehead and scalp slide on the loose layer
        under the galea, and follow the brows.
    untangle_rounds : int
        Most rounds of the fold repair after the solve: where a triangle has
        folded over (the skin bunched past what the membrane resolves in the
        iterations), the displacement around it is relaxed toward its
        neighbours' mean, over a growing ring, until no triangle is folded.
    untangle_smoothing : int
        Relaxation sweeps per round of the fold repair. Folds the relaxation leaves
        are settled by rigid patches (:meth:`FoldPatches.settle`).
    skull_clearance : float
        Fraction of its rest tissue depth that every skin point keeps between itself
        and the skull, whatever the shape (the hard non-penetration guard).
    skull_spread : int
        Rings over which a guard push is spread with a fall-off around the pushed
        points.
    """

    membrane: float = 1.0
    strain_limit: float = 0.12
    stiffening: float = 6.0
    attachment: float = 400.0
    muscle: float = 500.0
    thickness: float = 50.0
    lid: float = 4000.0
    smoothness: float = 2.5
    iterations: int = 6
    tolerance: float = 1e-3
    margin: float = 0.08
    brow_margin: float = 0.25
    galea_slide: float = 0.8
    untangle_rounds: int = 6
    untangle_smoothing: int = 10
    skull_clearance: float = 0.3
    skull_spread: int = 5


@dataclass(frozen=True, slots=True, eq=False)
class SimulationReport:
    """What the solve found and did, for the command's report.

    Attributes
    ----------
    lips_separate : bool
        True when the upper and lower lips are separate surfaces (they can part).
    eyes_separate : (bool, bool)
        Per eye (right, left): whether the lids are separate surfaces.
    has_eyeballs : bool
    parts : tuple of str
    region_vertices, region_triangles : int
    factor_seconds, solve_seconds : float
    support : dict[str, str]
        Per shape ``full`` / ``approximated`` / ``unsupported``.
    notes : dict[str, str]
    relaxed : dict[str, int]
        Per shape, how many vertices the fold repair relaxed (0: none folded).
    folded : dict[str, int]
        Per shape, triangles still folded over after the repair (target 0): their unit normal
        more than 90 degrees from the mean normal of their one-ring, tested on the final shape
        over every triangle of the head (:class:`usd_autorig.geometry.folds.FoldTest`).
    folded_faces : dict[str, tuple of int]
        Per shape, those triangles (indices into the head's triangles).
    settled : dict[str, int]
        Per shape, how many vertices were moved by a rigid patch because relaxing
        did not unfold them (0: none).
    guarded : dict[str, int]
        Per shape, skin points the skull guard moved: pushed back out of the skull, or lifted
        with a pushed neighbour.
    eye_vertices : tuple of two (n,) bool, or None
        (right, left) eyeball vertices, which the gaze turns rigidly (for skinning them to eye joints).
    jaw_weights : (n,) float64 or None
        How much each vertex follows the jaw, in [0, 1]: the solver's skin jaw weights, 1 on the
        rigid lower mouth parts, followers interpolated from the skin they follow (jaw skinning).
    """

    lips_separate: bool
    eyes_separate: tuple[bool, bool]
    has_eyeballs: bool
    parts: tuple[str, ...]
    region_vertices: int
    region_triangles: int
    factor_seconds: float
    solve_seconds: float = 0.0
    support: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)
    relaxed: dict = field(default_factory=dict)
    folded: dict = field(default_factory=dict)
    folded_faces: dict = field(default_factory=dict)
    settled: dict = field(default_factory=dict)
    guarded: dict = field(default_factory=dict)
    eye_vertices: tuple | None = field(default=None, repr=False)
    jaw_weights: NDArray[np.float64] | None = field(default=None, repr=False)
