"""The video reader's input checks (the round trip in test_roundtrip.py reads real faces)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from usd_autorig.cli import main
from usd_autorig.errors import InputError, NoFaceError
from usd_autorig.performance.render_take import write_video
from usd_autorig.performance.video import read_video_take


def test_a_video_without_a_face_is_exit_3(sample_rig, tmp_path):
    frames = [np.full((96, 96, 3), 40 + 10 * i, np.uint8) for i in range(4)]
    video = write_video(tmp_path / "empty.mp4", frames, 12)
    with pytest.raises(NoFaceError):
        read_video_take(video)
    assert main(["animate", str(sample_rig["usd"]), str(video), "-o", str(tmp_path / "a.usdc")]) == 3
    assert not (tmp_path / "a.usdc").exists()


def test_image_folders(tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    with pytest.raises(InputError, match="holds no images"):
        read_video_take(folder)
    Image.new("RGB", (64, 64)).save(folder / "0001.png")
    Image.new("RGB", (32, 64)).save(folder / "0002.png")
    with pytest.raises(InputError, match="the first image 64x64"):
        read_video_take(folder)
    (folder / "0002.png").unlink()
    (folder / "0002.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="cannot be read as an image"):
        read_video_take(folder)


def test_a_file_that_is_not_a_video(sample_rig, tmp_path, capsys):
    bad = tmp_path / "take.mp4"
    bad.write_bytes(b"\0" * 1000)
    with pytest.raises(InputError, match="cannot be opened as a video"):
        read_video_take(bad)
    other = tmp_path / "take.xyz"
    other.write_text("?")
    capsys.readouterr()
    assert main(["animate", str(sample_rig["usd"]), str(other), "-o", str(tmp_path / "b.usdc")]) == 2
    assert "is not a take" in capsys.readouterr().err
