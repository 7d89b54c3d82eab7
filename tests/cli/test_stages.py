"""The README's stage-by-stage path: every command's USD output passes ``usdautorig validate``."""

from __future__ import annotations

from pathlib import Path

from usd_autorig.cli import main

SAMPLE = Path(__file__).resolve().parents[2] / "samples" / "meshmonk_face" / "face.ply"


def test_stage_by_stage_outputs_validate(tmp_path, capsys):
    marks, rig, shapes = tmp_path / "marks.usda", tmp_path / "rig.usda", tmp_path / "shapes.usda"
    assert main(["-q", "landmarks", str(SAMPLE), "-o", str(marks)]) == 0
    assert main(["-q", "validate", str(marks)]) == 0, capsys.readouterr().out
    assert main(["-q", "muscles", str(SAMPLE), "-o", str(rig)]) == 0
    assert main(["-q", "validate", str(rig)]) == 0, capsys.readouterr().out
    assert main(["-q", "expressions", str(rig), "-o", str(shapes)]) == 0
    capsys.readouterr()
    assert main(["-q", "validate", str(shapes)]) == 0, capsys.readouterr().out
    # the solved shapes are really in it: one AutorigExpression with offsets per recipe
    from pxr import Usd

    import usd_autorig  # noqa: F401

    stage = Usd.Stage.Open(str(shapes))
    solved = [p for p in stage.Traverse() if p.GetTypeName() == "AutorigExpression"
              and len(p.GetAttribute("autorig:offsets").Get() or []) > 0]
    assert len(solved) >= 52
