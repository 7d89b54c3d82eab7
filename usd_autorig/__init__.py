"""
usd_autorig
-----------

Automatic muscle-based facial rigs from a static head mesh (after Gao, Zhao,
Hao, Sezgin & Dodgson, *Automatic construction of 3D animatable facial
avatars*, CAVW 2010), baked to UsdSkel blendshapes and glTF morph targets.

The whole job is :func:`usd_autorig.pipeline.rig`; loading alone is
:func:`usd_autorig.io.load.load`. Importing the package registers the Autorig USD schema plugin before anything
else touches ``pxr.Usd`` (a plugin registered after the first stage exists is
only half-known to USD).
"""

from __future__ import annotations

__version__ = "0.1.0"

from usd_autorig.usd.schema import plugin_path
from usd_autorig.usd.schema import register as _register_schema

_register_schema()

from usd_autorig.errors import AutorigError, InputError, NoFaceError, OutputError  # noqa: E402
from usd_autorig.head import Head, SourceMesh  # noqa: E402

__all__ = [
    "__version__",
    "AutorigError",
    "Head",
    "InputError",
    "NoFaceError",
    "OutputError",
    "SourceMesh",
    "plugin_path",
]
