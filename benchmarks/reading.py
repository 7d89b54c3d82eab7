"""Do the shapes read as their names say? An independent reader's verdict, shape by shape.

The reader is MediaPipe's Face Landmarker blendshape head, the task file the package ships
(``usd_autorig/_data/face_landmarker.task``), which was trained on real faces and never saw our
rigs. Each head is rendered twice through one camera under one light: at rest, and with one
shape at weight 1. A shape is **read** when the reader's score of its own ARKit channel rises by
at least ``RISE`` (0.2) and that channel is among the ``TOP`` (3) channels that rose most. The
six emotions are read with the rule table :data:`EMOTIONS` (an EMFACS prototype per emotion, as
ARKit channels): an emotion is read when its weighted mean rise is the largest of the six.

Render conditions (:data:`CONDITIONS`, one set for every head, shape and row): the package's own
offscreen renderer (:mod:`usd_autorig.render.offscreen`, the "clay" look the landmark stage
detects on): grey Lambert shading from a light at the camera, creases darkened by the posed
mesh's cavity term (a head's own texture instead where it has one with detail), no eyeballs (the
sockets of a skin-only head show the dark background, as open eyes), an orthographic camera along
the head's frontal view, 512 x 512 pixels, square, centred half an eye distance below the eye line
and 1.05 outer-eye-corner distances to each side (brows to chin). ``--sweep`` reads the artists'
row alone under every condition of :data:`SWEEP` (skin-tone albedo under directional lights, a
key light off the camera axis, wider framing, resolution, a perspective portrait camera, ICT's
eyeballs): the light's direction is what matters. A key light 35 degrees above and 25 to the side
of the camera (the first version of this benchmark) shades one side of the face and the brows'
and cheeks' relief changes that shading more than the landmarks move: the artists read 0.48
there, 0.68 with the light 15 degrees above the camera, 0.82 with it at the camera (skin tone)
and 0.83 with the clay renderer (seeds 1000-1004); framing (1.5 eye distances), resolution (256,
1024 pixels) and ICT's eyeballs change it by at most 3 of the 65 shapes; a perspective portrait
camera (15 degrees, the face ~75 cm away) costs 0.10 under the light at the camera, so the
orthographic camera the issue names is kept.

Heads: ICT-FaceKit identities that calibration never used (default seeds 1000-1004, made from
the shared model), rigged as ``usdautorig rig`` does (detected landmarks, the default
predictor's muscles, the fitted skull, every recipe solved); ICT's own artist shapes on the same
identities, rendered the same way, are the reference row (emotions: the artist shapes composed
by the same table). The shared Lee Perry-Smith, MakeHuman and MeshMonk heads are read too (no
artist reference there). This is a check, never a fitting objective: calibration fits the
artists' geometry (``usdautorig calibrate``), and this benchmark only looks.

    PYTHONPATH=. python benchmarks/expressions.py --only reading [--seeds 1000:1005] [-o OUT.json]
    PYTHONPATH=. python benchmarks/reading.py [--seeds 1000:1005] [--no-shared] [-o OUT.json] [--images DIR]
    PYTHONPATH=. python benchmarks/reading.py --sweep [--seeds 1000:1005]      # the artists' row by condition

``--quick``: one identity, no shared heads. ``-o``: the results in the schema of
``benchmarks/harness.py`` (and ``--details OUT.json`` every head's readings). ``--shading``,
``--light``, ``--half``, ``--pixels``, ``--camera``, ``--eyes`` read under other conditions.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from harness import Recorder, add_options, shared_data

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usd_autorig.cli.seeds import parse_seeds

log = logging.getLogger("reading")

SHARED = shared_data()
NPZ = SHARED / "heads" / "ict_facekit" / "ict_facekit_model.npz"

#: the ARKit channels the reader can see on a skin-only head (no tongue, no cheek puff by air,
#: no gaze without eyeballs)
CHANNELS = ("browDownLeft", "browDownRight", "eyeBlinkLeft", "eyeBlinkRight", "jawOpen", "mouthFunnel",
            "mouthLeft", "mouthRight", "mouthPucker", "mouthRollLower", "mouthShrugLower", "mouthSmileLeft",
            "mouthSmileRight")
#: a shape is read when its channel rises at least this much ...
RISE = 0.2
#: ... and is among this many channels that rose most
TOP = 3

#: EMFACS prototypes as ARKit channels and weights (Ekman & Friesen's action units: joy
#: AU6+12, sadness AU1+4+15, surprise AU1+2+5B+26, fear AU1+2+4+5+20+26, anger AU4+5+7+23,
#: disgust AU9+10+15): used both to read an emotion from the reader's scores (weighted mean
#: rise; the largest of the six wins) and to compose the artist reference from ICT's shapes
EMOTIONS = {
    "joy": {"cheekSquintLeft": 0.6, "cheekSquintRight": 0.6, "mouthSmileLeft": 1.0, "mouthSmileRight": 1.0},
    "sadness": {"browInnerUp": 1.0, "browDownLeft": 0.3, "browDownRight": 0.3, "mouthFrownLeft": 1.0,
                "mouthFrownRight": 1.0},
    "surprise": {"browInnerUp": 1.0, "browOuterUpLeft": 1.0, "browOuterUpRight": 1.0, "eyeWideLeft": 0.8,
                 "eyeWideRight": 0.8, "jawOpen": 0.6},
    "fear": {"browInnerUp": 1.0, "browOuterUpLeft": 0.5, "browOuterUpRight": 0.5, "browDownLeft": 0.3,
             "browDownRight": 0.3, "eyeWideLeft": 1.0, "eyeWideRight": 1.0, "mouthStretchLeft": 1.0,
             "mouthStretchRight": 1.0, "jawOpen": 0.3},
    "anger": {"browDownLeft": 1.0, "browDownRight": 1.0, "eyeSquintLeft": 0.6, "eyeSquintRight": 0.6,
              "mouthPressLeft": 1.0, "mouthPressRight": 1.0},
    "disgust": {"noseSneerLeft": 1.0, "noseSneerRight": 1.0, "mouthUpperUpLeft": 0.6, "mouthUpperUpRight": 0.6,
                "mouthFrownLeft": 0.4, "mouthFrownRight": 0.4},
}

SHARED_HEADS = {
    "lee_perry_smith": "heads/lee_perry_smith/LeePerrySmith_textured.glb",
    "makehuman": "heads/makehuman/samples_public/mh_head_seed0000_neutral.obj",
    "meshmonk_template": "heads/meshmonk_template/template.ply",
}

#: the image side, pixels
PIXELS = 512
#: half the image side, in outer-eye-corner distances (the face frame's scale): the whole face,
#: brows to chin, with a margin, as MediaPipe's detector expects a portrait
HALF = 1.05
#: the "skin" shading: albedo of the skin (linear RGB, a light skin tone) and the eyes' sclera and iris
SKIN = (0.80, 0.66, 0.58)
SCLERA, IRIS = (0.85, 0.83, 0.80), (0.25, 0.17, 0.12)
#: directional lights of the "skin" shading, (pitch up, yaw toward image right, degrees; intensity):
#: "camera" one light at the camera; "above" a light 15 degrees above the camera and a weak fill from
#: one side; "key" the light of the first version (a strong key 35 degrees above and 25 to one side,
#: a fill from the other)
LIGHTS = {"camera": ((0.0, 0.0, 2.6),), "above": ((15.0, 0.0, 2.0), (0.0, -30.0, 0.6)),
          "key": ((35.0, 25.0, 3.5), (10.0, -40.0, 1.2))}
#: ambient light of the "skin" shading per light set
AMBIENT = {"camera": 0.2, "above": 0.2, "key": 0.12}
#: the perspective camera's vertical field of view, degrees (a portrait lens: the camera ~4 face
#: heights away)
FOV = 15.0


@dataclass(frozen=True, slots=True)
class Conditions:
    """How the reader's images are made (one set for every head, shape and row).

    Attributes
    ----------
    shading : str
        ``"clay"``: the package's own renderer (:mod:`usd_autorig.render.offscreen`, as the landmark
        stage sees a head): grey Lambert shading from a light at the camera, darkened in creases by
        the posed mesh's cavity term, a head's own texture where it has one with detail;
        ``"skin"``: pyrender's metallic-roughness shading of a uniform skin-tone albedo under
        :data:`LIGHTS` ``[light]``.
    light : str
        A key of :data:`LIGHTS` (``"skin"`` only; clay is always lit from the camera).
    half : float
        Half the image side in outer-eye-corner distances, centred half an eye distance below the
        eye line.
    pixels : int
        Image side.
    camera : str
        ``"orthographic"`` or ``"perspective"`` (``"skin"`` only; :data:`FOV`, the distance that
        frames the same half side at the face).
    eyes : bool
        ``"skin"`` only, ICT identities only: the identity's eyeballs (sclera and iris of the ICT
        model, which no expression moves) drawn in the sockets; else the sockets show the background.
    """

    shading: str = "clay"
    light: str = "camera"
    half: float = HALF
    pixels: int = PIXELS
    camera: str = "orthographic"
    eyes: bool = False

    def as_dict(self) -> dict:
        return {"shading": self.shading, "light": self.light, "half_eye_distances": self.half,
                "pixels": self.pixels, "camera": self.camera, "eyes": self.eyes}


#: what the benchmark renders with (chosen by the sweep below: ``--sweep``)
CONDITIONS = Conditions()
#: the conditions ``--sweep`` compares on the artists' row (name, conditions)
SWEEP = (
    ("skin, key + fill light (the first version)", Conditions(shading="skin", light="key")),
    ("skin, key + fill, framed wider (half 1.5)", Conditions(shading="skin", light="key", half=1.5)),
    ("skin, key + fill, 1024 px", Conditions(shading="skin", light="key", pixels=1024)),
    ("skin, key + fill, perspective", Conditions(shading="skin", light="key", camera="perspective")),
    ("skin, key + fill, eyeballs", Conditions(shading="skin", light="key", eyes=True)),
    ("skin, light 15 deg above the camera + fill", Conditions(shading="skin", light="above")),
    ("skin, light at the camera", Conditions(shading="skin")),
    ("skin, light at the camera, eyeballs", Conditions(shading="skin", eyes=True)),
    ("skin, light at the camera, perspective", Conditions(shading="skin", camera="perspective")),
    ("clay, light at the camera", Conditions()),
    ("clay, framed wider (half 1.5)", Conditions(half=1.5)),
    ("clay, 256 px", Conditions(pixels=256)),
)


def _ict_identity(seed: int) -> np.ndarray:
    """(26719, 3) float32: every vertex of an ICT-FaceKit identity (skin, sockets, eyeballs...), centimetres."""
    data = np.load(NPZ)
    w = np.random.default_rng(seed).standard_normal(len(data["identity_names"])).astype(np.float32)
    return data["neutral"] + np.tensordot(w, data["identity_modes"], 1)


def write_ict_identity(seed: int, folder: Path) -> tuple[Path, np.ndarray]:
    """An ICT-FaceKit identity's head skin as an OBJ (as ``shared/tools/sample_ict.py`` writes it).

    Returns the OBJ path and the identity's (11248, 3) float64 rest vertices, centimetres.
    """
    data = np.load(NPZ)
    nv, nf = 11248, 11144
    v = _ict_identity(seed)[:nv]
    quads = data["quads"][:nf]
    lines = [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in v]
    for q in quads:
        k = 4 if q[3] >= 0 else 3
        lines.append("f " + " ".join(str(int(i) + 1) for i in q[:k]))
    path = folder / f"ict_id_seed{seed:04d}.obj"
    path.write_text("\n".join(lines) + "\n")
    return path, v.astype(np.float64)


def ict_eyeballs(seed: int) -> tuple[tuple[np.ndarray, np.ndarray, tuple], ...]:
    """An ICT identity's eyeballs: ((k, 3) float64 vertices, (t, 3) int64 triangles, RGB albedo) for the
    scleras, then the irises (ICT materials ``M_Sclera*``, ``M_Iris*``; no expression moves them)."""
    data = np.load(NPZ)
    full = _ict_identity(seed).astype(np.float64)
    names = list(data["material_names"])
    out = []
    for prefix, colour in (("M_Sclera", SCLERA), ("M_Iris", IRIS)):
        ids = [i for i, n in enumerate(names) if n.startswith(prefix)]
        quads = data["quads"][np.isin(data["face_material"], ids)].astype(np.int64)
        tris = np.concatenate([quads[:, [0, 1, 2]], quads[quads[:, 3] >= 0][:, [0, 2, 3]]])
        used, local = np.unique(tris, return_inverse=True)
        out.append((full[used], local.reshape(tris.shape), colour))
    return tuple(out)


def ict_artist_shapes(names) -> dict[str, np.ndarray]:
    """ICT's artist displacement (11248, 3) per ARKit name it has (head skin, centimetres)."""
    from usd_autorig.training.calibrate import ict_reference_name

    data = np.load(NPZ)
    ict = list(data["expression_names"])
    modes = data["expression_modes"][:, :11248].astype(np.float64)
    out = {}
    for name in names:
        parts = ict_reference_name(name)
        if all(p in ict for p in parts):
            out[name] = sum(modes[ict.index(p)] for p in parts)
    return out


class Reader:
    """Renders a head through one fixed camera and reads MediaPipe's 52 blendshape scores.

    Parameters
    ----------
    head : usd_autorig.head.Head
        The head at rest (its texture, if any, is drawn by the clay shading).
    landmarks : usd_autorig.landmarks.result.Landmarks
        Its landmarks (the face frame and the frontal view place the camera).
    conditions : Conditions
    eyes : tuple, optional
        :func:`ict_eyeballs` of an ICT identity (drawn when ``conditions.eyes``).
    """

    def __init__(self, head, landmarks, conditions: Conditions = CONDITIONS, eyes=None):
        from usd_autorig.landmarks.detect import detector
        from usd_autorig.render.offscreen import View, look_at

        self.head = head
        self.conditions = conditions
        self.eyes = eyes if conditions.eyes else None
        self.detector = detector()
        frame = landmarks.frame()
        direction, up = look_at(np.asarray(landmarks.view_direction, dtype=np.float64),
                                np.asarray(landmarks.view_up, dtype=np.float64))
        # the whole face: centred half an eye distance below the eye line (brows to chin)
        centre = frame.origin - 0.5 * frame.scale * frame.axes[1]
        self.size = float(np.ptp(np.asarray(head.vertices), axis=0).max())
        self.view = View(direction, up, centre, conditions.half * frame.scale, conditions.pixels, 4.0 * self.size)

    def render(self, vertices: np.ndarray) -> np.ndarray:
        """(pixels, pixels, 3) uint8 of the head with these vertices."""
        vertices = np.asarray(vertices, dtype=np.float64)
        if self.conditions.shading == "clay":
            import dataclasses

            from usd_autorig.render.offscreen import Scene, render

            return render(Scene(dataclasses.replace(self.head, vertices=vertices)), self.view).color
        return self._skin(vertices)

    def _skin(self, vertices: np.ndarray) -> np.ndarray:
        import pyrender
        import trimesh

        from usd_autorig.render.offscreen import offscreen_renderer

        c, view = self.conditions, self.view
        scene = pyrender.Scene(bg_color=(0.12, 0.12, 0.14, 1.0), ambient_light=(AMBIENT[c.light],) * 3)
        parts = [(vertices, self.head.faces, SKIN, 0.8)]
        parts += [(v, f, colour, 0.4) for v, f, colour in (self.eyes or ())]
        for v, f, colour, roughness in parts:
            material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(*colour, 1.0), metallicFactor=0.0,
                                                          roughnessFactor=roughness)
            mesh = trimesh.Trimesh(v, np.asarray(f, dtype=np.int64), process=False)
            scene.add(pyrender.Mesh.from_trimesh(mesh, material=material, smooth=True))
        pose = view.pose()
        if c.camera == "orthographic":
            camera = pyrender.OrthographicCamera(xmag=view.half_size, ymag=view.half_size, znear=1e-3 * view.depth,
                                                 zfar=view.depth + 2.0 * self.size)
        else:
            distance = view.half_size / np.tan(np.radians(FOV) / 2.0)
            pose[:3, 3] = view.center + view.direction * distance
            camera = pyrender.PerspectiveCamera(yfov=np.radians(FOV), znear=0.05 * distance,
                                                zfar=distance + 2.0 * self.size)
        scene.add(camera, pose=pose)
        for pitch, yaw, intensity in LIGHTS[c.light]:
            p, y = np.radians(pitch), np.radians(yaw)
            tilt = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
            turn = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
            light = pose.copy()
            light[:3, :3] = pose[:3, :3] @ turn @ tilt
            scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=intensity), pose=light)
        color, _ = offscreen_renderer(c.pixels, c.pixels).render(scene)
        return np.ascontiguousarray(color[..., :3])

    def scores(self, vertices: np.ndarray) -> dict[str, float]:
        detection = self.detector.detect(self.render(vertices), score=False)
        return {} if detection is None else dict(detection.blendshapes)


def verdict(rest: dict[str, float], posed: dict[str, float], channel: str) -> dict:
    """Whether ``channel`` is read from the reader's scores at rest and posed."""
    if not rest or not posed:
        return {"read": False, "rise": None, "rank": None, "top": []}
    rises = {k: posed.get(k, 0.0) - rest.get(k, 0.0) for k in posed if k != "_neutral"}
    order = sorted(rises, key=lambda k: -rises[k])
    rank = order.index(channel) + 1 if channel in order else None
    rise = float(rises.get(channel, 0.0))
    return {"read": bool(rise >= RISE and rank is not None and rank <= TOP), "rise": round(rise, 4), "rank": rank,
            "top": [[k, round(float(rises[k]), 3)] for k in order[:TOP]]}


def emotion_verdict(rest: dict[str, float], posed: dict[str, float], emotion: str) -> dict:
    """Whether ``emotion`` wins the rule table on these scores."""
    if not rest or not posed:
        return {"read": False, "as": None}
    evidence = {}
    for name, table in EMOTIONS.items():
        total = sum(table.values())
        evidence[name] = sum(w * (posed.get(k, 0.0) - rest.get(k, 0.0)) for k, w in table.items()) / total
    best = max(evidence, key=lambda k: evidence[k])
    return {"read": best == emotion, "as": best, "evidence": {k: round(float(v), 4) for k, v in evidence.items()}}


def _rig_shapes(path: Path, names) -> tuple:
    """What ``usdautorig rig`` makes of a head: (head, landmarks, {name: (n, 3) displacement})."""
    from usd_autorig.expressions.controls import controls_from_mediapipe
    from usd_autorig.expressions.recipes import library
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks
    from usd_autorig.muscles.layer import build_muscles
    from usd_autorig.muscles.predictor import default_predictor_path, read_predictor
    from usd_autorig.simulation.model import simulate_expressions

    head = load(path)
    landmarks = detect_landmarks(head)
    layer = build_muscles(head, landmarks, predictor=read_predictor(default_predictor_path()))
    recipes = library([m.name for m in layer.muscles])
    by_name = {r.name: r for r in recipes}
    wanted = [by_name[n] for n in names if n in by_name]
    fields, _ = simulate_expressions(head.vertices, head.faces, layer.muscles, layer.skull,
                                     controls_from_mediapipe(landmarks.dense), wanted)
    return head, landmarks, {n: np.asarray(fields[n]) for n in names if n in fields}


def read_head(label: str, path: Path, artist: dict | None, images: Path | None,
              conditions: Conditions = CONDITIONS, eyes=None) -> dict:
    """Every channel and emotion of one head, ours (and the artists' where given)."""
    names = list(CHANNELS) + list(EMOTIONS)
    t0 = time.perf_counter()
    head, landmarks, ours = _rig_shapes(path, names)
    reader = Reader(head, landmarks, conditions, eyes)
    rows = {"ours": {}, "artist": {}}
    sets = [("ours", ours)]
    if artist is not None:
        sets.append(("artist", artist_set(artist)))
    rest = read_shapes(reader, label, sets, names, rows, images)
    return {"head": label, "rest_detected": bool(rest), "seconds": round(time.perf_counter() - t0, 2), **rows}


def artist_set(artist: dict) -> dict:
    """The artists' shapes the benchmark reads: the channels, and the emotions composed by :data:`EMOTIONS`."""
    composites = {e: sum(w * artist[k] for k, w in table.items() if k in artist) for e, table in EMOTIONS.items()}
    return {**{k: artist[k] for k in CHANNELS if k in artist}, **composites}


def read_shapes(reader: Reader, label: str, sets, names, rows: dict, images: Path | None) -> dict:
    """Fill ``rows[who][name]`` with the verdict of every shape of every set; returns the rest scores."""
    vertices = np.asarray(reader.head.vertices, dtype=np.float64)
    rest = reader.scores(vertices)
    for who, shapes in sets:
        for name in names:
            if name not in shapes:
                continue
            posed_vertices = vertices + shapes[name]
            posed = reader.scores(posed_vertices)
            if images is not None:
                from PIL import Image

                images.mkdir(parents=True, exist_ok=True)
                Image.fromarray(reader.render(posed_vertices)).save(images / f"{label}_{who}_{name}.png")
            rows[who][name] = (emotion_verdict(rest, posed, name) if name in EMOTIONS
                               else verdict(rest, posed, name))
    if images is not None:
        from PIL import Image

        images.mkdir(parents=True, exist_ok=True)
        Image.fromarray(reader.render(vertices)).save(images / f"{label}_neutral.png")
    return rest


def summarise(results: list[dict], who: str, heads: list[str]) -> dict:
    """Per channel: heads read (of those with a reading); overall fraction; emotions read."""
    per_channel, per_emotion = {}, {}
    for name in CHANNELS:
        got = [r[who][name]["read"] for r in results if r["head"] in heads and name in r[who]]
        per_channel[name] = [int(sum(got)), len(got)]
    for name in EMOTIONS:
        got = [r[who][name]["read"] for r in results if r["head"] in heads and name in r[who]]
        per_emotion[name] = [int(sum(got)), len(got)]
    total = sum(v[1] for v in per_channel.values())
    read = sum(v[0] for v in per_channel.values())
    emo_total = sum(v[1] for v in per_emotion.values())
    emo_read = sum(v[0] for v in per_emotion.values())
    return {"reading": round(read / total, 4) if total else None, "channels": per_channel,
            "channels_on_3_of_5": sum(1 for v in per_channel.values() if v[1] and v[0] >= 0.6 * v[1]),
            "emotions": per_emotion, "emotions_read_per_head": round(emo_read / max(1, len(heads)), 2),
            "emotion_reading": round(emo_read / emo_total, 4) if emo_total else None}


def reading(seeds, shared: bool = True, images: Path | None = None, conditions: Conditions = CONDITIONS) -> dict:
    """The reading benchmark: held-out ICT identities (ours and the artists'), then the shared heads."""
    results = []
    artist_all = ict_artist_shapes(set(CHANNELS) | {k for t in EMOTIONS.values() for k in t})
    with tempfile.TemporaryDirectory(prefix="usd_autorig_reading_") as tmp:
        for seed in seeds:
            path, _ = write_ict_identity(seed, Path(tmp))
            label = f"ict{seed}"
            log.info("reading %s", label)
            eyes = ict_eyeballs(seed) if conditions.eyes else None
            results.append(read_head(label, path, artist_all, images, conditions, eyes))
    ict_heads = [r["head"] for r in results]
    others = []
    if shared:
        for label, rel in SHARED_HEADS.items():
            if (SHARED / rel).exists():
                log.info("reading %s", label)
                results.append(read_head(label, SHARED / rel, None, images, conditions))
                others.append(label)
    return {"seeds": list(seeds), "rise": RISE, "top": TOP, "channels": list(CHANNELS),
            "conditions": conditions.as_dict(), "emotion_table": EMOTIONS,
            "ict_ours": summarise(results, "ours", ict_heads), "ict_artist": summarise(results, "artist", ict_heads),
            "shared_ours": summarise(results, "ours", others) if others else None,
            "heads": results}


def sweep(seeds, conditions=SWEEP) -> dict:
    """The artists' row alone under each of several render conditions (the instrument's own check).

    Each ICT identity's landmarks are detected once (as the rig does); then, per condition, its rest
    and every artist channel and emotion composite are read. Returns ``{"seeds", "rows": [{"name",
    "conditions", "reading", "channels", "emotions", ...}]}`` with :func:`summarise`'s fields.
    """
    from usd_autorig.io.load import load
    from usd_autorig.landmarks.stage import detect_landmarks

    names = list(CHANNELS) + list(EMOTIONS)
    artist = artist_set(ict_artist_shapes(set(CHANNELS) | {k for t in EMOTIONS.values() for k in t}))
    heads = []
    with tempfile.TemporaryDirectory(prefix="usd_autorig_reading_") as tmp:
        for seed in seeds:
            path, _ = write_ict_identity(seed, Path(tmp))
            head = load(path)
            heads.append((f"ict{seed}", head, detect_landmarks(head), ict_eyeballs(seed)))
    rows = []
    for name, cond in conditions:
        log.info("sweep: %s", name)
        results = []
        for label, head, landmarks, eyes in heads:
            out = {"ours": {}, "artist": {}}
            rest = read_shapes(Reader(head, landmarks, cond, eyes), label, [("artist", artist)], names, out, None)
            results.append({"head": label, "rest_detected": bool(rest), **out})
        rows.append({"name": name, "conditions": cond.as_dict(),
                     **summarise(results, "artist", [h[0] for h in heads])})
    return {"seeds": list(seeds), "rise": RISE, "top": TOP, "rows": rows}


def print_sweep(out: dict) -> None:
    print(f"\nThe artists' row (ICT seeds {out['seeds'][0]}-{out['seeds'][-1]}) by render condition: "
          f"channels read (rise >= {out['rise']}, top {out['top']}), emotions read per head")
    short = [c.replace("mouth", "m.").replace("Left", "L").replace("Right", "R") for c in CHANNELS]
    print("| condition | reading | emotions | " + " | ".join(short) + " |")
    print("|---|---|---|" + "---|" * len(CHANNELS))
    for row in out["rows"]:
        cells = [str(row["channels"][c][0]) for c in CHANNELS]
        print(f"| {row['name']} | {row['reading']:.2f} | {row['emotions_read_per_head']:.1f} | " + " | ".join(cells) + " |")


def print_table(out: dict) -> None:
    heads = out["heads"]
    print(f"\nReading (rise >= {out['rise']}, among the top {out['top']}): heads read / heads")
    cols = [("ict ours", out["ict_ours"]), ("ict artist", out["ict_artist"])]
    if out.get("shared_ours"):
        cols.append(("shared ours", out["shared_ours"]))
    print("| channel | " + " | ".join(c for c, _ in cols) + " |")
    print("|---|" + "---|" * len(cols))
    for name in CHANNELS:
        print(f"| {name} | " + " | ".join("{}/{}".format(*s["channels"][name]) for _, s in cols) + " |")
    print("| **reading** | " + " | ".join(f"{s['reading']:.2f}" if s["reading"] is not None else "-" for _, s in cols) + " |")
    for name in EMOTIONS:
        print(f"| {name} | " + " | ".join("{}/{}".format(*s["emotions"][name]) for _, s in cols) + " |")
    print("| **emotions read per head** | " + " | ".join(f"{s['emotions_read_per_head']:.1f} of 6" for _, s in cols) + " |")
    print(f"\nper head: ours / artists (+ read, . not; the channel's rise); conditions {out['conditions']}")
    ict = [r for r in heads if r["artist"]]
    others = [r for r in heads if not r["artist"]]

    def cell(r, who, name):
        v = r[who].get(name)
        if v is None:
            return "-"
        mark = "+" if v["read"] else "."
        return mark if name in EMOTIONS else f"{mark}{v['rise']:.2f}" if v["rise"] is not None else mark

    print("| shape | " + " | ".join(r["head"] for r in ict + others) + " |")
    print("|---|" + "---|" * (len(ict) + len(others)))
    for name in list(CHANNELS) + list(EMOTIONS):
        cells = [f"{cell(r, 'ours', name)} / {cell(r, 'artist', name)}" for r in ict]
        cells += [cell(r, "ours", name) for r in others]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("emotions read as (ours / artists): " + "; ".join(
        r["head"] + ": " + ", ".join(f"{e}->{r['ours'][e]['as']}/{r['artist'].get(e, {}).get('as', '-')}"
                                     for e in EMOTIONS if e in r["ours"]) for r in heads))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1000:1005", help="ICT identity seeds, A:B or N, comma-separated "
                    "(held out from calibration)")
    ap.add_argument("--no-shared", action="store_true", help="ICT identities only")
    ap.add_argument("--images", type=Path, help="save every rendered tile here (to look at them)")
    ap.add_argument("--details", type=Path, help="also write every head's readings here (JSON)")
    ap.add_argument("--sweep", action="store_true", help="only the artists' row, under each condition of SWEEP")
    ap.add_argument("--shading", choices=("clay", "skin"), default=CONDITIONS.shading)
    ap.add_argument("--light", choices=tuple(LIGHTS), default=CONDITIONS.light)
    ap.add_argument("--half", type=float, default=CONDITIONS.half, help="half image side, eye distances")
    ap.add_argument("--pixels", type=int, default=CONDITIONS.pixels)
    ap.add_argument("--camera", choices=("orthographic", "perspective"), default=CONDITIONS.camera)
    ap.add_argument("--eyes", action="store_true", help="draw ICT identities' eyeballs (skin shading)")
    add_options(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    seeds = list(parse_seeds(args.seeds))
    rec = Recorder("reading")
    if args.sweep:
        out = sweep(seeds[:1] if args.quick else seeds)
        print_sweep(out)
        for row in out["rows"]:
            rec.add(f"artist {row['name']}", "reading", row["reading"], "1")
    else:
        conditions = Conditions(shading=args.shading, light=args.light, half=args.half, pixels=args.pixels,
                                camera=args.camera, eyes=args.eyes)
        out = reading(seeds[:1] if args.quick else seeds, shared=not (args.no_shared or args.quick),
                      images=args.images, conditions=conditions)
        print_table(out)
        record(rec, out)
    if args.details:
        args.details.write_text(json.dumps(out, indent=1))
    rec.write(args.output)
    return 0


def record(rec: Recorder, out: dict) -> None:
    """The reading fractions of :func:`reading`'s result, in the harness schema."""
    for who in ("ict_ours", "ict_artist", "shared_ours"):
        s = out.get(who)
        if s:
            rec.add(who, "reading", s["reading"], "1")
            rec.add(who, "emotion_reading", s["emotion_reading"], "1")
            rec.add(who, "channels_on_3_of_5", s["channels_on_3_of_5"], "count")


if __name__ == "__main__":
    sys.exit(main())
