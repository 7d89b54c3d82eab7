"""
system.py
---------

The global step of the solve: one sparse system over the free vertices (membrane, attachment,
muscle, thickness and pin weights, all fixed when the model is built) factored once (sparse
Cholesky: CHOLMOD through ``cholespy``), and the local/global iterations that reuse the factor
for every shape and every iteration.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix, diags
from scipy.sparse import hstack as sparse_hstack

from usd_autorig.simulation.bones import BoneTargets, SkullBacking
from usd_autorig.simulation.membrane import Membrane
from usd_autorig.simulation.region import LocalVertices
from usd_autorig.simulation.settings import SolverSettings

__all__ = ["Cholesky", "FactoredSystem"]

log = logging.getLogger(__name__)


class Cholesky:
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


@dataclass(frozen=True, slots=True, eq=False)
class FactoredSystem:
    """The factored global system of the solve (working frame).

    Every point weight is a per-vertex area (working units squared) times a stiffness of
    :class:`~usd_autorig.simulation.settings.SolverSettings`; arrays over head vertices are (n,),
    over local vertices (:class:`~usd_autorig.simulation.region.LocalVertices`) (nl,).

    Attributes
    ----------
    settings : SolverSettings
    local : LocalVertices
    membrane : Membrane
    backing : SkullBacking
    attachment : (n,) float64
        Weight of the spring to the control target: ``attachment * stiffness * blend`` (loosened
        where the jaw weight blends) plus ``lid`` times the lid weight.
    muscle : (n,) float64
        Weight of the muscle target: ``muscle * min(support, 1)``.
    thickness : (n,) float64
        Weight of the thickness term on the bone-backed vertices (0 elsewhere).
    pin : (n,) float64
        Weight pinning to its target a free vertex no usable triangle touches (0 elsewhere).
    matrix : (nf, nf) CSR float64
        The system matrix on the free vertices (membrane stiffness plus the point weights).
    factor : Cholesky
        Its factor.
    fixed_coupling : (nf, nx) CSR float64
        The matrix's block coupling the free vertices to the fixed (rim) ones.
    membrane_load : (nf, 2m) CSR float64
        ``G^T W`` on the free rows, both gradient columns side by side: maps the projected
        gradients of the local step to the right-hand side.
    smooth_rows : (nf, nl) CSR float64 or None
        The free rows of the smoothness term's matrix ``K_s`` (None without one): its pull on the
        free vertices is ``K_s`` times the control targets.
    """

    settings: SolverSettings
    local: LocalVertices
    membrane: Membrane
    backing: SkullBacking
    attachment: NDArray[np.float64]
    muscle: NDArray[np.float64]
    thickness: NDArray[np.float64]
    pin: NDArray[np.float64]
    matrix: csr_matrix
    factor: Cholesky
    fixed_coupling: csr_matrix
    membrane_load: csr_matrix
    smooth_rows: csr_matrix | None

    @classmethod
    def build(cls, membrane: Membrane, local: LocalVertices, bones: BoneTargets, backing: SkullBacking,
              support: NDArray[np.float64], settings: SolverSettings,
              galea: NDArray[np.float64] | None = None) -> FactoredSystem:
        """Assemble and factor the system; ``support`` (n,) float64 is the largest actuator weight per
        vertex, ``galea`` (n,) float64 (optional) how much of the skin lies over the frontalis and its
        galea (the weight of their fields), where the attachment is loosened by ``settings.galea_slide``."""
        s = settings
        n = len(local.region)
        loc = local.vertices
        vert_area = membrane.vertex_area(n)
        lid_w = np.maximum.reduce([w for pair in bones.lids for w in pair] + [bones.contact])
        # where the jaw weight blends (0 < w < 1) the skin is stretched or bunched between the moving
        # mandible and the still skull: loosen the attachment there so the membrane spreads the strain
        blend = 1.0 - 0.99 * np.sqrt(np.clip(4.0 * bones.jaw * (1.0 - bones.jaw), 0.0, 1.0))
        # the forehead and scalp ride on the loose layer under the galea: loosen their attachment
        # (smoothly, by the frontalis fields' weight) so the skin around the brows follows them
        if galea is not None:
            blend = blend * (1.0 - s.galea_slide * np.clip(galea, 0.0, 1.0))
        attachment = vert_area * (s.attachment * backing.stiffness * blend + s.lid * lid_w)
        muscle = vert_area * s.muscle * np.minimum(support, 1.0)
        thickness = np.zeros(n)
        if backing.present:
            thickness[backing.index] = vert_area[backing.index] * s.thickness
        weighted, matrix = membrane.stiffness()
        # smoothness: the Dirichlet energy of what the skin moves beyond its control targets b (jaw,
        # lids), smoothness * area * |grad (x - b)|^2 per triangle (the membrane's operator with no
        # rotation let free). The muscle fields vary at the scale of their fall-offs, but their sum
        # still turns neighbouring small triangles (the lips, the mouth corners, the inside of the
        # mouth) against each other, which the membrane (free to rotate every triangle) does not
        # resist: this spreads such a bend over the skin around it, at no extra cost (the same
        # sparsity, one factor). Against the targets, not the rest shape, so the jaw still parts the lips.
        smooth_rows = None
        if s.smoothness > 0:
            w = diags(membrane.area * s.smoothness)
            g0, g1 = membrane.gradient_columns
            dirichlet = (g0.T @ w @ g0 + g1.T @ w @ g1).tocsr()
            smooth_rows = dirichlet[local.free].tocsr()
            matrix = matrix + dirichlet
        point = (attachment + muscle + thickness)[loc]
        # a free vertex that no usable triangle touches (unreferenced, or only in degenerate
        # triangles) has no stiffness at all: pin it to its target so the system stays regular
        lonely = point + np.asarray(abs(matrix).sum(axis=1)).ravel() <= 0.0
        pin = np.zeros(n)
        if lonely.any():
            pin[loc[lonely]] = float(np.median(point[point > 0])) if np.any(point > 0) else 1.0
        matrix = matrix + diags(point + pin[loc])
        free, fixed = local.free, local.fixed
        free_block = matrix[free][:, free]
        return cls(s, local, membrane, backing, attachment, muscle, thickness, pin, free_block, Cholesky(free_block),
                   matrix[free][:, fixed].tocsr(), sparse_hstack([g[free] for g in weighted]).tocsr(),
                   smooth_rows)

    def iterate(self, bones: NDArray[np.float64], offsets: NDArray[np.float64]) -> NDArray[np.float64]:
        """Solve a batch of shapes by local/global iterations.

        Parameters
        ----------
        bones : (3, nl, S) float64
            Control targets of the local vertices (working frame), per component and shape.
        offsets : (3, nl, S) float64
            Muscle offsets of the local vertices (working units).

        Returns
        -------
        (3, nl, S) float64
            Local positions: the free ones solved, the fixed ones at ``bones + offsets``. A shape
            stops iterating once no free vertex moves more than ``tolerance``.
        """
        s = self.settings
        free, fixed = self.local.free, self.local.fixed
        local = self.local.vertices
        shapes = bones.shape[2]
        n_free = len(free)
        # every array of the loop is component-major, (3, vertices, shapes): contiguous per component
        point_weight = (self.attachment + self.muscle + self.pin)[local]
        muscle_weight = self.muscle[local]
        point_rhs = point_weight[:, None] * bones + muscle_weight[:, None] * offsets  # (3, nl, S)
        x = bones + offsets
        # the rim (fixed) vertices stay at their targets: their pull on the free ones is the same every iteration
        rhs_fixed = np.stack([point_rhs[k][free] - self.fixed_coupling @ x[k][fixed] for k in range(3)])  # (3, nf, S)
        if self.smooth_rows is not None:
            # the smoothness term pulls the displacement's gradient toward the controls' (the jaw and
            # lids move the skin as their smooth weights say; what the muscles add is smoothed)
            for k in range(3):
                rhs_fixed[k] += self.smooth_rows @ bones[k]
        # thickness planes move with their vertex's control transform (anchor displacement ~ bone displacement)
        backing = self.backing
        if backing.present:
            backed = backing.local
            anchor = backing.anchor.T[:, :, None] + (bones[:, backed] - backing.rest.T[:, :, None])  # (3, k, S)
            normal = backing.normal.T[:, :, None]  # (3, k, 1)
            depth = backing.depth[:, None]
            thickness_weight = self.thickness[backing.index][:, None]
            # rows of the free block that carry a thickness term
            free_row = np.full(len(local), -1, np.int64)
            free_row[free] = np.arange(n_free)
            backed_rows = free_row[backed]
        active = np.arange(shapes)
        prev = x[:, free]  # the free positions before each iteration (its change decides when a shape stops)
        for it in range(max(s.iterations, 1)):
            n_active = len(active)
            x_active = x[:, :, active] if n_active < shapes else x
            # local step: membrane projections (rotation blended with the strain-limited stretch)
            projected = self.membrane.local_step(x_active, s)  # per component (2m, S)
            rhs = rhs_fixed[:, :, active] if n_active < shapes else rhs_fixed.copy()
            for k in range(3):
                rhs[k] += self.membrane_load @ projected[k]
            if backing.present:
                x_backed = x_active[:, backed]
                d = np.einsum("jis,jis->is", x_backed - anchor[:, :, active], normal)
                rhs[:, backed_rows] += thickness_weight * (x_backed - (d - depth)[None] * normal)
            solved = self.factor.solve(rhs.transpose(1, 0, 2).reshape(n_free, 3 * n_active))
            solved = solved.reshape(n_free, 3, n_active).transpose(1, 0, 2)
            change = np.abs(solved - (prev[:, :, active] if n_active < shapes else prev)).max(axis=(0, 1))
            if n_active < shapes:
                x[np.ix_(np.arange(3), free, active)] = solved
                prev[:, :, active] = solved
            else:
                x[:, free] = solved
                prev = solved
            log.debug("iteration %d: largest change %s", it, np.round(change, 5))
            active = active[change > s.tolerance]
            if len(active) == 0:
                break
        return x
