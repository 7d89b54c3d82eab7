"""
rig_file.py
-----------

What a performance needs from a rig file written by ``usdautorig rig``:
the SkelRoot, the Skeleton and its joints, the blendshape names; and, for a
glb of the performance, the head with its shapes and overlays back in file space.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import InputError

__all__ = ["RigFile", "open_rig", "rig_shapes", "rig_overlays_of"]


@dataclass(frozen=True, slots=True, eq=False)
class RigFile:
    """A rig's skeleton binding.

    Attributes
    ----------
    path : Path
    stage : pxr.Usd.Stage
    skel_root, skeleton : str
        Prim paths.
    joints : tuple of str
        The Skeleton's joint paths.
    rest : (j, 4, 4) float64
        Rest transforms (parent space, row-vector convention as USD stores them).
    names : tuple of str
        Blendshape names, in the first bound mesh's ``skel:blendShapes`` order, then any others.
    skinned : bool
        Whether any mesh carries joint weights (``primvars:skel:jointIndices``).
    """

    path: Path
    stage: object = field(repr=False)
    skel_root: str
    skeleton: str
    joints: tuple[str, ...]
    rest: NDArray[np.float64] = field(repr=False)
    names: tuple[str, ...]
    skinned: bool


def open_rig(path: str | Path) -> RigFile:
    """Open a rig's USD and find its SkelRoot, Skeleton and blendshapes.

    Raises
    ------
    InputError
        Not a USD file, or no SkelRoot with a Skeleton and blendshapes.
    """
    from pxr import Sdf, Usd, UsdSkel

    import usd_autorig  # noqa: F401 - the Autorig schema

    path = Path(path)
    if not path.is_file():
        raise InputError("does not exist", path)
    try:
        layer = Sdf.Layer.FindOrOpen(str(path))
    except Exception as error:  # noqa: BLE001 - pxr raises Tf errors of its own kind
        raise InputError(f"cannot be opened as USD: {error}".replace("\n", " "), path) from None
    if layer is None:
        raise InputError("cannot be opened as USD", path)
    stage = Usd.Stage.Open(layer)
    root = next((p for p in stage.Traverse() if p.IsA(UsdSkel.Root)), None)
    if root is None:
        raise InputError("has no SkelRoot (is it a rig from `usdautorig rig`?)", path)
    targets = UsdSkel.BindingAPI(root).GetSkeletonRel().GetTargets()
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(targets[0])) if targets else None
    if skel is None or not skel.GetPrim().IsValid():
        skel = next((UsdSkel.Skeleton(p) for p in Usd.PrimRange(root) if p.IsA(UsdSkel.Skeleton)), None)
    if skel is None:
        raise InputError(f"the SkelRoot {root.GetPath()} has no Skeleton", path)
    names: list[str] = []
    skinned = False
    for prim in Usd.PrimRange(root):
        if not prim.HasAPI(UsdSkel.BindingAPI):
            continue
        binding = UsdSkel.BindingAPI(prim)
        shapes = binding.GetBlendShapesAttr().Get()
        if shapes:
            names.extend(str(s) for s in shapes if str(s) not in names)
        if binding.GetJointIndicesPrimvar().HasAuthoredValue():
            skinned = True
    if not names:
        raise InputError("has no blendshapes bound to its skeleton", path)
    joints = tuple(str(j) for j in (skel.GetJointsAttr().Get() or []))
    rest_attr = skel.GetRestTransformsAttr().Get() or []
    rest = np.array([np.array(m) for m in rest_attr], dtype=np.float64).reshape(-1, 4, 4)
    return RigFile(path=path, stage=stage, skel_root=str(root.GetPath()), skeleton=str(skel.GetPath()),
                   joints=joints, rest=rest, names=tuple(names), skinned=skinned)


def rig_shapes(rig: RigFile, head) -> dict[str, NDArray[np.float64]]:
    """The rig's BlendShape offsets as file-space displacements of ``head.vertices``.

    Parameters
    ----------
    rig : RigFile
    head : Head
        ``usd_autorig.io.load.load(rig.path)``: its meshes are named by prim path.

    Returns
    -------
    dict of str -> (n, 3) float64, in :attr:`RigFile.names` order
    """
    from pxr import UsdSkel

    shapes = {name: np.zeros((head.n_vertices, 3)) for name in rig.names}
    for m in head.meshes:
        prim = rig.stage.GetPrimAtPath(m.name)
        if not prim or not prim.HasAPI(UsdSkel.BindingAPI):
            continue
        binding = UsdSkel.BindingAPI(prim)
        names = [str(s) for s in (binding.GetBlendShapesAttr().Get() or [])]
        targets = binding.GetBlendShapeTargetsRel().GetTargets()
        linear = np.asarray(m.transform, dtype=np.float64)[:3, :3]
        for name, target in zip(names, targets):
            shape = UsdSkel.BlendShape(rig.stage.GetPrimAtPath(target))
            offsets = np.asarray(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
            idx = shape.GetPointIndicesAttr().Get()
            index = np.arange(m.n_points) if idx is None or len(idx) == 0 else np.asarray(idx, dtype=np.int64)
            if len(index) != len(offsets) or (len(index) and (index.min() < 0 or index.max() >= m.n_points)):
                raise InputError(f"BlendShape {target} has offsets that do not fit its mesh", rig.path)
            shapes[name][m.vertex_offset + index] += offsets @ linear.T
    return shapes


def rig_overlays_of(rig: RigFile, head) -> dict | None:
    """The viewer overlays (:func:`usd_autorig.bake.overlays.rig_overlays`) read from the rig's Autorig prims."""
    from usd_autorig.bake.overlays import rig_overlays
    from usd_autorig.usd import schema
    from usd_autorig.usd.muscles import read_muscles, read_skull

    for m in head.meshes:
        prim = rig.stage.GetPrimAtPath(m.name)
        if not prim or not prim.HasAPI(schema.RIG_API):
            continue
        to_file = np.asarray(m.transform, dtype=np.float64)
        muscles = read_muscles(prim, to_file)
        skull = None
        targets = prim.GetRelationship("autorig:skull").GetTargets()
        if targets:
            skull = read_skull(rig.stage.GetPrimAtPath(targets[0]), to_file)
        names, points = [], np.zeros((0, 3))
        for t in prim.GetRelationship("autorig:landmarks").GetTargets():
            lp = rig.stage.GetPrimAtPath(t)
            if lp and lp.GetAttribute("scheme").Get() == "gao37":
                names = [str(n) for n in lp.GetAttribute("names").Get()]
                local = np.asarray(lp.GetAttribute("points").Get(), dtype=np.float64).reshape(-1, 3)
                points = local @ to_file[:3, :3].T + to_file[:3, 3]
        return rig_overlays(names, points, muscles, skull)
    return None
