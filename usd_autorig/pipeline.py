"""
pipeline.py
-----------

The whole job, end to end: load -> landmarks -> muscles -> expressions -> bake,
as one call (:func:`rig`) that the ``usdautorig rig`` command wraps.

Every output path is checked before any work starts; all outputs (USD with its
texture sidecars, glTF, preview sheet, report) are written in one atomic
transaction at the end, so a failure anywhere leaves nothing behind.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usd_autorig import __version__
from usd_autorig.io.atomic import check_writable
from usd_autorig.errors import AutorigError, InputError, OutputError, StageError
from usd_autorig.preload import enabled, preload

__all__ = ["rig", "rig_options", "input_digest", "RigResult", "STAGES", "DEFAULT_SHAPES"]

log = logging.getLogger(__name__)

#: the stages, in order, as reported in progress and timings
STAGES = ("load", "landmarks", "muscles", "expressions", "bake", "preview", "write")
DEFAULT_SHAPES = "arkit,emotions,muscles"


@dataclass(frozen=True, slots=True)
class RigResult:
    """What :func:`rig` produced.

    Attributes
    ----------
    files : tuple of Path
        Every file written.
    report : dict
        The run report (the JSON written with ``report=``).
    """

    files: tuple[Path, ...]
    report: dict = field(default_factory=dict)


class _Progress:
    def __init__(self, callback: Callable[[str, int, int, float], None] | None):
        self.callback = callback
        self.seconds: dict[str, float] = {}
        self._start = 0.0
        self._name = ""

    def start(self, name: str) -> None:
        self._name = name
        self._start = time.perf_counter()
        log.info("[%d/%d] %s ...", STAGES.index(name) + 1, len(STAGES), name)

    def done(self) -> None:
        dt = time.perf_counter() - self._start
        self.seconds[self._name] = round(dt, 4)
        log.info("[%d/%d] %s done in %.2f s", STAGES.index(self._name) + 1, len(STAGES), self._name, dt)
        if self.callback is not None:
            self.callback(self._name, STAGES.index(self._name) + 1, len(STAGES), dt)


def _check_outputs(output: Path, gltf, preview, report, hero=None) -> None:
    from usd_autorig.usd.asset import OUTPUT_EXTENSIONS

    if output.suffix.lower() not in OUTPUT_EXTENSIONS:
        raise OutputError(f"the rig must be .usda, .usdc or .usdz, not '{output.suffix}'", output)
    for path, ext in ((gltf, ".glb"), (preview, ".png"), (hero, ".png"), (report, ".json")):
        if path is not None and Path(path).suffix.lower() != ext:
            raise OutputError(f"must end in {ext}", path)
    finals = [Path(p).absolute() for p in (output, gltf, preview, hero, report) if p is not None]
    if len(set(finals)) != len(finals):
        raise OutputError("two outputs share one path", output)
    for p in finals:
        check_writable(p)


def input_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, as hex: the report's ``input_sha256``."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def rig_options(shapes: str = DEFAULT_SHAPES, predictor: str | Path | None = None) -> dict:
    """The options that shape a rig, as the report's ``options`` records them.

    Parameters
    ----------
    shapes, predictor
        As :func:`rig` takes them.

    Returns
    -------
    dict
        ``shapes``: the selected shape names in order (aliases resolved, so two spellings of one
        selection compare equal); ``predictor``: ``"default"``, ``"none"`` or the file's
        ``{"path", "sha256"}``.

    Raises
    ------
    AutorigError
        An unknown shape name.
    """
    from usd_autorig.expressions.shape_names import UnknownNameError, parse_shapes

    try:
        selection = list(parse_shapes(shapes))
    except UnknownNameError as error:
        raise AutorigError(f"--shapes: {error}") from None
    key = "default" if predictor is None else str(predictor)
    if key.lower() in ("default", "none"):
        chosen = key.lower()
    else:
        if not Path(predictor).is_file():
            raise InputError("no such predictor file", predictor)
        chosen = {"path": str(predictor), "sha256": input_digest(predictor)}
    return {"shapes": selection, "predictor": chosen}


class _WarningTrap(logging.Handler):
    """Collects every warning logged during the run, for the report."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def rig(
    input_path: str | Path,
    output: str | Path,
    *,
    gltf: str | Path | None = None,
    preview: str | Path | None = None,
    hero: str | Path | None = None,
    report: str | Path | None = None,
    shapes: str = DEFAULT_SHAPES,
    predictor: str | Path | None = None,
    on_stage: Callable[[str, int, int, float], None] | None = None,
    preload: bool = False,
) -> RigResult:
    """Rig a head file and bake it to USD (and optionally glTF).

    Parameters
    ----------
    input_path : str or Path
        OBJ, PLY, glTF/GLB or USD head.
    output : str or Path
        ``.usda``, ``.usdc`` or ``.usdz``: the component asset with the UsdSkel
        blendshapes and every Autorig prim.
    gltf : str or Path, optional
        ``.glb`` with morph targets and the emotion clip.
    preview : str or Path, optional
        ``.png`` contact sheet of the neutral head and every shape, framed on the whole face.
    hero : str or Path, optional
        ``.png`` hero sheet: jawOpen, eyeBlink, mouthSmile, browInnerUp, mouthPucker and the six
        emotions, large (:data:`usd_autorig.render.contact_sheet.HERO`).
    report : str or Path, optional
        ``.json`` run report.
    shapes : str
        Selection such as ``"arkit,emotions,muscles"`` or ``"arkit,jawOpen"``
        (groups and names, any alias; see :mod:`usd_autorig.expressions.shape_names`).
    predictor : str or Path, optional
        A trained muscle predictor (``usdautorig train``), ``"default"`` (the
        shipped one, also when omitted) or ``"none"`` (muscles placed straight
        from the MediaPipe anchors of MUSCLES.md §2).
    on_stage : callable, optional
        Called as ``on_stage(name, index, count, seconds)`` after each stage.
    preload : bool
        Import the later stages' modules on a background thread while the head loads and its
        landmarks are found (:mod:`usd_autorig.preload`; the command line does, the API does
        not by default).

    Returns
    -------
    RigResult
    """
    input_path = Path(input_path)
    output = Path(output).absolute()
    _check_outputs(output, gltf, preview, report, hero)
    options = rig_options(shapes, predictor)
    trap = _WarningTrap()
    root_logger = logging.getLogger("usd_autorig")
    root_logger.addHandler(trap)
    try:
        return _run(input_path, output, gltf, preview, hero, report, options, predictor, _Progress(on_stage), trap,
                    preload_modules=enabled(preload))
    finally:
        root_logger.removeHandler(trap)




def _run(input_path, output, gltf, preview, hero, report_path, options, predictor_path, progress, trap, *,
         preload_modules: bool) -> RigResult:
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.io.load import load

    if preload_modules:
        preload()

    progress.start("load")
    head = load(input_path)
    digest = input_digest(input_path)
    progress.done()

    progress.start("landmarks")
    landmarks = detect_landmarks(head)
    progress.done()

    from usd_autorig.usd.asset import apply_rig_api, create_asset, save_asset
    from usd_autorig.usd.rig import author_rig_prims
    from usd_autorig.bake.gltf import bake_gltf
    from usd_autorig.bake.usd import Joints, bake_usd
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.expressions.recipes import library
    from usd_autorig.usd.expressions import author_expressions
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.muscles.predictor import default_predictor_path, read_predictor
    from usd_autorig.simulation.model import simulate_expressions
    from usd_autorig.bake.sizes import size_report

    progress.start("muscles")
    if predictor_path is not None and str(predictor_path).lower() == "none":
        model = None  # asked for: muscles straight from the MediaPipe anchors
    elif predictor_path is not None and str(predictor_path).lower() != "default":
        model = read_predictor(predictor_path)
    elif default_predictor_path().is_file():
        model = read_predictor(default_predictor_path())
    else:
        log.warning("warning: no default muscle predictor is installed: muscles placed from MediaPipe anchors")
        model = None
    layer = build_muscles(head, landmarks, predictor=model)
    progress.done()

    progress.start("expressions")
    selection = options["shapes"]
    muscle_names = [m.name for m in layer.muscles]
    recipes = [r for r in library(muscle_names) if r.name in set(selection)]
    order = {name: i for i, name in enumerate(selection)}
    recipes.sort(key=lambda r: order[r.name])
    missing = [n for n in selection if n not in {r.name for r in recipes}]
    if missing:
        raise StageError(f"no recipe for {', '.join(missing)}", input_path)
    controls = controls_from_mediapipe(landmarks.dense)
    fields, sim = simulate_expressions(head.vertices, head.faces, layer.muscles, layer.skull, controls, recipes)
    shapes = {r.name: fields[r.name] for r in recipes}
    if not sim.lips_separate:
        log.warning("warning: %s: the lips are one fused surface: mouth shapes stretch them but cannot part them",
                    input_path)
    folded = {n: k for n, k in sim.folded.items() if k}
    if folded:
        worst = sorted(folded, key=lambda n: (-folded[n], n))[:3]
        log.warning("warning: %s: %d of %d shapes keep folded triangles after the fold repair (%d in all; most in %s)",
                    input_path, len(folded), len(recipes), sum(folded.values()), ", ".join(worst))
    progress.done()

    progress.start("bake")
    asset = create_asset(head, output)
    prims = author_rig_prims(asset, layer, landmarks)
    expr_paths = author_expressions(asset.stage, asset.rig_path.AppendChild("Expressions"), recipes)
    apply_rig_api(asset, landmarks=prims["landmarks"], muscles=prims["muscles"], skull=prims["skull"],
                  expressions=expr_paths, predictor=layer.placement)
    eye_r, eye_l = controls.eye_centres
    neck = controls.jaw_pivot - 0.6 * controls.face_size * controls.up
    joints = Joints(head=neck, jaw=controls.jaw_pivot, eye_left=eye_l, eye_right=eye_r)
    usd_bake = bake_usd(asset.stage, head, [str(p) for p in asset.mesh_paths], shapes, joints=joints)
    extra = {}
    glb = None
    if gltf is not None:
        glb = bake_gltf(head, shapes, deltas=usd_bake.deltas.in_space(head, "file"))
        extra[str(Path(gltf).absolute())] = glb.glb
    progress.done()

    if preview is not None or hero is not None:
        progress.start("preview")
        from PIL import Image

        from usd_autorig.render.contact_sheet import render_contact_sheet, render_hero_sheet

        framing = dict(centre=controls.centre, up=controls.up, forward=controls.forward,
                       face_size=controls.face_size, frame_points=landmarks.points)
        sheets = []
        if preview is not None:
            sheets.append((preview, render_contact_sheet(head.vertices, head.faces, shapes, **framing,
                                                         over={r.name: r.corrective_of for r in recipes if r.corrective_of})))
        if hero is not None:
            sheets.append((hero, render_hero_sheet(head.vertices, head.faces, shapes, **framing)))
        for path, sheet in sheets:
            buf = io.BytesIO()
            Image.fromarray(sheet).save(buf, format="PNG")
            extra[str(Path(path).absolute())] = buf.getvalue()
        progress.done()

    progress.start("write")
    approximated = sorted(n for n, s in sim.support.items() if s == "approximated")
    unsupported = sorted(n for n, s in sim.support.items() if s == "unsupported")
    body = {
        "tool": f"usd_autorig {__version__}",
        "input": str(input_path),
        "input_sha256": digest,
        "options": options,
        "outputs": {"usd": str(output), "gltf": None if gltf is None else str(gltf),
                    "preview": None if preview is None else str(preview),
                    "hero": None if hero is None else str(hero),
                    "report": None if report_path is None else str(report_path)},
        "head": {"meshes": len(head.meshes), "points": head.n_vertices, "triangles": head.n_faces,
                 "meters_per_unit": head.meters_per_unit, "up_axis": head.up_axis},
        "detector": {"confidence": float(landmarks.score), "detector": landmarks.detector},
        "view": {"direction": np.asarray(landmarks.view_direction).tolist(), "up": np.asarray(landmarks.view_up).tolist(),
                 "method": landmarks.view_method, "views_tried": int(landmarks.views_tried)},
        "muscles": {"placement": layer.placement, "count": len(layer.muscles)},
        "shapes": {"names": list(usd_bake.names), "count": len(usd_bake.names),
                   "approximated": {n: sim.notes.get(n, "") for n in approximated},
                   "unsupported": {n: sim.notes.get(n, "") for n in unsupported}},
        "simulation": {"lips_separate": bool(sim.lips_separate), "eyes_separate": list(sim.eyes_separate),
                       "has_eyeballs": bool(sim.has_eyeballs), "parts": list(sim.parts),
                       "region_vertices": int(sim.region_vertices), "region_triangles": int(sim.region_triangles),
                       "factor_seconds": round(float(sim.factor_seconds), 4),
                       "solve_seconds": round(float(sim.solve_seconds), 4),
                       "relaxed_vertices": {n: k for n, k in sorted(sim.relaxed.items()) if k},
                       "settled_vertices": {n: k for n, k in sorted(sim.settled.items()) if k},
                       "skull_guarded_points": {n: k for n, k in sorted(sim.guarded.items()) if k},
                       "folded_triangles": {n: k for n, k in sorted(sim.folded.items()) if k},
                       "correctives": {r.name: r.corrective_of for r in recipes if r.corrective_of}},
        "seconds": dict(progress.seconds),
        "warnings": list(dict.fromkeys(list(head.warnings) + trap.messages)),
    }
    late = {}
    if report_path is not None:
        def make_report(written):
            sizes = {str(final): tmp.stat().st_size for final, tmp in written.items()}
            data = dict(body)
            data["sizes"] = {"files": sizes, "blendshape_bytes": {"sparse": usd_bake.sparse_bytes,
                                                                  "dense": usd_bake.dense_bytes}}
            data["seconds"] = dict(progress.seconds)
            return (json.dumps(_jsonable(data), indent=2, sort_keys=True) + "\n").encode()

        late[str(Path(report_path).absolute())] = make_report
    files = save_asset(asset, output, extra=extra, late=late)
    progress.done()
    body["seconds"] = dict(progress.seconds)
    body["sizes"] = size_report(files)
    return RigResult(files=tuple(files), report=_jsonable(body))






def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if hasattr(value, "__dataclass_fields__"):
        return _jsonable({k: getattr(value, k) for k in value.__dataclass_fields__})
    return value
