"""The confinement rule, the output clash check and the limits, on small folders."""

from __future__ import annotations

import os
from types import SimpleNamespace

import pytest

from usd_autorig.errors import InputError, OutputError
from usd_autorig.io import confine
from usd_autorig.io.confine import (
    Confinement,
    Limits,
    check_count,
    check_memory,
    check_outputs,
)


def test_names_inside_pass_and_are_recorded_outside_ones_are_skipped_or_refused(tmp_path):
    (tmp_path / "in" / "sub").mkdir(parents=True)
    (tmp_path / "out").mkdir()
    src = tmp_path / "in" / "head.obj"
    src.write_text("v 0 0 0\n")
    (tmp_path / "in" / "sub" / "m.mtl").write_text("")
    (tmp_path / "out" / "x.png").write_text("")
    os.symlink(tmp_path / "out" / "x.png", tmp_path / "in" / "link.png")
    c = Confinement(src)
    assert c.allow("sub/m.mtl") == (tmp_path / "in" / "sub" / "m.mtl").resolve()
    assert c.allow("sub/../sub/m.mtl") is not None and len(c.read) == 2
    for name in ("../out/x.png", str(tmp_path / "out" / "x.png"), "link.png", "/etc/passwd"):
        assert c.allow(name, what="texture") is None
    assert len(c.warnings) == 4 and all("outside the input's folder" in w for w in c.warnings)
    with pytest.raises(InputError, match="--strict"):
        Confinement(src, strict=True).allow("link.png")


def test_outputs_clash_with_inputs_by_path_symlink_and_hard_link_and_with_each_other(tmp_path):
    src = tmp_path / "head.obj"
    src.write_text("v")
    os.link(src, tmp_path / "hard.json")
    os.symlink(src, tmp_path / "soft.json")
    for out in (src, tmp_path / "hard.json", tmp_path / "soft.json", tmp_path / "." / "head.obj"):
        with pytest.raises(OutputError, match="overwrite the input"):
            check_outputs([out], [src])
    with pytest.raises(OutputError, match="two outputs are one file"):
        check_outputs([tmp_path / "a.png", tmp_path / "b" / ".." / "a.png"])
    check_outputs([tmp_path / "a.png", tmp_path / "b.png", None], [src])  # distinct: fine


def test_declared_counts_and_limits():
    assert check_count(10, 12, 120, "vertices", "f") == 10
    with pytest.raises(InputError, match="declares 11 vertices"):
        check_count(11, 12, 120, "vertices", "f")
    with pytest.raises(InputError, match="negative"):
        check_count(-1, 1, 10, "faces", "f")
    with pytest.raises(InputError, match="exceed the limit of 5"):
        Limits(5).check_triangles(6, "f")
    assert Limits(10).max_bytes == 64 << 20 and Limits(10**7).max_bytes > 64 << 20


def test_memory_estimate_refuses_what_does_not_fit(monkeypatch):
    head = SimpleNamespace(n_vertices=100_000, path="big.obj")
    monkeypatch.setattr(confine, "available_memory", lambda: 256 << 20)
    with pytest.raises(InputError, match="MB available"):
        check_memory(head, 84)
    monkeypatch.setattr(confine, "available_memory", lambda: 64 << 30)
    check_memory(head, 84)
    monkeypatch.setattr(confine, "available_memory", lambda: None)
    check_memory(head, 84)
