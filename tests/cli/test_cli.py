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


def test_verbosity_flags_go_before_or_after_the_command(tmp_path, capsys):
    import logging

    points, counts, indices = quad_grid(2, 2)
    path = write_obj(tmp_path / "grid.obj", points, counts, indices)
    for argv in (["-q", "info", str(path)], ["info", str(path), "-q"], ["info", "-q", str(path)]):
        assert main(argv) == 0
        assert logging.getLogger("usd_autorig").handlers[0].level == logging.ERROR, argv
    assert main(["info", str(path), "--verbose"]) == 0
    assert logging.getLogger("usd_autorig").handlers[0].level == logging.DEBUG
    assert main(["-v", "info", str(path)]) == 0  # given before, not reset by the command's default
    assert logging.getLogger("usd_autorig").handlers[0].level == logging.DEBUG
    capsys.readouterr()


def test_one_seed_syntax():
    from usd_autorig.cli.seeds import parse_seed_range, parse_seeds
    from usd_autorig.errors import InputError

    assert parse_seeds("0:3") == (0, 1, 2)
    assert parse_seeds("7") == (7,)
    assert parse_seeds("0:2, 10:12,5") == (0, 1, 10, 11, 5)
    assert parse_seed_range("4:9") == range(4, 9)
    for bad in ("5:5", "a:b", "3:1", "-1:2", "0:3,2", "", "1-3"):
        with pytest.raises(InputError):
            parse_seeds(bad)
    with pytest.raises(InputError, match="contiguous"):
        parse_seed_range("0:2,5")


@pytest.mark.parametrize("command", ["train", "evaluate", "dataset", "calibrate"])
def test_training_commands_without_the_extra_say_how_to_install_it(tmp_path, command):
    """With scikit-learn unimportable (a package in front of it on the path that fails to import),
    each training command stops with one line naming the extra, exit 2, and writes nothing."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    fake = tmp_path / "site" / "sklearn"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('scikit-learn is not installed (test stand-in)')\n")
    args = {"train": ["train", str(tmp_path), "-o", str(tmp_path / "p.npz")],
            "evaluate": ["evaluate", str(tmp_path)],
            "dataset": ["dataset", "ict", "--seeds", "0:2", "-o", str(tmp_path / "d")],
            "calibrate": ["calibrate", "--ict", str(tmp_path / "m.npz"), "-o", str(tmp_path / "r.json")]}[command]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), str(root)])}
    run = subprocess.run([sys.executable, "-m", "usd_autorig", *args], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install usd-autorig[train]" in lines[0] and command in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site"]


def test_calibrate_takes_module_functions_not_file_paths(tmp_path, capsys):
    plugin = tmp_path / "factory.py"
    plugin.write_text("raise SystemExit('executed')\n")
    code = main(["calibrate", "--ict", str(tmp_path / "m.npz"), "-o", str(tmp_path / "r.json"),
                 "--muscles", f"{plugin}:make"])
    assert code == 2
    assert "module:function" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def test_landmarks_outputs_are_named_by_o(tmp_path, capsys):
    points, counts, indices = quad_grid(2, 2)
    path = write_obj(tmp_path / "grid.obj", points, counts, indices)
    assert main(["landmarks", str(path), "-o", str(tmp_path / "a.txt")]) == 4
    assert "use .json" in capsys.readouterr().err
    assert main(["landmarks", str(path), "-o", str(tmp_path / "a.json"), "-o", str(tmp_path / "b.json")]) == 4
    assert "once per kind" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.obj"]
