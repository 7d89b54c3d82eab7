"""The package's shape: imports flow one way between the stage packages, no module imports
itself back through others, and nothing on the rig path reaches training code.

The rule is the import-linter contract in ``pyproject.toml`` (``lint-imports`` runs it in
``make test``); these tests check the same order on the real import graph (grimp, the library
import-linter is built on) and prove that a planted upward import or cycle is caught.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

CHECK = r"""
import sys, tomllib
import grimp

layers = tomllib.load(open(sys.argv[1], "rb"))["tool"]["importlinter"]["contracts"][0]["layers"]
graph = grimp.build_graph("usd_autorig", cache_dir=None)
rank = {}
for i, layer in enumerate(layers):
    for name in layer.split("|"):
        rank[name.strip()] = len(layers) - i
def layer_of(module):
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in rank:
            return ".".join(parts[:k])
    return None
problems = []
for importer in sorted(graph.modules):
    for imported in sorted(graph.find_modules_directly_imported_by(importer)):
        a, b = layer_of(importer), layer_of(imported)
        if a and b and a != b and rank[a] < rank[b]:
            problems.append(f"upward: {importer} imports {imported}")
# cycles between modules (any length), found as strongly connected components
import itertools
index, low, stack, on, out, counter = {}, {}, [], set(), [], itertools.count()
sys.setrecursionlimit(10000)
def visit(v):
    index[v] = low[v] = next(counter); stack.append(v); on.add(v)
    for w in graph.find_modules_directly_imported_by(v):
        if w not in index:
            visit(w); low[v] = min(low[v], low[w])
        elif w in on:
            low[v] = min(low[v], index[w])
    if low[v] == index[v]:
        comp = []
        while True:
            w = stack.pop(); on.discard(w); comp.append(w)
            if w == v: break
        if len(comp) > 1:
            out.append(sorted(comp))
for v in sorted(graph.modules):
    if v not in index:
        visit(v)
for comp in out:
    if comp != ["usd_autorig"] and not all(m == "usd_autorig" or m.count(".") == 1 and m.endswith("__init__") for m in comp):
        problems.append("cycle: " + " <-> ".join(comp))
print("\n".join(problems))
"""


def _problems(package_parent: Path) -> list[str]:
    """Upward imports and cycles in the ``usd_autorig`` found under ``package_parent``."""
    result = subprocess.run([sys.executable, "-c", CHECK, str(ROOT / "pyproject.toml")], cwd=package_parent,
                            env={"PYTHONPATH": str(package_parent), "PATH": "/usr/bin:/bin"},
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return [line for line in result.stdout.splitlines() if line]


def _copy(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "usd_autorig", tmp_path / "usd_autorig",
                    ignore=shutil.ignore_patterns("__pycache__", "_data", "_schema"))
    return tmp_path


def test_the_contract_names_every_stage_package():
    layers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]["layers"]
    named = {n.strip().removeprefix("usd_autorig.") for layer in layers for n in layer.split("|")}
    packages = {p.name for p in (ROOT / "usd_autorig").iterdir() if (p / "__init__.py").is_file()}
    assert packages <= named, packages - named


def test_imports_flow_one_way_without_cycles():
    assert _problems(ROOT) == []


def test_a_planted_upward_import_is_caught(tmp_path):
    root = _copy(tmp_path)
    surface = root / "usd_autorig" / "geometry" / "surface.py"
    surface.write_text(surface.read_text() + "\nfrom usd_autorig.pipeline import rig  # planted\n")
    problems = _problems(root)
    assert "upward: usd_autorig.geometry.surface imports usd_autorig.pipeline" in problems


def test_a_planted_cycle_inside_a_stage_is_caught(tmp_path):
    root = _copy(tmp_path)
    scheme = root / "usd_autorig" / "landmarks" / "scheme.py"
    scheme.write_text(scheme.read_text() + "\nfrom usd_autorig.landmarks import stage  # planted\n")
    problems = _problems(root)
    assert any(p.startswith("cycle:") and "usd_autorig.landmarks.scheme" in p and "usd_autorig.landmarks.stage" in p
               for p in problems), problems


def test_the_rig_path_never_imports_training():
    """A process that rigs imports no training module and no scikit-learn (checked for real)."""
    code = ("import sys, usd_autorig.pipeline, usd_autorig.cli.rig, usd_autorig.muscles.layer, usd_autorig.bake.gltf\n"
            "bad = sorted(m for m in sys.modules if m.startswith(('usd_autorig.training', 'sklearn', 'cca_zoo')))\n"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
