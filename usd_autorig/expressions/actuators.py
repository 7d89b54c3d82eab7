"""
actuators.py
------------

Per-muscle displacement fields: Waters linear, sheet and sphincter muscles,
and the pseudo-actuators for shapes muscles cannot make.

Each actuator is evaluated once on the rest mesh into a sparse field: the
vertices it reaches, their weights and their displacement at full activation
(``a = 1``). The quasi-static solver (:mod:`usd_autorig.simulation.model`) uses these
fields as muscle targets; summing them times activations is the kinematic
Waters model of ``docs/expressions.md`` (the model).

Actuator tokens (the ``muscles`` of an ``AutorigExpression``) are a muscle
name with optional qualifiers, ``name[:mode][:sector]``:

* ``mode`` (sphincters): ``tighten``, ``press``, ``pucker``, ``funnel``
  (presets of the sphincter's (kx, ky, kz), docs/expressions.md, recipes); ``orbital``
  keeps the muscle's own stiffness;
* ``sector``: ``upper``, ``lower``, ``left``, ``right`` (subject's own), a
  smooth half of the zone.

Pseudo-actuators start with ``pseudo:`` and are built from the face
controls instead of a muscle record: ``pseudo:puff_L``/``_R`` (cheek
pressure), ``pseudo:lip_roll_upper``/``_lower`` (the lip swung into the mouth about the
straight lip line), ``pseudo:lip_turn_upper``/``_lower`` and ``pseudo:lip_turn_out_upper``/``_lower``
(the lip's cross-section turned about its own long axis, into the mouth or out of it),
``pseudo:lip_shift_L``/``_R`` (sideways shift of the mouth), ``pseudo:lip_lift_lower`` (the lower
lip and the chin pushed up and forward together, the mentalis' shrug), ``pseudo:brow_lower_L``/``_R``
(the brow drawn down and in over the eye: the depressor supercilii, procerus and the orbital
orbicularis's upper fibres, which the 23-muscle template does not have, :data:`BROW_LOWERERS`). The
lip turns, the lift and the brow lowerers are evaluated on demand (:data:`ON_DEMAND`; they are not in
:data:`PSEUDO_ACTUATORS`, whose fields every model prepares), so a library that does not use them
solves as before.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from usd_autorig.expressions.controls import FaceControls, rotate_about
from usd_autorig.expressions.lips import LipAnalysis, falloff, smoothstep
from usd_autorig.geometry.surface import edge_lengths
from usd_autorig.muscles.model import Muscle

__all__ = [
    "ActuatorField",
    "SPHINCTER_MODES",
    "SECTORS",
    "PSEUDO_ACTUATORS",
    "APONEUROTIC_SHEETS",
    "BROW_DEPRESSORS",
    "BROW_LOWERERS",
    "LIP_TURNS",
    "LIP_LIFT",
    "LIP_LIFT_DISTANCE",
    "ON_DEMAND",
    "LIP_ROOT_ACROSS",
    "LIP_ROOT_DEPTH",
    "LIP_TURN_DEGREES",
    "parse_token",
    "muscle_field",
    "pseudo_field",
]

log = logging.getLogger(__name__)

#: sphincter (kx, ky, kz) presets, docs/expressions.md, recipes
SPHINCTER_MODES: dict[str, tuple[float, float, float]] = {
    "tighten": (1.0, 0.6, 0.0),
    "press": (0.3, 1.0, 0.0),
    "pucker": (1.0, 0.8, 1.0),
    "funnel": (0.8, 0.3, 0.8),
}
SECTORS = ("upper", "lower", "left", "right")
PSEUDO_ACTUATORS = (
    "pseudo:puff_R",
    "pseudo:puff_L",
    "pseudo:lip_roll_upper",
    "pseudo:lip_roll_lower",
    "pseudo:lip_shift_R",
    "pseudo:lip_shift_L",
)

#: sheet muscles whose origin is an aponeurosis rather than bone: the frontalis arises from the
#: galea aponeurotica, which rides on loose tissue over the skull. Contracting, the muscle
#: shortens from both ends: the brow rises toward the origin line and the galea (with the forehead
#: and scalp skin over it) is drawn forward, toward the brow, so the forehead bunches between
#: them. ICT-FaceKit's artist browInnerUp does this on every held-out identity: the upper forehead
#: slides toward the brow at up to ~45 % of the brow's rise, fading out about 1.2 zone lengths
#: above the origin line (docs/expressions.md).
APONEUROTIC_SHEETS = ("frontalis_med", "frontalis_lat")
#: the galea's largest draw toward the insertion (fraction of the brow's travel) and the length of
#: galea beyond the origin line over which it rises from zero and falls back to zero (zone lengths)
GALEA_DRAW, GALEA_LENGTH = 0.45, 1.2
#: the muscles that pull the brows down and together (the solve grows its region around them and
#: the frontalis: :func:`usd_autorig.simulation.region.face_region`)
BROW_DEPRESSORS = ("corrugator", "procerus", "depressor_supercilii")

# geodesic gate: a vertex is reached when its graph distance from the insertion
# is below _GATE_FULL times its straight distance, cut at _GATE_ZERO times
_GATE_FULL, _GATE_ZERO = 1.6, 2.6


@dataclass(frozen=True, slots=True, eq=False)
class ActuatorField:
    """The sparse displacement field of one actuator at full activation.

    Attributes
    ----------
    token : str
        The actuator token it was built for.
    index : (k,) int64
        Vertices reached (indices into the mesh's vertices).
    weight : (k,) float64
        Influence in [0, 1] (the Waters A·R product, sheet Ru·Rv, sphincter f).
    displacement : (k, 3) float64
        Displacement at activation 1, file units.
    """

    token: str
    index: NDArray[np.int64]
    weight: NDArray[np.float64]
    displacement: NDArray[np.float64]

    def dense(self, n: int) -> NDArray[np.float64]:
        """(n, 3) float64 dense displacement."""
        out = np.zeros((n, 3))
        out[self.index] = self.displacement
        return out


def parse_token(token: str) -> tuple[str, str | None, str | None]:
    """Split ``name[:mode][:sector]`` into (name, mode, sector).

    Pseudo-actuator tokens (``pseudo:...``) come back whole as the name.
    """
    if token.startswith("pseudo:"):
        return token, None, None
    parts = token.split(":")
    name, mode, sector = parts[0], None, None
    for q in parts[1:]:
        if q in SECTORS:
            sector = q
        elif q in SPHINCTER_MODES or q == "orbital":
            mode = q
        else:
            raise ValueError(f"actuator token {token!r}: unknown qualifier {q!r}")
    return name, mode, sector


def _tangent(d: NDArray, normals: NDArray, keep_length: bool = True) -> NDArray:
    """Project vectors (k, 3) into the tangent planes of ``normals`` (k, 3)."""
    t = d - np.sum(d * normals, axis=1, keepdims=True) * normals
    if not keep_length:
        return t
    lt = np.linalg.norm(t, axis=1, keepdims=True)
    ld = np.linalg.norm(d, axis=1, keepdims=True)
    return np.divide(t * ld, lt, out=np.zeros_like(t), where=lt > 1e-12)


def _geodesic_gate(graph, vertices: NDArray, index: NDArray, source: NDArray, limit: float) -> NDArray:
    """Weights in [0, 1] that cut off vertices reached only around a gap (lips, lids).

    ``source`` is a 3D point on the skin; its nearest vertex among ``index``
    seeds a Dijkstra search over mesh edges limited to ``limit``.
    """
    if len(index) == 0:
        return np.zeros(0)
    # the seed is the nearest vertex on the graph's surface: a separate mesh hovering over the
    # insertion (an eyebrow, a hair cap) has no edge in the skin's graph and would reach nothing
    on_graph = index[np.diff(graph.indptr)[index] > 0]
    if len(on_graph) == 0:
        return np.zeros(len(index))
    seed = int(on_graph[np.argmin(np.linalg.norm(vertices[on_graph] - source, axis=1))])
    dist = csgraph.dijkstra(graph, indices=seed, limit=limit)[index]
    straight = np.linalg.norm(vertices[index] - vertices[seed], axis=1)
    ratio = dist / np.maximum(straight, 0.05 * limit)
    gate = np.clip((_GATE_ZERO - ratio) / (_GATE_ZERO - _GATE_FULL), 0.0, 1.0)
    gate[~np.isfinite(dist)] = 0.0
    return 0.5 - 0.5 * np.cos(np.pi * gate)


def _sector_weight(local_xy: NDArray, sector: str | None, scale: float) -> NDArray:
    """Smooth half-zone weights from sphincter-local (x: toward the left, y: up) coordinates."""
    if sector is None:
        return np.ones(len(local_xy))
    x, y = local_xy[:, 0], local_xy[:, 1]
    s = {"upper": y, "lower": -y, "left": x, "right": -x}[sector] / max(scale, 1e-12)
    return 0.5 + 0.5 * np.tanh(4.0 * s)


def _linear(m: Muscle, v: NDArray, nrm: NDArray, tree: cKDTree, graph) -> tuple[NDArray, NDArray, NDArray]:
    o, ins = np.asarray(m.origin, float), np.asarray(m.insertion, float)
    length = max(m.length, 1e-12)
    rs = m.start_radius if m.start_radius > 0 else 0.9 * length
    rf = m.falloff_radius if m.falloff_radius > rs else max(1.4 * length, 1.05 * rs)
    omega = np.radians(np.clip(m.influence_angle, 1.0, 89.0))
    idx = np.asarray(tree.query_ball_point(o, rf), dtype=np.int64)
    idx.sort()
    p = v[idx]
    rel = p - o
    dist = np.linalg.norm(rel, axis=1)
    axis = (ins - o) / length
    cosmu = np.divide(rel @ axis, dist, out=np.ones_like(dist), where=dist > 0)
    mu = np.arccos(np.clip(cosmu, -1, 1))
    ang = falloff(mu / omega)
    rad = np.where(dist <= rs, falloff(1 - dist / rs), falloff((dist - rs) / (rf - rs)))
    w = ang * rad
    keep = w > 1e-4
    idx, p, w = idx[keep], p[keep], w[keep]
    w = w * _geodesic_gate(graph, v, idx, ins, 3.0 * rf)
    keep = w > 1e-4
    idx, p, w = idx[keep], p[keep], w[keep]
    d = o - p
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    # the skin slides along its surface: keep the tangential part of the pull (it fades where the
    # origin lies straight below the skin instead of flipping direction)
    d = _tangent(d, nrm[idx], keep_length=False)
    k = m.contraction_limit * length
    return idx, w, (k * w)[:, None] * d


def _sheet(m: Muscle, v: NDArray, nrm: NDArray, tree: cKDTree, graph) -> tuple[NDArray, NDArray, NDArray]:
    o, ins = np.asarray(m.origin, float), np.asarray(m.insertion, float)
    length = max(m.length, 1e-12)
    lz = m.zone_length if m.zone_length > 0 else length
    width = m.zone_width if m.zone_width > 0 else 0.3 * length
    margin = m.zone_margin if m.zone_margin > 0 else 0.3 * length
    galea = GALEA_LENGTH * lz if _base_name(m) in APONEUROTIC_SHEETS else 0.0
    reach = np.hypot(max(lz + galea, margin), width if galea > 0 else width / 2) * 1.05
    idx = np.asarray(tree.query_ball_point(ins, reach), dtype=np.int64)
    idx.sort()
    near = idx[np.linalg.norm(v[idx] - ins, axis=1) < 0.5 * width + 1e-12] if len(idx) else idx
    n0 = nrm[near].mean(axis=0) if len(near) else nrm[idx].mean(axis=0)
    n0 /= max(np.linalg.norm(n0), 1e-12)
    d = (o - ins) / length
    d = d - (d @ n0) * n0
    d /= max(np.linalg.norm(d), 1e-12)
    wv = np.cross(n0, d)
    rel = v[idx] - ins
    u, lat, depth = rel @ d, rel @ wv, rel @ n0
    # signed weight along the fibres: 1 at the insertion, 0 at the origin line (the skin pulled
    # toward the origin); over the galea, negative (drawn toward the insertion) as a smooth bump
    # with zero slope at both ends, so the field has no step and no kink
    along = falloff(u / lz)
    if galea > 0:
        s_g = np.clip((u - lz) / galea, 0.0, 1.0)
        along = np.where(u <= lz, along, -GALEA_DRAW * np.sin(np.pi * s_g) ** 2)
    ru = np.where(u >= 0, along, falloff(-u / margin))
    if galea > 0:
        # the frontalis bellies have no lateral edge of their own: medially they meet each other
        # (and the procerus) over the glabella, laterally the next belly; full weight across the
        # zone's width, then a fall-off (:func:`falloff`) over as much again
        edge = np.clip((np.abs(lat) - width / 2) / (width / 2), 0.0, 1.0)
        rv = falloff(edge)
    else:
        rv = falloff(np.abs(lat) / (width / 2))
    signed = ru * rv * (1.0 - smoothstep((np.abs(depth) / (0.6 * (lz + galea)) - 0.8) / 0.4))
    w = np.abs(signed)
    keep = w > 1e-4
    idx, w, signed, u = idx[keep], w[keep], signed[keep], u[keep]
    gate = _geodesic_gate(graph, v, idx, ins, 3.0 * reach)
    w, signed = w * gate, signed * gate
    keep = w > 1e-4
    idx, w, signed, u = idx[keep], w[keep], signed[keep], u[keep]
    dirs = np.broadcast_to(d, (len(idx), 3)).copy()
    # over the galea the skin turns back over the skull: it slides by the part of the pull that lies
    # in its tangent plane (kept at full length, the pull would turn sideways where the scalp faces
    # the fibre direction); the two meet where the weight is zero
    dirs = np.where((u > lz)[:, None], _tangent(dirs, nrm[idx], keep_length=False), _tangent(dirs, nrm[idx]))
    k = m.contraction_limit * length
    return idx, w, (k * signed)[:, None] * dirs


def _base_name(m: Muscle) -> str:
    """The muscle's name without its side suffix (``frontalis_med_L`` -> ``frontalis_med``)."""
    head, _, tail = m.name.rpartition("_")
    return head if head and tail in ("L", "R") else m.name


def _sphincter(
    m: Muscle, mode: str | None, sector: str | None, v: NDArray, nrm: NDArray, tree: cKDTree
) -> tuple[NDArray, NDArray, NDArray]:
    c = np.asarray(m.center if m.center is not None else (np.asarray(m.origin) + np.asarray(m.insertion)) / 2, float)
    if m.major_axis is not None:
        xh = np.asarray(m.major_axis, float)
    else:
        xh = np.asarray(m.insertion, float) - np.asarray(m.origin, float)
    xh = xh / max(np.linalg.norm(xh), 1e-12)
    if m.semi_axes is not None:
        a, b = (float(s) for s in m.semi_axes)
    else:
        a = 0.5 * m.length
        b = 0.45 * a
    s = m.influence_scale if m.influence_scale > 0 else 1.6
    reach = s * max(a, b) * 1.05
    idx = np.asarray(tree.query_ball_point(c, reach), dtype=np.int64)
    idx.sort()
    near = idx[np.argsort(np.linalg.norm(v[idx] - c, axis=1))[: max(8, len(idx) // 20)]]
    n0 = nrm[near].mean(axis=0)
    yh = np.asarray(m.minor_axis, float) if m.minor_axis is not None else np.cross(n0, xh)
    yh = yh - (yh @ xh) * xh
    yh /= max(np.linalg.norm(yh), 1e-12)
    zh = np.cross(xh, yh)
    if zh @ n0 < 0:  # keep z outward whatever the stored handedness
        zh = -zh
    depth = m.depth if m.depth > 0 else b
    rel = v[idx] - c
    x, y, z = rel @ xh, rel @ yh, rel @ zh
    r = np.sqrt((x / (s * a)) ** 2 + (y / (s * b)) ** 2)
    f = falloff(r)
    f = f * smoothstep(1.5 - np.abs(z) / (s * max(depth, 1e-12) * 1.5))
    f = f * _sector_weight(np.c_[x, y], sector, 0.25 * b)
    if mode in SPHINCTER_MODES:
        kx, ky, kz = SPHINCTER_MODES[mode]
    elif m.stiffness is not None:
        kx, ky, kz = (float(t) for t in m.stiffness)
    else:
        kx, ky, kz = 1.0, 0.6, 0.3
    keep = f > 1e-4
    idx, f, x, y = idx[keep], f[keep], x[keep], y[keep]
    k = m.contraction_limit
    disp = k * f[:, None] * (-kx * x[:, None] * xh - ky * y[:, None] * yh)
    disp = _tangent(disp, nrm[idx]) + (k * kz * f**2 * s * b)[:, None] * zh
    return idx, f, disp


def muscle_field(
    muscle: Muscle,
    vertices: NDArray,
    normals: NDArray,
    *,
    mode: str | None = None,
    sector: str | None = None,
    tree: cKDTree | None = None,
    graph=None,
    faces: NDArray | None = None,
    token: str | None = None,
) -> ActuatorField:
    """Evaluate one muscle's displacement field at full activation on a rest mesh.

    Parameters
    ----------
    muscle : Muscle
        The muscle record (file space, see :class:`usd_autorig.muscles.model.Muscle`).
    vertices : (n, 3) float
        Rest skin vertices, the same space as the muscle.
    normals : (n, 3) float
        Unit outward vertex normals.
    mode, sector : str or None
        Sphincter mode preset and zone half (see the module docstring).
    tree : cKDTree, optional
        KD-tree over ``vertices`` (built when missing).
    graph : sparse (n, n), optional
        Edge-length graph (:func:`~usd_autorig.geometry.surface.edge_lengths`); needs ``faces`` when missing.

    Returns
    -------
    ActuatorField
        Sparse field: vertices moved toward the origin (linear), along the
        fibres (sheet) or toward the centre plus forward (sphincter), with
        the Waters fall-offs, in file units at activation 1.
    """
    v = np.asarray(vertices, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    tree = tree if tree is not None else cKDTree(v)
    if graph is None and muscle.kind != "sphincter":
        if faces is None:
            raise ValueError("muscle_field needs faces or graph for linear and sheet muscles")
        graph = edge_lengths(v, faces)
    if muscle.kind == "linear":
        idx, w, disp = _linear(muscle, v, nrm, tree, graph)
    elif muscle.kind == "sheet":
        idx, w, disp = _sheet(muscle, v, nrm, tree, graph)
    elif muscle.kind == "sphincter":
        idx, w, disp = _sphincter(muscle, mode, sector, v, nrm, tree)
    else:
        raise ValueError(f"muscle {muscle.name!r}: unknown kind {muscle.kind!r}")
    return ActuatorField(token or muscle.name, idx.astype(np.int64), w.astype(np.float64), disp.astype(np.float64))


def pseudo_field(
    token: str, vertices: NDArray, normals: NDArray, controls: FaceControls, lips: LipAnalysis | None
) -> tuple[NDArray, NDArray, NDArray]:
    """A pseudo-actuator's field at activation 1: (index (k,), weight (k,), displacement (k, 3)).

    ``pseudo:puff_R``/``_L`` push the cheek out along the normals;
    ``pseudo:lip_roll_upper``/``_lower`` roll the lip about the lip line into
    the mouth; ``pseudo:lip_turn_upper``/``_lower`` turn the lip's cross-section about its own
    long axis into the mouth, ``pseudo:lip_turn_out_upper``/``_lower`` out of it
    (:data:`LIP_TURNS`, :func:`_lip_turn`); ``pseudo:lip_shift_R``/``_L`` shift the mouth region
    sideways; ``pseudo:lip_lift_lower`` lifts the lower lip with the chin (:func:`_lip_lift`).
    """
    c = controls
    v = np.asarray(vertices, float)
    if token in ("pseudo:puff_R", "pseudo:puff_L"):
        side = 0 if token.endswith("_R") else 1
        radius = 0.35 * c.face_size
        d = np.linalg.norm(v - c.cheeks[side], axis=1)
        w = np.where(d < radius, np.cos(np.pi / 2 * d / radius), 0.0) ** 2
        side_sign = -1 if side == 0 else 1
        lateral = ((v - c.mouth_centre) @ c.left) * side_sign  # toward this cheek's side
        w *= smoothstep((lateral - 0.15 * c.mouth_width) / (0.5 * c.mouth_width))
        # the lips and the corner fold stay out of it (their normals face each other)
        w *= smoothstep((np.linalg.norm(v - c.mouth_corners[side], axis=1) - 0.08 * c.face_size) / (0.15 * c.face_size))
        idx = np.flatnonzero(w > 1e-4)
        return idx, w[idx], (0.08 * c.face_size * w[idx])[:, None] * normals[idx]
    lr = v - c.mouth_centre
    x = lr @ c.left / (0.5 * c.mouth_width * 1.1)
    y = lr @ c.up / (0.5 * c.mouth_width * 0.8)
    r = np.sqrt(x * x + y * y)
    f = falloff(r) * (lr @ c.forward > -0.25 * c.face_size)
    if token in ("pseudo:lip_shift_R", "pseudo:lip_shift_L"):
        r2 = r / 1.6
        f2 = falloff(r2) * (lr @ c.forward > -0.25 * c.face_size)
        sign = -1.0 if token.endswith("_R") else 1.0
        idx = np.flatnonzero(f2 > 1e-4)
        return idx, f2[idx], (sign * 0.25 * c.mouth_width * f2[idx])[:, None] * c.left
    if token in ("pseudo:lip_roll_upper", "pseudo:lip_roll_lower"):
        lower_label = lips.lower if lips is not None else (lr @ c.up < 0).astype(float)
        upper = token.endswith("upper")
        lab = (1 - lower_label) if upper else lower_label
        w = f * lab
        idx = np.flatnonzero(w > 1e-4)
        contact = 0.5 * (c.lip_upper + c.lip_lower)
        # roll the lip about the lip line, moving its surface toward the inside of the mouth
        angle = np.radians(45.0) * w[idx] * (-1.0 if upper else 1.0)
        moved = rotate_about(v[idx], contact, c.left, angle)
        return idx, w[idx], moved - v[idx]
    if token in LIP_TURNS:
        return _lip_turn(v, c, lips, token.endswith("upper"), outward="_out_" in token)
    if token in BROW_LOWERERS:
        return _brow_lower(v, normals, c, 0 if token.endswith("_R") else 1)
    if token == LIP_LIFT:
        return _lip_lift(v, c, lips)
    raise ValueError(f"unknown pseudo-actuator {token!r}")


#: the brow lowerers: the brow drawn down and in over the eye, bunched out over the orbital rim. The
#: corrugator alone pulls the brow medially (its fibres run 19 degrees below the horizontal), so
#: it lowers the brow by a third of its medial travel; ICT-FaceKit's artist browDown lowers the
#: brow about as far as it draws it in and brings it forward by half as much again, over the
#: whole brow and fading up the forehead: the depressor supercilii, the procerus and the orbital
#: orbicularis's upper fibres, which the 23-muscle template does not have (docs/expressions.md)
BROW_LOWERERS = ("pseudo:brow_lower_R", "pseudo:brow_lower_L")
#: the lowerer's reach, eye widths from the eye centre: its peak (lateral, up), its half-width
#: across the face, how far it fades up the forehead and down toward the lid
BROW_PEAK = (0.1, 1.0)
BROW_HALF_WIDTH, BROW_REACH_UP, BROW_REACH_DOWN = 1.4, 2.2, 0.8
#: travel at activation 1 (eye widths, along the skin), the outward bunching and the draw toward
#: the midline (per unit of the downward travel); ICT-FaceKit's artist browDown over the brow: down
#: and in about equally, forward by about 0.6 of that (identities 0-23; a bunching of 0.8 or a
#: draw of 0.7 fit them worse, train error 0.56 and 0.55 against 0.52 on seeds 0-5)
BROW_TRAVEL, BROW_BUNCH, BROW_MEDIAL = 0.4, 0.5, 1.0


def _brow_lower(v: NDArray, normals: NDArray, c: FaceControls, side: int) -> tuple[NDArray, NDArray, NDArray]:
    """One brow lowerer's field: (index (k,), weight (k,), displacement (k, 3)) at activation 1.

    The skin over the brow (``side`` 0: the subject's right, 1: left) slides down and toward the
    midline (by ``BROW_MEDIAL`` of the downward travel) along its surface, ``BROW_TRAVEL`` eye widths
    down at the peak, and bunches out along its normal by ``BROW_BUNCH`` of that; the weight is a
    product of :func:`falloff` across the face and up and down from :data:`BROW_PEAK` (so it fades
    before the midline, before the lid margin and up the forehead).
    """
    ew = max(c.eye_width, 1e-12)
    rel = v - c.eye_centres[side]
    lateral = (rel @ c.left) * (1.0 if side == 1 else -1.0) / ew
    up = (rel @ c.up) / ew
    ahead = (rel @ c.forward) / ew
    dx, dy = lateral - BROW_PEAK[0], up - BROW_PEAK[1]
    w = falloff(np.abs(dx) / BROW_HALF_WIDTH)
    w = w * np.where(dy >= 0, falloff(dy / BROW_REACH_UP), falloff(-dy / BROW_REACH_DOWN))
    # the face only: skin that faces forward and lies in front of the eye's back
    w = w * smoothstep((normals @ c.forward) / 0.3) * smoothstep(ahead + 1.0)
    idx = np.flatnonzero(w > 1e-4)
    medial = -c.left if side == 1 else c.left
    slide = _tangent(np.broadcast_to(-c.up + BROW_MEDIAL * medial, (len(idx), 3)).copy(), normals[idx])
    d = slide + BROW_BUNCH * normals[idx]
    return idx, w[idx], (BROW_TRAVEL * ew * w[idx])[:, None] * d


#: the lip turns: a lip's cross-section turned about its own long axis, into the mouth or out of it
LIP_TURNS = ("pseudo:lip_turn_upper", "pseudo:lip_turn_lower", "pseudo:lip_turn_out_upper",
             "pseudo:lip_turn_out_lower")
#: how far a lip turns at activation 1, degrees
LIP_TURN_DEGREES = 45.0
#: where a lip turns about, mouth widths: its root, this far from the seam across the lip (down for
#: the lower lip, up for the upper) and this far behind the seam (the lip hinges where it joins the
#: chin or the philtrum, its free edge at the seam swinging in or out; ICT-FaceKit's artist
#: mouthRollLower lifts the lower lip's front and takes it back, the chin below forward)
LIP_ROOT_ACROSS = 0.2
LIP_ROOT_DEPTH = 0.12
#: the lower lip lifted with the chin (the mentalis' push): the lower lip, the labiomental sulcus
#: and the chin go up and forward together, so the sulcus does not fold (:func:`_lip_lift`)
LIP_LIFT = "pseudo:lip_lift_lower"
#: how far the lower lip goes at activation 1, mouth widths (up and forward, equally: ICT-FaceKit's
#: artist mouthShrugLower on identity 1000 moves the lower lip 0.12 up and 0.14 forward, the chin
#: 0.14 up and 0.12 forward)
LIP_LIFT_DISTANCE = 0.2
#: the pseudo-actuators evaluated on demand (not prepared by every model)
ON_DEMAND = LIP_TURNS + (LIP_LIFT,) + BROW_LOWERERS


def _lip_turn(v: NDArray, c: FaceControls, lips: LipAnalysis | None, upper: bool,
              outward: bool = False) -> tuple[NDArray, NDArray, NDArray]:
    """The lip turn: each cross-section of one lip turns about the lip's own long axis at its root.

    The seam is modelled as the curve through the inner-lip midpoint and the two mouth corners
    (lateral offset ``s`` along ``left``, a quadratic set-back toward the corners, so it follows
    the dental arch); a vertex turns about the tangent of that curve at its own ``s``, around a
    pivot at the lip's root (:data:`LIP_ROOT_ACROSS` mouth widths from the seam across the lip,
    :data:`LIP_ROOT_DEPTH` behind it), by the same angle over the whole lip (a rigid turn of the
    cross-section, not a shear), fading out along the lip toward the corners and, beyond the lip
    (0.25 to 0.45 mouth widths from the pivot), onto the skin around it. Turning in, the lip's free
    edge (at the seam) goes back into the mouth and its front turns toward the other lip, while
    the skin beyond the root (the chin, the philtrum) comes forward; ``outward``: the other way,
    the lip everted as in a funnel or a pucker. Its side is the lower-lip label of ``lips``.
    Returns (index (k,), weight (k,), displacement (k, 3)), working units.
    """
    width = c.mouth_width
    mid = 0.5 * (c.lip_upper + c.lip_lower)
    left = c.left / max(float(np.linalg.norm(c.left)), 1e-30)
    corner = np.asarray(c.mouth_corners, float) - mid
    half = max(0.5 * float((corner[1] - corner[0]) @ left), 1e-6 * width)
    set_back = (corner - np.outer(corner @ left, left)).mean(axis=0)  # the corners' mean offset across
    rel = v - mid
    s = rel @ left
    t = np.clip(s / half, -1.5, 1.5)
    root = (LIP_ROOT_ACROSS * (1.0 if upper else -1.0)) * c.up - LIP_ROOT_DEPTH * c.forward
    pivot = mid + np.outer(s, left) + np.outer(t * t, set_back) + width * root
    tangent = left + np.outer(2.0 * t / half, set_back)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    arm = v - pivot
    across = arm - np.einsum("ij,ij->i", arm, tangent)[:, None] * tangent
    rho = np.linalg.norm(across, axis=1)
    along = smoothstep((1.1 - np.abs(t)) / 0.6)
    beyond = 1.0 - smoothstep((rho - 0.25 * width) / (0.2 * width))
    lower_label = lips.lower if lips is not None else ((v - c.mouth_centre) @ c.up < 0).astype(float)
    side = (1.0 - lower_label) if upper else lower_label
    inside = (v - c.mouth_centre) @ c.forward > -0.25 * c.face_size
    w = along * beyond * side * inside
    idx = np.flatnonzero(w > 1e-4)
    angle = np.radians(LIP_TURN_DEGREES) * w[idx] * (1.0 if upper else -1.0) * (-1.0 if outward else 1.0)
    k, p = tangent[idx], across[idx]  # turn the part across the axis (the part along it stays)
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    turned = p * cos + np.cross(k, p) * sin
    return idx, w[idx], turned - p


def _lip_lift(v: NDArray, c: FaceControls, lips: LipAnalysis | None) -> tuple[NDArray, NDArray, NDArray]:
    """The lower lip and the chin pushed up and forward together (the mentalis' action on the lip).

    A Waters linear mentalis pulls the chin's skin toward its origin under the lip, so the skin
    bunches into the labiomental sulcus while the lip stays (a crease, not a shrug). Here the
    whole lower lip, the sulcus and the chin translate by :data:`LIP_LIFT_DISTANCE` mouth widths
    along (up + forward) / sqrt(2), with one weight: full across the middle of the lip (fading
    along it from 0.5 to 1.1 half mouth widths), down to the menton and fading over 0.4 mouth
    widths below it, on the lower lip's side of the lip label (its smooth blend at the seam),
    the mouth's inside deeper than 0.25 face sizes left out. Returns (index (k,), weight (k,),
    displacement (k, 3)), working units.
    """
    width = c.mouth_width
    mid = 0.5 * (c.lip_upper + c.lip_lower)
    left = c.left / max(float(np.linalg.norm(c.left)), 1e-30)
    t = ((v - mid) @ left) / max(0.5 * width, 1e-12)
    along = smoothstep((1.1 - np.abs(t)) / 0.6)
    h = (v - c.chin) @ c.up
    below = smoothstep((h + 0.4 * width) / (0.4 * width))
    lower_label = lips.lower if lips is not None else ((v - c.mouth_centre) @ c.up < 0).astype(float)
    inside = (v - c.mouth_centre) @ c.forward > -0.25 * c.face_size
    w = along * below * lower_label * inside
    idx = np.flatnonzero(w > 1e-4)
    direction = (c.up + c.forward) / np.sqrt(2.0)
    return idx, w[idx], (LIP_LIFT_DISTANCE * width * w[idx])[:, None] * direction
