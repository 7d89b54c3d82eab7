"""
fields.py
---------

The muscle layer as the solve sees it: every actuator's displacement field on the skin, working
frame (:mod:`usd_autorig.expressions.actuators`), evaluated once per token and kept, and the
offsets a recipe's activations add up to.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from usd_autorig.expressions.actuators import (
    APONEUROTIC_SHEETS,
    BROW_DEPRESSORS,
    ActuatorField,
    muscle_field,
    parse_token,
    pseudo_field,
)
from usd_autorig.expressions.controls import FaceControls
from usd_autorig.expressions.lips import LipAnalysis
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.muscles.model import Muscle

__all__ = ["ActuatorFields"]


class ActuatorFields:
    """The actuator fields of one head, evaluated on demand and kept (working frame).

    State
    -----
    rest : (n, 3) float64
        Rest positions of the head vertices, working frame.
    normals : (n, 3) float64
        Skin vertex normals there.
    graph : (n, n) sparse
        Edge lengths of the skin.
    skin : (n,) bool
    controls : FaceControls or None
        Working frame; None for a bare surface (no pseudo-actuators).
    lips : LipAnalysis or None
        The mouth, for the pseudo-actuators.
    muscles : dict[str, Muscle]
        The muscles by name, working frame.
    gains : dict[str, float]
        Contraction gain per muscle name (1 when absent).
    region : (n,) bool or None
        Once set (:meth:`restrict`), fields evaluated from then on are cut to it; the fields
        evaluated before reach all the skin (the vertices of the region's rim follow them).
    fields : dict[str, ActuatorField]
        The fields evaluated so far, by token (index: head vertices; displacement: working units
        at activation 1, gain applied).
    """

    def __init__(self, rest: NDArray[np.float64], normals: NDArray[np.float64], graph, skin: NDArray[np.bool_],
                 controls: FaceControls | None, lips: LipAnalysis | None, muscles: dict[str, Muscle],
                 gains: dict[str, float]):
        self.rest, self.normals, self.graph, self.skin = rest, normals, graph, skin
        self.controls, self.lips = controls, lips
        self.muscles, self.gains = muscles, gains
        self.region: NDArray[np.bool_] | None = None
        self.fields: dict[str, ActuatorField] = {}
        self._tree = cKDTree(rest)

    def restrict(self, region: NDArray[np.bool_]) -> None:
        """Cut the fields evaluated from now on to ``region`` (n,) bool."""
        self.region = region

    def field(self, token: str) -> ActuatorField | None:
        """The actuator field of a token (working frame), or None when the rig lacks its muscle."""
        if token in self.fields:
            return self.fields[token]
        if token.startswith("pseudo:"):
            if self.controls is None:
                return None
            idx, w, d = pseudo_field(token, self.rest, self.normals, self.controls, self.lips)
        else:
            name, mode, sector = parse_token(token)
            if name not in self.muscles:
                return None
            fld = muscle_field(self.muscles[name], self.rest, self.normals, mode=mode, sector=sector, tree=self._tree,
                               graph=self.graph, token=token)
            idx, w, d = fld.index, fld.weight, fld.displacement * self.gains.get(name, 1.0)
        keep = self.skin[idx]
        if self.region is not None:
            keep &= self.region[idx]
        self.fields[token] = ActuatorField(token, idx[keep], w[keep], d[keep])
        return self.fields[token]

    def support(self) -> NDArray[np.float64]:
        """(n,) float64: the largest weight of the fields evaluated so far at every vertex."""
        out = np.zeros(len(self.rest))
        for fld in self.fields.values():
            np.maximum.at(out, fld.index, fld.weight)
        return out

    def brow_support(self, depressors: bool = True) -> NDArray[np.float64]:
        """(n,) float64: the largest weight of the brow muscles' fields evaluated so far (the
        aponeurotic sheets, :data:`~usd_autorig.expressions.actuators.APONEUROTIC_SHEETS`, and, when
        ``depressors``, :data:`~usd_autorig.expressions.actuators.BROW_DEPRESSORS`), whatever their
        mode or sector."""
        names = APONEUROTIC_SHEETS + (BROW_DEPRESSORS if depressors else ())
        out = np.zeros(len(self.rest))
        for tok, fld in self.fields.items():
            name = parse_token(tok)[0]
            base = name[:-2] if name.endswith(("_L", "_R")) else name
            if base in names:
                np.maximum.at(out, fld.index, fld.weight)
        return out

    def offsets(self, r: Recipe) -> NDArray[np.float64]:
        """(n, 3) float64: the sum of the recipe's activated fields, working units."""
        d = np.zeros((len(self.rest), 3))
        for tok, a in r.activation_dict().items():
            fld = self.field(tok)
            if fld is None or a == 0:
                continue
            d[fld.index] += a * fld.displacement
        return d
