"""
inputs.py
---------

What a batch rigs: the command line's files, folders, globs and manifests turned into one
:class:`HeadJob` per head, each with its own name (its output folder) and options.

A manifest is a ``.csv`` (a header row, then one row per head) or a ``.json`` (a list of objects,
or ``{"heads": [...]}``) with the columns of :data:`MANIFEST_COLUMNS`; ``input`` is required, the
rest default to the command line's options. Relative paths in a manifest are taken from the
manifest's own folder.
"""

from __future__ import annotations

import csv
import glob
import json
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from usd_autorig.errors import InputError, UsageError
from usd_autorig.io.confine import DEFAULT_MAX_TRIANGLES
from usd_autorig.io.load import SUPPORTED_EXTENSIONS
from usd_autorig.pipeline import DEFAULT_SHAPES

__all__ = ["HeadJob", "MANIFEST_COLUMNS", "collect", "outputs"]

#: the columns a manifest row may set
MANIFEST_COLUMNS = ("input", "name", "shapes", "predictor", "gltf", "usdz", "preview", "hero", "profile", "jaw",
                    "mouth_bag", "units", "strict", "max_triangles")
_TEXT_COLUMNS = ("profile", "jaw", "units")
_FLAG_COLUMNS = ("gltf", "usdz", "preview", "hero", "mouth_bag", "strict")
MANIFEST_EXTENSIONS = (".csv", ".json")
#: the batch's own files in its folder: no head may take these names
RESERVED = ("summary.json", "summary.csv", "index.html")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
_TRUE, _FALSE = ("1", "true", "yes", "on"), ("", "0", "false", "no", "off")


@dataclass(frozen=True, slots=True)
class HeadJob:
    """One head of a batch.

    Attributes
    ----------
    name : str
        The head's output folder under the batch's folder, and its files' stem.
    input : Path
        The head file, absolute.
    shapes : str
        The shape selection, as ``usdautorig rig --shapes`` takes it.
    predictor : str or None
        A predictor file (absolute), ``"default"``, ``"none"`` or None (the default).
    gltf, usdz, preview, hero : bool
        Also write a ``.glb``; write the rig as ``.usdz`` rather than ``.usdc``; write the
        contact sheet; also write the hero sheet.
    profile, jaw, mouth_bag, units
        As ``usdautorig rig --profile``, ``--jaw``, ``--no-mouth-bag`` (False) and ``--units`` take them
        (``arkit`` writes the rig as ``.usdz``, with its ``<name>_rig.usda`` sidecar).
    strict, max_triangles
        As ``usdautorig rig --strict`` and ``--max-triangles``: refuse an input that names a file
        outside its folder; refuse an input with more triangles.
    """

    name: str
    input: Path
    shapes: str = DEFAULT_SHAPES
    predictor: str | None = None
    gltf: bool = False
    usdz: bool = False
    preview: bool = True
    hero: bool = False
    profile: str = "full"
    jaw: str = "blendshape"
    mouth_bag: bool = True
    units: str | None = None
    strict: bool = False
    max_triangles: int = DEFAULT_MAX_TRIANGLES


def outputs(job: HeadJob, outdir: str | Path) -> dict[str, Path | None]:
    """The head's output paths: ``usd``, ``rig_layer`` (the arkit profile's sidecar), ``gltf``,
    ``preview``, ``hero``, ``report`` and ``view`` (None when not written), as the head's report lists them."""
    folder = Path(outdir).absolute() / job.name
    arkit = job.profile == "arkit"
    return {"usd": folder / f"{job.name}{'.usdz' if job.usdz or arkit else '.usdc'}",
            "rig_layer": folder / f"{job.name}_rig.usda" if arkit else None,
            "gltf": folder / f"{job.name}.glb" if job.gltf else None,
            "preview": folder / f"{job.name}_sheet.png" if job.preview else None,
            "hero": folder / f"{job.name}_hero.png" if job.hero else None,
            "report": folder / f"{job.name}_report.json",
            "view": None}


def _flag(value, column: str, where: Path) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise UsageError(f"column '{column}': expected true or false, not {value!r}", where)


def _count(value, column: str, where: Path) -> int:
    text = str(value).strip()
    if isinstance(value, bool) or not re.fullmatch(r"\d+", text) or int(text) < 1:
        raise UsageError(f"column '{column}': expected a positive whole number, not {value!r}", where)
    return int(text)


def _manifest_rows(path: Path) -> list[dict]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read the manifest: {error}", path) from None
    if path.suffix.lower() == ".csv":
        rows = list(csv.DictReader(text.splitlines()))
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise InputError(f"not valid JSON: {error}", path) from None
        rows = data.get("heads") if isinstance(data, Mapping) else data
        if not isinstance(rows, list) or not all(isinstance(r, Mapping) for r in rows):
            raise InputError('a JSON manifest is a list of objects or {"heads": [...]}', path)
    for number, row in enumerate(rows, 1):
        unknown = sorted(str(k) for k in row if k not in MANIFEST_COLUMNS)
        if unknown:
            raise UsageError(f"row {number}: unknown column(s) {', '.join(unknown)}; "
                             f"a manifest has {', '.join(MANIFEST_COLUMNS)}", path)
        if not str(row.get("input") or "").strip():
            raise UsageError(f"row {number}: no input", path)
    return [dict(r) for r in rows]


def _from_manifest(path: Path, defaults: HeadJob) -> list[tuple[HeadJob, bool]]:
    jobs = []
    for row in _manifest_rows(path):
        source = Path(str(row["input"]).strip())
        source = source if source.is_absolute() else path.parent / source
        if not source.is_file():
            raise UsageError(f"no such head file: {source}", path)
        predictor = str(row.get("predictor") or "").strip() or defaults.predictor
        if predictor and predictor.lower() not in ("default", "none") and not Path(predictor).is_absolute():
            predictor = str((path.parent / predictor).absolute())
        job = replace(defaults, name=str(row.get("name") or "").strip(), input=source.absolute(),
                      shapes=str(row.get("shapes") or "").strip() or defaults.shapes, predictor=predictor,
                      **{k: _flag(row[k], k, path) for k in _FLAG_COLUMNS if row.get(k) not in (None, "")},
                      **{k: str(row[k]).strip() for k in _TEXT_COLUMNS if str(row.get(k) or "").strip()},
                      **({"max_triangles": _count(row["max_triangles"], "max_triangles", path)}
                         if str(row.get("max_triangles") or "").strip() else {}))
        jobs.append((job, bool(job.name)))
    return jobs


def _expand(item: str) -> list[Path]:
    path = Path(item)
    if path.is_dir():
        return sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in SUPPORTED_EXTENSIONS)
    if path.is_file():
        return [path]
    if glob.has_magic(item):
        found = sorted(Path(p) for p in glob.glob(item, recursive=True))
        return [p for p in found if p.is_file() and p.suffix.lower() in SUPPORTED_EXTENSIONS + MANIFEST_EXTENSIONS]
    raise UsageError(f"no such file or folder: {item}")


def _safe_name(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._-")
    return name or "head"


def collect(items: Iterable[str | Path], defaults: HeadJob | None = None) -> list[HeadJob]:
    """The heads that ``items`` name, in order, each with a unique name.

    Parameters
    ----------
    items : iterable of str or Path
        Head files, folders (their head files, not recursively), globs (``**`` recurses) and
        manifests (``.csv``, ``.json``).
    defaults : HeadJob, optional
        The options of heads a manifest does not set (its ``name`` and ``input`` are ignored).

    Returns
    -------
    list of HeadJob
        One per head. Names come from the manifest's ``name`` column or the file's stem; stems
        that collide take their folder's name in front (``bob_head``, ``alice_head``).

    Raises
    ------
    UsageError
        Nothing to rig, a missing path, a glob that matches nothing, a bad manifest row, an
        invalid or repeated name, or one head file listed twice.
    """
    defaults = defaults or HeadJob(name="", input=Path())
    found: list[tuple[HeadJob, bool]] = []  # (job, named by a manifest)
    for item in items:
        item = str(item)
        paths = _expand(item)
        if not paths:
            raise UsageError(f"matches no head file: {item}")
        for path in paths:
            if path.suffix.lower() in MANIFEST_EXTENSIONS:
                found.extend(_from_manifest(path, defaults))
            else:
                found.append((replace(defaults, name="", input=path.absolute()), False))
    if not found:
        raise UsageError("no heads to rig")
    stems: dict[str, int] = {}
    for job, named in found:
        if not named:
            stems[_safe_name(job.input.stem)] = stems.get(_safe_name(job.input.stem), 0) + 1
    jobs, seen, sources = [], {}, {}
    for job, named in found:
        if named:
            name = job.name
            if not _NAME.match(name):
                raise UsageError(f"'{name}' is not a usable head name (letters, digits, '.', '_', '-')")
        else:
            stem = _safe_name(job.input.stem)
            name = stem if stems[stem] == 1 else _safe_name(f"{job.input.parent.name}_{job.input.stem}")
        if name.lower() in RESERVED:
            raise UsageError(f"'{name}' is the name of a file of the batch itself; name the head otherwise")
        key = replace(job, name="")
        if key in sources:
            raise UsageError(f"{job.input} is listed twice (as {sources[key]} and {name})")
        if name.lower() in seen:
            raise UsageError(f"two heads are named '{name}' ({seen[name.lower()]} and {job.input}); "
                             "name them in a manifest")
        seen[name.lower()] = job.input
        sources[key] = name
        jobs.append(replace(job, name=name))
    return jobs
