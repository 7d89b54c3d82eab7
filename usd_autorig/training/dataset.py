"""
dataset.py
----------

Training sets of rigged heads: build them from the shared ICT-FaceKit and
MakeHuman heads, and read any such folder back as arrays.

A training set is a folder of ``.usda`` files, one rigged head each: the head
mesh, ``AutorigLandmarks`` prims (``gao37`` and ``mediapipe478``) detected by
our own landmark pipeline on that head, and ``AutorigLinearMuscle`` /
``AutorigSheetMuscle`` / ``AutorigSphincterMuscle`` prims (origin, insertion,
anchors and properties), linked from the skin mesh's ``AutorigRigAPI``: written
and read by the rig's own writer and reader (:mod:`usd_autorig.usd.rig`).
A ``dataset.json`` beside them records how the set was made. Nothing else is
required: a studio's own rigged heads in this schema form a training set too.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import InputError, OutputError
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.muscles.specs import MUSCLE_NAMES
from usd_autorig.usd.rig import author_rig, read_rig

__all__ = [
    "Dataset",
    "DatasetError",
    "pool",
    "read_dataset",
    "build_dataset",
    "ground_truth_muscles",
    "default_detector",
    "shared_root",
    "dataset_files",
    "PROPERTY_NAMES",
    "SOURCES",
]

log = logging.getLogger(__name__)

SOURCES = ("ict", "makehuman")
#: per-muscle properties read_dataset returns (NaN where a muscle kind has none)
PROPERTY_NAMES = ("influence_angle", "start_radius", "falloff_radius", "zone_length", "zone_width", "zone_margin")
_METERS_PER_UNIT = {"ict": 0.01, "makehuman": 0.1}


class DatasetError(InputError):
    """A training-set folder is unusable (names the folder or file and the problem)."""


@dataclass(frozen=True, slots=True, eq=False)
class Dataset:
    """A training set as arrays, heads in file-name order: what training and evaluation read.

    All positions of a head are in its skin mesh's **local** space and units (the space the
    prims store them in), so landmarks and muscles of one head share a frame.

    Attributes
    ----------
    landmarks : (n, 37, 3) float64
        The paper's 37 landmarks (``gao37`` prim) of each head.
    endpoints : (n, 23, 2, 3) float64
        Origin (``[..., 0, :]``) and insertion (``[..., 1, :]``) of the 23 linear and sheet
        muscles, in ``muscle_names`` order.
    muscle_names : tuple of str
        :data:`usd_autorig.muscles.specs.MUSCLE_NAMES` (when the heads have exactly that set) or the
        common set in the first head's order.
    landmark_names : tuple of str
        The landmarks' names, in order (the same for every head; may be empty).
    heads : tuple of dict
        Per-head metadata: ``name`` (file stem), ``path``, ``source``, ``seed``,
        ``meters_per_unit``, ``landmark_detector``, ``n_points`` (skin mesh points).
    dense : (n, 478, 3) float64 or None
        MediaPipe's 478 points (``mediapipe478`` prim) when every head has them.
    properties : dict of str to (n, 23) float64
        :data:`PROPERTY_NAMES` per head and muscle (angles in degrees, lengths in mesh units);
        NaN where the muscle's kind has no such property.
    sphincters : dict of str to (n, 2) float64
        Semi-axes (a, b) of each sphincter present on every head.
    path : str
        The folder (``+``-joined folders for a pooled set, :func:`pool`).
    meta : dict
        ``dataset.json`` without its per-head entries; for a pooled set ``source`` and
        ``datasets`` (the description of each).

    Also: ``names``/``head_names`` (head file stems), ``dense_landmarks`` (= ``dense``),
    ``metadata`` (``meta`` plus the name lists), ``description``, ``lengths`` (n, 23),
    ``n_heads`` (= ``len``), :meth:`subset`.
    """

    landmarks: NDArray[np.float64]
    endpoints: NDArray[np.float64]
    muscle_names: tuple[str, ...]
    landmark_names: tuple[str, ...] = ()
    heads: tuple[dict, ...] = ()
    dense: NDArray[np.float64] | None = None
    properties: dict = field(default_factory=dict)
    sphincters: dict = field(default_factory=dict)
    path: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.landmarks)
        if self.landmarks.ndim != 3 or self.landmarks.shape[2] != 3:
            raise ValueError(f"landmarks must be (n, L, 3), got {self.landmarks.shape}")
        if self.endpoints.shape[0] != n or self.endpoints.shape[2:] != (2, 3):
            raise ValueError(f"endpoints must be (n, M, 2, 3) with n = {n}, got {self.endpoints.shape}")
        if len(self.muscle_names) != self.endpoints.shape[1]:
            raise ValueError(f"{len(self.muscle_names)} muscle names for {self.endpoints.shape[1]} muscles")
        if self.heads and len(self.heads) != n:
            raise ValueError(f"{len(self.heads)} head records for {n} heads")

    def __len__(self) -> int:
        return int(len(self.landmarks))

    @property
    def n_heads(self) -> int:
        return len(self)

    @property
    def names(self) -> tuple[str, ...]:
        """Head names (file stems), in order (``head0000``... where the heads carry none)."""
        return tuple(str(h.get("name", f"head{i:04d}")) for i, h in enumerate(self.heads)) if self.heads else \
            tuple(f"head{i:04d}" for i in range(len(self)))

    head_names = names

    @property
    def dense_landmarks(self) -> NDArray[np.float64] | None:
        """Alias of :attr:`dense`."""
        return self.dense

    @property
    def metadata(self) -> dict:
        """:attr:`meta` plus ``muscle_names`` and ``landmark_names``."""
        return {**self.meta, "muscle_names": self.muscle_names, "landmark_names": self.landmark_names}

    @property
    def description(self) -> dict:
        """Where the heads come from, for reports and the predictor file: ``path`` (folder name),
        ``n_heads``, ``source``, ``seeds`` ([first, last + 1] or None), ``landmark_detector``; for a
        pooled set ``source``, ``datasets`` (one description each) and ``n_heads``."""
        if "datasets" in self.meta:
            return {"source": self.meta.get("source", ""), "datasets": list(self.meta["datasets"]), "n_heads": len(self)}
        sources = sorted({str(h.get("source")) for h in self.heads if h.get("source")})
        seeds = sorted(int(h["seed"]) for h in self.heads if h.get("seed") is not None)
        return {"path": Path(self.path).name, "n_heads": len(self),
                "source": "+".join(sources) or str(self.meta.get("source", "")),
                "seeds": [seeds[0], seeds[-1] + 1] if seeds else None,
                "landmark_detector": sorted({str(h.get("landmark_detector", "")) for h in self.heads})}

    @property
    def lengths(self) -> NDArray[np.float64]:
        """(n, 23) muscle lengths |insertion - origin|."""
        return np.linalg.norm(self.endpoints[:, :, 1] - self.endpoints[:, :, 0], axis=-1)

    def subset(self, index) -> Dataset:
        """The heads at ``index`` (array of ints), same names and metadata."""
        index = np.asarray(index, dtype=np.int64)
        return Dataset(
            landmarks=self.landmarks[index], endpoints=self.endpoints[index], muscle_names=self.muscle_names,
            landmark_names=self.landmark_names, heads=tuple(self.heads[i] for i in index) if self.heads else (),
            dense=None if self.dense is None else self.dense[index],
            properties={k: v[index] for k, v in self.properties.items()},
            sphincters={k: v[index] for k, v in self.sphincters.items()}, path=self.path, meta=self.meta,
        )


def pool(datasets) -> Dataset:
    """One training set from several ``(path, Dataset)`` pairs, checking that their muscles and landmarks agree.

    Raises
    ------
    InputError
        Two sets have other muscles or another landmark count (names the later set).
    """
    (first_path, first), *rest = datasets
    for path, d in rest:
        if d.muscle_names != first.muscle_names:
            raise InputError(f"its muscles differ from those of {first_path}", path)
        if d.landmarks.shape[1:] != first.landmarks.shape[1:]:
            raise InputError(f"its landmark count differs from that of {first_path}", path)
    if not rest:
        return first
    sets = [d for _, d in datasets]
    shared_props = [k for k in first.properties if all(k in d.properties for d in sets)]
    shared_sph = [k for k in first.sphincters if all(k in d.sphincters for d in sets)]
    return Dataset(
        landmarks=np.concatenate([d.landmarks for d in sets]),
        endpoints=np.concatenate([d.endpoints for d in sets]),
        muscle_names=first.muscle_names,
        landmark_names=first.landmark_names,
        heads=tuple({"name": n, **h} for d in sets for n, h in zip(d.names, d.heads or ({},) * len(d))),
        dense=np.concatenate([d.dense for d in sets]) if all(d.dense is not None for d in sets) else None,
        properties={k: np.concatenate([d.properties[k] for d in sets]) for k in shared_props},
        sphincters={k: np.concatenate([d.sphincters[k] for d in sets]) for k in shared_sph},
        path="+".join(str(d.path) for d in sets),
        meta={"source": "+".join(sorted({str(d.description.get("source", "")) for d in sets})),
              "datasets": [d.description for d in sets]},
    )


# --------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------


def read_dataset(directory, *, min_heads: int = 3, muscle_names=None) -> Dataset:
    """Read a training-set folder into arrays.

    Parameters
    ----------
    directory : str or Path
        A folder of rigged ``.usda``/``.usdc``/``.usd`` heads (see the module doc).
    min_heads : int
        Fewer usable heads than this is an error.
    muscle_names : sequence of str, optional
        The muscles every head must have, in output order (default:
        :data:`usd_autorig.muscles.specs.MUSCLE_NAMES`).

    Returns
    -------
    Dataset

    Raises
    ------
    DatasetError
        Not a folder, too few heads, a head without a rig, ``gao37`` landmarks or some of
        the muscles, or heads whose muscle or landmark sets differ.
    """
    from pxr import Usd, UsdGeom

    import usd_autorig  # noqa: F401  (registers the schema before pxr.Usd is used)

    folder = Path(directory)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: not a folder")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".usda", ".usdc", ".usd") and not p.name.startswith("."))
    if len(files) < min_heads:
        raise DatasetError(f"{folder}: {len(files)} rigged head file(s), at least {min_heads} are needed")
    wanted = tuple(muscle_names) if muscle_names is not None else MUSCLE_NAMES
    meta_path = folder / "dataset.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    per_head = meta.get("heads", {})
    lms, dense, ends, props, sph, heads = [], [], [], [], [], []
    lm_names = None
    sph_names = first_extra = None
    for f in files:
        stage = Usd.Stage.Open(str(f))
        if stage is None:
            raise DatasetError(f"{f}: not a readable USD layer")
        try:
            rig = read_rig(stage, local=True)
        except InputError as error:
            raise DatasetError(str(error).replace(str(stage.GetRootLayer().identifier), str(f))) from None
        muscles = {m.name: m for m in rig.muscles}
        if not muscles:
            raise DatasetError(f"{f}: the rig has no muscle prims")
        missing = [n for n in wanted if n not in muscles]
        if missing:
            raise DatasetError(f"{f}: missing muscles {', '.join(missing)}")
        these_sph = tuple(sorted(n for n, m in muscles.items() if m.kind == "sphincter"))
        extra_lin = sorted(n for n, m in muscles.items() if m.kind != "sphincter" and n not in wanted)
        if heads and (these_sph != sph_names or extra_lin != first_extra):
            raise DatasetError(f"{f}: muscle set differs from {heads[0]['path']} "
                               f"(sphincters {list(these_sph)} vs {list(sph_names)}, extra {extra_lin} vs {first_extra})")
        sph_names, first_extra = these_sph, extra_lin
        lm = rig.landmarks
        if lm is None or not lm.names:
            raise DatasetError(f"{f}: no gao37 AutorigLandmarks prim")
        if len(lm.names) != 37:
            raise DatasetError(f"{f}: gao37 landmarks have {len(lm.names)} points, expected 37")
        if lm_names is None:
            lm_names = lm.names
        elif lm.names != lm_names:
            raise DatasetError(f"{f}: landmark names differ from {heads[0]['path']}")
        lms.append(lm.points)
        dense.append(lm.dense if lm.dense is not None and len(lm.dense) == 478 else None)
        ends.append([[muscles[n].origin, muscles[n].insertion] for n in wanted])
        row = np.full((len(wanted), len(PROPERTY_NAMES)), np.nan)
        for j, n in enumerate(wanted):
            m = muscles[n]
            if m.kind == "linear":
                row[j, :3] = (m.influence_angle, m.start_radius, m.falloff_radius)
            elif m.kind == "sheet":
                row[j, 3:] = (m.zone_length, m.zone_width, m.zone_margin)
        props.append(row)
        sph.append({n: np.asarray(muscles[n].semi_axes, dtype=np.float64) for n in these_sph})
        hm = per_head.get(f.name, {})
        heads.append({
            "path": str(f), "name": f.stem, "source": hm.get("source", meta.get("source", "")), "seed": hm.get("seed"),
            "meters_per_unit": float(UsdGeom.GetStageMetersPerUnit(stage)), "landmark_detector": lm.detector,
            "n_points": int(rig.point_counts[0]),
        })
    props = np.asarray(props)
    return Dataset(
        landmarks=np.asarray(lms, dtype=np.float64),
        landmark_names=tuple(lm_names),
        endpoints=np.asarray(ends, dtype=np.float64),
        muscle_names=wanted,
        properties={name: props[:, :, k] for k, name in enumerate(PROPERTY_NAMES)},
        dense=None if any(d is None for d in dense) else np.asarray(dense, dtype=np.float64),
        sphincters={n: np.stack([s[n] for s in sph]) for n in (sph_names or ())},
        heads=tuple(heads),
        path=str(folder),
        meta={k: v for k, v in meta.items() if k != "heads"},
    )


# --------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------


def shared_root(explicit=None) -> Path:
    """The shared folder holding ``data/`` and ``tools/`` (``../shared`` of the project).

    Looks at ``explicit``, ``$USD_AUTORIG_SHARED``, then ``shared`` beside or above the current
    folder and above the package.
    """
    cands = []
    if explicit:
        cands.append(Path(explicit))
    if os.environ.get("USD_AUTORIG_SHARED"):
        cands.append(Path(os.environ["USD_AUTORIG_SHARED"]))
    for base in (Path.cwd(), Path(__file__).resolve().parent):
        for parent in (base, *base.parents):
            cands.append(parent / "shared")
            cands.append(parent.parent / "shared")
    for c in cands:
        if (c / "data" / "heads").is_dir() and (c / "tools").is_dir():
            return c
    raise InputError(f"{explicit or '../shared'}: the shared data folder (data/heads, tools) was not found; pass --shared")


def dataset_files(folder) -> list[Path]:
    """Every file under a dataset folder (the heads, ``dataset.json``, the landmark cache): what
    ``train`` and ``evaluate`` read from it, which their outputs must not replace
    (:func:`usd_autorig.io.confine.check_outputs`). A missing folder holds none."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.rglob("*") if p.is_file())


def _generator_files(source: str, shared: Path) -> list[Path]:
    """The shared files a source's generator reads: its tool and its heads folder."""
    heads = shared / "data" / "heads" / ("ict_facekit" if source == "ict" else "makehuman")
    tools = shared / "tools"
    return [tools / ("sample_ict.py" if source == "ict" else "build_mh.py"),
            *sorted(p for p in heads.rglob("*") if p.is_file())]


def _generate(source: str, shared: Path, seeds: range, work: Path) -> list[tuple[int, Path]]:
    """Write the source heads for ``seeds`` with the shared tools; returns (seed, obj path)."""
    tool = shared / "tools" / ("sample_ict.py" if source == "ict" else "build_mh.py")
    if not tool.is_file():
        raise InputError(f"{tool}: head generator not found")
    out = []
    # the tools take (start, count): contiguous seeds in one call
    cmd = [sys.executable, str(tool), str(work), str(seeds.start), str(len(seeds))]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise InputError(f"{tool}: failed ({res.returncode}): {res.stderr.strip()[-500:]}")
    for s in seeds:
        stem = f"ict_id_seed{s:04d}" if source == "ict" else f"mh_head_seed{s:04d}"
        p = work / f"{stem}.obj"
        if not p.is_file():
            raise InputError(f"{tool}: did not write {p.name}")
        out.append((s, p))
    return out


def _head_key(head) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(head.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(head.faces, dtype=np.int64).tobytes())
    return h.hexdigest()[:32]




#: the fields of :class:`Landmarks` the landmark cache keeps (the detection record is not kept)
_CACHED = ("names", "points", "face_index", "barycentric", "confidence", "dense", "dense_face_index",
           "dense_barycentric", "dense_confidence")


def _detect_cached(head, cache: Path, detect) -> tuple[Landmarks, bool]:
    """(the head's landmarks, whether they came from the cache); cached by mesh content."""
    path = cache / f"{_head_key(head)}.landmarks.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            fields = {k: z[k] for k in _CACHED if k in z.files}
            detector = str(z["detector"])
        fields["names"] = tuple(str(x) for x in fields["names"])
        return Landmarks(path=head.path, detector=detector, **fields), True
    lm = detect(head)
    cache.mkdir(parents=True, exist_ok=True)
    from usd_autorig.io.atomic import staged

    arrays = {k: np.asarray(getattr(lm, k)) for k in _CACHED if getattr(lm, k) is not None}
    arrays["names"] = np.asarray(list(lm.names), dtype=str)
    with staged(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, detector=np.asarray(lm.detector, dtype=str), **arrays)
    return lm, False


def default_detector(head) -> Landmarks:
    """Our landmark pipeline on ``head`` (:func:`usd_autorig.landmarks.stage.detect_landmarks`)."""
    try:
        from usd_autorig.landmarks.stage import detect_landmarks
    except ImportError as error:  # the landmark stage is not installed in this build
        raise InputError(f"{head.path}: the landmark pipeline (usd_autorig.landmarks.stage) is not available: {error}") from error
    return detect_landmarks(head)


def ground_truth_muscles(source: str, head) -> tuple:
    """The template muscles of a generated head (the training rig's ground truth).

    Parameters
    ----------
    source : {"ict", "makehuman"}
    head : Head
        An ICT-FaceKit identity (head-skin topology), or a MakeHuman head; a MakeHuman head is
        matched to the template through the ``head_vertex_to_base_vertex`` mapping in the
        metadata beside its file when there is one
        (:func:`usd_autorig.training.makehuman.read_base_vertex`), so any vertex order or cut works.

    Returns
    -------
    tuple of Muscle
        In the head's file space.
    """
    from usd_autorig.training.makehuman import makehuman_muscles, read_base_vertex
    from usd_autorig.training.templates import ict_muscles

    if source == "ict":
        return ict_muscles(head.vertices)
    if source == "makehuman":
        base_vertex = read_base_vertex(head.path)
        try:
            return makehuman_muscles(head.vertices, base_vertex=base_vertex, faces=head.faces)
        except ValueError as error:
            raise InputError(f"{head.path}: {error}") from error
    raise InputError(f"{source}: unknown dataset source; expected one of {', '.join(SOURCES)}")


def build_dataset(source: str, seeds: range, out_dir, *, shared=None, detect=None, cache=None) -> dict:
    """Write a training set: one rigged ``.usda`` per generated head.

    Parameters
    ----------
    source : {"ict", "makehuman"}
    seeds : range
        Seeds of the heads (A inclusive, B exclusive).
    out_dir : str or Path
        Created if missing; existing head files of the same names are replaced.
    shared : str or Path, optional
        The shared folder (:func:`shared_root`).
    detect : callable, optional
        ``head -> Landmarks`` (default: :func:`default_detector`); results (their points, anchors
        and detector) are cached by mesh content in ``cache`` (default ``out_dir/.landmark_cache``).

    Returns
    -------
    dict
        The ``dataset.json`` content (heads, timings).
    """
    import usd_autorig  # noqa: F401
    from usd_autorig.io.atomic import write_text
    from usd_autorig.io.load import load
    from usd_autorig.usd.asset import create_asset, save_asset

    if source not in SOURCES:
        raise InputError(f"{source}: unknown dataset source; expected one of {', '.join(SOURCES)}")
    if len(seeds) == 0:
        raise InputError(f"{seeds.start}:{seeds.stop}: empty seed range")
    from usd_autorig.io.confine import check_outputs

    shared_dir = shared_root(shared)
    out = Path(out_dir)
    # the heads and the summary this run writes never replace what the generator reads (exit 4)
    check_outputs([out / "dataset.json", *(out / f"{source}_{seed:04d}.usda" for seed in seeds)],
                  _generator_files(source, shared_dir))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create the dataset folder: {error}", out) from error
    cache_dir = Path(cache) if cache is not None else out / ".landmark_cache"
    detect = detect or default_detector
    mpu = _METERS_PER_UNIT[source]
    meta_path = out / "dataset.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    if meta.get("source") not in (None, source):
        raise OutputError(f"holds a {meta.get('source')} dataset; use another folder for {source}", out)
    heads_meta = meta.get("heads", {})
    t_gen = t_lm = t_rig = 0.0
    with tempfile.TemporaryDirectory(prefix="usdautorig-dataset-") as work:
        t0 = time.perf_counter()
        generated = _generate(source, shared_dir, seeds, Path(work))
        t_gen = time.perf_counter() - t0
        for seed, obj in generated:
            head = load(obj)
            t1 = time.perf_counter()
            lm, cached = _detect_cached(head, cache_dir, detect)
            t2 = time.perf_counter()
            muscles = ground_truth_muscles(source, head)
            name = f"{source}_{seed:04d}"
            target = out / f"{name}.usda"
            asset = create_asset(head, target, name=name, meters_per_unit=mpu)
            author_rig(asset, lm, muscles=muscles, predictor=f"ground truth: {source} muscle template")
            stage = asset.stage
            root = stage.GetPrimAtPath(asset.root_path)
            root.SetCustomDataByKey("usdAutorig:dataset", {"source": source, "seed": int(seed)})
            save_asset(asset, target)
            t_rig += time.perf_counter() - t2
            t_lm += t2 - t1
            heads_meta[target.name] = {"source": source, "seed": int(seed), "generator": obj.name}
            log.info("%s: %s", target.name, "landmarks from the cache" if cached else f"landmarks {t2 - t1:.1f} s")
    meta.update({
        "format": "usd_autorig.training.dataset", "version": 1, "source": source,
        "generator": "sample_ict.py" if source == "ict" else "build_mh.py",
        "muscles": list(MUSCLE_NAMES), "heads": dict(sorted(heads_meta.items())),
    })
    write_text(meta_path, json.dumps(meta, indent=1, sort_keys=True) + "\n")
    meta["seconds"] = {"generate": round(t_gen, 2), "landmarks": round(t_lm, 2), "rig_and_write": round(t_rig, 2)}
    return meta


def cached_dataset(source: str, seeds: range, work) -> Path:
    """The dataset of ``source`` heads ``seeds`` under ``work``, built once.

    A ``.complete`` marker (holding the build seconds) records a finished
    build, so benchmarks and scripts that need the same training set reuse it.
    """
    folder = Path(work) / f"{source}_{seeds.start}-{seeds.stop}"
    if not (folder / ".complete").exists():
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        build_dataset(source, seeds, folder)
        (folder / ".complete").write_text(f"{time.perf_counter() - t0:.1f} s\n")
    return folder
