"""A real browser looks at the reports (issue 14, finding 9): each shipped study runs, and its
report.html opens in headless Chromium (Debian's `chromium`, driven by Playwright) in a 1280 px
window; plotly.js must draw every plot, nothing may make the page wider than the window, the
page logs no console error and loads nothing but its own file (it is self-contained).
Screenshots go to $NHSTUDY_SCREENSHOTS when it names a folder.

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


def _look(browser, path: Path, screenshot: str = "") -> tuple[dict, list[str], list[str]]:
    """What the page shows in the browser (its plots drawn or not, its width, its headings), the
    errors it logged and the URLs it requested."""
    page = browser.new_page(viewport={"width": WIDTH, "height": 900})
    errors: list[str] = []
    page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    page.on("pageerror", lambda error: errors.append(str(error)))
    requests: list[str] = []
    page.on("request", lambda request: requests.append(request.url))
    page.goto(path.resolve().as_uri())
    page.wait_for_load_state("load")
    # The page draws its plots as they come near the view; a reader scrolling down, or printing,
    # gets them all: here all at once.
    pending = page.evaluate("() => document.querySelectorAll('.plotly-graph-div:not(.js-plotly-plot)').length")
    page.evaluate("() => window.nhstudyDrawAll && window.nhstudyDrawAll()")
    facts = page.evaluate("""() => ({
        // a plot plotly.js drew holds its SVG layers; one it could not draw stays empty
        plots: [...document.querySelectorAll('.plotly-graph-div')].map(
            plot => [...plot.querySelectorAll('svg.main-svg')].some(svg => svg.getBoundingClientRect().height > 100)),
        pageWidth: document.documentElement.scrollWidth,
        headings: [...document.querySelectorAll('h2')].map(h => h.textContent)})""")
    facts["pending at load"] = pending
    screenshots = os.environ.get("NHSTUDY_SCREENSHOTS")
    if screenshots and screenshot:
        Path(screenshots).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(screenshots) / f"{screenshot}.png"), full_page=True)
    page.close()
    return facts, errors, requests


@pytest.mark.parametrize("name", [study.name for study in shipped()])
def test_report_renders_whole_in_a_browser(browser, reports, name):
    facts, errors, requests = _look(browser, reports[name], screenshot=name)
    assert facts["plots"] and all(facts["plots"]), f"{sum(not p for p in facts['plots'])} plots were not drawn"
    assert [url for url in requests if not url.startswith(("file:", "data:"))] == []
    assert facts["pageWidth"] <= WIDTH, f"the page is {facts['pageWidth']} px wide"
    assert not errors, errors
    assert "Outcome" in facts["headings"] and "Study file" in facts["headings"]


def test_negative_control_the_browser_sees_a_plot_not_drawn_and_a_request_out(browser, tmp_path):
    """A page with one plot drawn, one that no script draws, and an image from a server: the
    checks above catch both."""
    from nhstudy import plots, report

    good = plots.finish(plots.grid(1, 1), "drawn", height=300)
    plots.add(good, 1, plots.line([0, 1], [0, 1], "line"))
    page = tmp_path / "page.html"
    page.write_text(
        report._assemble(["<html><body>", report._Plot(good)])
        + '<div id="undrawn" class="plotly-graph-div"></div>'
        + '<img src="http://127.0.0.1:9/x.png"></body></html>'
    )
    facts, errors, requests = _look(browser, page)
    assert facts["plots"] == [True, False]
    assert "http://127.0.0.1:9/x.png" in requests and errors  # (the port is one browsers refuse)


NOTHING_FEASIBLE = """
[study]
name = "nothing_feasible"
[sweep]
pairing = "zip"
k = [0.5844, 0.4]
T = 20.0
method = "newton"
[planner]
max_iterations = 1
[starts]
list_deg = [[5, 5, 5, 5], [20, 20, 20, 20]]
[goals]
list_deg = [[15, 15, 15, 15], [160, 20, 160, 20]]
"""


def test_a_report_with_no_feasible_case_renders_without_errors(browser, tmp_path):
    """Found by a fresh-eyes review: empty line traces drew as NaN paths (ten console errors)
    and the error histogram's panel vanished. Now every panel is drawn, the empty ones say so."""
    study = tmp_path / "nothing.toml"
    study.write_text(NOTHING_FEASIBLE)
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out"), "-j", "1", "--quiet"])
    assert result.exit_code == 0 and "0 ok" in result.output, result.output
    html = (tmp_path / "out" / "report.html").read_text()
    assert "nothing to plot (no feasible case)" in html
    facts, errors, _ = _look(browser, tmp_path / "out" / "report.html", screenshot="nothing_feasible")
    assert facts["plots"] and all(facts["plots"]) and not errors, errors


def test_a_long_report_draws_its_plots_as_they_come_into_view(browser, reports):
    """closed_loop's report has dozens of plots: drawn at once they kept the page blank for
    seconds. At load only those near the view are drawn."""
    facts, _, _ = _look(browser, reports["closed_loop"])
    assert facts["pending at load"] > 10 and all(facts["plots"])
