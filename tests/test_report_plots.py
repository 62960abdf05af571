"""The report's plots: plain Plotly figure specifications that Plotly's own schema accepts, that
plot what results.csv says (an oracle that reads the CSV with the csv module, not pandas), and
that the page embeds with the same ids every time."""

from __future__ import annotations

import csv
import json
import math
import re
from collections import defaultdict

import numpy as np
import plotly.graph_objects as go
import pytest
from test_motors import MOTOR_STUDY
from test_studies import write_study

from nhstudy import plots, report
from nhstudy.study import load_study
from nhstudy.sweep import run_study


@pytest.fixture
def drawn(monkeypatch):
    """Every figure the reports embed, in order."""
    figures: list[dict] = []
    embed = plots.embed

    def keep(figure, div_id):
        figures.append(figure)
        return embed(figure, div_id)

    monkeypatch.setattr(plots, "embed", keep)
    return figures


@pytest.fixture(scope="module")
def sweep_out(tmp_path_factory):
    """A k x T sweep (some cases infeasible) that keeps three trajectories, without its report."""
    tmp_path = tmp_path_factory.mktemp("sweep")
    run_study(load_study(write_study(tmp_path, count=6)), tmp_path / "out", jobs=1, report=False)
    return tmp_path / "out"


def test_every_figure_of_a_study_report_is_valid_for_plotly(drawn, sweep_out, tmp_path):
    report.write_report(sweep_out)
    motors = tmp_path / "motors.toml"  # and the motor section's figures, with tracking
    motors.write_text(MOTOR_STUDY.format(extra='control = ["track"]'))  # the kept case is tracked
    run_study(load_study(motors), tmp_path / "motors", jobs=1)
    assert len(drawn) == 7 + 6  # the sweep's (see test_studies) and the motor study's (see test_motors)
    for figure in drawn:
        go.Figure(figure)  # raises on any property Plotly does not know, or a value it refuses
        json.dumps(figure, allow_nan=False)  # no NaN: JSON has none (missing values are null)
    titles = [figure["layout"].get("title", {}).get("text", "") for figure in drawn]
    assert any("motor speeds" in title for title in titles)
    tracked = [
        f
        for f in drawn
        if any(a.get("text") == "tracking error along the path" for a in f["layout"].get("annotations", []))
    ]
    assert len(tracked) == 1 and tracked[0]["layout"]["yaxis3"]["type"] == "log"


def test_negative_control_plotly_refuses_a_misspelt_property():
    figure = plots.grid(1, 1)
    plots.add(figure, 1, plots.line([1, 2], [3, 4], "a", linee={"color": "red"}))
    with pytest.raises(ValueError, match="linee"):
        go.Figure(figure)


def _rows(outdir):
    with open(outdir / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_feasible_share_against_k_is_what_results_csv_says(drawn, sweep_out):
    report.write_report(sweep_out)
    against_k = next(f for f in drawn if f["layout"]["title"]["text"].startswith("against friction ratio k"))
    oracle: dict[str, dict[float, list[bool]]] = defaultdict(lambda: defaultdict(list))
    for row in _rows(sweep_out):
        oracle[row["method"]][float(row["k"])].append(row["status"] == "ok")
    share_panel = [trace for trace in against_k["data"] if trace["yaxis"] == "y"]
    assert sorted(trace["name"] for trace in share_panel) == sorted(oracle)
    for trace in share_panel:
        expected = {k: sum(ok) / len(ok) for k, ok in oracle[trace["name"]].items()}
        assert dict(zip(trace["x"], trace["y"], strict=True)) == pytest.approx(expected)
    # the sweep has infeasible cases: a plot that drew every share as 1 would fail above
    assert any(y < 1 for trace in share_panel for y in trace["y"])


def test_the_error_histogram_counts_every_feasible_case(drawn, sweep_out):
    report.write_report(sweep_out)
    distributions = next(f for f in drawn if f["layout"]["xaxis"]["title"]["text"].startswith("log10 largest"))
    bars = next(trace for trace in distributions["data"] if trace["xaxis"] == "x")
    errors = [float(row["max_abs_error_deg"]) for row in _rows(sweep_out) if row["status"] == "ok"]
    assert sum(bars["y"]) == len(errors)
    logs = [math.log10(max(e, 1e-16)) for e in errors]
    low, width = bars["x"][0] - bars["width"][0] / 2, bars["width"][0]
    counted = [0] * len(bars["y"])  # the oracle bins by hand (the last bin closed, as numpy's)
    for value in logs:
        counted[min(int((value - low) / width), len(counted) - 1)] += 1
    assert counted == bars["y"]


def test_values_are_json_numbers_or_null():
    assert plots.values([1, 2.5, float("nan"), float("inf"), -float("inf"), np.float32(0.25)]) == [
        1.0,
        2.5,
        None,
        None,
        None,
        0.25,
    ]


def test_counts_axis_steps_in_whole_cases_when_they_are_few():
    few, many = plots.grid(1, 1), plots.grid(1, 1)
    plots.add(few, 1, plots.histogram([0.1, 0.2, 0.9], 4, "#000"))
    plots.add(many, 1, plots.histogram(np.linspace(0, 1, 100), 4, "#000"))
    plots.count_axis(few, 1)
    plots.count_axis(many, 1)
    assert few["layout"]["yaxis"]["dtick"] == 1 and "dtick" not in many["layout"]["yaxis"]


def test_a_page_embeds_plotly_once_and_its_plots_under_fixed_ids():
    figure = plots.finish(plots.grid(1, 2, titles=("left", "right")), "two panels", height=300)
    page = report._assemble(["<p>a</p>", report._Plot(figure), report._Plot(figure)])
    # the drawing script, a call per plot, then plotly.js and the call that draws what is in view
    assert page.count("<script>") == 1 + 2 + 1 and page.count(plots.library_script()) == 1
    assert page.index(plots.drawing_script()) < page.index("plot-1") < page.index(plots.library_script())
    assert re.findall(r'<div id="(plot-\d+)"', page) == ["plot-1", "plot-2"]
    assert page == report._assemble(["<p>a</p>", report._Plot(figure), report._Plot(figure)])
    assert "plotly" not in report._assemble(["<p>no plots</p>"]).lower()  # no plot, no library
    assert [a["text"] for a in figure["layout"]["annotations"]][:2] == ["left", "right"]


def test_the_toolbar_cannot_send_the_data_to_plotlys_cloud():
    """A fresh-eyes review clicked plotly.js 4's "Share chart..." button: it opens Plotly's cloud
    with the figure, that is the study's data. The page's config turns it off."""
    figure = plots.finish(plots.grid(1, 1), "t", height=300)
    plots.add(figure, 1, plots.line([0, 1], [0, 1], "a"))
    embedded = plots.embed(figure, "plot-1")
    config = json.loads(re.search(r'nhstudyPlot\("plot-1", (.*)\);</script>', embedded).group(1))["config"]
    assert config["showSendToCloud"] is False and config["displaylogo"] is False
    assert "plotlyServerURL" in config and not config["plotlyServerURL"]


def test_a_panel_with_nothing_to_plot_says_so_and_draws_no_empty_line():
    """All cases infeasible: the line traces are empty, and plotly.js drew them as NaN paths
    (console errors) and left the histogram's panel out altogether."""
    figure = plots.grid(1, 2)
    plots.add(figure, 1, plots.line([], [], "nothing"))
    plots.add(figure, 1, plots.line([1, 2], [float("nan"), float("nan")], "no values"))
    plots.add(figure, 2, plots.line([1, 2], [3, 4], "drawn"))
    plots.finish(figure, "t", height=300)
    assert [trace.get("name") for trace in figure["data"]] == ["drawn", None]  # the placeholder last
    placeholder = figure["data"][1]
    assert placeholder["xaxis"] == "x" and placeholder["y"] == [None]
    notes = [a for a in figure["layout"].get("annotations", []) if a["xref"] == "x domain"]
    assert len(notes) == 1 and "nothing to plot" in notes[0]["text"]
    go.Figure(figure)


def test_histogram_bins_the_finite_values_and_hovers_in_display_units():
    bars = plots.histogram([0.0, 1.0, float("nan"), float("inf"), 1.0], 2, "#000", shown=lambda e: 10.0**e, unit="deg")
    assert bars["y"] == [1, 2]
    assert bars["customdata"] == [[1.0, pytest.approx(3.162278)], [pytest.approx(3.162278), 10.0]]
    assert "deg" in bars["hovertemplate"]


def test_plotted_numbers_keep_seven_significant_digits():
    assert plots.values([1 / 3, 2e-12 / 3, 123456789.0]) == [0.3333333, 6.666667e-13, 123456800.0]


def test_a_control_mode_with_no_finite_error_at_rest_gets_an_empty_panel(tmp_path):
    """Every tracked case lost (an infinite error at rest): its histogram panel says there is
    nothing to plot rather than showing a bin that no case is in."""
    import pandas as pd

    results = pd.DataFrame(
        {
            "rest_error_deg": [1e-5, 2e-5, float("inf"), float("inf")],
            "error_at_T_deg": [0.1, 0.2, 0.3, 0.4],
            "max_voltage_V": [1.0, 1.0, 1.0, 1.0],
            "extra_time_s": [0.0, 0.0, 1.0, 1.0],
            "control": ["open", "open", "track", "track"],
            "bandwidth_rad_s": [20.0] * 4,
            "trajectory": [""] * 4,
        }
    )
    parts = report._motor_section(results, tmp_path, results.iloc[0:0])
    by_control = next(p.figure for p in parts if isinstance(p, report._Plot))
    assert [a["text"] for a in by_control["layout"]["annotations"]][:2] == ["open", "track"]
    bars = [trace for trace in by_control["data"] if trace["type"] == "bar"]
    assert [trace["xaxis"] for trace in bars] == ["x"] and sum(bars[0]["y"]) == 2
    notes = [a["text"] for a in by_control["layout"]["annotations"] if a["xref"] == "x2 domain"]
    assert notes == ["nothing to plot (no case with a finite error at rest)"]


@pytest.mark.parametrize(
    ("rows", "cols", "titles", "shared_x", "shared_y", "spacing"),
    [
        (1, 1, 0, False, False, (0.08, 0.16)),
        (2, 3, 0, False, False, (0.11, 0.2)),
        (1, 2, 2, False, False, (0.1, 0.1)),
        (1, 3, 3, False, True, (0.04, 0.1)),
        (2, 1, 0, True, False, (0.1, 0.06)),
        (3, 2, 5, True, True, (0.07, 0.09)),
    ],
)
def test_the_grid_geometry_is_make_subplots(rows, cols, titles, shared_x, shared_y, spacing):
    """plots.grid_layout computes the panels' geometry that plotly's make_subplots computes (and
    validates, slowly): the same axes, anchors, domains, shared axes and titles."""
    from plotly.subplots import make_subplots

    expected = make_subplots(
        rows=rows,
        cols=cols,
        shared_xaxes=shared_x,
        shared_yaxes=shared_y,
        horizontal_spacing=spacing[0],
        vertical_spacing=spacing[1],
        subplot_titles=[f"title {i}" for i in range(titles)] or None,
    ).to_dict()["layout"]
    expected.pop("template", None)
    ours = plots.grid_layout(rows, cols, titles, shared_x, shared_y, spacing)

    def close(a, b):
        if isinstance(a, dict):
            assert isinstance(b, dict) and a.keys() == b.keys(), (a, b)
            for key in a:
                close(a[key], b[key])
        elif isinstance(a, list):
            assert isinstance(b, list) and len(a) == len(b)
            for x, y in zip(a, b, strict=True):
                close(x, y)
        elif isinstance(a, float):
            assert b == pytest.approx(a, abs=1e-12)
        else:
            assert a == b

    close(expected, ours)
    # the negative control: another row is another geometry
    with pytest.raises(AssertionError):
        close(expected, plots.grid_layout(rows + 1, cols, titles, shared_x, shared_y, spacing))
