"""
membrane.py
-----------

The skin layer: a co-rotational membrane per triangle with a biphasic strain limit. Its operators
(the deformation gradient of every triangle as a linear map of the vertex positions) go into the
factored system; its local step projects every gradient onto the closest rotation blended with the
closest strain-limited stretch (``docs/expressions.md``, the model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csr_matrix, diags
from scipy.sparse import vstack as sparse_vstack

from usd_autorig.geometry.surface import triangle_incidence
from usd_autorig.simulation.region import LocalVertices
from usd_autorig.simulation.settings import SolverSettings

__all__ = ["project_gradients", "Membrane"]

#: triangles per block of the local step's projection
_BLOCK = 2048


def project_gradients(fa, fb, k1: float, k2: float, lo: float, hi: float, nref, ncur, folded_at_rest=None):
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
    springs): inverted triangles are pushed back, except those ``folded_at_rest`` ((m,) bool,
    optional: already against their reference at rest). Returns the projected columns in the same
    layout.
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
    if folded_at_rest is not None:
        flipped &= ~np.asarray(folded_at_rest, bool)[:, None]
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


def _orientation(fa, fb, inc, inc_t):
    """The local step's orientation test: from the gradient columns ``fa``, ``fb`` (three (m, ...)
    component arrays each), the deformed normals (their cross product) and the reference normals
    (the sum over each triangle's one-ring, :func:`project_gradients`'s ``nref``), as two 3-tuples."""
    ax, ay, az = fa
    bx, by, bz = fb
    ncur = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
    return ncur, tuple(inc @ (inc_t @ c) - 3.0 * c for c in ncur)


@dataclass(frozen=True, slots=True, eq=False)
class Membrane:
    """The membrane on the triangles that touch the solved region (working frame).

    Positions it acts on are component arrays over the local vertices
    (:class:`~usd_autorig.simulation.region.LocalVertices`): (nl, S) per component, S shapes.

    Attributes
    ----------
    triangles : (m, 3) int64
        Head vertex indices of the skin triangles touching the region, degenerate ones dropped.
    local_triangles : (m, 3) int64
        The same triangles in local vertex numbers.
    area : (m,) float64
        Rest areas, working units squared.
    weight : (m,) float64
        Membrane weight of every triangle: ``area * membrane * (1 + stiffening)``.
    gradient_columns : tuple of two (m, nl) CSR float64
        Column 0 and column 1 of every triangle's 3x2 deformation gradient ``F = [e1 e2] Dm^-1``
        as a map of one component of the local positions (rest edges in the triangle's own 2D basis).
    gradient : (2m, nl) CSR float64
        Both columns stacked: one product gives both, per component.
    incidence, incidence_t : (m, nl) and (nl, m) CSR float64
        Triangle-vertex incidence (ones) and its transpose.
    folded_at_rest : (m,) bool
        Triangles whose rest normal already points against their one-ring's (a crease folded at
        rest: inside an ear, round a nostril's rim). The local step does not take them for
        inverted: pushing them "back" moved the skin around them with no muscle acting (up to 2 %
        of the face size at rest on a 50k-triangle ICT head), in every shape.
    """

    triangles: NDArray[np.int64]
    local_triangles: NDArray[np.int64]
    area: NDArray[np.float64]
    weight: NDArray[np.float64]
    gradient_columns: tuple[csr_matrix, csr_matrix]
    gradient: csr_matrix
    incidence: csr_matrix
    incidence_t: csr_matrix
    folded_at_rest: NDArray[np.bool_]

    @classmethod
    def build(cls, rest: NDArray[np.float64], triangles: NDArray[np.int64], local: LocalVertices,
              settings: SolverSettings) -> Membrane:
        """The membrane of ``triangles`` (m, 3) int64 (head indices) at ``rest`` (n, 3) float64 working frame."""
        tri = triangles
        e1, e2 = rest[tri[:, 1]] - rest[tri[:, 0]], rest[tri[:, 2]] - rest[tri[:, 0]]
        nt = np.cross(e1, e2)
        area2 = np.linalg.norm(nt, axis=1)
        good = area2 > 1e-14
        tri, e1, e2, nt, area2 = tri[good], e1[good], e2[good], nt[good], area2[good]
        area = 0.5 * area2
        b1 = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
        b2 = np.cross(nt / area2[:, None], b1)
        dm = np.stack([np.stack([np.einsum("ij,ij->i", e1, b1), np.einsum("ij,ij->i", e2, b1)], -1),
                       np.stack([np.einsum("ij,ij->i", e1, b2), np.einsum("ij,ij->i", e2, b2)], -1)], -2)
        dinv = np.linalg.inv(dm)  # (m, 2, 2): F = [e1 e2] @ dinv
        m = len(tri)
        nl = len(local.vertices)
        tri_loc = local.position[tri]
        # one gradient operator per column of F = [e1 e2] @ dinv, so that every component of every
        # column is a contiguous (m, S) array in the solve
        rows = np.repeat(np.arange(m), 3)
        columns = []
        for col in range(2):
            vals = np.stack([-(dinv[:, 0, col] + dinv[:, 1, col]), dinv[:, 0, col], dinv[:, 1, col]], axis=1)
            columns.append(coo_matrix((vals.ravel(), (rows, tri_loc.ravel())), shape=(m, nl)).tocsr())
        weight = area * (settings.membrane * (1.0 + settings.stiffening))
        incidence, incidence_t = triangle_incidence(nl, tri_loc)
        gradient = sparse_vstack(columns).tocsr()
        # the local step's orientation test at rest, computed as the local step computes it
        f = gradient @ rest[local.vertices]  # (2m, 3): columns 0 and 1 of F at rest
        ncur, nref = _orientation(f[:m].T, f[m:].T, incidence, incidence_t)
        folded = ncur[0] * nref[0] + ncur[1] * nref[1] + ncur[2] * nref[2] < 0
        return cls(tri, tri_loc, area, weight, (columns[0], columns[1]), gradient, incidence, incidence_t, folded)

    def vertex_area(self, n: int) -> NDArray[np.float64]:
        """(n,) float64: a third of the area of every triangle at each of its corners (head indices)."""
        out = np.zeros(n)
        for k in range(3):
            np.add.at(out, self.triangles[:, k], self.area / 3)
        return out

    def stiffness(self) -> tuple[list[csr_matrix], csr_matrix]:
        """The membrane's part of the system: per gradient column ``G_c^T W`` (nl, m) CSR, and
        ``K = sum_c G_c^T W G_c`` (nl, nl) CSR (W the triangle weights)."""
        weighted = [(g.T @ diags(self.weight)).tocsr() for g in self.gradient_columns]
        return weighted, (weighted[0] @ self.gradient_columns[0] + weighted[1] @ self.gradient_columns[1]).tocsr()

    def local_step(self, x: NDArray[np.float64], settings: SolverSettings) -> list[NDArray[np.float64]]:
        """The projected gradient columns at positions ``x`` (3, nl, S) float64
        (:func:`project_gradients`): per component, a (2m, S) float64 array whose rows 0..m-1 are
        column 0 of every triangle's projected gradient and rows m..2m-1 column 1.

        The projection runs block by block over the triangles (its element-wise temporaries stay in
        cache), each block exactly as over the whole; every array stays contiguous, so that numpy
        releases the interpreter lock for the solver's other thread."""
        k1 = settings.membrane
        k2 = settings.membrane * settings.stiffening
        lo, hi = 1.0 - settings.strain_limit, 1.0 + settings.strain_limit
        m = len(self.triangles)
        columns = [self.gradient @ x[k] for k in range(3)]  # columns 0 and 1 of F, per component (2m, S)
        fa = [c[:m] for c in columns]
        fb = [c[m:] for c in columns]
        ncur, nref = _orientation(fa, fb, self.incidence, self.incidence_t)
        out = [np.empty_like(c) for c in columns]
        for start in range(0, m, _BLOCK):
            b = slice(start, min(start + _BLOCK, m))
            pa, pb = project_gradients([c[b] for c in fa], [c[b] for c in fb], k1, k2, lo, hi,
                                       [c[b] for c in nref], [c[b] for c in ncur], self.folded_at_rest[b])
            for k in range(3):
                out[k][b] = pa[k]
                out[k][m + b.start : m + b.stop] = pb[k]
        return out
