"""
usd_autorig
-----------

Automatic muscle-based facial rigs from a static head mesh (after Gao, Zhao,
Hao, Sezgin & Dodgson, *Automatic construction of 3D animatable facial
avatars*, CAVW 2010), baked to UsdSkel blendshapes and glTF morph targets.

Importing the package registers the Autorig USD schema plugin before anything
else touches ``pxr.Usd`` (a plugin registered after the first stage exists is
only half-known to USD).
"""

from __future__ import annotations

__version__ = "0.1.0"

from .schema import plugin_path, register as _register_schema

_register_schema()

from .errors import AutorigError, InputError, NoFaceError, OutputError  # noqa: E402
from .head import Head, SourceMesh  # noqa: E402


def rig(input_path, output, **kwargs):
    """Rig a head end to end; see :func:`usd_autorig.pipeline.rig`.

    (Loading alone is ``from usd_autorig.load import load``: a package-level
    ``load`` function would be shadowed by the ``usd_autorig.load`` module.)
    """
    from .pipeline import rig as _rig

    return _rig(input_path, output, **kwargs)


__all__ = [
    "__version__",
    "AutorigError",
    "Head",
    "InputError",
    "NoFaceError",
    "OutputError",
    "SourceMesh",
    "plugin_path",
    "rig",
]
