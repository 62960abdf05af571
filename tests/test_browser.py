"""A real browser looks at the reports (issue 14, finding 9): each shipped study runs, and its
report.html opens in headless Chromium (Debian's `chromium`, driven by Playwright) in a 1280 px
window; every image must load, nothing may make the page wider than the window, and the page
logs no console error. Screenshots go to $NHSTUDY_SCREENSHOTS when it names a folder.

Skipped with the reason where no Chromium or Playwright is installed, so a bare machine's
pytest still passes; .ci/run installs Chromium."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from nhstudy.catalog import shipped
from nhstudy.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
playwright = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed (pip install playwright)")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium here (Debian: apt-get install chromium)")
WIDTH = 1280
# The flags this machine's closed network needs (no background connections, no updates).
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as driver:
        instance = driver.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield instance
        instance.close()


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Every shipped study, run once (in full: they are small enough)."""
    out = tmp_path_factory.mktemp("reports")
    made = {}
    for study in shipped():
        result = CliRunner().invoke(main, ["run", study.name, "-o", str(out / study.name), "-j", "2", "--quiet"])
        assert result.exit_code == 0, result.output
        made[study.name] = out / study.name / "report.html"
    return made


@pytest.mark.parametrize("name", [study.name for study in shipped()])
def test_report_renders_whole_in_a_browser(browser, reports, name):
    page = browser.new_page(viewport={"width": WIDTH, "height": 900})
    errors: list[str] = []
    page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(reports[name].resolve().as_uri())
    facts = page.evaluate("""() => ({
        images: [...document.images].map(image => image.complete && image.naturalWidth > 0),
        pageWidth: document.documentElement.scrollWidth,
        headings: [...document.querySelectorAll('h2')].map(h => h.textContent)})""")
    screenshots = os.environ.get("NHSTUDY_SCREENSHOTS")
    if screenshots:
        Path(screenshots).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(screenshots) / f"{name}.png"), full_page=True)
    page.close()
    assert facts["images"] and all(facts["images"]), f"{sum(not i for i in facts['images'])} images did not load"
    assert facts["pageWidth"] <= WIDTH, f"the page is {facts['pageWidth']} px wide"
    assert not errors, errors
    assert "Outcome" in facts["headings"] and "Study file" in facts["headings"]
