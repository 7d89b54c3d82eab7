"""
skeleton.py
-----------

A skeleton that drives: joint influences, joint motions of the shapes, and the joint clip.

Joints (:data:`JOINT_NAMES` order, indices 0-3): ``head``, ``head/jaw``,
``head/eye_L``, ``head/eye_R``. Influences per vertex (:class:`Skinning`):

* every vertex follows ``head`` (so a capture's head rotation moves the whole character);
* eyeball vertices follow their eye joint rigidly (weight 1), so a gaze is a joint rotation;
* with ``jaw="joint"``, the other vertices blend ``head`` and ``jaw`` by the solver's jaw
  weights (linear blend skinning); with ``jaw="blendshape"`` (the default) the jaw joint binds
  nothing and the jaw shapes carry the whole jaw motion.

A shape whose recipe turns a bound joint (gaze, and the jaw in joint mode) is stored relative to
the skinned pose (:func:`rebase_shapes`): skinning the rest mesh plus the stored deltas with that
joint pose gives the solved shape exactly, which is what game-engine ARKit rigs expect (the jaw
bone opens the mouth, ``jawOpen`` adds the rest).

Joint motions are rigid maps in **file** space, built with the same functions the solver moves the
eyeballs and the jaw with (:func:`usd_autorig.expressions.controls.rotate_about`,
:func:`~usd_autorig.expressions.controls.move_with_jaw`), so the skinned pose matches the solve.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from numpy.typing import NDArray

from usd_autorig.expressions.controls import FaceControls, move_with_jaw, rotate_about

__all__ = ["JOINT_NAMES", "JAW", "EYE_LEFT", "EYE_RIGHT", "Skinning", "JointClip", "skinning", "joint_motions",
           "rebase_shapes", "joint_clip", "local_joint_transforms"]

#: Skeleton joint paths, parents first
JOINT_NAMES = ("head", "head/jaw", "head/eye_L", "head/eye_R")
HEAD, JAW, EYE_LEFT, EYE_RIGHT = 0, 1, 2, 3
_PARENT = (-1, 0, 0, 0)
_NEGLIGIBLE = 1e-3
_CONTROLS = ("jaw_open", "jaw_forward", "jaw_sideways", "eye_yaw", "eye_pitch")


@dataclass(frozen=True, slots=True, eq=False)
class Skinning:
    """Joint influences of every head vertex.

    Attributes
    ----------
    indices : (n, 2) int32
        Joint indices (:data:`JOINT_NAMES`) of each vertex's two influences.
    weights : (n, 2) float32
        Their weights (rows sum to 1; the second is 0 where one joint rules).
    jaw : str
        ``"blendshape"`` or ``"joint"``.
    """

    indices: NDArray[np.int32]
    weights: NDArray[np.float32]
    jaw: str

    def rigid_joint(self, start: int, stop: int) -> int | None:
        """The one joint vertices ``start:stop`` follow with weight 1, or None when they blend or differ."""
        idx, w = self.indices[start:stop], self.weights[start:stop]
        if len(idx) == 0 or np.any(w[:, 1] != 0):
            return None
        first = int(idx[0, 0])
        return first if np.all(idx[:, 0] == first) else None

    def influences(self, rows) -> tuple[NDArray[np.int32], NDArray[np.float32]]:
        """The influences of vertices ``rows`` (indices or a slice) as the bakes write them: joint
        indices (k, 2) int32 and weights (k, 2) float32, a second weight that is not positive made 0,
        the joint of every zero weight 0, and the first weight one minus the second (exactly, in
        float32). :func:`skinning` makes them so already; this keeps the USD and glTF files valid
        for any :class:`Skinning`."""
        idx = np.array(self.indices[rows], dtype=np.int32)
        w = np.array(self.weights[rows], dtype=np.float32)
        w[:, 1] = np.where(w[:, 1] > 0, w[:, 1], 0.0)
        idx[w == 0] = 0
        w[:, 0] = 1.0 - w[:, 1]
        return idx, w

    def moving(self, joint: int) -> NDArray[np.bool_]:
        """(n,) bool: vertices ``joint`` influences."""
        return ((self.indices == joint) & (self.weights > 0)).any(axis=1)


def skinning(n: int, eyes: Sequence[NDArray[np.bool_]] | None = None, jaw_weights: NDArray | None = None,
             *, jaw: str = "blendshape") -> Skinning:
    """Influences of ``n`` vertices (see the module docstring).

    Parameters
    ----------
    n : int
    eyes : (right, left) pair of (n,) bool, optional
        Eyeball vertices.
    jaw_weights : (n,) float, optional
        Jaw weights in [0, 1]; used with ``jaw="joint"`` (required then).
    jaw : str
        ``"blendshape"`` or ``"joint"``.
    """
    if jaw not in ("blendshape", "joint"):
        raise ValueError(f"jaw must be 'blendshape' or 'joint', not {jaw!r}")
    indices = np.zeros((n, 2), np.int32)
    weights = np.zeros((n, 2), np.float32)
    weights[:, 0] = 1.0
    if jaw == "joint":
        if jaw_weights is None:
            raise ValueError("jaw='joint' needs jaw weights")
        w = np.clip(np.asarray(jaw_weights, np.float64).reshape(n), 0.0, 1.0).astype(np.float32)
        # the solver's weights are diffused over the surface: a thousandth is no influence (nor its complement)
        w[w < _NEGLIGIBLE] = 0.0
        w[w > 1.0 - _NEGLIGIBLE] = 1.0
        on = w > 0
        indices[on, 1] = JAW
        weights[on, 0] = 1.0 - w[on]
        weights[on, 1] = w[on]
        full = w >= 1.0
        indices[full, 0], weights[full] = JAW, (1.0, 0.0)
        indices[full, 1] = 0
    for mask, joint in zip(eyes or (), (EYE_RIGHT, EYE_LEFT)):
        m = np.asarray(mask, bool).reshape(n)
        indices[m] = (joint, 0)
        weights[m] = (1.0, 0.0)
    return Skinning(indices=indices, weights=weights, jaw=jaw)


def _affine(move, pivot: NDArray) -> NDArray[np.float64]:
    """(4, 4) column-vector matrix of the affine map ``move`` ((k, 3) -> (k, 3)), sampled at a frame about ``pivot``."""
    base = np.asarray(pivot, np.float64) + np.vstack([np.zeros(3), np.eye(3)])
    out = move(base)
    m = np.eye(4)
    m[:3, :3] = (out[1:] - out[0]).T
    m[:3, 3] = out[0] - m[:3, :3] @ base[0]
    return m


def _mix(recipes_weights) -> SimpleNamespace:
    """The joint controls of a weighted sum of recipes (each control adds linearly)."""
    total = {k: np.zeros(2) if k.startswith("eye") else 0.0 for k in _CONTROLS}
    for recipe, w in recipes_weights:
        for k in _CONTROLS:
            total[k] = total[k] + w * np.asarray(getattr(recipe, k, 0.0), np.float64)
    return SimpleNamespace(**{k: (tuple(map(float, v)) if k.startswith("eye") else float(v)) for k, v in total.items()})


def _motion(controls: FaceControls, r, jaw: bool) -> NDArray[np.float64]:
    """(4, 4, 4): the file-space rigid motion of each joint for recipe-like controls ``r``."""
    c = controls
    out = np.tile(np.eye(4), (4, 1, 1))
    if jaw and (r.jaw_open or r.jaw_forward or r.jaw_sideways):
        out[JAW] = _affine(lambda p: move_with_jaw(p, c, r), c.jaw_pivot)
    for side, joint in ((0, EYE_RIGHT), (1, EYE_LEFT)):
        yaw, pitch = np.radians(r.eye_yaw[side]), np.radians(r.eye_pitch[side])
        if yaw or pitch:
            centre = c.eye_centres[side]

            def turn(p, centre=centre, yaw=yaw, pitch=pitch):
                q = rotate_about(p, centre, c.up, np.full(len(p), yaw))
                return rotate_about(q, centre, c.left, np.full(len(p), -pitch))

            out[joint] = _affine(turn, centre)
    return out


def joint_motions(recipes: Sequence, controls: FaceControls, *, jaw: bool) -> dict[str, NDArray[np.float64]]:
    """Shape name -> (4, 4, 4) file-space motion of each joint at full weight (identity for unmoved joints).

    ``recipes``: objects with ``name`` and the controls ``jaw_open``, ``jaw_forward``,
    ``jaw_sideways``, ``eye_yaw``, ``eye_pitch`` (:class:`usd_autorig.expressions.recipes.Recipe`).
    The jaw moves only with ``jaw`` (joint mode).
    """
    return {r.name: _motion(controls, _mix([(r, 1.0)]), jaw) for r in recipes}


def rebase_shapes(vertices: NDArray, shapes: Mapping[str, NDArray], skin: Skinning,
                  motions: Mapping[str, NDArray]) -> dict[str, NDArray[np.float64]]:
    """The shapes relative to their skinned pose (file space).

    For a vertex blended by matrix ``M = sum_j w_j M_j`` of the shape's joint motions, the
    stored delta ``d`` satisfies ``M (x + d) = x + shape``: linear blend skinning of the
    rest point plus ``d`` lands on the solved point. Vertices that no moving joint
    influences keep their delta.

    Parameters
    ----------
    vertices : (n, 3) float
        Rest points, file space.
    shapes : mapping str -> (n, 3) float
    skin : Skinning
    motions : mapping str -> (4, 4, 4) float
        From :func:`joint_motions`; shapes without an entry are unchanged.
    """
    v = np.asarray(vertices, np.float64)
    out = {}
    for name, d in shapes.items():
        m = motions.get(name)
        d = np.asarray(d, np.float64)
        moved = [j for j in range(len(JOINT_NAMES)) if m is not None and not np.allclose(m[j], np.eye(4))]
        if not moved:
            out[name] = d
            continue
        rows = np.flatnonzero(np.isin(skin.indices, moved).any(axis=1))
        blend = np.einsum("kc,kcij->kij", skin.weights[rows].astype(np.float64), m[skin.indices[rows]])
        target = v[rows] + d[rows] - blend[:, :3, 3]
        local = np.linalg.solve(blend[:, :3, :3], target[:, :, None])[:, :, 0]
        new = d.copy()
        new[rows] = local - v[rows]
        out[name] = new
    return out


@dataclass(frozen=True, slots=True, eq=False)
class JointClip:
    """Joint poses over the clip's frames, in each joint's parent space (skeleton ``restTransforms`` convention).

    Attributes
    ----------
    translations : (frames, 4, 3) float64
    rotations : (frames, 4, 4) float64
        Unit quaternions (w, x, y, z) in the USD order (Gf.Quatf real first).
    """

    translations: NDArray[np.float64]
    rotations: NDArray[np.float64]

    @property
    def moves(self) -> bool:
        """Whether any joint leaves its rest pose."""
        rest = self.translations[:1]
        return bool(np.abs(self.translations - rest).max(initial=0) > 0 or
                    np.abs(self.rotations[..., 1:]).max(initial=0) > 0)


def _quaternion(r: NDArray) -> NDArray[np.float64]:
    """(w, x, y, z) of a 3x3 rotation (Shepperd's method, w >= 0)."""
    r = np.asarray(r, np.float64)
    t = np.trace(r)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-300))
        q = np.zeros(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.asarray(q, np.float64)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def local_joint_transforms(positions: NDArray, motion: NDArray) -> tuple[NDArray, NDArray]:
    """(4, 3) translations and (4, 4) quaternions (w, x, y, z) of the joints posed by ``motion``.

    ``positions`` (4, 3): joint rest positions (skeleton space, no rest rotation);
    ``motion`` (4, 4, 4): each joint's rigid motion in that space. The head joint
    is never moved, so a child's parent space is the head's rest frame.
    """
    p = np.asarray(positions, np.float64)
    t = np.empty((4, 3))
    q = np.empty((4, 4))
    for j in range(4):
        world = motion[j][:3, :3] @ p[j] + motion[j][:3, 3]
        parent = p[_PARENT[j]] if _PARENT[j] >= 0 else np.zeros(3)
        t[j] = world - parent
        q[j] = _quaternion(motion[j][:3, :3])
    return t, q


def joint_clip(names: Sequence[str], weights: NDArray, recipes: Mapping[str, object], controls: FaceControls,
               positions: NDArray, *, jaw: bool) -> JointClip:
    """The joint poses of a shape-weight clip: each frame's recipe controls summed by weight.

    Parameters
    ----------
    names : sequence of str
        The clip's shape names (columns of ``weights``).
    weights : (frames, len(names)) float
    recipes : mapping name -> recipe-like
        Shapes without a recipe drive no joint.
    controls : FaceControls
        File space (the pivots and axes of the motions).
    positions : (4, 3) float
        Joint rest positions in skeleton space (= file space here).
    jaw : bool
        Whether the jaw joint is animated (joint mode).
    """
    w = np.asarray(weights, np.float64)
    frames = w.shape[0]
    t = np.empty((frames, 4, 3))
    q = np.empty((frames, 4, 4))
    cols = [(k, recipes[n]) for k, n in enumerate(names) if n in recipes]
    for f in range(frames):
        mix = _mix([(r, w[f, k]) for k, r in cols if w[f, k]])
        t[f], q[f] = local_joint_transforms(positions, _motion(controls, mix, jaw))
    return JointClip(translations=t, rotations=q)
