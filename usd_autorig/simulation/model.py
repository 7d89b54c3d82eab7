"""
model.py
--------

Muscle-driven deformation: a quasi-static multi-layer skin model solved by
projective-dynamics local/global iterations with one sparse factorisation.

Layers (``docs/expressions.md``, the model), each in its own module:

* **skin** (:mod:`~usd_autorig.simulation.membrane`) — a co-rotational membrane per
  triangle with a biphasic strain limit: a soft as-rigid-as-possible term everywhere
  plus a stiff term that only acts once a principal stretch leaves ``[1 - c, 1 + c]``
  (the J-shaped stress-strain curve of skin);
* **muscles** (:mod:`~usd_autorig.simulation.fields`) — each actuator's Waters field
  (:mod:`usd_autorig.expressions.actuators`) is a soft positional target on the skin it reaches;
* **skull** (:mod:`~usd_autorig.simulation.bones`, :mod:`~usd_autorig.simulation.guard`) —
  attachment springs to the (jaw- or lid-moved) rest position, stiffer where the tissue is
  thin (k ∝ 1/depth), a thickness-preservation constraint along the skull normal and a hard
  non-penetration guard;
* **controls** — jaw and eyelids move the attachment targets with smooth
  weights (:mod:`usd_autorig.expressions.controls`); eyeballs and lower teeth follow
  rigidly; other parts follow the nearest skin (:mod:`~usd_autorig.simulation.face_parts`).

Every constraint's weight is fixed when the model is built, so the global
matrix is factored once (:mod:`~usd_autorig.simulation.system`) and every shape and
iteration costs only triangular solves; folds the iterations leave are repaired after
(:mod:`~usd_autorig.simulation.repair`). The solve runs on the face region (vertices an
actuator or control reaches, plus a margin, :mod:`~usd_autorig.simulation.region`) in a
working frame centred on the face and scaled by the face size
(:mod:`~usd_autorig.simulation.frame`); everything else stays still.
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.expressions.actuators import ON_DEMAND, PSEUDO_ACTUATORS, ActuatorField, parse_token
from usd_autorig.expressions.controls import FaceControls
from usd_autorig.expressions.recipes import muscle_gains
from usd_autorig.geometry.folds import FoldTest
from usd_autorig.geometry.surface import edge_lengths, vertex_normals
from usd_autorig.muscles.model import Skull
from usd_autorig.simulation.bones import BoneTargets, SkullBacking
from usd_autorig.simulation.face_parts import FaceParts, head_parts
from usd_autorig.simulation.fields import ActuatorFields
from usd_autorig.simulation.frame import WorkingFrame
from usd_autorig.simulation.guard import SkullGuard
from usd_autorig.simulation.membrane import Membrane
from usd_autorig.simulation.region import LocalVertices, face_region
from usd_autorig.simulation.repair import FoldRepair
from usd_autorig.simulation.settings import SimulationReport, SolverSettings
from usd_autorig.simulation.system import FactoredSystem
from usd_autorig.threads import solver_threads

__all__ = [
    "SolverSettings",
    "SkinModel",
    "SimulationReport",
    "build_model",
    "simulate_expressions",
]

log = logging.getLogger(__name__)


class SkinModel:
    """The factored skin model of one head for a fixed set of actuators.

    Build it with :func:`build_model`; call :meth:`solve` with recipes. Arrays over the head's
    vertices are (n,); the solve's arrays are over its local vertices (``local``) in the working
    frame (``frame``).

    Attributes
    ----------
    settings : SolverSettings
    controls : FaceControls or None
        File space; None for a bare surface.
    n : int
        Head vertices.
    frame : WorkingFrame
    rest : (n, 3) float64
        Rest positions, working frame.
    parts : FaceParts
        Lips, lids, eyeballs, jaw-rigid parts and followers.
    bones : BoneTargets
        Jaw and eyelid weights and targets.
    actuators : ActuatorFields
        The actuator fields (working frame).
    local : LocalVertices
        The solved region and its rim.
    backing : SkullBacking
        The bone-backed skin.
    system : FactoredSystem
        The membrane and the factored global system; its ``iterate`` solves a batch.
    repair : FoldRepair
    guard : SkullGuard
    relaxed, settled, folded, guarded : dict[str, int]
        Per solved shape: vertices the fold repair relaxed, vertices moved by a rigid patch,
        triangles still folded after the repair, skin points the skull guard moved.
    folded_faces : dict[str, (k,) int64]
        Per solved shape, the triangles (indices into the head's faces) its final displacement
        folds over (:class:`usd_autorig.geometry.folds.FoldTest` on every triangle of the head,
        skin and parts, in file space); ``folded`` counts them.
    factor_seconds : float
        Seconds to build and factor the model.
    """

    def __init__(self, vertices, faces, muscles, skull, controls, settings, tokens, gains=None):
        t0 = time.perf_counter()
        self.settings = s = settings
        self.controls = c = controls
        v_file = np.asarray(vertices, dtype=np.float64)
        f_all = np.asarray(faces, dtype=np.int64)
        self.n = len(v_file)
        self.frame = frame = WorkingFrame.of(v_file, c)
        self.rest = v0 = frame.points(v_file)
        parts = head_parts(v_file, f_all, c)
        skin = parts.skin
        fs = f_all[skin[f_all].all(axis=1)]
        graph = edge_lengths(v0, fs)
        cw = frame.controls(c) if c is not None else None
        self.parts = FaceParts.build(parts, v0, f_all, fs, graph, frame, c, cw)
        self.bones = BoneTargets.build(v0, fs, cw, self.parts.lips, self.parts.lids, skin)
        working = {m.name: frame.muscle(m) for m in (muscles or ())}
        self.actuators = fields = ActuatorFields(v0, vertex_normals(v0, fs), graph, skin, cw, self.parts.lips,
                                                 working, dict(gains or {}))
        # the matrix uses the fields of whole muscles and pseudo-actuators; qualified tokens
        # (modes, sectors) reach a subset of their muscle's skin and are evaluated on demand, and so
        # are the lip turns and the brow lowerers (cut to the region the others make, as calibration
        # fitted them), so a
        # library that uses them leaves every other shape as it was
        base = ({parse_token(t)[0] for t in tokens if t not in ON_DEMAND} | set(working)
                | (set(PSEUDO_ACTUATORS) if cw is not None else set()))
        for tok in sorted(base):
            fields.field(tok)
        support = fields.support()
        # region: everything an actuator or control reaches, grown by a margin along the surface
        # (wider around the brow muscles: the forehead, glabella and temples follow the brows)
        region = face_region(support, self.bones.jaw, self.bones.lids, skin, graph, s.margin,
                             fields.brow_support(), s.brow_margin)
        fields.restrict(region)
        touching = fs[region[fs].any(axis=1)]
        self.local = LocalVertices.around(region, touching)
        self.backing = SkullBacking.build(skull, frame, v0, self.local)
        membrane = Membrane.build(v0, touching, self.local, s)
        self.system = FactoredSystem.build(membrane, self.local, self.bones, self.backing, support, s,
                                           fields.brow_support(depressors=False))
        self.repair = FoldRepair.build(v0, fs, self.local, s, self._lip_sides(cw), self.bones.margin_vertices)
        self.guard = SkullGuard.build(self.backing, self.bones, self.repair, s)
        self.fold_test = FoldTest(v_file, f_all)
        self.relaxed: dict[str, int] = {}
        self.folded: dict[str, int] = {}
        self.settled: dict[str, int] = {}
        self.guarded: dict[str, int] = {}
        self.folded_faces: dict[str, NDArray[np.int64]] = {}
        self.factor_seconds = time.perf_counter() - t0
        log.debug("skin model: %d region vertices, %d triangles, %.2fs", int(region.sum()),
                  len(membrane.triangles), self.factor_seconds)

    def _lip_sides(self, cw) -> NDArray[np.int64] | None:
        """(n,) int64 where the lips are separate surfaces: 1 on the lower lip's side (label at least
        one half), 0 on the upper's, -1 deeper than 0.1 face sizes behind the mouth (the mouth's
        inside, which joins the two); None otherwise."""
        lips = self.parts.lips
        if cw is None or lips is None or not lips.separate:
            return None
        side = (lips.lower >= 0.5).astype(np.int64)
        side[(self.rest - cw.mouth_centre) @ cw.forward < -0.1] = -1
        return side

    def field(self, token: str) -> ActuatorField | None:
        """The actuator field of a token (working frame), or None when the rig lacks its muscle."""
        return self.actuators.field(token)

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
        machine's cores, at most 4, or ``USD_AUTORIG_THREADS``: :mod:`usd_autorig.threads`).
        Every batch is independent, so the result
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
            for name, (relaxed, settled, folds, guarded) in stats.items():
                self.relaxed[name], self.settled[name] = relaxed, settled
                self.folded[name], self.guarded[name] = len(folds), guarded
                self.folded_faces[name] = folds
        return [d - out[b] if b is not None else d for d, b in zip(out, bases)]

    def _solve_batch(self, recipes) -> tuple[list[NDArray], dict]:
        """Solve one batch: per recipe the (n, 3) file-space displacement, and per name the
        (relaxed, settled, guarded) counts of its repairs and, third, the triangles it leaves folded
        over ((k,) int64, by the fold test on the whole head)."""
        local, free = self.local.vertices, self.local.free
        # every array of the solve is component-major, (3, vertices, shapes): contiguous per component
        bones = np.stack([self.bones.targets(r, local).T for r in recipes], -1)  # (3, nl, S)
        offs = np.stack([self.actuators.offsets(r)[local].T for r in recipes], -1)
        x = self.system.iterate(bones, offs)
        x, relaxed, _ = self.repair.relax(x)
        x, guarded = self.guard.apply(x, bones, recipes)
        x, settled, _ = self.repair.settle(
            x, finish=lambda xx, j, changed: self.guard.apply(xx, bones[:, :, j : j + 1], recipes[j : j + 1],
                                                              changed)[0],
            split=np.array([r.jaw_open > 0 for r in recipes]))
        results, stats = [], {}
        moved = local[free]
        v0 = self.rest
        followers = []
        for k, r in enumerate(recipes):
            disp = np.zeros((self.n, 3))
            disp[moved] = (x[:, free, k].T - v0[moved]) * self.frame.scale
            disp, fol_moved, _ = self.parts.settle(self.parts.move(disp, r))
            results.append(disp)
            followers.append(fol_moved)
        for k, (r, folds) in enumerate(zip(recipes, self.fold_test.many(results))):
            stats[r.name] = (int(relaxed[k]), int(settled[k] + followers[k]), folds, int(guarded[k]))
        return results, stats

    def report(self) -> SimulationReport:
        """What the build and the solves so far found (``solve_seconds``, ``support`` and ``notes``
        are filled by :func:`simulate_expressions`)."""
        lips, lids = self.parts.lips, self.parts.lids
        return SimulationReport(
            lips_separate=bool(lips is not None and lips.separate),
            eyes_separate=tuple(bool(x is not None and x.separate) for x in lids),
            has_eyeballs=self.parts.has_eyeballs,
            parts=self.parts.parts.descriptions,
            region_vertices=int(self.local.region.sum()),
            region_triangles=int(len(self.system.membrane.triangles)),
            factor_seconds=self.factor_seconds,
            relaxed=dict(self.relaxed),
            folded=dict(self.folded),
            folded_faces={n: tuple(int(i) for i in f) for n, f in self.folded_faces.items()},
            settled=dict(self.settled),
            guarded=dict(self.guarded),
            eye_vertices=(self.parts.parts.eyes[0].copy(), self.parts.parts.eyes[1].copy()),
            jaw_weights=self._jaw_follow(),
        )

    def _jaw_follow(self) -> NDArray[np.float64]:
        """(n,) jaw weights over every vertex: skin weights, rigid lower parts 1, followers interpolated."""
        p = self.parts.parts
        w = np.asarray(self.bones.jaw, dtype=np.float64).copy()
        w[p.jaw_rigid] = 1.0
        fol = np.flatnonzero(p.follow >= 0)
        if len(fol):
            w[fol] = np.einsum("kc,kc->k", p.follow_weights[fol], w[p.follow_corners[fol]])
        return np.clip(w, 0.0, 1.0)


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
        if r.needs_eyes and has_eyes:
            sup, note = "full", ""
        if miss:
            sup = "approximated" if sup == "full" else sup
            note = (note + "; " if note else "") + "the rig lacks " + ", ".join(miss)
        support[r.name], notes[r.name] = sup, note
    shapes = {r.name: f for r, f in zip(recipes, fields)}
    rep = replace(rep, solve_seconds=solve_s, support=support, notes=notes)
    return shapes, rep
