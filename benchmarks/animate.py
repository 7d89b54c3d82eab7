"""``usdautorig animate`` on videos of our own rigs: round-trip correlations and seconds per minute of video.

For each head (the bundled sample, and the shared heads when ``../shared/data`` is there) the head is rigged
with the ARKit shapes a camera sees well and the six emotions; two clips are played on the rig, rendered to
an .mp4 with the project's offscreen renderer and read back by the video reader (MediaPipe's blendshape
head, one-euro smoothing, neutral calibration):

* ``synthetic``: each ARKit channel rises and falls on its own (:func:`synthetic_curves`); the correlation
  of each recovered channel with the curve that made it;
* ``emotions``: the rig's six-emotion clip; for each emotion, the ARKit channel that follows it best.

Speed: seconds of reading (decode + landmarker) and cleaning per minute of video, at the render's
resolution and rate, beside the rendering time of the same frames (one run, side by side).

    python benchmarks/animate.py [--json OUT.json (default out/animate_benchmark.json)] [--data ../shared/data]
        [--quick] [--pixels 384]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SHAPES = ("jawOpen", "eyeBlinkLeft", "eyeBlinkRight", "mouthSmileLeft", "mouthSmileRight", "browInnerUp",
          "browDownLeft", "browDownRight", "mouthPucker", "mouthFunnel")
FPS = 24.0


def _heads(data: Path | None, quick: bool) -> dict[str, Path]:
    heads = {"meshmonk_sample": ROOT / "samples" / "meshmonk_face" / "face.ply"}
    if data is not None and data.is_dir() and not quick:
        h = data / "heads"
        for name, path in {
            "lee_perry_smith": h / "lee_perry_smith" / "LeePerrySmith_textured.glb",
            "ict_facekit": h / "ict_facekit" / "samples_public" / "ict_id_seed0000.obj",
            "makehuman": h / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj",
        }.items():
            if path.is_file():
                heads[name] = path
    return heads


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=str(ROOT / "out" / "animate_benchmark.json"),
                        help="where to write the results (default: %(default)s)")
    parser.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    parser.add_argument("--quick", action="store_true", help="the bundled sample only")
    parser.add_argument("--pixels", type=int, default=384)
    args = parser.parse_args(argv)


    from usd_autorig.bake.emotion_clip import emotion_clip
    from usd_autorig.performance.roundtrip import round_trip, synthetic_curves
    from usd_autorig.pipeline import rig

    data = Path(args.data)
    if not data.is_dir():
        data = ROOT.parent.parent / "shared" / "data"
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, src in _heads(data, args.quick).items():
            usd = Path(tmp) / f"{name}.usdc"
            rig(src, usd, shapes=",".join(SHAPES) + ",emotions")
            synth = round_trip(usd, SHAPES, synthetic_curves(SHAPES, FPS), FPS, Path(tmp) / f"{name}_synth.mp4",
                               pixels=args.pixels)
            clip = emotion_clip(SHAPES + ("anger", "fear", "surprise", "sadness", "joy", "disgust"), fps=FPS)
            emo = round_trip(usd, clip.names, clip.weights, FPS, Path(tmp) / f"{name}_emotions.mp4",
                             pixels=args.pixels)
            minutes = (synth.video_seconds + emo.video_seconds) / 60.0
            read = synth.seconds["read"] + emo.seconds["read"]
            clean = synth.seconds["clean"] + emo.seconds["clean"]
            render = synth.seconds["render"] + emo.seconds["render"]
            results[name] = {
                "synthetic": {n: round(float(c), 3) for n, c in synth.correlations.items()},
                "emotions": {n: {"channel": ch, "correlation": round(float(c), 3)} for n, (ch, c) in emo.best.items()},
                "video_seconds": round(synth.video_seconds + emo.video_seconds, 2),
                "pixels": args.pixels, "fps": FPS,
                "seconds_per_video_minute": {"read": round(read / minutes, 2), "clean": round(clean / minutes, 3),
                                             "render": round(render / minutes, 2)},
            }
            print(f"{name}: done", file=sys.stderr)

    print(f"{'head':18s} {'channel':18s} {'corr':>6s}")
    for name, r in results.items():
        for ch, c in r["synthetic"].items():
            print(f"{name:18s} {ch:18s} {c:6.3f}")
        for emo, e in r["emotions"].items():
            print(f"{name:18s} {emo + ' (' + e['channel'] + ')':32s} {e['correlation']:6.3f}")
    print()
    print(f"{'head':18s} {'video s':>8s} {'read s/min':>11s} {'clean s/min':>12s} {'render s/min':>13s}")
    for name, r in results.items():
        s = r["seconds_per_video_minute"]
        print(f"{name:18s} {r['video_seconds']:8.1f} {s['read']:11.2f} {s['clean']:12.3f} {s['render']:13.2f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
