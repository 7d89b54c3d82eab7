"""
deferred_imports.py
-------------------

Stand-ins for modules that a dependency imports at its own import time but that
the rig never uses: MediaPipe imports matplotlib, ``matplotlib.pyplot`` and
OpenCV for its drawing helpers (0.8 s of imports on every run, for functions
detection never calls).

:func:`standing_in` puts a stand-in in ``sys.modules`` for each named module
the process has not imported yet, for as long as the ``with`` block runs (the
dependency's import). A stand-in imports the real module the first time any
of its attributes is asked for, and answers from it from then on; after the
block, the names import normally for everyone. So the only trace is the
dependency's own reference to the stand-in, which behaves as the module.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.machinery
import importlib.util
import sys
import threading
import types

__all__ = ["standing_in"]

_LOCK = threading.Lock()


class _ImportedOnUse(types.ModuleType):
    """Stands for a module until one of its attributes is asked for."""

    def __init__(self, spec):
        super().__init__(spec.name)
        self.__spec__ = spec  # what the import system reads of a module it finds in sys.modules

    def __getattr__(self, attr):
        name = self.__spec__.name
        with _LOCK:
            if sys.modules.get(name) is self:
                del sys.modules[name]
        return getattr(importlib.import_module(name), attr)


def _spec(name: str, parents: dict):
    """The module spec of ``name``, found without importing anything (a submodule is looked up in
    its parent's folders)."""
    parent, _, child = name.rpartition(".")
    try:
        if not parent:
            return importlib.util.find_spec(name)
        parent_spec = parents.get(parent) or _spec(parent, parents)
        if parent_spec is None or parent_spec.submodule_search_locations is None:
            return None
        return importlib.machinery.PathFinder.find_spec(name, list(parent_spec.submodule_search_locations))
    except (ImportError, ValueError):
        return None


@contextlib.contextmanager
def standing_in(*names: str):
    """Stand-ins for the modules ``names`` (parents before their submodules) while the block runs.

    A name already imported, or one that cannot be found, is left alone; a
    submodule stands in only with its parent.
    """
    placed: dict[str, _ImportedOnUse] = {}
    specs: dict = {}
    with _LOCK:
        for name in names:
            parent = name.rpartition(".")[0]
            if name in sys.modules or (parent and parent not in placed):
                continue
            spec = _spec(name, specs)
            if spec is None:
                continue
            specs[name] = spec
            placed[name] = sys.modules[name] = _ImportedOnUse(spec)
            if parent:  # ``import a.b as c`` reads b from a
                placed[parent].__dict__[name.rpartition(".")[2]] = placed[name]
    try:
        yield
    finally:
        with _LOCK:
            for name, stand_in in placed.items():
                if sys.modules.get(name) is stand_in:
                    del sys.modules[name]
