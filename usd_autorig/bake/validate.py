"""
validate.py
-----------

Check a written rig, USD or glTF, the way its consumers will read it.

USD (``.usd``, ``.usda``, ``.usdc``, ``.usdz``): every validator of
``pxr.UsdValidation``; the Autorig schema (every ``Autorig*`` prim type and
applied API known to USD, every property the schema defines authored with the
schema's type); the UsdSkel contract, by evaluation on an in-memory flattened
copy (the user's file is only opened for reading): every bound mesh is inside a
SkelRoot with a Skeleton, its ``skel:blendShapes`` and
``skel:blendShapeTargets`` agree, and ``UsdSkel.BlendShapeQuery`` deforms the
mesh by exactly the stored offsets of each shape; the animation source is a
SkelAnimation whose shape weights match its shape names.

glTF (``.glb``, ``.gltf``): the Khronos glTF-Validator (zero errors, zero
warnings) and our own structural checks (same morph target count on every
primitive, ``mesh.weights`` and ``mesh.extras.targetNames`` of that length,
unique names, morph accessor counts, POSITION min/max equal to the data).

Where the glTF-Validator is looked for, never in the current folder:

1. ``$USD_AUTORIG_GLTF_VALIDATOR`` (the ``gltf-validator`` npm package folder,
   or a folder holding ``node_modules/gltf-validator``);
2. the pinned copy of the source checkout this package runs from
   (``.tools/node/node_modules``, installed by ``bash .ci/consumers.sh``);
3. the pinned copy in the user cache (``$XDG_CACHE_HOME/usd_autorig``, else
   ``~/.cache/usd_autorig``), installed there from the npm registry on first
   use when ``npm`` is on ``PATH``.

Node is ``$USD_AUTORIG_NODE`` or ``node`` on ``PATH``; without it the
validation stops with a message saying how to install it.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError, ValidationError

__all__ = [
    "GLTF_SUFFIXES",
    "Report",
    "USD_SUFFIXES",
    "find_gltf_validator",
    "install_gltf_validator",
    "validate",
    "validate_gltf",
    "validate_usd",
    "validator_cache",
]

log = logging.getLogger(__name__)

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
GLTF_SUFFIXES = (".glb", ".gltf")
VALIDATOR_VERSION = "2.0.0-dev.3.10"
_SCRIPT = Path(__file__).resolve().parents[1] / "_data" / "gltf_validate.js"
#: stored offsets must come back from UsdSkel within this, relative to the largest offset (float32 sums)
_EVAL_TOLERANCE = 1e-5


@dataclass(frozen=True, slots=True)
class Report:
    """The outcome of validating one file.

    Attributes
    ----------
    path : str
    kind : str
        ``"usd"`` or ``"gltf"``.
    problems : tuple of str
        Everything that fails; empty when the file is clean.
    checks : tuple of str
        What was run.
    """

    path: str
    kind: str
    problems: tuple[str, ...]
    checks: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.problems


def validate(path, *, khronos: bool = True) -> Report:
    """Validate a USD or glTF file (chosen by its extension).

    Raises
    ------
    InputError
        The file is missing, has an unknown extension, cannot be opened, or a killed run's
        unfinished commit names it (:func:`usd_autorig.io.atomic.unfinished_commit`).
    ValidationError
        ``khronos`` is set and the glTF-Validator or Node is not installed.
    """
    from usd_autorig.io.atomic import UNFINISHED, unfinished_commit

    p = Path(path)
    if not p.is_file():
        raise InputError("no such file", p)
    journal = unfinished_commit(p)
    if journal is not None:
        raise InputError(UNFINISHED.format(journal=journal.name), p)
    suffix = p.suffix.lower()
    if suffix in USD_SUFFIXES:
        return validate_usd(p)
    if suffix in GLTF_SUFFIXES:
        return validate_gltf(p, khronos=khronos)
    raise InputError(f"not a USD or glTF file (extension {suffix or 'none'})", p)


# --------------------------------------------------------------------------- USD


def _open_stage(path: Path):
    from pxr import Tf, Usd

    try:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    except Tf.ErrorException as error:
        raise InputError(f"cannot be opened as USD: {str(error).strip().splitlines()[-1]}", path) from None
    if stage is None:
        raise InputError("cannot be opened as USD", path)
    return stage


def validate_usd(path) -> Report:
    """Validate a USD rig; see the module docstring."""
    from pxr import Usd, UsdValidation

    import usd_autorig  # noqa: F401  (schema registered before Usd is used)

    path = Path(path)
    stage = _open_stage(path)
    problems: list[str] = []
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    for error in UsdValidation.ValidationContext(validators).Validate(stage):
        if error.HasNoError():
            continue
        sites = ", ".join(str(s.GetPrim().GetPath()) for s in error.GetSites() if s.IsPrim()) or "stage"
        problems.append(f"{error.GetValidator().GetMetadata().name}: {error.GetMessage()} [{sites}]")
    problems += _schema_problems(stage)
    copy = Usd.Stage.Open(stage.Flatten())  # in memory: evaluation never touches the file
    problems += _skel_problems(copy)
    checks = (f"UsdValidation ({len(validators)} validators)", "Autorig schema", "UsdSkel evaluation")
    return Report(str(path), "usd", tuple(problems), checks)


def _attr_def_type(prim_def, name):
    a = prim_def.GetAttributeDefinition(name)
    return str(a.GetTypeName()) if a else None


def _schema_problems(stage) -> list[str]:
    from pxr import Usd

    from usd_autorig.usd.schema import RIG_API

    registry = Usd.SchemaRegistry()
    problems = []
    rig_def = registry.FindAppliedAPIPrimDefinition(RIG_API)
    # the API's own properties (autorig:skin, ...): other autorig:* data (an expression's solved
    # autorig:offsets) belongs to the prim that holds it
    rig_props = set(rig_def.GetPropertyNames()) if rig_def else set()
    for prim in stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)):
        type_name = str(prim.GetTypeName())
        defs = []
        if type_name.startswith("Autorig"):
            d = registry.FindConcretePrimDefinition(type_name)
            if d is None:
                abstract = registry.FindAbstractPrimDefinition(type_name)
                why = "an abstract type" if abstract else "unknown (is the Autorig schema plugin loaded?)"
                problems.append(f"{prim.GetPath()}: prim type {type_name} is {why}")
            else:
                defs.append(d)
        for api in prim.GetAppliedSchemas():
            if api.startswith("Autorig"):
                d = registry.FindAppliedAPIPrimDefinition(api)
                if d is None:
                    problems.append(f"{prim.GetPath()}: applied schema {api} is unknown (is the Autorig plugin loaded?)")
                else:
                    defs.append(d)
        has_rig_props = any(p.GetName() in rig_props for p in prim.GetAuthoredProperties())
        if has_rig_props and RIG_API not in prim.GetAppliedSchemas():
            problems.append(f"{prim.GetPath()}: has autorig:* properties but no {RIG_API}")
        for d in defs:
            for attr in prim.GetAuthoredAttributes():
                want = _attr_def_type(d, attr.GetName())
                if want is None:
                    continue
                # USD reports the schema's type for a builtin: look at what the layers hold
                authored = {str(spec.typeName) for spec in attr.GetPropertyStack(Usd.TimeCode.Default())}
                for got in sorted(authored - {want}):
                    problems.append(f"{prim.GetPath()}: {attr.GetName()} is authored as {got}, the schema says {want}")
    return problems


def _skel_problems(stage) -> list[str]:
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    problems = []
    cache = UsdSkel.Cache()
    roots = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    for r in roots:
        cache.Populate(UsdSkel.Root(r), Usd.PrimDefaultPredicate)
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        binding = UsdSkel.BindingAPI(prim)
        tokens_attr = binding.GetBlendShapesAttr()
        targets_rel = binding.GetBlendShapeTargetsRel()
        if not (tokens_attr and tokens_attr.HasAuthoredValue()) and not (targets_rel and targets_rel.GetTargets()):
            continue
        where = str(prim.GetPath())
        if not prim.HasAPI(UsdSkel.BindingAPI):
            problems.append(f"{where}: has blendshape bindings but no SkelBindingAPI")
        tokens = list(tokens_attr.Get() or []) if tokens_attr else []
        targets = list(targets_rel.GetTargets()) if targets_rel else []
        if len(tokens) != len(targets):
            problems.append(f"{where}: {len(tokens)} skel:blendShapes but {len(targets)} skel:blendShapeTargets")
            continue
        if len(set(tokens)) != len(tokens):
            problems.append(f"{where}: skel:blendShapes has duplicate names")
        if not any(prim.GetPath().HasPrefix(r.GetPath()) for r in roots):
            problems.append(f"{where}: bound blendshapes outside any SkelRoot are ignored by UsdSkel")
            continue
        query = cache.GetSkinningQuery(prim)
        if not query or not query.HasBlendShapes():
            problems.append(f"{where}: UsdSkel finds no blendshapes (no Skeleton bound?)")
            continue
        skel = binding.GetInheritedSkeleton()
        if not skel:
            problems.append(f"{where}: no Skeleton bound (skel:skeleton)")
        points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), dtype=np.float64)
        n = len(points)
        shape_ok = True
        for t, target in zip(tokens, targets):
            sp = stage.GetPrimAtPath(target)
            if not sp or not sp.IsA(UsdSkel.BlendShape):
                problems.append(f"{where}: blendshape {t!r} targets {target}, which is not a BlendShape")
                shape_ok = False
                continue
            bs = UsdSkel.BlendShape(sp)
            off = bs.GetOffsetsAttr().Get() or []
            noff = bs.GetNormalOffsetsAttr().Get()
            idx = bs.GetPointIndicesAttr().Get()
            want = len(idx) if idx is not None and bs.GetPointIndicesAttr().HasAuthoredValue() else n
            if len(off) != want:
                problems.append(f"{target}: {len(off)} offsets for {want} points")
                shape_ok = False
            if noff is not None and len(noff) not in (0, len(off)):
                problems.append(f"{target}: {len(noff)} normalOffsets for {len(off)} offsets")
            if idx is not None and len(idx) and (min(idx) < 0 or max(idx) >= n):
                problems.append(f"{target}: pointIndices outside 0..{n - 1}")
                shape_ok = False
        if not shape_ok:
            continue
        bsq = UsdSkel.BlendShapeQuery(binding)
        point_indices = bsq.ComputeBlendShapePointIndices()
        sub_offsets = bsq.ComputeSubShapePointOffsets()
        scale = max(float(np.abs(np.array(o)).max(initial=0.0)) for o in sub_offsets) if sub_offsets else 0.0
        for k, (t, target) in enumerate(zip(tokens, targets)):
            weights = np.zeros(len(tokens), dtype=np.float32)
            weights[k] = 1.0
            sub_w, bs_idx, sub_idx = bsq.ComputeSubShapeWeights(Vt.FloatArray.FromNumpy(weights))
            deformed = Vt.Vec3fArray.FromNumpy(points.astype(np.float32))
            bsq.ComputeDeformedPoints(sub_w, bs_idx, sub_idx, point_indices, sub_offsets, deformed)
            got = np.array(deformed, dtype=np.float64) - points.astype(np.float32).astype(np.float64)
            expected = np.zeros_like(points)
            bs = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
            off = np.array(bs.GetOffsetsAttr().Get(), dtype=np.float64).reshape(-1, 3)
            idx = bs.GetPointIndicesAttr().Get() if bs.GetPointIndicesAttr().HasAuthoredValue() else None
            if idx is None:
                expected[:] = off
            else:
                np.add.at(expected, np.asarray(idx, dtype=np.int64), off)
            err = float(np.abs(got - expected).max(initial=0.0))
            if err > _EVAL_TOLERANCE * max(scale, 1e-12) + 1e-7 * float(np.abs(points).max(initial=1.0)):
                problems.append(f"{where}: UsdSkel applies {t!r} off its stored offsets by {err:.3g}")
    # animation sources
    for prim in stage.Traverse():
        if not prim.HasAPI(UsdSkel.BindingAPI):
            continue
        rel = UsdSkel.BindingAPI(prim).GetAnimationSourceRel()
        for target in (rel.GetTargets() if rel else []):
            ap = stage.GetPrimAtPath(target)
            if not ap or not ap.IsA(UsdSkel.Animation):
                problems.append(f"{prim.GetPath()}: skel:animationSource {target} is not a SkelAnimation")
                continue
            anim = UsdSkel.Animation(ap)
            names = list(anim.GetBlendShapesAttr().Get() or [])
            attr = anim.GetBlendShapeWeightsAttr()
            times = attr.GetTimeSamples() or [Usd.TimeCode.Default()]
            for t in times:
                w = attr.Get(t)
                if w is not None and len(w) != len(names):
                    problems.append(f"{target}: {len(w)} blendShapeWeights at time {t} for {len(names)} blendShapes")
                    break
    return problems


# --------------------------------------------------------------------------- glTF


#: the source checkout this package runs from (its pinned consumers live in .tools/ there)
_CHECKOUT = Path(__file__).resolve().parents[2]


def validator_cache() -> Path:
    """Folder of the user-cache copy of the pinned glTF-Validator (an npm ``--prefix``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "usd_autorig" / f"gltf-validator-{VALIDATOR_VERSION}"


def _pinned(package: Path) -> bool:
    try:
        return json.loads((package / "package.json").read_text()).get("version") == VALIDATOR_VERSION
    except (OSError, ValueError):
        return False


def find_gltf_validator() -> tuple[str | None, Path | None]:
    """(node executable, gltf-validator package folder); either None when not found.

    Looks where the module docstring says, never in the current folder; does not install.
    """
    node = os.environ.get("USD_AUTORIG_NODE") or shutil.which("node")
    env = os.environ.get("USD_AUTORIG_GLTF_VALIDATOR")
    if env:
        e = Path(env)
        found = next((c for c in (e, e / "node_modules" / "gltf-validator") if (c / "package.json").is_file()), None)
        return node, found
    candidates = [validator_cache() / "node_modules" / "gltf-validator"]
    if (_CHECKOUT / "pyproject.toml").is_file():
        candidates.insert(0, _CHECKOUT / ".tools" / "node" / "node_modules" / "gltf-validator")
    package = next((c for c in candidates if (c / "package.json").is_file() and _pinned(c)), None)
    return node, package


def install_gltf_validator() -> Path:
    """Install the pinned glTF-Validator from the npm registry into :func:`validator_cache`; its package folder.

    Raises
    ------
    ValidationError
        ``npm`` is not on ``PATH`` or the install failed.
    """
    npm = shutil.which("npm")
    if npm is None:
        raise ValidationError(_install_hint(node_missing=shutil.which("node") is None))
    prefix = validator_cache()
    prefix.mkdir(parents=True, exist_ok=True)
    if not (prefix / "package.json").is_file():
        (prefix / "package.json").write_text('{"name": "usd-autorig-validator", "private": true}\n')
    log.info("installing gltf-validator %s from the npm registry into %s (once)", VALIDATOR_VERSION, prefix)
    run = subprocess.run([npm, "install", "--prefix", str(prefix), "--no-audit", "--no-fund", "--loglevel=error",
                          f"gltf-validator@{VALIDATOR_VERSION}"], capture_output=True, text=True, timeout=900,
                         check=False)
    package = prefix / "node_modules" / "gltf-validator"
    if run.returncode != 0 or not _pinned(package):
        raise ValidationError(f"npm could not install gltf-validator@{VALIDATOR_VERSION} into {prefix}: "
                              f"{(run.stderr or run.stdout).strip()[-500:] or run.returncode}")
    return package


def _install_hint(node_missing: bool = False) -> str:
    """How to get the Khronos validator, in one line short enough to be shown whole (messages are
    cut at 300 characters)."""
    head = "Node.js is not installed (`apt-get install nodejs npm`, or set USD_AUTORIG_NODE); " if node_missing else ""
    return (head + f"gltf-validator {VALIDATOR_VERSION} installs from the npm registry into {validator_cache()} on "
            "first use, or by `bash .ci/consumers.sh`, or set USD_AUTORIG_GLTF_VALIDATOR (--no-khronos: our checks only)")


def _khronos_problems(path: Path) -> list[str]:
    node, package = find_gltf_validator()
    if node is None:
        raise ValidationError(_install_hint(node_missing=True), path)
    if package is None:
        if os.environ.get("USD_AUTORIG_GLTF_VALIDATOR"):
            raise ValidationError("USD_AUTORIG_GLTF_VALIDATOR names no gltf-validator package folder", path)
        package = install_gltf_validator()
    run = subprocess.run(
        [node, str(_SCRIPT), str(package), str(path)], capture_output=True, text=True, timeout=600, check=False
    )
    if run.returncode != 0:
        raise ValidationError(f"glTF-Validator did not run: {run.stderr.strip() or run.returncode}", path)
    report = json.loads(run.stdout)
    problems = []
    for m in report.get("issues", {}).get("messages", []):
        if m.get("severity", 3) <= 1:
            level = "error" if m["severity"] == 0 else "warning"
            problems.append(f"glTF-Validator {level} {m['code']}: {m['message']} [{m.get('pointer', '')}]")
    return problems


def validate_gltf(path, *, khronos: bool = True) -> Report:
    """Validate a glTF rig; see the module docstring."""
    path = Path(path)
    try:
        import pygltflib

        gltf = pygltflib.GLTF2().load(str(path))
        if gltf is None:
            raise ValueError("not glTF")
        if path.suffix.lower() == ".gltf":
            with warnings.catch_warnings():  # "file orphaned": we only read it into memory
                warnings.simplefilter("ignore", UserWarning)
                gltf.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    except Exception as error:  # pygltflib raises many types on bad bytes
        raise InputError(f"cannot be read as glTF: {error}", path) from None
    problems = _khronos_problems(path) if khronos else []
    try:
        problems += _structure_problems(gltf)
    except Exception as error:  # malformed references while reading data
        problems.append(f"unreadable structure: {type(error).__name__}: {error}")
    checks = (("Khronos glTF-Validator",) if khronos else ()) + ("morph target structure",)
    return Report(str(path), "gltf", tuple(problems), checks)


def _structure_problems(gltf) -> list[str]:
    from usd_autorig.bake.gltf import read_accessor

    problems = []
    for mi, mesh in enumerate(gltf.meshes):
        counts = [len(p.targets or []) for p in mesh.primitives]
        where = f"mesh {mi} ({mesh.name or 'unnamed'})"
        if len(set(counts)) > 1:
            problems.append(f"{where}: primitives have different morph target counts {counts}")
        n_targets = max(counts, default=0)
        if n_targets == 0:
            continue
        names = (mesh.extras or {}).get("targetNames") if isinstance(mesh.extras, dict) else None
        if names is None:
            problems.append(f"{where}: no mesh.extras.targetNames")
        else:
            if len(names) != n_targets:
                problems.append(f"{where}: {len(names)} targetNames for {n_targets} morph targets")
            if len(set(names)) != len(names):
                problems.append(f"{where}: duplicate targetNames")
        if mesh.weights is None or len(mesh.weights) != n_targets:
            problems.append(f"{where}: mesh.weights has {len(mesh.weights or [])} entries for {n_targets} targets")
        for pi, prim in enumerate(mesh.primitives):
            base_pos = prim.attributes.POSITION
            if base_pos is None:
                problems.append(f"{where} primitive {pi}: no POSITION")
                continue
            count = gltf.accessors[base_pos].count
            for ti, target in enumerate(prim.targets or []):
                for attr, index in sorted(target.items()):
                    if getattr(prim.attributes, attr, None) is None:
                        problems.append(f"{where} primitive {pi} target {ti}: {attr} has no base attribute")
                    acc = gltf.accessors[index]
                    if acc.count != count:
                        problems.append(f"{where} primitive {pi} target {ti}: {attr} count {acc.count} != {count}")
                    if attr == "POSITION":
                        problems += _minmax_problems(gltf, index, read_accessor, f"{where} primitive {pi} target {ti}")
            problems += _minmax_problems(gltf, base_pos, read_accessor, f"{where} primitive {pi} base")
    for ai, anim in enumerate(gltf.animations):
        for ch in anim.channels:
            if ch.target.path != "weights" or ch.target.node is None:
                continue
            node = gltf.nodes[ch.target.node]
            if node.mesh is None:
                problems.append(f"animation {ai}: weights channel on node {ch.target.node} without a mesh")
                continue
            n_targets = max((len(p.targets or []) for p in gltf.meshes[node.mesh].primitives), default=0)
            sampler = anim.samplers[ch.sampler]
            n_in = gltf.accessors[sampler.input].count
            n_out = gltf.accessors[sampler.output].count
            if n_out != n_in * n_targets:
                problems.append(f"animation {ai}: {n_out} weight values for {n_in} keys x {n_targets} targets")
    return problems


def _minmax_problems(gltf, index, read_accessor, where) -> list[str]:
    acc = gltf.accessors[index]
    if not acc.min or not acc.max:  # pygltflib reads a missing min/max as []
        return [f"{where}: POSITION accessor {index} has no min/max"]
    data = read_accessor(gltf, index).astype(np.float32)
    lo, hi = data.min(axis=0), data.max(axis=0)
    if not (np.array_equal(np.float32(acc.min), lo) and np.array_equal(np.float32(acc.max), hi)):
        return [f"{where}: POSITION accessor {index} min/max differ from its data"]
    return []
