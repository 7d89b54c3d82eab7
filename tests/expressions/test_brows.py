"""The brow shapes against ICT-FaceKit's artist shapes on an identity calibration never used."""

from __future__ import annotations

import numpy as np

BROWS = ("browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight")


def test_brow_shapes_move_the_forehead_with_icts_amplitude_on_a_held_out_identity(shared_data):
    """Solved with the shipped recipes on ICT identity 1004 (held out), each brow shape points the
    way ICT's artist shape does and moves the face by about as much: the forehead is reached, not
    cut off at the old region's edge (which left a third to a half of ICT's norm unreachable)."""
    from usd_autorig.expressions.recipes import library
    from usd_autorig.simulation.model import simulate_expressions
    from usd_autorig.training.calibrate import ict_heads

    (h,) = ict_heads(str(shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz"), [1004])
    recipes = [r for r in library([m.name for m in h.muscles]) if r.name in BROWS]
    shapes, report = simulate_expressions(h.vertices, h.faces, h.muscles, h.skull, h.controls, recipes)
    assert sum(report.folded.values()) == 0
    forehead = h.mask & (h.vertices[:, 1] > h.controls.eye_centres[:, 1].max() + 0.6 * h.controls.face_size)
    for name in BROWS:
        ours, theirs = shapes[name][h.mask].ravel(), h.references[name][h.mask].ravel()
        cosine = ours @ theirs / (np.linalg.norm(ours) * np.linalg.norm(theirs))
        amplitude = np.linalg.norm(ours) / np.linalg.norm(theirs)
        if name.startswith("browDown"):
            # the brow lowerer draws the brow down, not only in (the corrugator alone: cosine 0.69-0.71)
            assert cosine > 0.75 and 0.65 < amplitude < 1.5, (name, cosine, amplitude)
            # where ICT's brow moves, it comes down by most of ICT's travel (the corrugator alone
            # lowered it by 15 % of that: its fibres run 19 degrees below the horizontal)
            ref = h.references[name]
            moved = np.linalg.norm(ref, axis=1) > 0.2 * np.linalg.norm(ref, axis=1).max()
            up = h.controls.up
            lowered = -(shapes[name][moved] @ up).mean() / -(ref[moved] @ up).mean()
            assert 0.55 < lowered < 1.3, (name, lowered)
            continue
        # the raisers (before the forehead was reached: cosine 0.59-0.61, amplitude 0.41-0.57)
        assert cosine > 0.7 and 0.65 < amplitude < 1.5, (name, cosine, amplitude)
        # the frontalis draws the upper forehead too (ICT's artist shapes: by 40-50 % of the brow's rise)
        top = np.linalg.norm(shapes[name][forehead], axis=1)
        assert top.max() > 0.15 * np.linalg.norm(shapes[name], axis=1).max(), name


def test_a_library_using_the_brow_lowerers_leaves_the_other_shapes_as_they_were(shared_data):
    """The brow lowerers' fields are evaluated on demand and cut to the region the muscles make
    (as calibration fitted them): a model prepared for them solves a brow raiser exactly as one
    that is not, and the lowerer itself draws the brow down, toward the midline and out."""
    from usd_autorig.expressions.actuators import BROW_LOWERERS, PSEUDO_ACTUATORS
    from usd_autorig.expressions.recipes import Recipe, library
    from usd_autorig.simulation.model import build_model
    from usd_autorig.training.calibrate import ict_heads

    (h,) = ict_heads(str(shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz"), [1004])
    names = [m.name for m in h.muscles]
    raise_ = next(r for r in library(names) if r.name == "browInnerUp")
    lower = Recipe("lower", "custom", ("pseudo:brow_lower_L",), (1.0,))
    plain = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls, tokens=names + list(PSEUDO_ACTUATORS))
    both = build_model(h.vertices, h.faces, h.muscles, h.skull, h.controls,
                       tokens=names + list(PSEUDO_ACTUATORS) + list(BROW_LOWERERS))
    (a,), (b, d) = plain.solve([raise_]), both.solve([raise_, lower])
    np.testing.assert_allclose(a, b, atol=1e-12)
    c = h.controls
    peak = np.argmax(np.linalg.norm(d, axis=1))
    # the subject's left brow, over the left eye: down, toward the midline (-left) and forward
    assert (h.vertices[peak] - c.eye_centres[1]) @ c.up > 0
    assert d[peak] @ c.up < 0 and d[peak] @ c.left < 0 and d[peak] @ c.forward > 0, d[peak]
