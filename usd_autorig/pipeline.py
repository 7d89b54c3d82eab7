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
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from usd_autorig import __version__
from usd_autorig.errors import InputError, OutputError, StageError, UsageError, failure_record
from usd_autorig.io.atomic import check_writable, write_text
from usd_autorig.io.confine import DEFAULT_MAX_TRIANGLES, check_memory, check_outputs
from usd_autorig.preload import enabled, preload

__all__ = ["rig", "rig_options", "input_digest", "RigResult", "STAGES", "DEFAULT_SHAPES", "PROFILES", "JAW_MODES"]

log = logging.getLogger(__name__)

#: the stages, in order, as reported in progress and timings
STAGES = ("load", "landmarks", "muscles", "expressions", "bake", "preview", "write")
DEFAULT_SHAPES = "arkit,emotions,muscles"
#: what the asset is for: ``full`` every Autorig prim in it; ``arkit`` a .usdz for AR Quick Look (the rig
#: prims in a sidecar layer beside it); ``game`` shapes, skeleton and clip only (no rig prims)
PROFILES = ("full", "arkit", "game")
#: how the jaw moves: ``blendshape`` (the jaw shapes carry the whole motion, the jaw joint binds nothing) or
#: ``joint`` (the jaw joint skins the chin with the solver's jaw weights; the jaw shapes are baked on top)
JAW_MODES = ("blendshape", "joint")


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
        self.current: str | None = None

    def start(self, name: str) -> None:
        self.current = name
        self._name = name
        self._start = time.perf_counter()
        log.info("[%d/%d] %s ...", STAGES.index(name) + 1, len(STAGES), name)

    def done(self) -> None:
        dt = time.perf_counter() - self._start
        self.seconds[self._name] = round(dt, 4)
        log.info("[%d/%d] %s done in %.2f s", STAGES.index(self._name) + 1, len(STAGES), self._name, dt)
        if self.callback is not None:
            self.callback(self._name, STAGES.index(self._name) + 1, len(STAGES), dt)


def _check_outputs(input_path: Path, output: Path, gltf, preview, report, hero=None, profile: str = "full",
                   view=None) -> None:
    from usd_autorig.usd.asset import OUTPUT_EXTENSIONS

    if output.suffix.lower() not in OUTPUT_EXTENSIONS:
        raise OutputError(f"the rig must be .usda, .usdc or .usdz, not '{output.suffix}'", output)
    for path, ext in ((gltf, ".glb"), (preview, ".png"), (hero, ".png"), (report, ".json"), (view, ".html")):
        if path is not None and Path(path).suffix.lower() != ext:
            raise OutputError(f"must end in {ext}", path)
    finals = [Path(p).absolute() for p in (output, gltf, preview, hero, report, view) if p is not None]
    if profile == "arkit":
        from usd_autorig.usd.asset import rig_layer_name

        finals.append(output.with_name(rig_layer_name(output)))
    check_outputs(finals, [input_path])
    for p in finals:
        check_writable(p)


def input_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, as hex: the report's ``input_sha256``."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def rig_options(
    shapes: str = DEFAULT_SHAPES,
    predictor: str | Path | None = None,
    *,
    profile: str = "full",
    jaw: str = "blendshape",
    mouth_bag: bool = True,
    units: str | float | None = None,
    strict: bool = False,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
) -> dict:
    """The options that shape a rig, checked, as the report's ``options`` records them.

    Parameters
    ----------
    shapes, predictor, profile, jaw, mouth_bag, units, strict, max_triangles
        As :func:`rig` takes them.

    Returns
    -------
    dict
        ``shapes``: the selected shape names in order (aliases resolved, so two spellings of one
        selection compare equal); ``predictor``: ``"default"``, ``"none"`` or the file's
        ``{"path", "sha256"}``; ``profile``, ``jaw``, ``mouth_bag``; ``units``: the metres per unit
        asked for (None: the file's own, else a guess); ``strict``, ``max_triangles``.

    Raises
    ------
    UsageError
        An unknown profile, jaw mode or shape name.
    InputError
        A bad unit or a predictor file that is not there.
    """
    from usd_autorig.expressions.shape_names import UnknownNameError, parse_shapes
    from usd_autorig.io.units import parse_units

    if profile not in PROFILES:
        raise UsageError(f"--profile must be one of {', '.join(PROFILES)}, not {profile!r}")
    if jaw not in JAW_MODES:
        raise UsageError(f"--jaw must be one of {', '.join(JAW_MODES)}, not {jaw!r}")
    try:
        selection = list(parse_shapes(shapes))
    except UnknownNameError as error:
        raise UsageError(f"--shapes: {error}") from None
    key = "default" if predictor is None else str(predictor)
    if key.lower() in ("default", "none"):
        chosen = key.lower()
    else:
        if not Path(predictor).is_file():
            raise InputError("no such predictor file", predictor)
        chosen = {"path": str(predictor), "sha256": input_digest(predictor)}
    return {"shapes": selection, "predictor": chosen, "profile": profile, "jaw": jaw, "mouth_bag": bool(mouth_bag),
            "units": parse_units(units), "strict": bool(strict), "max_triangles": int(max_triangles)}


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
    profile: str = "full",
    jaw: str = "blendshape",
    mouth_bag: bool = True,
    view: str | Path | None = None,
    strict: bool = False,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
    units: str | float | None = None,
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
        from the MediaPipe anchors of usd_autorig.muscles.specs.MUSCLE_SPECS).
    on_stage : callable, optional
        Called as ``on_stage(name, index, count, seconds)`` after each stage.
    preload : bool
        Import the later stages' modules on a background thread while the head loads and its
        landmarks are found (:mod:`usd_autorig.preload`; the command line does, the API does
        not by default).
    profile : str
        One of :data:`PROFILES`. ``arkit`` needs a ``.usdz`` output.
    jaw : str
        One of :data:`JAW_MODES`.
    mouth_bag : bool
        Add a dark mouth bag behind the lips when the head has no mouth interior.
    view : str or Path, optional
        ``.html`` viewer page of the glb (:mod:`usd_autorig.view.page`), written in the same run.
    strict : bool
        Refuse an input that names files outside its own folder (default: skip them with a warning).
    max_triangles : int
        The most triangles the input may have (:mod:`usd_autorig.io.confine`).
    units : str or float, optional
        The input's unit when the file does not say (``m``, ``cm``, ``mm``, ``in``, ``ft``, ``dm`` or metres
        per unit); default: guessed from the face (:mod:`usd_autorig.io.units`). Both outputs use the one
        decision.

    Returns
    -------
    RigResult

    Raises
    ------
    AutorigError
        Any failure, with ``stage`` set to the stage that failed. With ``report``
        a failure report (``ok``, ``error``, ``exit_code``, ``stage``) is written
        there unless the report path itself is the problem.
    """
    input_path = Path(input_path)
    output = Path(output).absolute()
    _check_outputs(input_path, output, gltf, preview, report, hero, profile, view)
    progress = _Progress(on_stage)
    trap = _WarningTrap()
    root_logger = logging.getLogger("usd_autorig")
    root_logger.addHandler(trap)
    try:
        recorded = rig_options(shapes, predictor, profile=profile, jaw=jaw, mouth_bag=mouth_bag, units=units,
                               strict=strict, max_triangles=max_triangles)  # a bad option is refused before any work
        if profile == "arkit" and output.suffix.lower() != ".usdz":
            raise UsageError(f"--profile arkit writes a .usdz package for AR Quick Look, not '{output.suffix}'", output)
        options = _Options(profile=profile, jaw=jaw, mouth_bag=bool(mouth_bag), view=view, units=units,
                           recorded=recorded)
        return _run(input_path, output, gltf, preview, hero, report, recorded["shapes"], predictor, progress, trap,
                    options, preload_modules=enabled(preload), strict=strict, max_triangles=max_triangles)
    except BaseException as error:
        if getattr(error, "stage", None) is None and not isinstance(error, KeyboardInterrupt):
            try:
                error.stage = progress.current or "options"
            except AttributeError:  # exceptions without a __dict__
                pass
        if report is not None and not isinstance(error, (OutputError, KeyboardInterrupt)):
            _write_failure_report(report, error, input_path, progress, trap)
        raise
    finally:
        root_logger.removeHandler(trap)


@dataclass(frozen=True, slots=True)
class _Options:
    profile: str
    jaw: str
    mouth_bag: bool
    view: str | Path | None = None
    units: str | float | None = None
    recorded: dict | None = None  # rig_options(): the report's ``options``


def _write_failure_report(path, error: BaseException, input_path: Path, progress: _Progress, trap) -> None:
    body = failure_record(error, progress.current or "options")
    body.update({"tool": f"usd_autorig {__version__}", "input": str(input_path),
                 "seconds": dict(progress.seconds), "warnings": list(dict.fromkeys(trap.messages))})
    try:
        write_text(path, json.dumps(_jsonable(body), indent=2, sort_keys=True) + "\n")
    except OSError as write_error:  # the failure itself stays the error reported
        log.error("error: the failure report could not be written: %s", write_error)




def _run(input_path, output, gltf, preview, hero, report_path, selection, predictor_path, progress, trap, options, *,
         preload_modules: bool, strict: bool, max_triangles: int) -> RigResult:
    from usd_autorig.io.load import load
    from usd_autorig.io.units import decide_units
    from usd_autorig.landmarks.character import detect_character_landmarks, neck_weights

    if preload_modules:
        preload()

    progress.start("load")
    head = load(input_path, strict=strict, max_triangles=max_triangles)
    check_outputs([output, gltf, preview, hero, report_path], head.files)
    check_memory(head, len(selection))
    digest = input_digest(input_path)
    progress.done()

    progress.start("landmarks")
    character = detect_character_landmarks(head)
    landmarks = character.landmarks
    decided = decide_units(head, landmarks.frame().scale, options.units)
    progress.done()

    from usd_autorig.bake.gltf import bake_gltf
    from usd_autorig.bake.sizes import size_report
    from usd_autorig.bake.usd import Joints, bake_usd
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.expressions.recipes import library
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.muscles.predictor import default_predictor_path, read_predictor
    from usd_autorig.simulation.model import simulate_expressions
    from usd_autorig.usd.asset import create_asset, save_asset
    from usd_autorig.usd.rig import author_rig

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
    if character.region is not None:  # a whole character: only the head moves, the neck blends to rest
        blend = neck_weights(head, landmarks)[:, None]
        shapes = {name: field * blend for name, field in shapes.items()}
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
    textured = ()
    if head.format not in ("usd", "usda", "usdc", "usdz"):  # a USD source is referenced untouched
        from usd_autorig.geometry.atlas import with_color_texture

        head, textured = with_color_texture(head)
        if textured:
            log.info("UV atlas and base-colour texture baked from the vertex colours of %s", ", ".join(textured))
    asset = create_asset(head, output, meters_per_unit=decided.meters_per_unit)
    layer_data = dict(asset.stage.GetRootLayer().customLayerData)
    layer_data["usdAutorig:unitsSource"] = decided.source  # file, option or guess
    layer_data["usdAutorig:unitsKnown"] = decided.source != "guess"  # a guess is read back as unknown
    asset.stage.GetRootLayer().customLayerData = layer_data
    author_rig(asset, landmarks, layer, recipes=recipes)
    eye_r, eye_l = controls.eye_centres
    neck = controls.jaw_pivot - 0.6 * controls.face_size * controls.up
    joints = Joints(head=neck, jaw=controls.jaw_pivot, eye_left=eye_l, eye_right=eye_r)
    rig_head, rig_shapes, eyes, jaw_weights, bag_note = _mouth_bag(head, shapes, recipes, controls, sim,
                                                                   options.mouth_bag)
    if rig_head is not head:
        from usd_autorig.usd.asset import add_meshes

        add_meshes(asset, rig_head, output)
    skin, baked, clip, motion_clip, skeleton = _skeleton(rig_head, rig_shapes, recipes, controls, eyes, jaw_weights,
                                                         joints, options.jaw)
    skeleton["mouth_bag"] = bag_note
    usd_bake = bake_usd(asset.stage, rig_head, [str(p) for p in asset.mesh_paths], baked, joints=joints, clip=clip,
                        skin=skin, joint_clip=motion_clip)
    extra = {}
    rig_layer = None
    if options.profile != "full":
        from usd_autorig.usd.asset import detach_rig, rig_layer_name

        sidecar = detach_rig(asset, output, keep=options.profile == "arkit")
        if sidecar is not None:
            rig_layer = output.with_name(rig_layer_name(output))
            extra[str(rig_layer)] = sidecar
    glb = None
    if gltf is not None or options.view is not None:
        from usd_autorig.bake.overlays import rig_overlays

        overlays = rig_overlays(landmarks.names, landmarks.points, layer.muscles, layer.skull,
                                view_direction=landmarks.view_direction, view_up=landmarks.view_up)
        glb = bake_gltf(replace(rig_head, meters_per_unit=decided.meters_per_unit), baked,
                        deltas=usd_bake.deltas.in_space(rig_head, "file"), clip=clip, skin=skin,
                        joint_clip=motion_clip, joints=joints.positions(), overlays=overlays)
        if gltf is not None:
            extra[str(Path(gltf).absolute())] = glb.glb
    if options.view is not None:
        from usd_autorig.view.page import build_page

        extra[str(Path(options.view).absolute())] = build_page(glb.glb, title=input_path.stem).encode("utf-8")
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
        "ok": True,
        "exit_code": 0,
        "stage": None,
        "error": None,
        "tool": f"usd_autorig {__version__}",
        "input": str(input_path),
        "input_sha256": digest,
        "options": options.recorded,
        "profile": options.profile,
        "outputs": {"usd": str(output), "rig_layer": None if rig_layer is None else str(rig_layer),
                    "gltf": None if gltf is None else str(gltf),
                    "preview": None if preview is None else str(preview),
                    "hero": None if hero is None else str(hero),
                    "report": None if report_path is None else str(report_path),
                    "view": None if options.view is None else str(options.view)},
        "head": {"meshes": len(head.meshes), "points": head.n_vertices, "triangles": head.n_faces,
                 "meters_per_unit": head.meters_per_unit, "up_axis": head.up_axis,
                 "textures_from_vertex_colors": list(textured)},
        "units": decided.as_dict(),
        "character": None if character.region is None else {
            "head_found_by": character.region.how, "views": int(character.views),
            "region_points": int(len(character.crop.vertices)), "region_triangles": int(len(character.crop.faces))},
        "detector": {"confidence": float(landmarks.score), "detector": landmarks.detector},
        "view": {"direction": np.asarray(landmarks.view_direction).tolist(), "up": np.asarray(landmarks.view_up).tolist(),
                 "method": landmarks.view_method, "views_tried": int(landmarks.views_tried)},
        "muscles": {"placement": layer.placement, "count": len(layer.muscles)},
        "skeleton": skeleton,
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
                       "folded_faces": {n: list(f) for n, f in sorted(sim.folded_faces.items()) if f},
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
            # what each file written with the report holds (the rig, its texture folders and
            # sidecars, the glb, the sheets): ``batch --resume`` redoes a head when one changed
            data["files_sha256"] = {str(final): input_digest(tmp) for final, tmp in written.items()}
            data["seconds"] = dict(progress.seconds)
            return (json.dumps(_jsonable(data), indent=2, sort_keys=True) + "\n").encode()

        late[str(Path(report_path).absolute())] = make_report
    files = save_asset(asset, output, extra=extra, late=late)
    progress.done()
    body["seconds"] = dict(progress.seconds)
    body["sizes"] = size_report(files)
    return RigResult(files=tuple(files), report=_jsonable(body))






def _mouth_bag(head, shapes, recipes, controls, sim, wanted: bool):
    """The head to bake (with a mouth bag when it has no mouth interior), its shapes, eyeball and jaw weights."""
    from usd_autorig.bake.mouth_bag import bag_shapes, has_mouth_interior, mouth_bag, with_mouth_bag

    eyes, jaw_weights = sim.eye_vertices, sim.jaw_weights
    if not wanted:
        return head, shapes, eyes, jaw_weights, "not asked for (--no-mouth-bag)"
    if has_mouth_interior(head.vertices, controls):
        return head, shapes, eyes, jaw_weights, "none needed: the head has a mouth interior"
    bag = mouth_bag(controls)
    moved = bag_shapes(bag, recipes, controls)
    k = len(bag.points)
    log.info("mouth bag: the head has no mouth interior; a %d-point bag behind the lips follows the jaw", k)
    return (with_mouth_bag(head, bag), {n: np.vstack([d, moved[n]]) for n, d in shapes.items()},
            tuple(np.concatenate([m, np.zeros(k, bool)]) for m in eyes),
            np.concatenate([jaw_weights, bag.jaw_weights]), f"added: {k} points behind the lips, moved by the jaw")


def _skeleton(head, shapes, recipes, controls, eyes, jaw_weights, joints, jaw):
    """Joint influences, the shapes to bake (relative to their skinned pose), the clip and its joint poses."""
    from usd_autorig.bake.emotion_clip import emotion_clip
    from usd_autorig.bake.skeleton import JAW, JOINT_NAMES, joint_clip, joint_motions, rebase_shapes, skinning

    skin = skinning(head.n_vertices, eyes=eyes, jaw_weights=jaw_weights, jaw=jaw)
    motions = joint_motions(recipes, controls, jaw=jaw == "joint")
    baked = rebase_shapes(head.vertices, shapes, skin, motions)
    clip = emotion_clip(list(shapes), gaze=True)
    poses = joint_clip(clip.names, clip.weights, {r.name: r for r in recipes}, controls, joints.positions(),
                       jaw=jaw == "joint")
    eyes = [int(np.count_nonzero(m)) for m in (eyes or ((), ()))]
    jaw_bound = int(np.count_nonzero(skin.moving(JAW)))
    if jaw == "blendshape":
        note = ("blendshape-only jaw: the jaw joint binds no vertex, the jaw shapes carry the whole jaw motion "
                "(--jaw joint skins it)")
    else:
        note = (f"jaw joint: {jaw_bound} vertices skinned with the solver's jaw weights; the jaw shapes are stored "
                "relative to the skinned jaw pose (the clip turns the jaw joint and plays them on top)")
    log.info("skeleton: head joint binds all %d points; eyeball points bound to the eye joints: %d right, %d left; %s",
             head.n_vertices, eyes[0] if eyes else 0, eyes[1] if eyes else 0, note)
    report = {"joints": list(JOINT_NAMES), "jaw": jaw, "head_bound_vertices": head.n_vertices,
              "eye_bound_vertices": {"right": eyes[0] if eyes else 0, "left": eyes[1] if eyes else 0},
              "jaw_bound_vertices": jaw_bound, "note": note}
    return skin, baked, clip, poses, report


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
