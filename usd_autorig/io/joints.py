"""
joints.py
---------

The head joint of a character's skeleton, where the file has one (glTF nodes, USD skeletons).

Rigged characters name their joints: ``Head``, ``head``, ``mixamorig:Head``, ``J_Bip_C_Head``,
``DEF-head``. :func:`head_joint` finds the first joint whose name ends in ``head`` (after a
separator or at the start) and returns its place in file space, which tells the head search
where to look on a whole body (:mod:`usd_autorig.landmarks.character`). OBJ and PLY carry no
skeleton.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.head import Head

__all__ = ["head_joint", "is_head_joint"]

log = logging.getLogger(__name__)

_HEAD = re.compile(r"(^|[^a-z0-9])head$", re.IGNORECASE)


def is_head_joint(name: str) -> bool:
    """Whether a joint name names the head (``Head``, ``mixamorig:Head``; not ``HeadTop_End``, ``forehead``)."""
    return bool(_HEAD.search(name.rsplit("/", 1)[-1].strip()))


def head_joint(head: Head) -> tuple[str, NDArray[np.float64]] | None:
    """The head joint's name and (3,) float64 position in file space, or None.

    Read from ``head.path`` for glTF/GLB (node world transforms) and USD
    (``UsdSkel.Skeleton`` bind transforms, world space); None for other
    formats, for files without such a joint, and for files that cannot be
    read again (the mesh loaded; a skeleton is only a hint).
    """
    path = Path(head.path)
    try:
        if head.format in ("gltf", "glb"):
            return _gltf_head(path)
        if head.format in ("usd", "usda", "usdc", "usdz"):
            return _usd_head(path)
    except Exception as error:  # noqa: BLE001 - a hint only: the search goes on without it
        log.debug("%s: joints not read (%s)", path, error)
    return None


def _trs(node) -> NDArray[np.float64]:
    """(4, 4) local matrix of a pygltflib node (column vectors)."""
    if node.matrix is not None and len(node.matrix) == 16:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    if node.rotation is not None:
        m[:3, :3] = Rotation.from_quat(np.asarray(node.rotation, dtype=np.float64)).as_matrix()
    if node.scale is not None:
        m[:3, :3] = m[:3, :3] * np.asarray(node.scale, dtype=np.float64)[None, :]
    if node.translation is not None:
        m[:3, 3] = node.translation
    return m


def _gltf_head(path: Path):
    import pygltflib

    doc = pygltflib.GLTF2().load(str(path))
    nodes = doc.nodes or []
    parent = {}
    for i, node in enumerate(nodes):
        for c in node.children or []:
            if 0 <= c < len(nodes):
                parent[c] = i
    for i, node in enumerate(nodes):
        if node.name and is_head_joint(node.name):
            m, k, seen = np.eye(4), i, set()
            while k is not None and k not in seen:
                seen.add(k)
                m = _trs(nodes[k]) @ m
                k = parent.get(k)
            return str(node.name), m[:3, 3].copy()
    return None


def _usd_head(path: Path):
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path), load=Usd.Stage.LoadAll)
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Skeleton):
            continue
        skel = UsdSkel.Skeleton(prim)
        joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
        binds = skel.GetBindTransformsAttr().Get()
        world = np.asarray(cache.GetLocalToWorldTransform(prim), dtype=np.float64).T
        for j, name in enumerate(joints):
            if is_head_joint(name):
                if binds is not None and len(binds) == len(joints):
                    # bind transforms are world space at bind time (row vectors in USD)
                    return name.rsplit("/", 1)[-1], np.asarray(binds[j], dtype=np.float64).T[:3, 3].copy()
                rest = UsdSkel.Cache().GetSkelQuery(skel).ComputeJointSkelTransforms(Usd.TimeCode.Default(), True)
                if rest is not None and len(rest) == len(joints):
                    m = world @ np.asarray(rest[j], dtype=np.float64).T
                    return name.rsplit("/", 1)[-1], m[:3, 3].copy()
    return None
