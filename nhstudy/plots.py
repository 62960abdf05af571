"""The report's plots as Plotly figure specifications: plain dicts of data and layout.

The browser draws them (plotly.js, embedded once per page), so a report costs the Python side
only the JSON of what is plotted: matplotlib took 0.3 to 0.9 s per figure, as long as a sweep
of 10,000 cases, and its PNGs could not be zoomed or read off by hovering. The specs are plain
dicts rather than `plotly.graph_objects` (which validates every property as it is set, 50 to
100 ms a figure); a test validates every spec the report makes against Plotly's schema.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd
import plotly.io
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

Figure = dict[str, Any]

# matplotlib's ten colours, which are plotly.js's too: a plan's dashed line takes its joint's.
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22")
SYMBOLS = ("circle", "square", "diamond", "triangle-up", "triangle-down", "triangle-left", "triangle-right")
DASHES = ("solid", "dash", "dot", "dashdot")
# What the browser's toolbar offers: no plotly logo, no link to plotly's site (the page is offline).
CONFIG = {"displaylogo": False, "responsive": True, "toImageButtonOptions": {"format": "svg"}}
FONT = {"family": "system-ui, sans-serif", "size": 12}


def values(column: Iterable[Any]) -> list[float | None]:
    """Numbers as JSON takes them: NaN and infinities (no value to plot) as null."""
    out: list[float | None] = []
    for value in column:
        number = float(value)
        out.append(number if math.isfinite(number) else None)
    return out


@functools.lru_cache(maxsize=32)
def _grid_layout(
    rows: int, cols: int, titles: int, shared_x: bool, shared_y: bool, spacing: tuple[float, float]
) -> str:
    """Plotly's own subplot geometry (axis domains, anchors, title positions) for a grid, as
    JSON: make_subplots costs about 20 ms, a copy of what it computed microseconds."""
    figure = make_subplots(
        rows=rows,
        cols=cols,
        shared_xaxes=shared_x,
        shared_yaxes=shared_y,
        horizontal_spacing=spacing[0],
        vertical_spacing=spacing[1],
        subplot_titles=[f"title {i}" for i in range(titles)] or None,
    )
    layout = figure.to_dict()["layout"]
    layout.pop("template", None)  # plotly.js's plain defaults: white panels, grey grid
    return json.dumps(layout)


def grid(
    rows: int,
    cols: int,
    titles: Sequence[str] = (),
    shared_x: bool = False,
    shared_y: bool = False,
    spacing: tuple[float, float] = (0.08, 0.16),
) -> Figure:
    """An empty figure of rows x cols panels, numbered 1.. row by row; titles above the panels."""
    layout = json.loads(_grid_layout(rows, cols, len(titles), shared_x, shared_y, spacing))
    for annotation, title in zip(layout.get("annotations", []), titles, strict=True):
        annotation["text"] = title
        annotation["font"] = {"size": 12}
    return {"data": [], "layout": layout}


def axis(figure: Figure, panel: int, letter: str) -> dict[str, Any]:
    """The layout entry of panel's x or y axis (panel 1 is 'xaxis', panel 2 'xaxis2', ...)."""
    key = f"{letter}axis" + ("" if panel == 1 else str(panel))
    entry: dict[str, Any] = figure["layout"].setdefault(key, {})
    return entry


def add(figure: Figure, panel: int, trace: dict[str, Any]) -> None:
    """Append a trace to a panel of the figure."""
    suffix = "" if panel == 1 else str(panel)
    figure["data"].append({**trace, "xaxis": "x" + suffix, "yaxis": "y" + suffix})


def log_axis(entry: dict[str, Any]) -> None:
    """A log scale labelled 10⁻⁹ rather than 1e-09."""
    entry.update(type="log", exponentformat="power")


def count_axis(figure: Figure, panel: int, shared: bool = False) -> None:
    """Panel's y axis as a count of cases: from zero, and in whole steps where the counts are
    few (plotly would label 0.2, 0.4, ... cases). shared: the panels share this axis."""
    suffix = "" if panel == 1 else str(panel)
    shown = [t for t in figure["data"] if shared or t.get("yaxis") == "y" + suffix]
    counts = [c for trace in shown for c in trace["y"] if c is not None]
    entry = axis(figure, panel, "y")
    entry.update(title={"text": "cases"}, rangemode="tozero")
    if counts and max(counts) <= 8:
        entry["dtick"] = 1


def finish(figure: Figure, title: str, height: int, legend: bool = True) -> Figure:
    """The figure's title (none if empty), height, fonts and margins."""
    figure["layout"].update(
        height=height,
        font=FONT,
        margin={"l": 70, "r": 20, "t": 60 if title else 30, "b": 55},
        showlegend=legend,
        legend={"font": {"size": 11}},
    )
    if title:
        figure["layout"]["title"] = {"text": title, "font": {"size": 13}, "x": 0.5, "xanchor": "center"}
    for key, entry in figure["layout"].items():
        if key.startswith(("xaxis", "yaxis")):
            entry.setdefault("showline", True)
            entry.setdefault("linecolor", "#444")
            entry.setdefault("mirror", True)
            entry.setdefault("zeroline", False)
    return figure


def histogram(data: Sequence[float] | np.ndarray, bins: np.ndarray | int, colour: str) -> dict[str, Any]:
    """A bar trace of counts per bin, binned here (numpy) so the page carries the counts, not
    every value."""
    counts, edges = np.histogram(np.asarray(data, dtype=float), bins=bins)
    return {
        "type": "bar",
        "x": values((edges[:-1] + edges[1:]) / 2),
        "y": [int(c) for c in counts],
        "width": values(np.diff(edges)),
        "marker": {"color": colour},
        "showlegend": False,
        "hovertemplate": "%{x:.3g}: %{y} cases<extra></extra>",
    }


def line(x: Iterable[Any], y: Iterable[Any], name: str, **style: Any) -> dict[str, Any]:
    """A scatter trace drawn as a line (with markers if style asks)."""
    return {
        "type": "scatter",
        "mode": style.pop("mode", "lines"),
        "x": values(x),
        "y": values(y),
        "name": name,
        **style,
    }


def page_script() -> str:
    """plotly.js, once per page (about 4.8 MB, the price of a report that works offline)."""
    return f"<script>{get_plotlyjs()}</script>"


def embed(figure: Figure, div_id: str) -> str:
    """The figure as a <div> drawn by plotly.js (page_script must be on the page). Ids are given,
    not random, so that the same results give the same page."""
    height = figure["layout"].get("height", 450)
    return str(
        plotly.io.to_html(
            figure,
            include_plotlyjs=False,
            full_html=False,
            div_id=div_id,
            validate=False,
            config=CONFIG,
            default_height=f"{height}px",
        )
    )


def frame_values(frame: pd.DataFrame, column: str) -> list[float | None]:
    """A column as plottable numbers (text and empty cells as null)."""
    return values(pd.to_numeric(frame[column], errors="coerce"))
