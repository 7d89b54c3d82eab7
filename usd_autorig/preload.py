"""
preload.py
----------

Start-up time for the command line: the modules the later stages need (the renderer, the
solver, USD, the glTF writer) are imported on one background thread while the head loads and its
landmarks are found, so the imports overlap with file parsing, rendering and detection, which run
in native code. MediaPipe is not among them: it loads in the face detector's own process
(:mod:`usd_autorig.landmarks.detect`), which the landmark stage starts when it first needs it.
Starting that process here instead, first thing, was measured (``benchmarks/detector_start.py``):
the stage then waits less for it, but the whole rig took longer on a 2-core machine, where the
detector's start competes with these imports and the head's own work.

This is the one place that does it, and it is a switch: ``usdautorig rig`` turns it on; the
Python API (:func:`usd_autorig.pipeline.rig`) leaves it off unless asked (``preload=True``), so
a host application (a DCC's Python, a farm worker that imports the package once) never gets a
thread it did not ask for. ``USD_AUTORIG_PRELOAD=0`` turns it off everywhere.
"""

from __future__ import annotations

import importlib
import logging
import os
import threading

__all__ = ["MODULES", "enabled", "preload"]

log = logging.getLogger(__name__)

#: what the stages import, in the order they need it; ``module:function`` entries are imported,
#: then called (the GL platform is chosen before pyrender loads)
MODULES = ("usd_autorig.render.offscreen:gl_platform", "trimesh", "pyrender", "usd_autorig.muscles.predictor",
           "usd_autorig.muscles.layer", "igl", "usd_autorig.expressions.controls", "usd_autorig.simulation.model",
           "cholespy", "usd_autorig.expressions.recipes", "pxr.Usd", "pxr.UsdGeom", "pxr.UsdSkel", "pxr.UsdShade",
           "pxr.UsdUtils", "pxr.Kind", "usd_autorig.usd.asset", "usd_autorig.bake.usd", "usd_autorig.bake.gltf",
           "pygltflib", "PIL.Image", "usd_autorig.bake.sizes")


def enabled(requested: bool) -> bool:
    """Whether to preload: ``requested``, unless ``USD_AUTORIG_PRELOAD=0`` says no."""
    return requested and os.environ.get("USD_AUTORIG_PRELOAD", "1").strip() not in ("0", "false", "no", "off")


def preload(names: tuple[str, ...] = MODULES) -> threading.Thread:
    """Import ``names`` on a background thread and return it (started).

    A module that fails to import stops the thread quietly: the stage's own import raises the
    error later, with its context. The thread is not a daemon: when a stage fails early, the
    interpreter lets the imports finish before it exits instead of finalising under a
    half-loaded extension module.
    """

    def work():
        try:
            for name in names:
                module, _, call = name.partition(":")
                loaded = importlib.import_module(module)
                if call:
                    getattr(loaded, call)()
        except Exception as error:  # noqa: BLE001 - the stage's own import raises it, with its context
            log.debug("preload stopped at %s: %s", name, error)

    thread = threading.Thread(target=work, name="usd_autorig-preload", daemon=False)
    thread.start()
    return thread
