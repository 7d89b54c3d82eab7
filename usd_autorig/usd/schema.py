"""
schema.py
---------

The Autorig USD schema: registration of the codeless plugin and the names of
its prim types and properties.

The schema's source is ``schemas/schema.usda`` in the repository; the generated
``generatedSchema.usda`` and ``plugInfo.json`` ship inside the package in
``usd_autorig/_schema`` (see ``schemas/generate.py``). Hosts that do not import
this package (usdview, Houdini, Blender, Omniverse) load the same folder by
setting ``PXR_PLUGINPATH_NAME`` to :func:`plugin_path`.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "plugin_path",
    "register",
    "LANDMARKS",
    "LINEAR_MUSCLE",
    "SHEET_MUSCLE",
    "SPHINCTER_MUSCLE",
    "MUSCLE",
    "SKULL",
    "EXPRESSION",
    "RIG_API",
    "MUSCLE_TYPES",
]

_PLUGIN_DIR = Path(__file__).resolve().parents[1] / "_schema"

#: typed prim schemas
LANDMARKS = "AutorigLandmarks"
MUSCLE = "AutorigMuscle"  # abstract base
LINEAR_MUSCLE = "AutorigLinearMuscle"
SHEET_MUSCLE = "AutorigSheetMuscle"
SPHINCTER_MUSCLE = "AutorigSphincterMuscle"
SKULL = "AutorigSkull"
EXPRESSION = "AutorigExpression"
#: single-apply API schema for the head Mesh
RIG_API = "AutorigRigAPI"

MUSCLE_TYPES = (LINEAR_MUSCLE, SHEET_MUSCLE, SPHINCTER_MUSCLE)

_registered = False


def plugin_path() -> Path:
    """The folder holding ``plugInfo.json`` and ``generatedSchema.usda``.

    Put it on ``PXR_PLUGINPATH_NAME`` for a host that does not import
    ``usd_autorig``::

        export PXR_PLUGINPATH_NAME="$(python -c 'import usd_autorig; print(usd_autorig.plugin_path())')"
    """
    return _PLUGIN_DIR


def register() -> None:
    """Register the schema plugin with USD (idempotent).

    Must run before the first ``Usd.Stage`` is created in the process; the
    package ``__init__`` calls it on import.
    """
    global _registered
    if _registered:
        return
    if not (_PLUGIN_DIR / "plugInfo.json").is_file():
        raise RuntimeError(f"{_PLUGIN_DIR}: the Autorig schema plugin is missing (plugInfo.json)")
    from pxr import Plug

    Plug.Registry().RegisterPlugins([str(_PLUGIN_DIR)])
    _registered = True
