"""
sizes.py
--------

File sizes of a rig's outputs and what sparse storage saves over dense deltas.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = ["dense_delta_bytes", "size_report"]


def dense_delta_bytes(n_vertices: int, n_shapes: int) -> int:
    """Bytes of dense float32 position + normal deltas: ``n_shapes x n_vertices x 2 x 12``."""
    return int(n_vertices) * int(n_shapes) * 24


def size_report(paths: Sequence[str | os.PathLike] = (), *, usd=None, gltf=None) -> dict:
    """Sizes for the report and ``benchmarks/rig.py``.

    Parameters
    ----------
    paths : sequence of path
        Written files; each one's size in bytes is reported (missing ones as None).
    usd : usd_autorig.bake.usd.UsdBake, optional
    gltf : usd_autorig.bake.gltf.GltfBake, optional
        Bake results; their blendshape / morph payloads are reported as
        written (sparse where smaller) and as they would be all dense.

    Returns
    -------
    dict
        ``{"files": {path: bytes}, "usd": {...}, "gltf": {...}}`` with, per bake,
        ``shapes``, ``sparse_bytes``, ``dense_bytes``, ``ratio`` (sparse / dense)
        and ``kept_points`` (points stored over all shapes and meshes).
    """
    out: dict = {"files": {}}
    for p in paths:
        p = Path(p)
        out["files"][str(p)] = p.stat().st_size if p.is_file() else None
    for key, bake in (("usd", usd), ("gltf", gltf)):
        if bake is None:
            continue
        kept = sum(d.count for mesh in bake.deltas.meshes for d in mesh)
        entry: Mapping = {
            "shapes": len(bake.names),
            "sparse_bytes": int(bake.sparse_bytes),
            "dense_bytes": int(bake.dense_bytes),
            "ratio": (bake.sparse_bytes / bake.dense_bytes) if bake.dense_bytes else 0.0,
            "kept_points": int(kept),
        }
        if key == "gltf":
            entry = dict(entry, glb_bytes=len(bake.glb))
        out[key] = dict(entry)
    return out
