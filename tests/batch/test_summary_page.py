"""``index.html`` opened in headless Chromium: every thumbnail loads, every link resolves to a
file of the batch, failed heads show their exit code, stage and message."""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import unquote, urlparse

from selenium.webdriver.common.by import By

from conftest import chromium_driver


def test_summary_page_in_chromium(batch):
    result, _, _ = batch
    driver = chromium_driver()
    try:
        driver.get((result.outdir / "index.html").as_uri())
        assert "usdautorig batch" in driver.title
        images = driver.find_elements(By.TAG_NAME, "img")
        assert len(images) == sum(1 for h in result.heads if h.ok)
        for image in images:
            assert driver.execute_script("return arguments[0].complete && arguments[0].naturalWidth > 0", image), \
                image.get_attribute("src")
            width, height = driver.execute_script("return [arguments[0].naturalWidth, arguments[0].naturalHeight]",
                                                  image)
            assert width >= 256 and height >= 128
        links = [a.get_attribute("href") for a in driver.find_elements(By.TAG_NAME, "a")]
        files = {Path(unquote(urlparse(href).path)) for href in links}
        assert all(path.is_file() for path in files), sorted(map(str, files))
        expected = {Path(p) for h in result.heads for p in h.files.values()}
        assert expected <= files
        assert {result.outdir / "summary.json", result.outdir / "summary.csv"} <= files
        text = driver.find_element(By.TAG_NAME, "body").text
        for head in result.heads:
            assert head.name in text
            if not head.ok:
                assert f"exit {head.exit_code} at {head.stage}" in text
        # a report link opens as the report
        report = next(h.files["report"] for h in result.heads if h.ok)
        driver.get(Path(report).as_uri())
        assert json.loads(driver.find_element(By.TAG_NAME, "body").text)["input_sha256"]
    finally:
        driver.quit()
