"""
specs.py
--------

The muscle set of the rig: its fixed list, the muscle templates anchored on
the ICT-FaceKit and MakeHuman topologies, placement from MediaPipe landmarks,
the sphincter ellipses and the per-muscle properties.

Muscles follow ``docs/muscles.md`` (muscle set): 23 linear and sheet muscles (11 bilateral
pairs and the midline mentalis), plus the sphincters orbicularis oris and
orbicularis oculi (right, left). Positions are in the space of the vertices
given (file space for a :class:`~usd_autorig.head.Head`).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from functools import cache, lru_cache
from importlib import resources

import numpy as np
from numpy.typing import NDArray

from usd_autorig.muscles.base_mesh import read_base_vertex as makehuman_base_vertex
from usd_autorig.muscles.base_mesh import remap_template
from usd_autorig.muscles.model import Muscle

__all__ = [
    "MuscleSpec",
    "MUSCLE_SPECS",
    "MUSCLE_NAMES",
    "SPHINCTER_NAMES",
    "MOUTH_MP",
    "EYE_MP",
    "load_template",
    "template_muscles",
    "template_mediapipe",
    "ict_muscles",
    "makehuman_muscles",
    "makehuman_template",
    "makehuman_base_vertex",
    "orbicularis_oris",
    "orbicularis_oculi",
    "sphincters_from_mediapipe",
    "mediapipe_endpoints",
    "load_properties",
    "default_properties",
    "fit_properties",
    "muscle_properties",
    "property_fits",
    "REGRESSED",
    "mirror_name",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class MuscleSpec:
    """One linear or sheet muscle of the fixed set (``docs/muscles.md`` (muscle set)).

    Attributes
    ----------
    name : str
        Stable id with ``_R`` / ``_L`` suffix (subject's side), or none for midline.
    kind : str
        ``"linear"`` or ``"sheet"``.
    side : str
        ``"right"``, ``"left"`` or ``"midline"``.
    action_units : tuple of int
        FACS AUs.
    mp_origin, mp_insertion : int
        MediaPipe face-mesh vertex of the origin's skin anchor and of the insertion.
    """

    name: str
    kind: str
    side: str
    action_units: tuple[int, ...]
    mp_origin: int
    mp_insertion: int


def _pair(base: str, kind: str, aus: tuple[int, ...], o_r: int, o_l: int, i_r: int, i_l: int) -> list[MuscleSpec]:
    return [
        MuscleSpec(f"{base}_R", kind, "right", aus, o_r, i_r),
        MuscleSpec(f"{base}_L", kind, "left", aus, o_l, i_l),
    ]


#: the 23 linear and sheet muscles in their fixed order (docs/muscles.md, muscle set)
MUSCLE_SPECS: tuple[MuscleSpec, ...] = tuple(
    _pair("frontalis_med", "sheet", (1,), 109, 338, 107, 336)
    + _pair("frontalis_lat", "sheet", (2,), 103, 332, 63, 293)
    + _pair("corrugator", "linear", (4,), 55, 285, 105, 334)
    + _pair("llsan", "linear", (9,), 188, 412, 98, 327)
    + _pair("lls", "linear", (10,), 119, 348, 39, 269)
    + _pair("zyg_minor", "linear", (11,), 117, 346, 40, 270)
    + _pair("zyg_major", "linear", (12,), 116, 345, 57, 287)
    + _pair("risorius", "linear", (20,), 215, 435, 57, 287)
    + _pair("buccinator", "linear", (14,), 213, 433, 61, 291)
    + _pair("dao", "linear", (15,), 170, 395, 61, 291)
    + _pair("dli", "sheet", (16,), 32, 262, 181, 405)
    + [MuscleSpec("mentalis", "linear", "midline", (17,), 18, 199)]
)
MUSCLE_NAMES: tuple[str, ...] = tuple(s.name for s in MUSCLE_SPECS)
SPHINCTER_NAMES: tuple[str, ...] = ("orb_oris", "orb_oculi_R", "orb_oculi_L")
_SPEC_BY_NAME = {s.name: s for s in MUSCLE_SPECS}

#: MediaPipe ids of the eight mouth landmarks, Gao's FP7, FP8 (corners R, L),
#: FP5, FP6 (upper, lower lip midpoints), FP13, FP14, FP15, FP16
MOUTH_MP: tuple[int, ...] = (61, 291, 0, 17, 37, 267, 84, 314)
#: MediaPipe ids of (outer corner, inner corner, upper lid, lower lid) per eye
EYE_MP: dict[str, tuple[int, int, int, int]] = {"R": (33, 133, 159, 145), "L": (263, 362, 386, 374)}

_SPHINCTER_AUS = {"orb_oris": (8, 18, 22, 23, 24, 28), "orb_oculi_R": (6, 7), "orb_oculi_L": (6, 7)}


def mirror_name(name: str) -> str:
    """The bilateral partner's name (``zyg_major_R`` -> ``zyg_major_L``); midline names map to themselves."""
    if name.endswith("_R"):
        return name[:-2] + "_L"
    if name.endswith("_L"):
        return name[:-2] + "_R"
    return name


# --------------------------------------------------------------------------
# Templates
# --------------------------------------------------------------------------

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
        The 23 muscles in :data:`MUSCLE_NAMES` order, then :data:`SPHINCTER_NAMES`.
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
        :data:`MUSCLE_NAMES` then :data:`SPHINCTER_NAMES`; insertion faces index the fan
        triangulation of the head-skin polygons (as :class:`~usd_autorig.head.Head` builds it).
    """
    return template_muscles(vertices, load_template("ict"), units_per_mm=units_per_mm)


def makehuman_template(base_vertex=None, faces=None) -> dict:
    """The MakeHuman muscle template for a head of any hm08 vertex order or cut.

    Parameters
    ----------
    base_vertex : (n,) int, optional
        hm08 base-mesh vertex of each head vertex (``head_vertex_to_base_vertex``, see
        :func:`makehuman_base_vertex`; ``np.arange(n)`` for the full base mesh). Default: the
        head cut written by ``build_mh.py``, in its vertex order.
    faces : (m, 3) int, optional
        The head's triangles, used to re-derive the anchor face indices.
    """
    template = load_template("makehuman")
    if base_vertex is None:
        return template
    return remap_template(template, base_vertex, faces)


def makehuman_muscles(vertices, *, base_vertex=None, faces=None, units_per_mm: float = 0.01) -> tuple[Muscle, ...]:
    """Ground-truth muscles of a MakeHuman hm08 head (decimetres by default).

    The template is anchored on hm08 base-mesh vertices: a head whose vertices come in another
    order or another cut than ``build_mh.py``'s must give its ``head_vertex_to_base_vertex``
    mapping (:func:`makehuman_base_vertex` reads it from the metadata beside the mesh).

    Parameters
    ----------
    vertices : (n, 3) float
        The head's vertices (any identity or expression), in file order.
    base_vertex : (n,) int, optional
        hm08 base vertex of each head vertex; without it the head must be ``build_mh.py``'s cut
        (4558 vertices, in its order).
    faces : (m, 3) int, optional
        The head's triangles (fan triangulation of its polygons): with ``base_vertex``, the
        insertion faces are found in them; without them those faces are -1.
    units_per_mm : float
        Mesh units per millimetre (0.01 for MakeHuman's decimetres).

    Returns
    -------
    tuple of Muscle
        :data:`MUSCLE_NAMES` then :data:`SPHINCTER_NAMES`.
    """
    v = np.asarray(vertices, dtype=np.float64)
    template = makehuman_template(base_vertex, faces)
    n = template["topology"]["n_vertices"]
    if v.ndim != 2 or v.shape != (n, 3):
        hint = ("" if base_vertex is not None
                else "; pass base_vertex (head_vertex_to_base_vertex) for another vertex order or cut")
        raise ValueError(f"vertices must be ({n}, 3) for the MakeHuman template, got {v.shape}{hint}")
    return template_muscles(v, template, units_per_mm=units_per_mm)


# --------------------------------------------------------------------------
# Sphincters
# --------------------------------------------------------------------------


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


def mediapipe_endpoints(dense478) -> NDArray[np.float64]:
    """(23, 2, 3) skin anchors (origin, insertion) of the muscles straight from MediaPipe points.

    The origins are *skin* points here; project them onto a skull (:mod:`usd_autorig.muscles.skull`).
    """
    p = np.asarray(dense478, dtype=np.float64)
    return np.stack([[p[s.mp_origin], p[s.mp_insertion]] for s in MUSCLE_SPECS])


# --------------------------------------------------------------------------
# Properties (Gao et al. 2010, "Sphincter Muscle and Skull Fitting"; docs/muscles.md, properties)
# --------------------------------------------------------------------------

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
        kind = _SPEC_BY_NAME[name].kind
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
        spec = _SPEC_BY_NAME[name]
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
