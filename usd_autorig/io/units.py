"""
units.py
--------

One decision of the input's metres per unit, used by every output (USD ``metersPerUnit``, the glb's metres).

In order:

1. ``file``: the file says so (glTF: metres; USD: the stage's ``metersPerUnit``;
   :attr:`usd_autorig.head.Head.meters_per_unit`);
2. ``option``: the user says so (``--units m|cm|mm|in|ft``, or a number of metres);
3. ``guess``: from the detected face. An adult's outer-eye-corner distance is
   8-11 cm (:data:`EYE_DISTANCE_M`): the common unit that puts the detected
   distance in that range, widened by :data:`SCATTER` (the detector's corners
   fall a little off the anatomical ones), is taken, else the metres per unit
   that make it 9.5 cm, to two significant figures. The
   report says it was guessed and a warning is logged.

An option that contradicts the file is ignored with a warning: a file's own units win. So are
file units that make the face implausibly sized (warned, kept).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from usd_autorig.errors import InputError
from usd_autorig.head import Head

__all__ = ["EYE_DISTANCE_M", "UNITS", "Units", "decide_units", "parse_units"]

log = logging.getLogger(__name__)

#: metres per unit of the unit names ``--units`` accepts (and the guess tries)
UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
#: an adult's outer-eye-corner distance: plausible range and typical value, metres
EYE_DISTANCE_M = (0.08, 0.11, 0.095)
#: how far the detector's eye corners may fall from the anatomical ones (a factor)
SCATTER = 1.1


@dataclass(frozen=True, slots=True)
class Units:
    """The metres-per-unit decision for one input.

    Attributes
    ----------
    meters_per_unit : float
        Metres per file unit, used by both outputs.
    source : str
        ``file``, ``option`` or ``guess``.
    name : str or None
        The unit's name when it is one of :data:`UNITS`.
    eye_distance_m : float or None
        The face's outer-eye-corner distance in metres under this decision.
    """

    meters_per_unit: float
    source: str
    name: str | None
    eye_distance_m: float | None

    def as_dict(self) -> dict:
        return {"meters_per_unit": self.meters_per_unit, "source": self.source, "name": self.name,
                "eye_distance_m": None if self.eye_distance_m is None else round(self.eye_distance_m, 5)}


def parse_units(text: str | float | None) -> float | None:
    """Metres per unit from a unit name (:data:`UNITS`) or a positive number of metres; None for None.

    Raises
    ------
    InputError
        Neither (exit code 2).
    """
    if text is None:
        return None
    if isinstance(text, (int, float)):
        value = float(text)
    elif str(text).strip().lower() in UNITS:
        return UNITS[str(text).strip().lower()]
    else:
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"--units: unknown unit {text!r}; use one of {', '.join(UNITS)} or metres per unit") from None
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"--units: metres per unit must be a positive number, not {text!r}")
    return value


def _name(mpu: float) -> str | None:
    return next((n for n, v in UNITS.items() if abs(v - mpu) <= 1e-9 * v), None)


def decide_units(head: Head, eye_distance: float | None, option: str | float | None = None) -> Units:
    """Decide the metres per unit of ``head`` (rules in the module docstring).

    Parameters
    ----------
    head : Head
    eye_distance : float or None
        The detected outer-eye-corner distance, file units.
    option : str or float, optional
        ``--units``: a name of :data:`UNITS` or metres per unit.

    Returns
    -------
    Units
    """
    asked = parse_units(option)
    lo, hi, typical = EYE_DISTANCE_M
    eye = float(eye_distance) if eye_distance is not None and eye_distance > 0 else None
    if head.meters_per_unit is not None:
        mpu = float(head.meters_per_unit)
        if asked is not None and abs(asked - mpu) > 1e-9 * mpu:
            log.warning("warning: %s: --units %s ignored: the file says %g metres per unit", head.path, option, mpu)
        units = Units(mpu, "file", _name(mpu), None if eye is None else eye * mpu)
        if eye is not None and not lo / 2 <= eye * mpu <= hi * 2:
            log.warning("warning: %s: the file's units make the eyes %.3g m apart (an adult's: 0.08-0.11 m)",
                        head.path, eye * mpu)
        return units
    if asked is not None:
        return Units(asked, "option", _name(asked), None if eye is None else eye * asked)
    if eye is None:
        log.warning("warning: %s: units unknown and no face to guess them from: 1 metre per unit", head.path)
        return Units(1.0, "guess", "m", None)
    # a common unit that puts the face in the adult range, widened by the detector's scatter, is taken
    # (two never do: the nearest, cm and in, are 2.54 apart); the nearest to typical if ever
    fits = [(abs(np.log(eye * v / typical)), n) for n, v in UNITS.items() if lo / SCATTER <= eye * v <= hi * SCATTER]
    if fits:
        name = min(fits)[1]
        mpu = UNITS[name]
    else:
        raw = typical / eye
        mpu = float(f"{raw:.2g}")
        name = None
    log.warning("warning: %s: units unknown; guessed %s from the face (eyes %.3g units apart; an adult's are "
                "8-11 cm): pass --units to say", head.path, name or f"{mpu:g} m per unit", eye)
    return Units(mpu, "guess", name, eye * mpu)
