"""Headless Chromium (Debian's chromium + chromium-driver) driven by Selenium, for the viewer page."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np

from _synth import require_tool

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


def browser(width: int = 1100, height: int = 760):
    """A headless Chromium with WebGL on SwiftShader, logging the console and the network."""
    require_tool(CHROMIUM, "Chromium (Debian chromium)")
    require_tool(DRIVER, "chromedriver (Debian chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader", f"--window-size={width},{height}", "--hide-scrollbars",
                "--no-first-run", "--disable-background-networking", "--disable-component-update"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    return webdriver.Chrome(service=Service(DRIVER), options=options)


def open_page(driver, url: str, timeout: float = 120.0) -> None:
    """Load the page and wait until the viewer says it is ready (or failed)."""
    driver.get(url)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        state = driver.execute_script("return window.viewer ? [window.viewer.ready, window.viewer.error] : null")
        if state and state[1]:
            raise AssertionError(f"the viewer failed: {state[1]}")
        if state and state[0]:
            return
        time.sleep(0.2)
    raise AssertionError("the viewer did not get ready")


def settle(driver, frames: int = 3) -> None:
    """Wait until the page has drawn ``frames`` more frames."""
    start = driver.execute_script("return window.viewer.frames")
    end = time.monotonic() + 30
    while driver.execute_script("return window.viewer.frames") < start + frames and time.monotonic() < end:
        time.sleep(0.05)


def screenshot(driver) -> np.ndarray:
    """(h, w, 3) uint8 of the 3D view only (the canvas)."""
    import io

    from PIL import Image
    from selenium.webdriver.common.by import By

    png = driver.find_element(By.CSS_SELECTOR, "#view canvas").screenshot_as_png
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def console_errors(driver) -> list[str]:
    """Console messages at level SEVERE (errors), excluding none."""
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def requests(driver) -> list[str]:
    """Every URL the page asked for (DevTools Network.requestWillBeSent in the performance log)."""
    urls = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            urls.append(message["params"]["request"]["url"])
    return urls


def network_requests(urls, page_url: str) -> list[str]:
    """The requests that left the page: anything but the page itself and ``data:``/``blob:`` URLs."""
    return [u for u in urls if u != page_url and not u.startswith(("data:", "blob:"))]


def save(image: np.ndarray, path: Path) -> None:
    from PIL import Image

    Image.fromarray(image).save(path)
