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

import importlib
import io
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .atomic import check_writable
from .errors import AutorigError, OutputError, StageError

__all__ = ["rig", "author_rig_prims", "RigResult", "STAGES", "DEFAULT_SHAPES"]

log = logging.getLogger(__name__)

#: the stages, in order, as reported in progress and timings
STAGES = ("load", "landmarks", "muscles", "expressions", "bake", "write")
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


def _check_outputs(output: Path, gltf, preview, report) -> None:
    from .asset import OUTPUT_EXTENSIONS

    if output.suffix.lower() not in OUTPUT_EXTENSIONS:
        raise OutputError(f"the rig must be .usda, .usdc or .usdz, not '{output.suffix}'", output)
    for path, ext in ((gltf, ".glb"), (preview, ".png"), (report, ".json")):
        if path is not None and Path(path).suffix.lower() != ext:
            raise OutputError(f"must end in {ext}", path)
    finals = [Path(p).absolute() for p in (output, gltf, preview, report) if p is not None]
    if len(set(finals)) != len(finals):
        raise OutputError("two outputs share one path", output)
    for p in finals:
        check_writable(p)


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
    report: str | Path | None = None,
    shapes: str = DEFAULT_SHAPES,
    predictor: str | Path | None = None,
    on_stage: Callable[[str, int, int, float], None] | None = None,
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
        ``.png`` contact sheet of the neutral head and every shape.
    report : str or Path, optional
        ``.json`` run report.
    shapes : str
        Selection such as ``"arkit,emotions,muscles"`` or ``"arkit,jawOpen"``
        (groups and names, any alias; see :mod:`usd_autorig.names`).
    predictor : str or Path, optional
        A trained muscle predictor (``usdautorig train``), ``"default"`` (the
        shipped one, also when omitted) or ``"none"`` (muscles placed straight
        from the MediaPipe anchors of MUSCLES.md §2).
    on_stage : callable, optional
        Called as ``on_stage(name, index, count, seconds)`` after each stage.

    Returns
    -------
    RigResult
    """
    from .names import UnknownNameError, parse_shapes

    input_path = Path(input_path)
    output = Path(output).absolute()
    _check_outputs(output, gltf, preview, report)
    try:
        selection = parse_shapes(shapes)
    except UnknownNameError as error:
        raise AutorigError(f"--shapes: {error}") from None
    trap = _WarningTrap()
    root_logger = logging.getLogger("usd_autorig")
    root_logger.addHandler(trap)
    try:
        return _run(input_path, output, gltf, preview, report, selection, predictor, _Progress(on_stage), trap)
    finally:
        root_logger.removeHandler(trap)


#: what the stages import, in the order they need it: imported on a background thread while the
#: head loads and its landmarks are found (imports overlapped with file parsing, rendering and
#: detection, which run in native code); ``render.gl_platform`` is chosen before pyrender loads;
#: ``module:function`` entries are imported, then called
_IMPORT_AHEAD = ("trimesh", "pyrender", "usd_autorig.detect:import_mediapipe", "usd_autorig.fitted_predictor",
                 "usd_autorig.muscle_layer", "igl", "usd_autorig.controls", "usd_autorig.simulate", "cholespy",
                 "usd_autorig.expressions", "pxr.Usd", "pxr.UsdGeom", "pxr.UsdSkel", "pxr.UsdShade", "pxr.UsdUtils",
                 "pxr.Kind", "usd_autorig.asset", "usd_autorig.bake_usd", "usd_autorig.bake_gltf", "pygltflib",
                 "PIL.Image", "usd_autorig.sizes")


def _import_ahead(names=_IMPORT_AHEAD) -> threading.Thread:
    """Import modules on a background thread. A failure is left for the stage's own import to raise,
    where it is reported. Not a daemon: when a stage fails early, the interpreter lets the imports
    finish before it exits instead of finalising under a half-loaded extension module."""
    def work():
        try:
            from .render import gl_platform

            gl_platform()
            for name in names:
                module, _, call = name.partition(":")
                loaded = importlib.import_module(module)
                if call:
                    getattr(loaded, call)()
        except Exception:  # noqa: BLE001 - the stage's own import raises it, with its context
            return

    thread = threading.Thread(target=work, name="usd_autorig-import-ahead", daemon=False)
    thread.start()
    return thread


def _run(input_path, output, gltf, preview, report_path, selection, predictor_path, progress, trap) -> RigResult:
    from .landmarks import detect_landmarks
    from .load import load

    _import_ahead()

    progress.start("load")
    head = load(input_path)
    progress.done()

    progress.start("landmarks")
    landmarks = detect_landmarks(head)
    progress.done()

    from .asset import apply_rig_api, create_asset, save_asset
    from .bake_gltf import bake_gltf
    from .bake_usd import Joints, bake_usd
    from .controls import controls_from_mediapipe
    from .expressions import author_expressions, library
    from .muscle_layer import build_muscles
    from .fitted_predictor import default_predictor_path, read_predictor
    from .simulate import simulate_expressions
    from .sizes import size_report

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
    if preview is not None:
        from PIL import Image

        from .contact_sheet import render_contact_sheet

        sheet = render_contact_sheet(head.vertices, head.faces, shapes, centre=controls.centre, up=controls.up,
                                     forward=controls.forward, face_size=controls.face_size,
                                     over={r.name: r.corrective_of for r in recipes if r.corrective_of})
        buf = io.BytesIO()
        Image.fromarray(sheet).save(buf, format="PNG")
        extra[str(Path(preview).absolute())] = buf.getvalue()
    progress.done()

    progress.start("write")
    approximated = sorted(n for n, s in sim.support.items() if s == "approximated")
    unsupported = sorted(n for n, s in sim.support.items() if s == "unsupported")
    body = {
        "tool": f"usd_autorig {__version__}",
        "input": str(input_path),
        "outputs": {"usd": str(output), "gltf": None if gltf is None else str(gltf),
                    "preview": None if preview is None else str(preview),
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


def _skin_anchors(asset, faces, barycentrics):
    """Anchors into ``Head.faces`` -> anchors into the skin mesh's own triangulation (-1 elsewhere)."""
    head = asset.head
    mesh = head.meshes[asset.skin_index]
    n_tris = int(np.count_nonzero(head.face_mesh == asset.skin_index))
    faces = np.asarray(faces, dtype=np.int64)
    local = faces - mesh.face_offset
    off = (faces < 0) | (local < 0) | (local >= n_tris)
    local[off] = -1
    bary = np.asarray(barycentrics, dtype=np.float64).copy()
    bary[off] = 0.0
    return local, bary


def author_rig_prims(asset, layer, landmarks) -> dict:
    """Author the landmarks (both schemes), muscles and skull of a rig under ``asset.rig_path``.

    Parameters
    ----------
    asset : usd_autorig.asset.Asset
    layer : usd_autorig.muscle_layer.MuscleLayer
    landmarks : usd_autorig.landmarks.Landmarks

    Returns
    -------
    dict
        ``landmarks`` (two paths), ``muscles`` (paths), ``skull`` (path).
    """
    from dataclasses import replace

    from .anatomy import property_fits
    from .landmark_files import author_landmarks
    from .muscle_prims import author_muscles, author_skull

    stage, rig_path, head = asset.stage, asset.rig_path, asset.head
    f2l = asset.file_to_local()
    mesh = head.meshes[asset.skin_index]
    lm = author_landmarks(landmarks, stage, rig_path, f2l, face_offset=mesh.face_offset,
                          face_count=int(np.count_nonzero(head.face_mesh == asset.skin_index)))
    muscles = []
    for m in layer.muscles:
        (face,), _ = _skin_anchors(asset, [m.insertion_face], np.zeros((1, 3)))
        muscles.append(replace(m, insertion_face=int(face)))
    skull = layer.skull
    if skull.skin_vertex is not None:
        skull = replace(skull, skin_vertex=skull.skin_vertex - mesh.vertex_offset)
    muscle_paths = author_muscles(stage, rig_path.AppendChild("Muscles"), muscles, f2l,
                                  fits=property_fits(units_per_mm=layer.units_per_mm))
    skull_path = author_skull(stage, rig_path.AppendChild("Skull"), skull, f2l)
    return {"landmarks": lm, "muscles": muscle_paths, "skull": skull_path}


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
