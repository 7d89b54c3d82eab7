"""The viewer page in headless Chromium: it loads, shapes and clips move the head, overlays toggle, nothing is fetched.

Needs Debian's ``chromium`` and ``chromium-driver`` (``bash .ci/consumers.sh``); skips without them, except
under CI=true. Screenshots of each check are written to the test's tmp folder.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from _browser import browser, console_errors, network_requests, open_page, requests, save, screenshot, settle

pytestmark = pytest.mark.consumer


@pytest.fixture(scope="module")
def page(sample_rig):
    driver = browser()
    url = sample_rig["html"].as_uri()
    try:
        open_page(driver, url)
        driver.execute_script("window.viewer.pause(); window.viewer.seek(0);")
        settle(driver)
        yield driver, url
    finally:
        driver.quit()


def _changed(a: np.ndarray, b: np.ndarray, threshold: int = 12) -> np.ndarray:
    return np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2) > threshold


def test_page_loads_with_every_shape_clip_and_overlay(page, sample_rig):
    driver, _ = page
    names = driver.execute_script("return window.viewer.names")
    assert "jawOpen" in names and "joy" in names and len(names) == 16
    assert driver.execute_script("return Object.keys(window.viewer.actions)") == ["emotions"]
    assert sorted(driver.execute_script("return Object.keys(window.viewer.overlays)")) == \
        ["landmarks", "muscles", "skull", "sphincters"]
    sliders = driver.execute_script("return [...document.querySelectorAll('input[data-shape]')].map(e => e.dataset.shape)")
    assert sorted(sliders) == sorted(names)
    groups = driver.execute_script("return [...document.querySelectorAll('#groups [data-group]')].map(e => e.dataset.group)")
    assert groups == ["ARKit", "emotions"]
    assert console_errors(driver) == []


def test_jaw_open_changes_the_mouth_region(page, tmp_path):
    driver, _ = page
    rest = screenshot(driver)
    marks = driver.execute_script("return window.viewer.landmarkPixels()")
    driver.execute_script("window.viewer.setWeight('jawOpen', 1)")
    settle(driver)
    open_ = screenshot(driver)
    driver.execute_script("window.viewer.setWeight('jawOpen', 0)")
    settle(driver)
    back = screenshot(driver)
    save(rest, tmp_path / "rest.png")
    save(open_, tmp_path / "jaw_open.png")
    changed = _changed(rest, open_)
    # the mouth: between the mouth corners, from the nose tip down to the chin
    scale = rest.shape[1] / driver.execute_script("return document.getElementById('view').clientWidth")
    x0 = int(marks["FP07_mouth_corner_right"][0] * scale)
    x1 = int(marks["FP08_mouth_corner_left"][0] * scale)
    y0 = int(marks["FP04_nose_tip"][1] * scale)
    y1 = int(marks["CP08_menton"][1] * scale)
    x0, x1 = sorted((x0, x1))
    mouth = changed[y0:y1, x0:x1]
    assert mouth.size > 0 and mouth.mean() > 0.10
    # above the eyes nothing moves
    top = int(min(marks["FP17_brow_mid_right"][1], marks["FP18_brow_mid_left"][1]) * scale)
    assert changed[:top].mean() < 0.01
    assert _changed(rest, back).mean() < 0.001  # jawOpen = 0 is the rest pose again


def test_the_clip_plays(page, tmp_path):
    driver, _ = page
    # surprise at its hold, then let it play into joy (the clip: one emotion per 1.5 s, from neutral)
    driver.execute_script("window.viewer.select('emotions'); window.viewer.seek(3.6)")
    settle(driver)
    first = screenshot(driver)
    still = screenshot(driver)
    driver.execute_script("window.viewer.play()")
    t = -1.0
    end = time.monotonic() + 120
    while t < 0 and time.monotonic() < end:
        # pause in the page itself as soon as the clip reaches joy's hold, so the frame is the one measured
        t = driver.execute_script("const a = window.viewer.actions.emotions;"
                                  "if (a.time >= 6.6) { window.viewer.pause(); return a.time; } return -1;")
        time.sleep(0.02)
    settle(driver)
    second = screenshot(driver)
    weights = driver.execute_script("return window.viewer.weights()")
    driver.execute_script("window.viewer.seek(0)")
    settle(driver)
    save(first, tmp_path / "playing_first.png")
    save(second, tmp_path / "playing_second.png")
    assert t >= 6.6
    assert _changed(first, still).mean() == 0.0  # paused: nothing moves
    if t < 6.8:  # within joy's hold (a slow machine may have played further)
        assert weights["joy"] > 0.9
    assert _changed(first, second).mean() > 0.003


def test_overlays_toggle(page, tmp_path):
    driver, _ = page
    plain = screenshot(driver)
    for name in ("landmarks", "muscles", "sphincters", "skull"):
        driver.execute_script(f"document.querySelector('input[data-overlay=\"{name}\"]').click()")
        settle(driver)
        shown = screenshot(driver)
        save(shown, tmp_path / f"overlay_{name}.png")
        assert driver.execute_script(f"return window.viewer.overlays['{name}'].visible") is True
        assert _changed(plain, shown).mean() > 0.0005, name
        driver.execute_script(f"document.querySelector('input[data-overlay=\"{name}\"]').click()")
        settle(driver)
        assert _changed(plain, screenshot(driver)).mean() < 0.0005, name


def test_search_filters_the_sliders(page):
    driver, _ = page
    driver.execute_script("const s = document.getElementById('search'); s.value = 'blink';"
                          "s.dispatchEvent(new Event('input'));")
    shown = driver.execute_script("return [...document.querySelectorAll('.slider')]"
                                  ".filter(e => !e.classList.contains('hidden')).map(e => e.textContent)")
    driver.execute_script("const s = document.getElementById('search'); s.value = '';"
                          "s.dispatchEvent(new Event('input'));")
    assert len(shown) == 2 and all("eyeBlink" in t for t in shown)


def test_no_network_request_and_no_console_error(page):
    driver, url = page
    urls = requests(driver)
    assert url in urls  # the log does record requests
    assert network_requests(urls, url) == []
    assert console_errors(driver) == []
