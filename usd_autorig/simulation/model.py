"""
model.py
--------

Muscle-driven deformation: a quasi-static multi-layer skin model solved by
projective-dynamics local/global iterations with one sparse factorisation.

Layers (``MUSCLES.md`` §1.5-1.6):

* **skin** — a co-rotational membrane per triangle with a biphasic strain
  limit: a soft as-rigid-as-possible term everywhere plus a stiff term that
  only acts once a principal stretch leaves ``[1 - c, 1 + c]`` (the J-shaped
  stress-strain curve of skin);
* **muscles** — each actuator's Waters field (:mod:`usd_autorig.expressions.actuators`)
  is a soft positional target on the skin it reaches;
* **skull** — attachment springs to the (jaw- or lid-moved) rest position,
  stiffer where the tissue is thin (k ∝ 1/depth), a thickness-preservation
  constraint along the skull normal and a hard non-penetration projection;
* **controls** — jaw and eyelids move the attachment targets with smooth
  weights (:mod:`usd_autorig.expressions.controls`); eyeballs and lower teeth follow
  rigidly; other parts follow the nearest skin.

Every constraint's weight is fixed when the model is built, so the global
matrix is factored once (sparse Cholesky: CHOLMOD, through ``cholespy``) and
every shape and iteration costs only triangular solves. The solve runs on the face region
(vertices an actuator or control reaches, plus a margin) in a working frame
centred on the face and scaled by the face size; everything else stays still.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csgraph, diags
from scipy.sparse import hstack as sparse_hstack
from scipy.sparse import vstack as sparse_vstack
from scipy.spatial import cKDTree

from usd_autorig.expressions.actuators import (
    PSEUDO_ACTUATORS,
    ActuatorField,
    edge_graph,
    muscle_field,
    parse_token,
    pseudo_field,
)
from usd_autorig.expressions.controls import (
    FaceControls,
    Parts,
    analyse_lips,
    eyelid_weights,
    find_parts,
    jaw_weights,
    move_with_jaw,
    rotate_about,
)
from usd_autorig.expressions.recipes import Recipe
from usd_autorig.muscles.model import Muscle, Skull
from usd_autorig.geometry.folds import FoldPatches, folded_over
from usd_autorig.geometry.surface import ClosestPoints, vertex_normals
from usd_autorig.threads import solver_threads

__all__ = [
    "SolverSettings",
    "SkinModel",
    "SimulationReport",
    "build_model",
    "simulate_expressions",
]

log = logging.getLogger(__name__)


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
    iterations : int
        Most local/global iterations per shape.
    tolerance : float
        A shape stops iterating once no vertex moves more than this (face sizes).
    margin : float
        Region grown around actuated vertices, fraction of the face size.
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
    iterations: int = 6
    tolerance: float = 1e-3
    margin: float = 0.08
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
        Per shape, triangles still folded over after the repair (target 0).
    settled : dict[str, int]
        Per shape, how many vertices were moved by a rigid patch because relaxing
        did not unfold them (0: none).
    guarded : dict[str, int]
        Per shape, skin points the skull guard moved: pushed back out of the skull, or lifted
        with a pushed neighbour.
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
    settled: dict = field(default_factory=dict)
    guarded: dict = field(default_factory=dict)


def _membrane_projection(fa, fb, k1: float, k2: float, lo: float, hi: float, nref, ncur):
    """Projected deformation gradients, component by component.

    ``fa`` and ``fb`` are the two columns of every triangle's 3x2 deformation
    gradient F, each a sequence of three (m, S) arrays (x, y, z components for
    m triangles and S shapes). Each F = U diag(s) V^T (closed-form 2x2
    eigenproblem of F^T F) is replaced by U diag((k1 + k2 clip(s, lo, hi)) / (k1 + k2)) V^T:
    the blend of the closest rotation (weight k1) and the closest strain-limited
    stretch (weight k2). ``nref`` (three (m, S) arrays) are the expected normals
    and ``ncur`` the deformed ones (the columns' cross product): a triangle whose
    deformed normal points against its expected one is projected onto the closest
    *orientation-preserving* target (the edge-repulsion role of Zhang et al.'s
    springs): inverted triangles are pushed back. Returns the projected columns in the same layout.
    """
    ax, ay, az = fa
    bx, by, bz = fb
    a = ax * ax + ay * ay + az * az
    b = ax * bx + ay * by + az * bz
    d = bx * bx + by * by + bz * bz
    half = 0.5 * (a + d)
    disc = np.sqrt(np.maximum(0.25 * (a - d) ** 2 + b * b, 0.0))
    s0 = np.sqrt(np.maximum(half + disc, 0.0))
    s1 = np.sqrt(np.maximum(half - disc, 0.0))
    # eigenvector (vx, vy) of the larger eigenvalue, unnormalised; the other is (-vy, vx)
    offdiag = np.abs(b) > 1e-14 * np.maximum(half, 1e-300)
    wide = a >= d
    vx = np.where(offdiag, half + disc - d, wide.astype(np.float64))
    vy = np.where(offdiag, b, (~wide).astype(np.float64))
    scale = 1.0 / (k1 + k2)
    c0 = (k1 + k2 * np.clip(s0, lo, hi)) * scale / np.maximum(s0, 1e-12)
    c1 = (k1 + k2 * np.clip(s1, lo, hi)) * scale / np.maximum(s1, 1e-12)
    # P = U diag(t) V^T = F V diag(c) V^T = F M, with M = V diag(c0, c1) V^T symmetric 2x2
    xx, yy, xy = vx * vx, vy * vy, vx * vy
    inv = 1.0 / (xx + yy)
    m00 = (c0 * xx + c1 * yy) * inv
    m11 = (c0 * yy + c1 * xx) * inv
    m01 = (c0 - c1) * xy * inv
    pa = [fa[k] * m00 + fb[k] * m01 for k in range(3)]
    pb = [fa[k] * m01 + fb[k] * m11 for k in range(3)]
    flipped = ncur[0] * nref[0] + ncur[1] * nref[1] + ncur[2] * nref[2] < 0
    if flipped.any():
        # there the second column u1 = F v1 c1 is replaced by the orientation-preserving one,
        # n_ref x u0 scaled to |u1|: P = u0 v0^T + u1' v1^T
        fi = np.nonzero(flipped)
        nv = np.sqrt(xx[fi] + yy[fi])
        ux, uy = vx[fi] / nv, vy[fi] / nv
        u0 = np.stack([(fa[k][fi] * ux + fb[k][fi] * uy) * c0[fi] for k in range(3)], axis=1)
        alt = np.cross(np.stack([c[fi] for c in nref], axis=1), u0)
        alt *= ((c1 * s1)[fi] / np.maximum(np.linalg.norm(alt, axis=1), 1e-12))[:, None]
        for k in range(3):
            pa[k][fi] = u0[:, k] * ux - alt[:, k] * uy
            pb[k][fi] = u0[:, k] * uy + alt[:, k] * ux
    return pa, pb


def _moves_jaw(r: Recipe) -> bool:
    return bool(r.jaw_open or r.jaw_forward or r.jaw_sideways)


class _Cholesky:
    """Sparse Cholesky factor of a symmetric positive definite matrix (CHOLMOD through cholespy).

    Against SuperLU's LU of the same matrix (``SymmetricMode``, minimum degree), each
    24-right-hand-side solve is 4.5-4.8x faster on face regions and the factorisation 2x slower
    (``benchmarks/expressions.py --only factor``); the solves are what the iterations repeat. Its
    ordering also stays fast on large regions, where SuperLU's minimum degree took minutes.
    """

    def __init__(self, a):
        from cholespy import CholeskySolverD, MatrixType

        a = a.tocsr()
        a.sort_indices()
        self.shape = a.shape
        try:
            self._factor = CholeskySolverD(a.shape[0], a.indptr.astype(np.int32), a.indices.astype(np.int32),
                                           a.data.astype(np.float64), MatrixType.CSR)
        except ValueError as error:
            raise ValueError(f"the solve matrix ({a.shape[0]} free vertices) cannot be factored: {error}") from None
        self._lock = threading.Lock()  # one factor, one CHOLMOD workspace: one solve at a time

    def solve(self, b: NDArray) -> NDArray[np.float64]:
        """``A^-1 b`` for ``b`` (n, k) float64."""
        b = np.ascontiguousarray(b, dtype=np.float64)
        x = np.empty_like(b)
        with self._lock:
            self._factor.solve(b, x)
        return x


class SkinModel:
    """The factored skin model of one head for a fixed set of actuators.

    Build it with :func:`build_model`; call :meth:`solve` with recipes.
    """

    def __init__(self, vertices, faces, muscles, skull, controls, settings, tokens, gains=None):
        t0 = time.perf_counter()
        self.gains = dict(gains or {})
        self.settings = s = settings
        self.controls = c = controls
        v_file = np.asarray(vertices, dtype=np.float64)
        f_all = np.asarray(faces, dtype=np.int64)
        self.n = n = len(v_file)
        if c is not None:
            self.centre, self.scale = c.centre, float(c.face_size)
        else:  # a bare surface: centre of the bounding box, scale its diagonal
            lo, hi = v_file.min(axis=0), v_file.max(axis=0)
            self.centre, self.scale = 0.5 * (lo + hi), float(np.linalg.norm(hi - lo))
        self.v0 = (v_file - self.centre) / self.scale  # working frame
        if c is not None:
            self.parts: Parts = find_parts(v_file, f_all, c)
        else:
            used = np.zeros(n, bool)
            used[f_all.ravel()] = True
            none = np.zeros(n, bool)
            self.parts = Parts(used, (none, none), none, np.full(n, -1, np.int64), (),
                               np.zeros((n, 3), np.int64), np.zeros((n, 3)))
        skin = self.parts.skin
        fs = f_all[skin[f_all].all(axis=1)]
        v0 = self.v0
        self.normals = vertex_normals(v0, fs)
        graph = edge_graph(v0, fs)
        self.graph = graph
        self.cw = cw = self._working_controls() if c is not None else None
        zero = np.zeros(n)
        self.lips, self.lids = None, (None, None)
        self.w_jaw, self.w_lid = zero, [(zero, zero), (zero, zero)]
        self.close_angle = [np.radians(30.0)] * 2
        if cw is not None:
            self.lips = analyse_lips(v0, fs, graph, cw.lip_upper, cw.lip_lower, cw.mouth_width, 0.8 * cw.mouth_width,
                                     up=cw.up)
            self.lids = tuple(
                analyse_lips(v0, fs, graph, cw.lid_upper[i], cw.lid_lower[i], cw.eye_width, 0.9 * cw.eye_width,
                             up=cw.up)
                for i in range(2)
            )
            self.w_jaw = jaw_weights(v0, cw, self.lips, fs) * skin
            self.w_lid = [eyelid_weights(v0, cw, i, self.lids[i]) for i in range(2)]
            self.w_lid = [(wu * skin, wl * skin) for wu, wl in self.w_lid]
            # eye closing angles: rotate the upper margin down onto the lower one about the eyeball centre
            for i in range(2):
                a = [np.arctan2((p - cw.eye_centres[i]) @ cw.up, (p - cw.eye_centres[i]) @ cw.forward)
                     for p in (cw.lid_upper[i], cw.lid_lower[i])]
                self.close_angle[i] = max(a[0] - a[1], np.radians(10.0))
        # actuator fields
        tree = cKDTree(v0)
        self.muscles = {m.name: m for m in (muscles or ())}
        self.fields: dict[str, ActuatorField] = {}
        self.relaxed: dict[str, int] = {}  # per solved shape: vertices the fold repair relaxed
        self.folded: dict[str, int] = {}  # per solved shape: triangles still folded after the repair
        self.settled: dict[str, int] = {}  # per solved shape: vertices moved by a rigid patch
        self.guarded: dict[str, int] = {}  # per solved shape: skin points pushed out of the skull
        wm = [self._muscle_working(m) for m in self.muscles.values()]
        wm = {m.name: m for m in wm}
        self._tree, self._wm = tree, wm
        # the matrix uses the fields of whole muscles and pseudo-actuators; qualified tokens
        # (modes, sectors) reach a subset of their muscle's skin and are evaluated on demand
        base = {parse_token(t)[0] for t in tokens} | set(wm) | (set(PSEUDO_ACTUATORS) if cw is not None else set())
        for tok in sorted(base):
            self.field(tok)
        support = np.zeros(n)
        for fld in self.fields.values():
            np.maximum.at(support, fld.index, fld.weight)
        self.support = support
        # region: everything an actuator or control reaches, grown by a margin along the surface
        lid_any = np.maximum.reduce([w for pair in self.w_lid for w in pair])
        seed = (support > 1e-4) | (self.w_jaw > 1e-4) | (lid_any > 1e-4)
        seeds = np.flatnonzero(seed & skin)
        if len(seeds) == 0:
            raise ValueError("no skin vertex is reached by any actuator or control")
        dist = csgraph.dijkstra(graph, indices=seeds, limit=s.margin, min_only=True)
        region = np.isfinite(dist) & skin
        self.region = region
        self._skull_setup(skull)
        self._build_system(region, fs)
        self._follower_setup(f_all)
        self.factor_seconds = time.perf_counter() - t0
        log.debug("skin model: %d region vertices, %d triangles, %.2fs", int(region.sum()), len(self.tri), self.factor_seconds)

    # ------------------------------------------------------------------ setup

    def _working_controls(self) -> FaceControls:
        c, o, k = self.controls, self.centre, self.scale
        def w(p):
            return (np.asarray(p) - o) / k
        return FaceControls(
            left=c.left, up=c.up, forward=c.forward, face_size=1.0, face_width=c.face_width / k,
            jaw_pivot=w(c.jaw_pivot), mouth_corners=w(c.mouth_corners), lip_upper=w(c.lip_upper),
            lip_lower=w(c.lip_lower), chin=w(c.chin), eye_centres=w(c.eye_centres), eye_corners=w(c.eye_corners),
            lid_upper=w(c.lid_upper), lid_lower=w(c.lid_lower), cheeks=w(c.cheeks),
        )

    def _muscle_working(self, m: Muscle) -> Muscle:
        from dataclasses import replace

        o, k = self.centre, self.scale
        def pt(p):
            return None if p is None else (np.asarray(p, float) - o) / k
        def ln(x):
            return float(x) / k
        return replace(
            m, origin=pt(m.origin), insertion=pt(m.insertion), center=pt(m.center),
            start_radius=ln(m.start_radius), falloff_radius=ln(m.falloff_radius), zone_length=ln(m.zone_length),
            zone_width=ln(m.zone_width), zone_margin=ln(m.zone_margin), depth=ln(m.depth),
            semi_axes=None if m.semi_axes is None else np.asarray(m.semi_axes, float) / k,
        )

    def _skull_setup(self, skull: Skull | None) -> None:
        n = self.n
        self.has_skull = skull is not None and len(skull.vertices) > 0
        self.stiff = np.ones(n)
        if not self.has_skull:
            return
        sv = (np.asarray(skull.vertices, float) - self.centre) / self.scale
        sf = np.ascontiguousarray(skull.faces, dtype=np.int64)
        sn = vertex_normals(sv, sf)
        self.skull_w = (np.ascontiguousarray(sv), sf)
        src = None if skull.skin_vertex is None else np.asarray(skull.skin_vertex, np.int64)
        self.skull_src = src if src is not None and len(src) == len(sv) and (src < n).all() and (src >= 0).all() else None
        idx = np.flatnonzero(self.region)
        _, j = cKDTree(sv).query(self.v0[idx])
        anchor, normal = sv[j], sn[j]
        depth = np.einsum("ij,ij->i", self.v0[idx] - anchor, normal)
        ok = depth > 1e-4
        # a vertex is bone-backed when its closest skull point faces it and is near (not across the mouth/orbit)
        dist = np.linalg.norm(self.v0[idx] - anchor, axis=1)
        ok &= dist < 0.12
        ok &= depth > 0.6 * dist
        self.skull_idx = idx[ok]
        self.skull_anchor, self.skull_normal, self.skull_depth = anchor[ok], normal[ok], depth[ok]
        ref = np.median(self.skull_depth) if ok.any() else 1.0
        self.stiff[self.skull_idx] = np.clip(ref / self.skull_depth, 0.3, 3.0)

    def _build_system(self, region: NDArray, fs: NDArray) -> None:
        s = self.settings
        v0 = self.v0
        tri = fs[region[fs].any(axis=1)]
        self.tri = tri
        free = np.flatnonzero(region)
        self.free = free
        used = np.unique(tri.ravel())
        self.fixed = np.setdiff1d(used, free)
        e1, e2 = v0[tri[:, 1]] - v0[tri[:, 0]], v0[tri[:, 2]] - v0[tri[:, 0]]
        nt = np.cross(e1, e2)
        area2 = np.linalg.norm(nt, axis=1)
        good = area2 > 1e-14
        tri, e1, e2, nt, area2 = tri[good], e1[good], e2[good], nt[good], area2[good]
        self.tri = tri
        area = 0.5 * area2
        b1 = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
        b2 = np.cross(nt / area2[:, None], b1)
        dm = np.stack([np.stack([np.einsum("ij,ij->i", e1, b1), np.einsum("ij,ij->i", e2, b1)], -1),
                       np.stack([np.einsum("ij,ij->i", e1, b2), np.einsum("ij,ij->i", e2, b2)], -1)], -2)
        dinv = np.linalg.inv(dm)  # (m, 2, 2): F = [e1 e2] @ dinv
        m = len(tri)
        # the solve only ever touches the vertices of these triangles: free (region) and fixed (its rim)
        loc = np.union1d(free, self.fixed)
        self.loc = loc
        pos = np.full(self.n, -1, np.int64)
        pos[loc] = np.arange(len(loc))
        self.loc_free, self.loc_fixed = pos[free], pos[self.fixed]
        tri_loc = pos[tri]
        # one gradient operator per column of F = [e1 e2] @ dinv, so that every component of every
        # column is a contiguous (m, S) array in the solve
        rows = np.repeat(np.arange(m), 3)
        self.gops = []
        for col in range(2):
            vals = np.stack([-(dinv[:, 0, col] + dinv[:, 1, col]), dinv[:, 0, col], dinv[:, 1, col]], axis=1)
            self.gops.append(coo_matrix((vals.ravel(), (rows, tri_loc.ravel())), shape=(m, len(loc))).tocsr())
        k_mem = s.membrane * (1.0 + s.stiffening)
        tri_w = area * k_mem
        self.tri_w = tri_w
        self.tri_loc = tri_loc
        self.incidence = coo_matrix((np.ones(3 * m), (rows, tri_loc.ravel())), shape=(m, len(loc))).tocsr()
        self.incidence_t = self.incidence.T.tocsr()
        vert_area = np.zeros(self.n)
        for k in range(3):
            np.add.at(vert_area, tri[:, k], area / 3)
        lid_w = np.maximum.reduce([w for pair in self.w_lid for w in pair])
        # where the jaw weight blends (0 < w < 1) the skin is stretched or bunched between the moving
        # mandible and the still skull: loosen the attachment there so the membrane spreads the strain
        blend = 1.0 - 0.99 * np.sqrt(np.clip(4.0 * self.w_jaw * (1.0 - self.w_jaw), 0.0, 1.0))
        self.c_att = vert_area * (s.attachment * self.stiff * blend + s.lid * lid_w)
        self.c_mus = vert_area * s.muscle * np.minimum(self.support, 1.0)
        self.c_th = np.zeros(self.n)
        if self.has_skull:
            self.c_th[self.skull_idx] = vert_area[self.skull_idx] * s.thickness
        gtw = [(g.T @ diags(tri_w)).tocsr() for g in self.gops]
        kmat = (gtw[0] @ self.gops[0] + gtw[1] @ self.gops[1]).tocsr()
        diag = (self.c_att + self.c_mus + self.c_th)[loc]
        # a free vertex that no usable triangle touches (unreferenced, or only in degenerate
        # triangles) has no stiffness at all: pin it to its target so the system stays regular
        lonely = diag + np.asarray(abs(kmat).sum(axis=1)).ravel() <= 0.0
        self.c_pin = np.zeros(self.n)
        if lonely.any():
            self.c_pin[loc[lonely]] = float(np.median(diag[diag > 0])) if np.any(diag > 0) else 1.0
        kmat = kmat + diags(diag + self.c_pin[loc])
        lf, lx = self.loc_free, self.loc_fixed
        kff = kmat[lf][:, lf]
        self.kfx = kmat[lf][:, lx].tocsr()
        self.gtw = sparse_hstack([g[lf] for g in gtw]).tocsr()  # (free, 2m): both columns' rows stacked
        self.gstack = sparse_vstack(self.gops).tocsr()  # (2m, local): both columns of F in one product
        self.matrix = kff  # (free, free) CSR: the system every iteration solves
        self.factor = _Cholesky(kff)
        # fold repair: every skin triangle within the solved vertices, their incidence and edge adjacency
        ext = pos[fs[np.all(pos[fs] >= 0, axis=1)]]
        self.ext = ext
        self.loc_is_free = np.zeros(len(loc), bool)
        self.loc_is_free[lf] = True
        self.patches = FoldPatches(v0[loc], ext, np.ones(len(ext), bool), self.loc_is_free)
        self.adj = self.patches.adj
        self.adj_deg = np.maximum(np.asarray(self.adj.sum(axis=1)).ravel(), 1.0)
        self.skull_loc = np.searchsorted(loc, self.skull_idx) if self.has_skull else np.zeros(0, np.int64)
        self._guard_setup()

    def _guard_setup(self) -> None:
        """The skull guard: the skull in two rigid pieces, and the skin points each piece guards.

        The mandible is the part of the skull whose skin moves with the jaw (jaw
        weight of the skin point it lies under at least one half); the cranium is
        the rest; triangles joining the two are dropped (the gap between the
        jaws). Each piece guards the free skin points on its front side at rest
        (positive signed distance): none may end behind one of its faces.
        """
        self.guard_pieces = []
        self.skull_pieces = []  # (moves with the jaw, faces (t, 3), rim (t,) bool), skull file indices
        self.skull_mandible = np.zeros(0, bool)
        if not self.has_skull:
            return
        import igl

        sv, sf = self.skull_w
        _, src = cKDTree(self.v0).query(sv) if self.skull_src is None else (None, self.skull_src)
        mandible = self.w_jaw[src] >= 0.5
        self.skull_mandible = mandible
        lf = self.loc_free
        rest = self.v0[self.loc[lf]]
        for jaw, keep in ((False, ~mandible[sf].any(axis=1)), (True, mandible[sf].all(axis=1))):
            faces = sf[keep]
            if len(faces) == 0:
                continue
            rim_v = np.zeros(len(sv), bool)
            bf = igl.boundary_facets(faces)
            rim_v[np.asarray(bf[0] if isinstance(bf, tuple) else bf).ravel()] = True
            rim = rim_v[faces].any(axis=1)
            self.skull_pieces.append((jaw, faces, rim))
            cp = ClosestPoints(sv, faces)
            sd, _c, _face, _n = cp.signed(rest)
            ok = sd > 0  # on the piece's front side (over its footprint or beyond its rim)
            clear = self.settings.skull_clearance * sd[ok]
            # a point that moved (relative to the piece) less than reach cannot have come within its clearance
            self.guard_pieces.append((jaw, cp, rim, lf[ok], clear, sd[ok] - clear))

    def _follower_setup(self, f_all: NDArray) -> None:
        """Fold patches of the follower parts (their triangles and the ring around them), file space."""
        self.follower_patches = None
        fol = self.parts.follow >= 0
        if not fol.any():
            return
        touch = fol[f_all].any(axis=1)
        near = np.zeros(self.n, bool)
        near[f_all[touch].ravel()] = True
        ring = near[f_all].any(axis=1)
        sub_v = np.unique(f_all[ring])
        lut = np.full(self.n, -1, np.int64)
        lut[sub_v] = np.arange(len(sub_v))
        self.follower_sub = sub_v
        self.follower_patches = FoldPatches(self.v0[sub_v] * self.scale + self.centre, lut[f_all[ring]],
                                             touch[ring], fol[sub_v], unit=self.scale)

    def _untangle(self, x: NDArray) -> tuple[NDArray, NDArray[np.int64], NDArray[np.int64]]:
        """Reduce folded triangles by relaxing the displacement around them.

        ``x`` (3, nl, S): solved positions of the local vertices. Where the solve left
        triangles folded over (muscle and control targets bunching the skin past what
        the membrane resolved, mostly at the mouth corners, inside the lips and at the
        lid margins), the displacement of the free vertices around them is relaxed
        toward its neighbours' mean, over a patch that grows round after round. Each
        shape keeps the state with the fewest folds (never more than the solve left).
        The work runs on the sub-mesh the patches can reach. Returns the repaired
        positions and, per shape, how many vertices were relaxed and how many
        triangles stay folded.
        """
        rounds = self.settings.untangle_rounds
        relaxed = np.zeros(x.shape[2], np.int64)
        bad = self.patches.folded(x) & self.patches.counted[:, None]
        best_count = bad.sum(axis=0)
        todo = np.flatnonzero(best_count)
        if len(todo) == 0 or rounds <= 0:
            return x, relaxed, best_count
        growth = [1 + r // 2 for r in range(rounds)]  # rings added per round: the patch grows

        def grow(mask, rings):
            out = np.zeros(len(mask), bool)
            out[self.patches.rings(np.flatnonzero(mask), rings)] = True
            return out

        zone = np.zeros(len(self.loc), bool)
        zone[self.ext[bad[:, todo].any(axis=1)].ravel()] = True
        zone = grow(zone, sum(growth))  # every vertex a patch may reach
        near = grow(zone, 2)  # their triangles, and the triangles around those (for the ring normals)
        tri3 = np.flatnonzero(near[self.ext].any(axis=1))
        sub_v = np.unique(self.ext[tri3])
        lut = np.full(len(self.loc), -1, np.int64)
        lut[sub_v] = np.arange(len(sub_v))
        sub_t = lut[self.ext[tri3]]
        counted = grow(zone, 1)[self.ext[tri3]].any(axis=1)  # the triangles whose flag can change
        inc = coo_matrix((np.ones(3 * len(tri3)), (np.repeat(np.arange(len(tri3)), 3), sub_t.ravel())),
                         shape=(len(tri3), len(sub_v))).tocsr()
        inc_t = inc.T.tocsr()
        keep = self.patches.counted[tri3] & counted
        sadj = self.adj[sub_v][:, sub_v].tocsr()
        sdeg = self.adj_deg[sub_v][:, None]
        movable = (zone & self.loc_is_free)[sub_v]
        rest = self.v0[self.loc[sub_v]].T[:, :, None]

        def folds(xx):
            return folded_over(xx, sub_t, inc, inc_t) & keep[:, None]

        cur = x[:, sub_v][:, :, todo]
        folded = folds(cur)
        outside = best_count[todo] - folded.sum(axis=0)  # folds no patch can reach stay as they are
        mark = np.zeros((len(sub_v), len(todo)), bool)
        for rnd in range(rounds):
            mark |= (inc_t @ folded.astype(np.float64)) > 0
            for _ in range(growth[rnd]):
                mark |= (sadj @ mark.astype(np.float64)) > 0
            mark &= movable[:, None]
            # vertex-major (ns, 3, T), so that one product per sweep relaxes all three components
            d = (cur - rest).transpose(1, 0, 2).copy()
            flat = d.reshape(len(sub_v), -1)
            # only the rows some shape marked change: relax those (their neighbours are read in full)
            rows = np.flatnonzero(mark.any(axis=1))
            radj, rdeg, rmark = sadj[rows], sdeg[rows][:, :, None], mark[rows][:, None, :]
            for _ in range(self.settings.untangle_smoothing):
                mean = (radj @ flat).reshape(len(rows), 3, -1)
                now = d[rows]
                d[rows] = np.where(rmark, 0.5 * now + 0.5 * mean / rdeg, now)
            cur = rest + d.transpose(1, 0, 2)
            folded = folds(cur)
            count = folded.sum(axis=0) + outside
            relaxed[todo] = mark.sum(axis=0)
            better = count < best_count[todo]
            for j in np.flatnonzero(better):
                x[:, sub_v, todo[j]] = cur[:, :, j]
            best_count[todo[better]] = count[better]
            log.debug("untangle round %d: folded %s", rnd, count)
            going = count > 0  # shapes without folds are done
            if not going.any():
                break
            todo, cur, folded, mark, outside = (todo[going], cur[:, :, going], folded[:, going], mark[:, going],
                                                outside[going])
        return x, relaxed, best_count

    # ------------------------------------------------------------------ solve

    def _bone_targets(self, r: Recipe) -> NDArray:
        """(nl, 3) rest positions of the local vertices moved by the jaw and eyelid controls (working frame)."""
        cw, loc = self.cw, self.loc
        v0 = self.v0[loc]
        out = v0.copy()
        wj = self.w_jaw[loc]
        jaw_idx = np.flatnonzero(wj > 0)
        if len(jaw_idx) and _moves_jaw(r):
            out[jaw_idx] = move_with_jaw(v0[jaw_idx], cw, r, wj[jaw_idx])
        for i in range(2):
            wu, wl = self.w_lid[i]
            up_angle = r.eyelid_upper[i] * self.close_angle[i] * (1.0 if r.eyelid_upper[i] > 0 else 0.35)
            lo_angle = -r.eyelid_lower[i] * self.close_angle[i] * 0.4
            pitch = np.radians(r.eye_pitch[i])
            yaw = np.radians(r.eye_yaw[i])
            for w, ang in ((wu[loc], up_angle - 0.5 * pitch), (wl[loc], lo_angle - 0.35 * pitch)):
                idx = np.flatnonzero(w > 0)
                if len(idx) == 0 or (ang == 0 and yaw == 0):
                    continue
                p = rotate_about(out[idx], cw.eye_centres[i], cw.left, ang * w[idx])
                if yaw:
                    p = rotate_about(p, cw.eye_centres[i], cw.up, 0.15 * yaw * w[idx])
                out[idx] = p
        return out

    def field(self, token: str) -> ActuatorField | None:
        """The actuator field of a token (working frame), or None when the rig lacks its muscle."""
        if token in self.fields:
            return self.fields[token]
        skin = self.parts.skin
        if token.startswith("pseudo:"):
            if self.cw is None:
                return None
            idx, w, d = pseudo_field(token, self.v0, self.normals, self.cw, self.lips)
        else:
            name, mode, sector = parse_token(token)
            if name not in self._wm:
                return None
            fld = muscle_field(self._wm[name], self.v0, self.normals, mode=mode, sector=sector, tree=self._tree,
                               graph=self.graph, token=token)
            idx, w, d = fld.index, fld.weight, fld.displacement * self.gains.get(name, 1.0)
        keep = skin[idx]
        if hasattr(self, "region"):
            keep &= self.region[idx]
        self.fields[token] = ActuatorField(token, idx[keep], w[keep], d[keep])
        return self.fields[token]

    def _muscle_offsets(self, r: Recipe) -> NDArray:
        d = np.zeros((self.n, 3))
        for tok, a in r.activation_dict().items():
            fld = self.field(tok)
            if fld is None or a == 0:
                continue
            d[fld.index] += a * fld.displacement
        return d

    def missing_tokens(self, recipes) -> list[str]:
        """Actuator tokens the recipes use that this model has no field for."""
        used = {t for r in recipes for t in r.muscles}
        return sorted(t for t in used if self.field(t) is None)

    def solve(self, recipes, chunk: int = 8, workers: int | None = None) -> list[NDArray[np.float64]]:
        """Solve recipes; returns per recipe the (n, 3) file-space displacement of every head vertex.

        A recipe whose ``corrective_of`` names another recipe of the list is solved
        together with it and returned as the difference from it alone (so the two
        shapes at weight 1 give the combined solve); its fold counts in the report
        are those of the combined state.

        Recipes are solved in batches of ``chunk`` (one multi-right-hand-side
        solve per iteration); batches run on ``workers`` threads (default: the
        machine's cores, at most 4, or ``USD_AUTORIG_THREADS``: :mod:`usd_autorig.threads`). Every batch is independent, so the result
        does not depend on the number of workers. (Forked processes were tried:
        on two cores the memory-bound solve gained 1.33x, no more than threads,
        and a fork inside a process with other threads can deadlock.)
        """
        recipes = list(recipes)
        position = {r.name: k for k, r in enumerate(recipes)}
        jobs, bases = [], []
        for r in recipes:  # a corrective is solved on top of its base; its shape is the difference
            b = position.get(r.corrective_of) if r.corrective_of else None
            if r.corrective_of and b is None:
                log.warning("%s corrects %s, which is not among the shapes solved: it is solved alone",
                            r.name, r.corrective_of)
            if b is not None and recipes[b].corrective_of:
                b = None  # one level only: a corrective of a corrective is solved alone
            jobs.append(recipes[b].plus(r, r.name) if b is not None else r)
            bases.append(b)
        for r in jobs:  # evaluate every field first: the batches only read them
            for tok in r.muscles:
                self.field(tok)
        batches = [jobs[start : start + chunk] for start in range(0, len(jobs), chunk)]
        workers = solver_threads() if workers is None else max(int(workers), 1)
        workers = min(workers, len(batches))
        if workers == 1:
            done = [self._solve_batch(b) for b in batches]
        else:
            with ThreadPoolExecutor(workers) as pool:
                done = list(pool.map(self._solve_batch, batches))
        out = []
        for shapes, stats in done:
            out.extend(shapes)
            for name, (relaxed, settled, folded, guarded) in stats.items():
                self.relaxed[name], self.settled[name] = relaxed, settled
                self.folded[name], self.guarded[name] = folded, guarded
        return [d - out[b] if b is not None else d for d, b in zip(out, bases)]

    def _solve_batch(self, recipes) -> tuple[list[NDArray], dict]:
        """Solve one batch: per recipe the (n, 3) file-space displacement, and per name the
        (relaxed, settled, folded, guarded) counts of its repairs."""
        s = self.settings
        v0, loc, lf, lx = self.v0, self.loc, self.loc_free, self.loc_fixed
        nb = len(recipes)
        nf = len(lf)
        # every array of the loop is component-major, (3, vertices, shapes): contiguous per component
        bones = np.stack([self._bone_targets(r).T for r in recipes], -1)  # (3, nl, S)
        offs = np.stack([self._muscle_offsets(r)[loc].T for r in recipes], -1)
        c_pt = (self.c_att + self.c_mus + self.c_pin)[loc]
        c_mus = self.c_mus[loc]
        pt_rhs = c_pt[:, None] * bones + c_mus[:, None] * offs  # (3, nl, S)
        x = bones + offs
        # the rim (fixed) vertices stay at their targets: their pull on the free ones is the same every iteration
        rhs_fixed = np.stack([pt_rhs[k][lf] - self.kfx @ x[k][lx] for k in range(3)])  # (3, nf, S)
        # thickness planes move with their vertex's control transform (anchor displacement ~ bone displacement)
        if self.has_skull:
            si_full = self.skull_idx
            si = self.skull_loc
            anchor = self.skull_anchor.T[:, :, None] + (bones[:, si] - v0[si_full].T[:, :, None])  # (3, k, S)
            nrm = self.skull_normal.T[:, :, None]  # (3, k, 1)
            depth = self.skull_depth[:, None]
            c_th = self.c_th[si_full][:, None]
            # rows of the free block that carry a thickness term
            free_pos = np.full(len(loc), -1, np.int64)
            free_pos[lf] = np.arange(nf)
            si_free = free_pos[si]
        k1 = s.membrane
        k2 = s.membrane * s.stiffening
        lo, hi = 1.0 - s.strain_limit, 1.0 + s.strain_limit
        gstack = self.gstack
        m = gstack.shape[0] // 2
        inc, inc_t = self.incidence, self.incidence_t
        active = np.arange(nb)
        prev = x[:, lf]  # the free positions before each iteration (its change decides when a shape stops)
        for it in range(max(s.iterations, 1)):
            na = len(active)
            xa = x[:, :, active] if na < nb else x
            # local step: membrane projections (rotation blended with the strain-limited stretch)
            fab = [gstack @ xa[k] for k in range(3)]  # columns 0 and 1 of F, per component (2m, na)
            fa = [c[:m] for c in fab]
            fb = [c[m:] for c in fab]
            ax, ay, az = fa
            bx, by, bz = fb
            ncur = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
            # orientation reference: the deformed surface's normal around each triangle (its neighbours')
            nref = tuple(inc @ (inc_t @ c) - 3.0 * c for c in ncur)
            pa, pb = _membrane_projection(fa, fb, k1, k2, lo, hi, nref, ncur)
            rhs = rhs_fixed[:, :, active] if na < nb else rhs_fixed.copy()
            for k in range(3):
                rhs[k] += self.gtw @ np.concatenate([pa[k], pb[k]])
            if self.has_skull:
                xs = xa[:, si]
                d = np.einsum("jis,jis->is", xs - anchor[:, :, active], nrm)
                rhs[:, si_free] += c_th * (xs - (d - depth)[None] * nrm)
            sol = self.factor.solve(rhs.transpose(1, 0, 2).reshape(nf, 3 * na))
            sol = sol.reshape(nf, 3, na).transpose(1, 0, 2)
            change = np.abs(sol - (prev[:, :, active] if na < nb else prev)).max(axis=(0, 1))
            if na < nb:
                x[np.ix_(np.arange(3), lf, active)] = sol
                prev[:, :, active] = sol
            else:
                x[:, lf] = sol
                prev = sol
            log.debug("iteration %d: largest change %s", it, np.round(change, 5))
            active = active[change > s.tolerance]
            if len(active) == 0:
                break
        x, relaxed, _ = self._untangle(x)
        x, guarded = self._guard(x, bones, recipes)
        x, settled, folded = self.patches.settle(
            x, finish=lambda xx, j, changed: self._guard(xx, bones[:, :, j : j + 1], recipes[j : j + 1], changed)[0])
        results, stats = [], {}
        free_full = loc[lf]
        for k, r in enumerate(recipes):
            disp = np.zeros((self.n, 3))
            disp[free_full] = (x[:, lf, k].T - v0[free_full]) * self.scale
            disp, fol_moved, fol_left = self._settle_followers(self._parts(disp, r))
            results.append(disp)
            stats[r.name] = (int(relaxed[k]), int(settled[k] + fol_moved), int(folded[k] + fol_left), int(guarded[k]))
        return results, stats

    def _guard(self, x: NDArray, bones: NDArray, recipes, only: NDArray | None = None) -> tuple[NDArray, NDArray[np.int64]]:
        """Keep the skin outside the skull: ``x``, ``bones`` (3, nl, S) local positions and control targets.

        The skull is rigid in two pieces (:meth:`_guard_setup`): the cranium stays,
        the mandible moves with each recipe's jaw rotation and shift. A guarded
        point inside a piece, or closer to it than ``skull_clearance`` of its rest
        distance, is moved to the closest point of the piece plus that clearance
        along the piece's normal (signed distance with pseudonormals, in the
        piece's own frame). Only points that moved farther relative to a piece
        than their rest clearance allows are queried. Bone-backed points also keep
        that fraction of their depth along their anchor's normal (the anchors move
        with their point's controls). Returns the positions and, per shape, how
        many points were moved. ``only`` (nl,) bool, optional: consider only these
        points (the others are known to be clear).
        """
        if not self.has_skull:
            return x, np.zeros(x.shape[2], np.int64)
        v0, loc, clear = self.v0, self.loc, self.settings.skull_clearance
        si = self.skull_loc
        b_anchor, b_normal, b_depth = self.skull_anchor, self.skull_normal, self.skull_depth
        if only is not None:
            keep = only[si]
            si, b_anchor, b_normal, b_depth = si[keep], b_anchor[keep], b_normal[keep], b_depth[keep]
        anchor = b_anchor.T[:, :, None] + (bones[:, si] - v0[loc[si]].T[:, :, None])
        nrm = b_normal.T[:, :, None]
        d = np.einsum("jis,jis->is", x[:, si] - anchor, nrm)
        lift = np.maximum(clear * b_depth[:, None] - d, 0.0)
        before = x.copy()
        x[:, si] += lift[None] * nrm
        cw = self.cw
        for jaw, cp, rim, g, g_clear, reach in self.guard_pieces:
            if only is not None:
                keep = only[g]
                g, g_clear, reach = g[keep], g_clear[keep], reach[keep]
            rest = self.patches.rest[g]
            for j, r in enumerate(recipes):
                pts = x[:, g, j].T
                moves = jaw and _moves_jaw(r)
                if moves:  # into the mandible's rest frame
                    pts = move_with_jaw(pts, cw, r, inverse=True)
                k = np.flatnonzero(np.linalg.norm(pts - rest, axis=1) > reach)
                if len(k) == 0:
                    continue
                sd, closest, face, normal = cp.signed(pts[k])
                hit = (sd < g_clear[k]) & ~rim[face]
                if not hit.any():
                    continue
                k = k[hit]
                out = closest[hit] + g_clear[k, None] * normal[hit]
                if moves:  # back to the moved mandible
                    out = move_with_jaw(out, cw, r)
                x[:, g[k], j] = out.T
        # every push, spread with a fall-off over the rings around the pushed points so that the skin
        # lifts off the bone as a smooth bump instead of a kink (pushes point out of the skull, and a
        # neighbour takes the largest of its neighbours' mean pushes, so none is pushed in)
        push = x - before
        hold = np.abs(push).sum(axis=0) > 0  # (nl, S)
        rings = self.settings.skull_spread
        for j in np.flatnonzero(hold.any(axis=0)):
            spread = push[:, :, j].T.copy()
            # the spread reaches ``rings`` rings around the pushed points: only those rows can change
            near = self.patches.rings(np.flatnonzero(hold[:, j]), rings)
            near_adj, near_deg, near_free = self.adj[near], self.adj_deg[near, None], ~hold[near, j]
            for _ring in range(rings):
                mean = (near_adj @ spread) / near_deg
                cur = spread[near]
                take = near_free & (np.einsum("ij,ij->i", mean, mean) > np.einsum("ij,ij->i", cur, cur))
                spread[near[take]] = mean[take]
            spread[~self.loc_is_free] = 0.0
            x[:, :, j] = before[:, :, j] + spread.T
        moved = np.abs(x - before).sum(axis=0) > 0
        return x, moved.sum(axis=0)

    def _settle_followers(self, disp: NDArray) -> tuple[NDArray, int, int]:
        """Settle folds of the follower parts of one shape's (n, 3) file-space displacement.

        Returns the displacement, the vertices moved and the follower folds left.
        """
        fp = self.follower_patches
        if fp is None:
            return disp, 0, 0
        sub = self.follower_sub
        x = (fp.rest + disp[sub]).T[:, :, None]
        if fp.count(x)[0] == 0:
            return disp, 0, 0
        x, moved, left = fp.settle(x)
        disp[sub] = x[:, :, 0].T - fp.rest
        return disp, int(moved[0]), int(left[0])

    def _parts(self, disp: NDArray, r: Recipe) -> NDArray:
        """Move eyeballs, lower teeth and follower parts (file space)."""
        c = self.controls
        p = self.parts
        if c is None:
            return disp
        v = self.v0 * self.scale + self.centre
        for i in range(2):
            idx = np.flatnonzero(p.eyes[i])
            if len(idx) and (r.eye_yaw[i] or r.eye_pitch[i]):
                q = rotate_about(v[idx], c.eye_centres[i], c.up, np.full(len(idx), np.radians(r.eye_yaw[i])))
                q = rotate_about(q, c.eye_centres[i], c.left, np.full(len(idx), -np.radians(r.eye_pitch[i])))
                disp[idx] = q - v[idx]
        idx = np.flatnonzero(p.jaw_rigid)
        if len(idx) and _moves_jaw(r):
            disp[idx] = move_with_jaw(v[idx], c, r) - v[idx]
        fol = np.flatnonzero(p.follow >= 0)
        if len(fol):
            disp[fol] = np.einsum("kc,kcj->kj", p.follow_weights[fol], disp[p.follow_corners[fol]])
        return disp

    def report(self) -> SimulationReport:
        has_eyes = bool(self.parts.eyes[0].any() and self.parts.eyes[1].any())
        return SimulationReport(
            lips_separate=bool(self.lips is not None and self.lips.separate),
            eyes_separate=tuple(bool(x is not None and x.separate) for x in self.lids),
            has_eyeballs=has_eyes,
            parts=self.parts.descriptions,
            region_vertices=int(self.region.sum()),
            region_triangles=int(len(self.tri)),
            factor_seconds=self.factor_seconds,
            relaxed=dict(self.relaxed),
            folded=dict(self.folded),
            settled=dict(self.settled),
            guarded=dict(self.guarded),
        )


def build_model(
    vertices: NDArray,
    faces: NDArray,
    muscles,
    skull: Skull | None,
    controls: FaceControls,
    tokens=None,
    settings: SolverSettings | None = None,
    gains: dict | None = None,
) -> SkinModel:
    """Build and factor the skin model of a head.

    Parameters
    ----------
    vertices : (n, 3) float
        Head vertices, file space (``Head.vertices``).
    faces : (m, 3) int
        Triangles (``Head.faces``); several parts and open boundaries are fine.
    muscles : iterable of Muscle
        File space.
    skull : Skull or None
        Fitted skull (file space); without one the attachment is uniform and
        there is no non-penetration constraint.
    controls : FaceControls or None
        Jaw, eye and mouth points (file space); None for a bare surface
        (muscles only: no jaw, lids, parts or pseudo-actuators).
    tokens : iterable of str, optional
        Actuator tokens to prepare fields for (default: every muscle plus
        every pseudo-actuator); recipes using other tokens have to rebuild.
    settings : SolverSettings, optional
    gains : dict[str, float], optional
        Contraction gain per muscle name (default: the calibrated gains shipped
        with the expression library, :func:`usd_autorig.expressions.recipes.muscle_gains`;
        pass ``{}`` for none).
    """
    from usd_autorig.expressions.recipes import muscle_gains

    muscles = list(muscles or ())
    if tokens is None:
        tokens = [m.name for m in muscles] + list(PSEUDO_ACTUATORS)
    gains = muscle_gains() if gains is None else gains
    return SkinModel(vertices, faces, muscles, skull, controls, settings or SolverSettings(), tokens, gains)


def simulate_expressions(
    vertices: NDArray,
    faces: NDArray,
    muscles,
    skull: Skull | None,
    controls: FaceControls,
    recipes,
    settings: SolverSettings | None = None,
    gains: dict | None = None,
) -> tuple[dict[str, NDArray[np.float64]], SimulationReport]:
    """Solve every recipe on a head.

    Parameters
    ----------
    vertices, faces : (n, 3) float, (m, 3) int
        ``Head.vertices`` / ``Head.faces`` (file space).
    muscles : iterable of Muscle
    skull : Skull or None
    controls : FaceControls
    recipes : iterable of Recipe
    settings : SolverSettings, optional
    gains : dict[str, float], optional
        Contraction gain per muscle (default: the shipped calibrated gains).

    Returns
    -------
    shapes : dict[str, (n, 3) float64]
        Per recipe name, the file-space displacement of every head vertex.
    report : SimulationReport
        Lips/eyes analysis, parts, timings, per-shape support and notes
        (shapes whose actuators the rig lacks are flagged ``approximated``).
    """
    recipes = list(recipes)
    muscles = list(muscles or ())
    tokens = sorted({t for r in recipes for t in r.muscles} | {m.name for m in muscles})
    model = build_model(vertices, faces, muscles, skull, controls, tokens, settings, gains)
    t0 = time.perf_counter()
    fields = model.solve(recipes)
    solve_s = time.perf_counter() - t0
    rep = model.report()
    support, notes = {}, {}
    has_eyes = rep.has_eyeballs
    for r in recipes:
        sup, note = r.support, r.note
        miss = [t for t in r.muscles if model.field(t) is None]
        if r.extra.get("needs") == "eyes" and has_eyes:
            sup, note = "full", ""
        if miss:
            sup = "approximated" if sup == "full" else sup
            note = (note + "; " if note else "") + "the rig lacks " + ", ".join(miss)
        support[r.name], notes[r.name] = sup, note
    shapes = {r.name: f for r, f in zip(recipes, fields)}
    from dataclasses import replace

    rep = replace(rep, solve_seconds=solve_s, support=support, notes=notes)
    return shapes, rep
