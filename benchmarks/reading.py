"""Do the shapes read as their names say? An independent reader's verdict, shape by shape.

The reader is MediaPipe's Face Landmarker blendshape head, the task file the package ships
(``usd_autorig/_data/face_landmarker.task``), which was trained on real faces and never saw our
rigs. Each head is rendered twice through one orthographic camera framed on the whole face
(brows and chin included) under one light: at rest, and with one shape at weight 1. A shape is
**read** when the reader's score of its own ARKit channel rises by at least ``RISE`` (0.2) and
that channel is among the ``TOP`` (3) channels that rose most. The six emotions are read with
the rule table :data:`EMOTIONS` (an EMFACS prototype per emotion, as ARKit channels): an emotion
is read when its weighted mean rise is the largest of the six.

Heads: ICT-FaceKit identities that calibration never used (default seeds 1000-1004, made from
the shared model), rigged as ``usdautorig rig`` does (detected landmarks, the default
predictor's muscles, the fitted skull, every recipe solved); ICT's own artist shapes on the same
identities, rendered the same way, are the reference row (emotions: the artist shapes composed
by the same table). The shared Lee Perry-Smith, MakeHuman and MeshMonk heads are read too (no
artist reference there). This is a check, never a fitting objective: calibration fits the
artists' geometry (``usdautorig calibrate``), and this benchmark only looks.

    PYTHONPATH=. python benchmarks/expressions.py --only reading [--seeds 1000:1005] [-o OUT.json]
    PYTHONPATH=. python benchmarks/reading.py [--seeds 1000:1005] [--no-shared] [-o OUT.json] [--images DIR]

``--quick``: one identity, no shared heads. ``-o``: the results in the schema of
``benchmarks/harness.py`` (and ``--details OUT.json`` every head's readings).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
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

PIXELS = 512


def write_ict_identity(seed: int, folder: Path) -> tuple[Path, np.ndarray]:
    """An ICT-FaceKit identity's head skin as an OBJ (as ``shared/tools/sample_ict.py`` writes it).

    Returns the OBJ path and the identity's (11248, 3) float64 rest vertices, centimetres.
    """
    data = np.load(NPZ)
    nv, nf = 11248, 11144
    w = np.random.default_rng(seed).standard_normal(len(data["identity_names"])).astype(np.float32)
    v = (data["neutral"] + np.tensordot(w, data["identity_modes"], 1))[:nv]
    quads = data["quads"][:nf]
    lines = [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in v]
    for q in quads:
        k = 4 if q[3] >= 0 else 3
        lines.append("f " + " ".join(str(int(i) + 1) for i in q[:k]))
    path = folder / f"ict_id_seed{seed:04d}.obj"
    path.write_text("\n".join(lines) + "\n")
    return path, v.astype(np.float64)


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
    """Renders a head through one fixed camera and reads MediaPipe's 52 blendshape scores."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, landmarks):
        from usd_autorig.landmarks.detect import detector

        self.faces = np.asarray(faces, dtype=np.int64)
        self.detector = detector()
        frame = landmarks.frame()
        # the whole face: half an eye distance above the eye line (brows) to 1.5 below (chin)
        centre = frame.origin - 0.5 * frame.scale * frame.axes[1]
        self.centre = centre
        self.direction = np.asarray(landmarks.view_direction, dtype=np.float64)
        self.up = np.asarray(landmarks.view_up, dtype=np.float64)
        self.half = 1.05 * frame.scale
        self.depth = 4.0 * float(np.ptp(np.asarray(vertices), axis=0).max())

    def render(self, vertices: np.ndarray) -> np.ndarray:
        """(PIXELS, PIXELS, 3) uint8 of the head with these vertices."""
        import pyrender
        import trimesh

        from usd_autorig.render.offscreen import offscreen_renderer

        right = np.cross(self.up, self.direction)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([right, self.up, self.direction]).T
        pose[:3, 3] = self.centre + self.direction * self.depth
        mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), self.faces, process=False)
        material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(0.80, 0.66, 0.58, 1.0), metallicFactor=0.0,
                                                      roughnessFactor=0.8)
        scene = pyrender.Scene(bg_color=(0.12, 0.12, 0.14, 1.0), ambient_light=(0.12, 0.12, 0.12))
        scene.add(pyrender.Mesh.from_trimesh(mesh, material=material, smooth=True))
        scene.add(pyrender.OrthographicCamera(xmag=self.half, ymag=self.half, znear=1e-3 * self.depth,
                                              zfar=3.0 * self.depth), pose=pose)
        # a key light from above and to one side of the camera, a weaker fill from the other side
        for pitch, yaw, intensity in ((35.0, 25.0, 3.5), (10.0, -40.0, 1.2)):
            p, y = np.radians(pitch), np.radians(yaw)
            tilt = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
            turn = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
            light = pose.copy()
            light[:3, :3] = pose[:3, :3] @ turn @ tilt
            scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=intensity), pose=light)
        color, _ = offscreen_renderer(PIXELS, PIXELS).render(scene)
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


def read_head(label: str, path: Path, artist: dict | None, images: Path | None) -> dict:
    """Every channel and emotion of one head, ours (and the artists' where given)."""
    names = list(CHANNELS) + list(EMOTIONS)
    t0 = time.perf_counter()
    head, landmarks, ours = _rig_shapes(path, names)
    reader = Reader(head.vertices, head.faces, landmarks)
    rest = reader.scores(head.vertices)
    rows = {"ours": {}, "artist": {}}
    sets = [("ours", ours)]
    if artist is not None:
        composites = {e: sum(w * artist[k] for k, w in table.items() if k in artist) for e, table in EMOTIONS.items()}
        sets.append(("artist", {**{k: artist[k] for k in CHANNELS if k in artist}, **composites}))
    for who, shapes in sets:
        for name in names:
            if name not in shapes:
                continue
            posed_vertices = head.vertices + shapes[name]
            posed = reader.scores(posed_vertices)
            if images is not None:
                from PIL import Image

                images.mkdir(parents=True, exist_ok=True)
                Image.fromarray(reader.render(posed_vertices)).save(images / f"{label}_{who}_{name}.png")
            rows[who][name] = (emotion_verdict(rest, posed, name) if name in EMOTIONS
                               else verdict(rest, posed, name))
    if images is not None:
        from PIL import Image

        Image.fromarray(reader.render(head.vertices)).save(images / f"{label}_neutral.png")
    return {"head": label, "rest_detected": bool(rest), "seconds": round(time.perf_counter() - t0, 2), **rows}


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


def reading(seeds, shared: bool = True, images: Path | None = None) -> dict:
    """The reading benchmark: held-out ICT identities (ours and the artists'), then the shared heads."""
    results = []
    artist_all = ict_artist_shapes(set(CHANNELS) | {k for t in EMOTIONS.values() for k in t})
    with tempfile.TemporaryDirectory(prefix="usd_autorig_reading_") as tmp:
        for seed in seeds:
            path, _ = write_ict_identity(seed, Path(tmp))
            label = f"ict{seed}"
            log.info("reading %s", label)
            results.append(read_head(label, path, artist_all, images))
    ict_heads = [r["head"] for r in results]
    others = []
    if shared:
        for label, rel in SHARED_HEADS.items():
            if (SHARED / rel).exists():
                log.info("reading %s", label)
                results.append(read_head(label, SHARED / rel, None, images))
                others.append(label)
    return {"seeds": list(seeds), "rise": RISE, "top": TOP, "channels": list(CHANNELS),
            "emotion_table": EMOTIONS,
            "ict_ours": summarise(results, "ours", ict_heads), "ict_artist": summarise(results, "artist", ict_heads),
            "shared_ours": summarise(results, "ours", others) if others else None,
            "heads": results}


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
    print("\nper head (ours): channel rises")
    for r in heads:
        cells = [f"{n}={r['ours'][n]['rise']}" + ("*" if r["ours"][n]["read"] else "") for n in CHANNELS if n in r["ours"]]
        print(f"  {r['head']}: " + ", ".join(cells))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1000:1005", help="ICT identity seeds, A:B or N, comma-separated "
                    "(held out from calibration)")
    ap.add_argument("--no-shared", action="store_true", help="ICT identities only")
    ap.add_argument("--images", type=Path, help="save every rendered tile here (to look at them)")
    ap.add_argument("--details", type=Path, help="also write every head's readings here (JSON)")
    add_options(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    seeds = list(parse_seeds(args.seeds))
    out = reading(seeds[:1] if args.quick else seeds, shared=not (args.no_shared or args.quick), images=args.images)
    print_table(out)
    if args.details:
        args.details.write_text(json.dumps(out, indent=1))
    rec = Recorder("reading")
    record(rec, out)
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
