"""The command line, run in-process through ``main(argv)``."""

from __future__ import annotations

import json

import pytest

from meshes import quad_grid, write_obj
from usd_autorig import __version__
from usd_autorig.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2
    assert "usage" in capsys.readouterr().err


def test_info_table_and_json(tmp_path, capsys):
    points, counts, indices = quad_grid(3, 2)
    path = write_obj(tmp_path / "grid.obj", points, counts, indices)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "4:6" in out and "unknown" in out and "boundary" in out
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["totals"]["points"] == len(points)
    assert info["meshes"][0]["faces_by_arity"] == {"4": 6}
    assert info["totals"]["components"] == 1 and info["totals"]["watertight"] is False
    assert info["totals"]["boundary_edges"] == 2 * (3 + 2)
    assert info["units"]["known"] is False


def test_info_on_shared_heads(heads, capsys):
    for name, path in heads.items():
        assert main(["info", str(path), "--json"]) == 0, name
        info = json.loads(capsys.readouterr().out)
        assert info["totals"]["points"] > 4000
    # the scan is one closed surface once its UV seams are joined
    assert main(["info", str(heads["lee_perry_smith"]), "--json"]) == 0
    lps = json.loads(capsys.readouterr().out)
    assert lps["totals"]["watertight"] is True and lps["totals"]["components"] == 1


def test_info_bad_input_exit_code_and_message(tmp_path, capsys):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "missing points" in err
    assert main(["info", str(tmp_path / "absent.glb")]) == 2
