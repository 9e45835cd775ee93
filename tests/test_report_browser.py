"""The report in a real browser: headless Chromium at 1300 px opens report.html.

A copy of the page gets a script that, once loaded, checks every image and measures the
layout; Chromium's ``--dump-dom`` returns the page with the measurements written into it.
The checks: every image decodes to a non-empty bitmap, the page is no wider than the window,
no element reaches past the window's right edge, and no number printed with its
standard error shows more digits than the error supports. A full-page screenshot is saved
(``POLARWATER_SCREENSHOT`` names where to copy it). Skipped where no Chromium is installed
(``make install`` installs Debian's ``chromium`` when run as root).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import pytest
from polarwater_experiments.report import write_report
from polarwater_experiments.tables import overstated

WIDTH = 1300
BROWSERS = ("chromium", "chromium-browser", "google-chrome")
CHROMIUM = next((path for path in map(shutil.which, BROWSERS) if path), None)
pytestmark = [
    pytest.mark.slow,  # a browser start takes seconds
    pytest.mark.skipif(
        CHROMIUM is None, reason="no Chromium on PATH (apt-get install chromium, or make install as root)"
    ),
]

MEASURE = """
<script>
window.addEventListener("load", () => {
  // after "load" every image has been fetched: a broken one is complete with no natural size
  const images = [...document.images].map((img, i) => img.complete && img.naturalWidth > 0
    ? {i, width: img.naturalWidth, height: img.naturalHeight} : {i, error: "did not decode"});
  const overflow = [...document.body.querySelectorAll("*")]
    .map((el) => ({tag: el.tagName, right: el.getBoundingClientRect().right,
                   text: (el.textContent || "").slice(0, 60)}))
    .filter((el) => el.right > window.innerWidth + 0.5);
  const out = document.createElement("script");
  out.type = "application/json";
  out.id = "measured";
  out.textContent = JSON.stringify({images, overflow, innerWidth: window.innerWidth,
    scrollWidth: document.documentElement.scrollWidth, scrollHeight: document.documentElement.scrollHeight,
    tables: document.querySelectorAll("table").length, text: document.body.innerText});
  document.body.appendChild(out);
});
</script>
"""


def _chromium(*args: str, height: int = 900) -> subprocess.CompletedProcess:
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        f"--window-size={WIDTH},{height}",
    ]
    assert CHROMIUM is not None
    return subprocess.run([CHROMIUM, *flags, *args], capture_output=True, text=True, timeout=120)


def measure(page: Path) -> dict:
    """Load ``page`` with the measuring script; returns what it measured."""
    probe = page.with_name(page.stem + "_measure.html")
    probe.write_text(page.read_text().replace("</body>", MEASURE + "</body>"))
    result = _chromium("--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    found = re.search(r'<script type="application/json" id="measured">(.*?)</script>', result.stdout, re.S)
    assert found, f"no measurement in Chromium's DOM dump; stderr: {result.stderr[-2000:]}"
    return json.loads(found.group(1))


def test_the_probe_sees_a_broken_image_and_an_overflowing_element(tmp_path):
    page = tmp_path / "bad.html"
    page.write_text(
        '<!doctype html><html><body><img src="data:image/png;base64,iVBORw0KGgoAAAAN">'
        '<div style="width:2000px">too wide</div></body></html>'
    )
    found = measure(page)
    assert "error" in found["images"][0]
    assert found["scrollWidth"] > WIDTH and [el["tag"] for el in found["overflow"]] == ["DIV"]


def test_report_in_chromium_images_decode_and_nothing_overflows(results_folder, tmp_path):
    page, _ = write_report(results_folder)
    found = measure(page)
    assert found["innerWidth"] == WIDTH
    assert found["tables"] == 47
    assert len(found["images"]) == 23
    # as the reader sees it: no value +- error shows more digits than its error supports
    assert "+- " in found["text"] and overstated(found["text"]) == []
    for image in found["images"]:
        assert "error" not in image and image["width"] > 100 and image["height"] > 100, image
    assert found["scrollWidth"] <= WIDTH, f"page is {found['scrollWidth']} px wide at {WIDTH} px"
    assert found["overflow"] == [], found["overflow"][:5]

    shot = tmp_path / "report.png"
    height = min(found["scrollHeight"], 16000)
    _chromium(f"--screenshot={shot}", page.as_uri(), height=height)
    image = cv2.imread(str(shot))
    assert image is not None and image.shape[1] == WIDTH and image.shape[0] == height
    assert image.std() > 10  # not a blank page
    if os.environ.get("POLARWATER_SCREENSHOT"):
        shutil.copy2(shot, os.environ["POLARWATER_SCREENSHOT"])
