"""
source.py
---------

What a format reader gets from :func:`usd_autorig.io.load.load` (:class:`ReadContext`: options,
the confinement of the input, its limits, the warning list) and hands back (one :class:`RawMesh`
per source mesh, before the checks every format shares), and the texture image reader.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np

from usd_autorig.io.confine import Confinement, Limits

__all__ = ["RawMesh", "ReadContext", "read_image"]


@dataclass(slots=True)
class ReadContext:
    """What a reader works under.

    Attributes
    ----------
    confine : Confinement
        The files the input may make us read (every other file a reader opens goes through it).
    limits : Limits
        Size and triangle limits.
    textures : bool
        Read textures.
    warnings : list of str
        Problems that do not stop the load; the reader appends to it.
    """

    confine: Confinement
    limits: Limits = field(default_factory=Limits)
    textures: bool = True
    warnings: list[str] = field(default_factory=list)


class RawMesh:
    """A source mesh before checks: plain attributes, filled by the readers."""

    def __init__(self, name, points, counts, indices, transform=None, uv=None, uv_indices=None,
                 normals=None, colors=None, texture=None, texture_path=None, material=None):
        self.name = name
        self.points = points
        self.counts = counts
        self.indices = indices
        self.transform = np.eye(4) if transform is None else np.asarray(transform, dtype=np.float64)
        self.uv = uv
        self.uv_indices = uv_indices
        self.normals = normals
        self.colors = colors
        self.texture = texture
        self.texture_path = texture_path
        self.material = material


def read_image(source, warnings: list[str], label: str) -> np.ndarray | None:
    """An (h, w, 3) uint8 image from a path or bytes, or None with a warning."""
    from PIL import Image

    try:
        if isinstance(source, (bytes, bytearray)):
            image = Image.open(io.BytesIO(source))
        else:
            image = Image.open(source)
        image.load()
        return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()
    except Exception as error:  # unreadable texture: geometry still loads
        warnings.append(f"texture {label} cannot be read ({type(error).__name__}: {error}); loaded without it")
        return None
