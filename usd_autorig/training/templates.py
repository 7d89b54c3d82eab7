"""
templates.py
------------

The ground-truth muscle templates of the training sets: muscles anchored on the ICT-FaceKit and
MakeHuman topologies (``_data/muscle_template_*.json``), placed on any head of that topology.
Training code: the rig places muscles with the predictor (:mod:`usd_autorig.muscles.layer`);
MakeHuman heads of other vertex orders or cuts are matched in :mod:`usd_autorig.training.makehuman`.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

import numpy as np
from numpy.typing import NDArray

from usd_autorig.muscles.model import Muscle
from usd_autorig.muscles.sphincters import orbicularis_oculi, orbicularis_oris

__all__ = ["load_template", "template_muscles", "template_mediapipe", "ict_muscles"]

_TEMPLATE_FILES = {"ict": "muscle_template_ict.json", "makehuman": "muscle_template_makehuman.json"}


@cache
def load_template(source: str = "ict") -> dict:
    """The muscle template shipped for a topology (``"ict"`` or ``"makehuman"``), as parsed JSON.

    Every anchor is ``{"face", "vertices", "barycentric"}``: a triangle of the topology's
    fan triangulation, its three vertex ids and the barycentric weights of the point.
    """
    if source not in _TEMPLATE_FILES:
        raise ValueError(f"unknown template {source!r}; expected one of {sorted(_TEMPLATE_FILES)}")
    text = resources.files("usd_autorig").joinpath("_data", _TEMPLATE_FILES[source]).read_text()
    return json.loads(text)


def _anchor_point(vertices: NDArray[np.float64], anchor: dict) -> NDArray[np.float64]:
    ids = np.asarray(anchor["vertices"], dtype=np.int64)
    w = np.asarray(anchor["barycentric"], dtype=np.float64)
    return (w / w.sum()) @ vertices[ids]


def _barycentric(anchor: dict) -> NDArray[np.float64]:
    w = np.asarray(anchor["barycentric"], dtype=np.float64)
    return w / w.sum()


def _patch_normal(vertices: NDArray[np.float64], patch) -> NDArray[np.float64]:
    f = np.asarray(patch, dtype=np.int64)
    n = np.cross(vertices[f[:, 1]] - vertices[f[:, 0]], vertices[f[:, 2]] - vertices[f[:, 0]]).sum(axis=0)
    return n / np.linalg.norm(n)


def _angle_deg(u: NDArray[np.float64], w: NDArray[np.float64]) -> float:
    c = float(np.dot(u, w) / (np.linalg.norm(u) * np.linalg.norm(w)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def template_muscles(vertices, template: dict, *, units_per_mm: float | None = None) -> tuple[Muscle, ...]:
    """Place the template's muscles on a mesh of the template's topology.

    Insertions are the skin anchors; origins are their skin anchors pushed inward along
    the local skin normal by the anchored soft-tissue depth (the depth table of
    :mod:`usd_autorig.muscles.skull`, so they lie within a few mm of a skull fitted on that
    head, which is further smoothed and thinned where space is short); properties are measured from the template's
    property anchors
    (fall-off radii and cone angle of linear muscles, zone length, width and margin of
    sheets); sphincters come from their landmark anchors (Eq. 6).

    Parameters
    ----------
    vertices : (n, 3) float
        Vertices of a mesh with the template's topology (any identity), in any space.
    template : dict
        From :func:`load_template`.
    units_per_mm : float, optional
        Mesh units per millimetre (default: the template's, e.g. 0.1 for ICT centimetres).

    Returns
    -------
    tuple of Muscle
        The 23 muscles in :data:`usd_autorig.muscles.specs.MUSCLE_NAMES` order, then
        :data:`usd_autorig.muscles.specs.SPHINCTER_NAMES`.
    """
    v = np.asarray(vertices, dtype=np.float64)
    n_expected = template["topology"]["n_vertices"]
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < n_expected:
        raise ValueError(f"vertices must be ({n_expected}, 3) for template {template['topology']['name']}, got {v.shape}")
    scale = float(template["units_per_mm"] if units_per_mm is None else units_per_mm)
    out = []
    for rec in template["muscles"]:
        ins = _anchor_point(v, rec["insertion"])
        skin_o = _anchor_point(v, rec["origin"])
        normal = _patch_normal(v, rec["origin"]["normal_patch"])
        origin = skin_o - rec["origin"]["depth_mm"] * scale * normal
        pa = {k: _anchor_point(v, a) for k, a in rec["property_anchors"].items()}
        kw: dict = {}
        if rec["kind"] == "linear":
            kw["start_radius"] = float(np.linalg.norm(pa["start"] - origin))
            kw["falloff_radius"] = float(np.linalg.norm(pa["falloff"] - origin))
            kw["influence_angle"] = _angle_deg(ins - origin, pa["angle"] - origin)
        else:
            kw["zone_length"] = float(np.linalg.norm(pa["zone_end"] - ins))
            kw["zone_width"] = float(np.linalg.norm(pa["width_a"] - pa["width_b"]))
            kw["zone_margin"] = float(np.linalg.norm(pa["margin"] - ins))
        out.append(
            Muscle(
                name=rec["name"],
                kind=rec["kind"],
                side=rec["side"],
                action_units=tuple(rec["action_units"]),
                origin=origin,
                insertion=ins,
                insertion_face=int(rec["insertion"]["face"]),
                insertion_barycentric=_barycentric(rec["insertion"]) if int(rec["insertion"]["face"]) >= 0 else None,
                contraction_limit=float(rec["contraction_limit"]),
                **kw,
            )
        )
    up_a, up_b = (_anchor_point(v, a) for a in template["up"]["points"])
    up = up_b - up_a
    sph = template["sphincters"]
    mouth = np.stack([_anchor_point(v, a) for a in sph["orb_oris"]["points"]])
    out.append(orbicularis_oris(mouth, up))
    for side in ("R", "L"):
        eye = np.stack([_anchor_point(v, a) for a in sph[f"orb_oculi_{side}"]["points"]])
        out.append(orbicularis_oculi(eye, up, side))
    return tuple(out)


def template_mediapipe(vertices, template: dict) -> NDArray[np.float64]:
    """(478, 3) MediaPipe points on a mesh of the template's topology, from the template's fixed
    correspondence table (where the detector put each point on the template's neutral head).

    This is a correspondence, not a detection: use it for references and tests on heads of that
    topology; use the landmark stage on anything else.
    """
    v = np.asarray(vertices, dtype=np.float64)
    return np.stack([_anchor_point(v, a) for a in template["mediapipe478"]])


def ict_muscles(vertices, *, units_per_mm: float = 0.1) -> tuple[Muscle, ...]:
    """Ground-truth muscles of an ICT-FaceKit identity (head-skin vertices ``0:11248``, or the full model).

    Parameters
    ----------
    vertices : (11248, 3) or (26719, 3) float
        An ICT-FaceKit head (any identity, any expression), centimetres by default.
    units_per_mm : float
        Mesh units per millimetre (0.1 for the model's centimetres; pass 0.1 * s if scaled by s).

    Returns
    -------
    tuple of Muscle
        :data:`usd_autorig.muscles.specs.MUSCLE_NAMES` then :data:`usd_autorig.muscles.specs.SPHINCTER_NAMES`;
        insertion faces index the fan triangulation of the head-skin polygons (as :class:`~usd_autorig.head.Head` builds it).
    """
    return template_muscles(vertices, load_template("ict"), units_per_mm=units_per_mm)
