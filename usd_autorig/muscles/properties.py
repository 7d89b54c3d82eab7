"""
properties.py
-------------

The per-muscle properties (Gao et al. 2010, "Sphincter Muscle and Skull Fitting";
``docs/muscles.md``, properties): influence angles and the length-regressed radii and zone sizes, as a
table fitted on training rigs (:func:`fit_properties`), shipped in the package
(:func:`load_properties`) and applied to placed endpoints (:func:`muscle_properties`).
"""

from __future__ import annotations

import json
import logging
from functools import lru_cache
from importlib import resources

import numpy as np

from usd_autorig.muscles.model import Muscle
from usd_autorig.muscles.specs import MUSCLE_NAMES, MUSCLE_SPECS, SPEC_BY_NAME

__all__ = ["REGRESSED", "default_properties", "fit_properties", "load_properties", "muscle_properties", "property_fits"]

log = logging.getLogger(__name__)

#: properties regressed on muscle length, per kind
REGRESSED = {"linear": ("start_radius", "falloff_radius"), "sheet": ("zone_length", "zone_width", "zone_margin")}

# default properties (docs/muscles.md, properties): (omega deg, Rs/L, Rf/L, K/L) linear; (K/L, Lz/L, W mm, Lm/L) sheet
_DEFAULTS = {
    "corrugator": (30, 0.9, 1.5, 0.35), "llsan": (25, 0.9, 1.3, 0.25), "lls": (30, 0.9, 1.3, 0.25),
    "zyg_minor": (30, 0.9, 1.3, 0.20), "zyg_major": (40, 0.95, 1.4, 0.30), "risorius": (35, 0.95, 1.3, 0.20),
    "buccinator": (35, 0.95, 1.3, 0.15), "dao": (40, 0.95, 1.3, 0.25), "mentalis": (45, 0.9, 1.4, 0.25),
    "frontalis_med": (0.20, 1.0, 15.0, 0.3), "frontalis_lat": (0.20, 1.0, 20.0, 0.3), "dli": (0.25, 1.0, 12.0, 0.2),
}


def _base(name: str) -> str:
    return name[:-2] if name[-2:] in ("_R", "_L") else name


def default_properties() -> dict:
    """The default properties (``docs/muscles.md``, properties) as a property table (see :func:`fit_properties`)."""
    table = {}
    for spec in MUSCLE_SPECS:
        d = _DEFAULTS[_base(spec.name)]
        if spec.kind == "linear":
            table[spec.name] = {"kind": "linear", "influence_angle": float(d[0]), "contraction_limit": float(d[3]),
                                "start_radius": [0.0, float(d[1])], "falloff_radius": [0.0, float(d[2])], "n": 0}
        else:
            table[spec.name] = {"kind": "sheet", "contraction_limit": float(d[0]), "zone_length": [0.0, float(d[1])],
                                "zone_width": [float(d[2]), 0.0], "zone_margin": [0.0, float(d[3])], "n": 0}
    return {"format": "usd_autorig.muscle_properties", "version": 1, "units": "mm", "source": "MUSCLES.md s6.3 defaults",
            "muscles": table}


def fit_properties(lengths_mm, properties: dict, *, names=MUSCLE_NAMES, contraction=None, source: str = "") -> dict:
    """Fit the property table on training rigs: mean influence angle per linear muscle, and an
    ordinary least-squares line ``q = alpha + beta * L`` per muscle for each length-dependent
    property (fall-off radii of linear muscles; zone length, width and margin of sheets).

    Parameters
    ----------
    lengths_mm : (n, m) float
        Muscle lengths of n training rigs, millimetres.
    properties : dict of str to (n, m) float
        ``influence_angle`` (degrees) and the :data:`REGRESSED` properties (millimetres), NaN
        where not applicable (as :attr:`usd_autorig.training.dataset.Dataset.properties`, scaled to mm).
    names : sequence of str
        The m muscle names.
    contraction : dict of str to float, optional
        Contraction limits to record (default: those of the default property table).

    Returns
    -------
    dict
        JSON-ready table: ``{"muscles": {name: {"kind", "influence_angle", "<prop>": [alpha, beta],
        "r2": {...}, "n"}}}``; alpha in mm.
    """
    lengths = np.asarray(lengths_mm, dtype=np.float64)
    defaults = default_properties()["muscles"]
    table = {}
    for j, name in enumerate(names):
        kind = SPEC_BY_NAME[name].kind
        rec = {"kind": kind, "contraction_limit": float((contraction or {}).get(name, defaults[name]["contraction_limit"]))}
        L = lengths[:, j]
        ok = np.isfinite(L)
        if kind == "linear":
            ang = np.asarray(properties["influence_angle"], dtype=np.float64)[:, j]
            rec["influence_angle"] = float(np.nanmean(ang)) if np.isfinite(ang).any() else defaults[name]["influence_angle"]
        rec["r2"] = {}
        for prop in REGRESSED[kind]:
            q = np.asarray(properties[prop], dtype=np.float64)[:, j]
            good = ok & np.isfinite(q)
            if good.sum() >= 2 and np.ptp(L[good]) > 0:
                beta, alpha = np.polyfit(L[good], q[good], 1)
                pred = alpha + beta * L[good]
                ss = float(np.sum((q[good] - q[good].mean()) ** 2))
                rec["r2"][prop] = float(1 - np.sum((q[good] - pred) ** 2) / ss) if ss > 0 else 1.0
            else:
                alpha, beta = defaults[name][prop]
            rec[prop] = [float(alpha), float(beta)]
        rec["n"] = int(ok.sum())
        table[name] = rec
    return {"format": "usd_autorig.muscle_properties", "version": 1, "units": "mm", "source": source, "muscles": table}


@lru_cache(maxsize=1)
def load_properties() -> dict:
    """The property table shipped in the package (``_data/muscle_properties.json``), else the defaults."""
    res = resources.files("usd_autorig").joinpath("_data", "muscle_properties.json")
    if res.is_file():
        return json.loads(res.read_text())
    log.warning("usd_autorig/_data/muscle_properties.json is missing from the package: using the default properties")
    return default_properties()


def muscle_properties(endpoints, *, units_per_mm: float, table: dict | None = None, names=MUSCLE_NAMES,
                      insertion_faces=None, insertion_barycentrics=None, origin_faces=None,
                      origin_barycentrics=None) -> tuple[Muscle, ...]:
    """Turn (predicted) endpoints into full :class:`Muscle` records with the property table.

    Parameters
    ----------
    endpoints : (m, 2, 3) float
        Origin and insertion of each muscle, in any space.
    units_per_mm : float
        That space's units per millimetre (:func:`usd_autorig.muscles.skull.units_per_mm` on a head).
    table : dict, optional
        From :func:`fit_properties` (default :func:`load_properties`).
    names : sequence of str
        The m muscle names (default the 23 of :data:`MUSCLE_NAMES`).
    insertion_faces, insertion_barycentrics, origin_faces, origin_barycentrics : optional
        Anchors to record, (m,) int and (m, 3) float.

    Returns
    -------
    tuple of Muscle
    """
    e = np.asarray(endpoints, dtype=np.float64)
    if e.shape != (len(names), 2, 3):
        raise ValueError(f"endpoints must be ({len(names)}, 2, 3), got {e.shape}")
    tab = (table or load_properties())["muscles"]
    out = []
    for j, name in enumerate(names):
        spec = SPEC_BY_NAME[name]
        rec = tab[name]
        o, i = e[j, 0], e[j, 1]
        L_mm = float(np.linalg.norm(i - o)) / units_per_mm

        def q(prop):
            alpha, beta = rec[prop]
            return max(alpha + beta * L_mm, 0.0) * units_per_mm

        kw: dict = {}
        if spec.kind == "linear":
            rs, rf = q("start_radius"), q("falloff_radius")
            kw.update(influence_angle=float(rec["influence_angle"]), start_radius=rs, falloff_radius=max(rf, rs * 1.05))
        else:
            kw.update(zone_length=q("zone_length"), zone_width=q("zone_width"), zone_margin=q("zone_margin"))
        out.append(Muscle(
            name=name, kind=spec.kind, side=spec.side, action_units=spec.action_units, origin=o.copy(), insertion=i.copy(),
            insertion_face=-1 if insertion_faces is None else int(insertion_faces[j]),
            insertion_barycentric=(None if insertion_barycentrics is None
                                   else np.asarray(insertion_barycentrics[j], dtype=np.float64)),
            origin_face=-1 if origin_faces is None else int(origin_faces[j]),
            origin_barycentric=None if origin_barycentrics is None else np.asarray(origin_barycentrics[j], dtype=np.float64),
            contraction_limit=float(rec["contraction_limit"]), **kw,
        ))
    return tuple(out)


def property_fits(table: dict | None = None, *, units_per_mm: float = 1.0) -> dict:
    """``{name: {prop: (alpha, beta)}}`` of the table with alpha in mesh units (for ``*Fit`` USD attributes)."""
    tab = (table or load_properties())["muscles"]
    return {n: {p: (rec[p][0] * units_per_mm, rec[p][1]) for p in REGRESSED[rec["kind"]]} for n, rec in tab.items()}
