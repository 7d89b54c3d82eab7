"""Round-trip truth: our rig plays known curves, is rendered to a video, and ``animate`` reads them back.

The bundled sample is a grey scan with fused lips and no eyeballs; on it the reader (MediaPipe's blendshape
head) sees the jaw and the smile, and the emotions through them. The per-channel figures for every channel
and every shared head come from ``python benchmarks/animate.py``.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from usd_autorig.bake.emotion_clip import emotion_clip
from usd_autorig.performance.animate import animate
from usd_autorig.performance.roundtrip import round_trip, synthetic_curves

pytestmark = pytest.mark.slow

log = logging.getLogger(__name__)

CHANNELS = ("jawOpen", "mouthSmileLeft", "mouthSmileRight", "eyeBlinkRight")
#: what the reader must recover on the sample (the others are reported, not required)
SEEN = {"jawOpen": 0.7, "mouthSmileLeft": 0.6}
FPS = 24.0


def test_synthetic_take_comes_back_from_video(sample_rig, tmp_path):
    from pxr import Usd, UsdSkel

    truth = synthetic_curves(CHANNELS, FPS, hold=0.6)
    video = tmp_path / "synthetic.mp4"
    rt = round_trip(sample_rig["usd"], CHANNELS, truth, FPS, video)
    log.info("round trip (synthetic): %s", {k: round(v, 3) for k, v in rt.correlations.items()})
    for name, floor in SEEN.items():
        assert rt.correlations[name] >= floor, (name, rt.correlations)
    # the recovered jaw curve rises where the truth does, and not elsewhere
    jaw = rt.recovered[:, rt.recovered_names.index("jawOpen")]
    up = truth[: len(jaw), 0] > 0.5
    assert jaw[up].mean() > 3 * jaw[~up].mean()
    # the command writes those weights onto the rig
    out = tmp_path / "anim.usdc"
    result = animate(sample_rig["usd"], video, out, fps=FPS)
    stage = Usd.Stage.Open(str(out))
    query = UsdSkel.Cache().GetAnimQuery(UsdSkel.Animation(stage.GetPrimAtPath(
        stage.GetRootLayer().customLayerData["usdAutorig"]["animation"])))
    order = [str(n) for n in query.GetBlendShapeOrder()]
    written = np.array([np.asarray(query.ComputeBlendShapeWeights(f))[order.index("jawOpen")]
                        for f in range(result.animation.n_frames)])
    np.testing.assert_allclose(written, jaw, atol=1e-6)
    assert stage.GetTimeCodesPerSecond() == FPS


def test_emotion_clip_comes_back_through_arkit_channels(sample_rig, tmp_path):
    from usd_autorig.performance.rig_file import open_rig

    clip = emotion_clip(open_rig(sample_rig["usd"]).names, fps=FPS)
    assert set(clip.names) == {"anger", "fear", "surprise", "sadness", "joy", "disgust"}
    rt = round_trip(sample_rig["usd"], clip.names, clip.weights, FPS, tmp_path / "emotions.mp4")
    log.info("round trip (emotions): %s", {k: (c, round(v, 3)) for k, (c, v) in rt.best.items()})
    scores = [v for _, v in rt.best.values()]
    # each emotion shows in some channel (its segment alone moves it), and not all in the same one;
    # the weakest is sadness on this face mask (about 0.49 since the forehead joined the solve: its
    # brows travel less where the mask ends above them, and the reader follows the mouth instead)
    assert min(scores) >= 0.45 and float(np.median(scores)) >= 0.7, rt.best
    assert len({c for c, _ in rt.best.values()}) >= 4, rt.best
    assert rt.best["joy"][1] >= 0.8, rt.best
