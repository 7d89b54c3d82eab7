"""Reading takes (Live Link Face CSV, JSON weights), smoothing and calibration."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from usd_autorig.errors import InputError
from usd_autorig.expressions.shape_names import ARKIT_52
from usd_autorig.performance.animate import clean_take, read_take
from usd_autorig.performance.filters import calibrate_neutral, neutral_of, one_euro
from usd_autorig.performance.readers import parse_timecode, read_csv_take, read_json_take

ROOT = Path(__file__).resolve().parents[2]
ROTATIONS = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
             "RightEyeYaw", "RightEyePitch", "RightEyeRoll")


def pascal(name: str) -> str:
    return name[0].upper() + name[1:]


def write_csv(path: Path, columns, rows, timecodes) -> Path:
    lines = [",".join(["Timecode", "BlendShapeCount", *columns])]
    for tc, row in zip(timecodes, rows):
        lines.append(",".join([tc, str(len(columns)), *(repr(float(v)) for v in row)]))
    path.write_text("\n".join(lines) + "\n")
    return path


def timecodes(n: int, fps: int, first: int = 0, hours: int = 13) -> list[str]:
    out = []
    for i in range(n):
        f = first + i
        s, ff = divmod(f, fps)
        m, s = divmod(s, 60)
        out.append(f"{hours:02d}:{m:02d}:{s:02d}:{ff:02d}.{(i * 37) % 1000:03d}")
    return out


def docs_aliases() -> list[tuple[str, str]]:
    """Every (alias, canonical) pair of the aliases table of docs/names.md that names an ARKit shape."""
    pairs = []
    for line in (ROOT / "docs" / "names.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[1].startswith("`"):
            continue
        aliases = re.findall(r"`([^`]+)`", cells[1])
        canon = re.findall(r"`([^`]+)`", cells[2])
        if len(aliases) == len(canon):
            pairs += [(a, c) for a, c in zip(aliases, canon) if c in ARKIT_52]
    return pairs


def test_live_link_face_take_reads_every_column(tmp_path, rng):
    n, fps = 75, 60
    w = np.round(rng.random((n, 52)), 6)
    r = np.round(rng.normal(0, 0.2, (n, 9)), 6)
    path = write_csv(tmp_path / "take.csv", [pascal(a) for a in ARKIT_52] + list(ROTATIONS), np.c_[w, r],
                     timecodes(n, fps, first=3 * 60 + 50))
    take = read_csv_take(path)
    assert take.names == ARKIT_52
    assert take.fps == 60.0  # the frame fields reach 59
    assert take.start == 13 * 3600 * 60 + 3 * 60 + 50
    np.testing.assert_array_equal(take.weights, w.astype(np.float32))
    np.testing.assert_array_equal(take.head, r[:, 0:3])
    np.testing.assert_array_equal(take.eye_left, r[:, 3:6])
    np.testing.assert_array_equal(take.eye_right, r[:, 6:9])


def test_every_alias_of_the_names_table_is_a_column(tmp_path):
    pairs = docs_aliases() + [(pascal(a), a) for a in ARKIT_52]
    assert len({a for a, _ in pairs}) > 60
    # spread the aliases over takes holding each canonical shape once
    takes: list[dict[str, str]] = []
    for alias, canon in pairs:
        for t in takes:
            if canon not in t.values():
                t[alias] = canon
                break
        else:
            takes.append({alias: canon})
    for k, columns in enumerate(takes):
        values = np.arange(len(columns), dtype=np.float64)[None, :] / 100 + np.zeros((3, 1))
        take = read_csv_take(write_csv(tmp_path / f"t{k}.csv", list(columns), values, timecodes(3, 30)), fps=30)
        assert take.names == tuple(columns.values())
        np.testing.assert_allclose(take.weights[0], values[0], atol=1e-7)


def test_frame_rate_gaps_and_start(tmp_path):
    tcs = timecodes(6, 24)
    del tcs[2]  # a dropped frame
    values = np.array([[0.0], [0.1], [0.3], [0.4], [0.5]])
    take = read_csv_take(write_csv(tmp_path / "gap.csv", ["JawOpen"], values, tcs))
    assert take.fps == 24.0  # frame fields up to 5: the smallest common rate above
    np.testing.assert_allclose(take.column("jawOpen"), [0.0, 0.1, 0.2, 0.3, 0.4, 0.5], atol=1e-6)
    take = read_csv_take(tmp_path / "gap.csv", fps=30)
    assert take.fps == 30.0 and take.start == 13 * 3600 * 30
    assert parse_timecode("01:02:03:04.5") == (1, 2, 3, 4.5)
    assert parse_timecode("01:02:03;04") == (1, 2, 3, 4.0)


@pytest.mark.parametrize("text, message", [
    ("JawOpen\n0.5\n", "no Timecode"),
    ("Timecode,JawOpen\n00:00:00:00,abc\n", "not a number"),
    ("Timecode,JawOpen\n00:00:00:00,0.1,0.2\n", "fields"),
    ("Timecode,JawOpen,Frobnicate\n00:00:00:00,0.1,0.2\n", "Frobnicate"),
    ("Timecode,JawOpen\nnoon,0.1\n", "time code"),
    ("Timecode,JawOpen\n00:00:00:01,0.1\n00:00:00:00,0.2\n", "do not increase"),
    ("Timecode,JawOpen,jawOpen\n00:00:00:00,0.1,0.2\n", "two columns"),
    ("Timecode,JawOpen\n", "no frames"),
    ("Timecode,JawOpen\n00:00:00:00,nan\n", "not finite"),
])
def test_bad_csv_is_one_line_naming_the_file(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as error:
        read_csv_take(path)
    assert message in str(error.value) and str(path) in str(error.value) and "\n" not in str(error.value)


def test_json_takes_in_each_form(tmp_path):
    rows = [[0.1, 0.2], [0.3, 0.4]]
    forms = {
        "ours": {"fps": 50, "start": 7, "names": ["jawOpen", "eyeBlink_L"], "weights": rows},
        "frames": {"fps": 50, "start": 7, "frames": [{"JawOpen": a, "EyeBlinkLeft": b} for a, b in rows]},
        "mediapipe": {"fps": 50, "start": 7, "frames": [
            [{"categoryName": "_neutral", "score": 0.9}, {"categoryName": "jawOpen", "score": a},
             {"category_name": "eyeBlinkLeft", "score": b}] for a, b in rows]},
    }
    for name, doc in forms.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(doc))
        take = read_json_take(path)
        assert take.names == ("jawOpen", "eyeBlinkLeft"), name
        assert take.fps == 50 and take.start == 7
        np.testing.assert_allclose(take.weights, rows, atol=1e-7)
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps([{"jawOpen": 0.5}, {"jawOpen": 0.25}]))
    take = read_take(bare, fps=25)
    assert take.fps == 25 and take.n_frames == 2


@pytest.mark.parametrize("doc, message", [
    ({"fps": 0, "frames": [{"jawOpen": 1}]}, "fps"),
    ({"frames": [{"jawOpen": "x"}]}, "finite number"),
    ({"frames": [{"notAShape": 1}]}, "notAShape"),
    ({"names": ["jawOpen"], "weights": [[1, 2]]}, "row 0"),
    ({"frames": []}, "no frames"),
    ({"frames": [{"jawOpen": 1}], "head": [[1, 2]]}, "head"),
])
def test_bad_json(tmp_path, doc, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as error:
        read_json_take(path)
    assert message in str(error.value) and str(path) in str(error.value)


def test_one_euro_smooths_jitter_and_follows_moves(rng):
    fps = 30.0
    t = np.arange(300) / fps
    clean = (t > 5).astype(np.float64)  # still, then a step
    noisy = clean + rng.normal(0, 0.05, len(t))
    out = one_euro(noisy, fps)
    still = slice(30, 150)
    assert out[still].std() < 0.4 * noisy[still].std()
    assert abs(out[-1] - 1.0) < 0.05  # settles on the new value
    assert np.argmax(out > 0.5) - 150 <= 3  # and follows the step within a few frames
    assert np.all(np.abs(out[:150] - 0) < 0.2)
    np.testing.assert_allclose(one_euro(np.full((20, 2), 0.3), fps), 0.3)


def test_neutral_calibration():
    w = np.array([[0.2, 0.0], [0.2, 0.1], [0.6, 1.0], [1.0, 0.5]])
    n = neutral_of(w, first=2)
    np.testing.assert_allclose(n, [0.2, 0.05])
    out = calibrate_neutral(w, n)
    np.testing.assert_allclose(out[:, 0], [0, 0, 0.5, 1.0])
    assert out[0, 1] == 0 and out[2, 1] == 1.0
    np.testing.assert_allclose(neutral_of(w, frame=2), w[2])
    with pytest.raises(IndexError):
        neutral_of(w, frame=9)


def test_csv_take_is_used_as_recorded_unless_a_neutral_frame_is_given(tmp_path):
    values = np.array([[0.2], [0.6], [1.0]])
    take = read_csv_take(write_csv(tmp_path / "t.csv", ["JawOpen"], values, timecodes(3, 30)), fps=30)
    np.testing.assert_array_equal(clean_take(take).weights, take.weights)
    np.testing.assert_allclose(clean_take(take, neutral_frame=0).column("jawOpen"), [0, 0.5, 1.0])
