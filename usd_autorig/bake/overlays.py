"""
overlays.py
-----------

The rig data a viewer draws over the head, as JSON for a glb's ``extras``.

:func:`rig_overlays` gathers, in **file** space (the space of the glb's mesh
node, under the root node's file -> glTF transform):

* ``landmarks``: the paper's 37 named points (``names``, ``points``);
* ``muscles``: linear and sheet muscles as origin -> insertion lines;
* ``sphincters``: each sphincter's ellipse (``center``, unit ``major_axis`` and
  ``minor_axis``, ``semi_axes``);
* ``skull``: the fitted skull (``vertices`` flat xyz, ``faces`` flat triangle indices);
* ``view``: the frontal view (unit ``direction`` toward the camera, ``up``).

Numbers are rounded to 6 significant digits (a viewer's need; keeps the JSON
small and the output the same on every run).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from usd_autorig.muscles.model import Muscle, Skull

__all__ = ["rig_overlays"]


def _round(values) -> list:
    a = np.asarray(values, dtype=np.float64)
    return [float(f"{x:.6g}") for x in a.reshape(-1)]


def _rows(values) -> list:
    a = np.asarray(values, dtype=np.float64)
    return [_round(r) for r in a.reshape(len(a), -1)]


def rig_overlays(
    landmark_names: Sequence[str],
    landmark_points: NDArray[np.float64],
    muscles: Sequence[Muscle],
    skull: Skull | None,
    *,
    view_direction: NDArray[np.float64] | None = None,
    view_up: NDArray[np.float64] | None = None,
) -> dict:
    """The overlay JSON (see the module docstring).

    Parameters
    ----------
    landmark_names : sequence of str
    landmark_points : (k, 3) float64
        File space; rows with NaN are left out.
    muscles : sequence of Muscle
    skull : Skull or None
    view_direction, view_up : (3,) float64, optional
        File space.

    Returns
    -------
    dict
    """
    pts = np.asarray(landmark_points, dtype=np.float64).reshape(-1, 3)
    keep = np.isfinite(pts).all(axis=1)
    out: dict = {
        "landmarks": {"names": [n for n, k in zip(landmark_names, keep) if k], "points": _rows(pts[keep])},
        "muscles": [
            {"name": m.name, "kind": m.kind, "origin": _round(m.origin), "insertion": _round(m.insertion)}
            for m in muscles if m.kind != "sphincter"
        ],
        "sphincters": [
            {"name": m.name, "center": _round(m.center), "major_axis": _round(m.major_axis),
             "minor_axis": _round(m.minor_axis), "semi_axes": _round(m.semi_axes)}
            for m in muscles if m.kind == "sphincter" and m.center is not None
        ],
    }
    if skull is not None and len(skull.faces):
        out["skull"] = {"vertices": _round(skull.vertices),
                        "faces": [int(i) for i in np.asarray(skull.faces, dtype=np.int64).reshape(-1)]}
    if view_direction is not None and view_up is not None:
        out["view"] = {"direction": _round(view_direction), "up": _round(view_up)}
    return out
