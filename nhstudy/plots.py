"""The report's plots as Plotly figure specifications: plain dicts of data and layout.

The browser draws them (plotly.js, embedded once per page), so a report costs the Python side
only the JSON of what is plotted: matplotlib took 0.3 to 0.9 s per figure, as long as a sweep
of 10,000 cases, and its PNGs could not be zoomed or read off by hovering. The specs are plain
dicts rather than `plotly.graph_objects` (which validates every property as it is set, 50 to
100 ms a figure); a test validates every spec the report makes against Plotly's schema.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import plotly.io
from plotly.offline import get_plotlyjs

Figure = dict[str, Any]

# matplotlib's ten colours, which are plotly.js's too: a plan's dashed line takes its joint's.
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
SYMBOLS = ("circle", "square", "diamond", "triangle-up", "triangle-down", "triangle-left", "triangle-right")
DASHES = ("solid", "dash", "dot", "dashdot")
# What the browser's toolbar offers: no plotly logo, no link to plotly's site, and no "Share
# chart" button, which would post the study's data to Plotly's cloud (the page is offline).
CONFIG = {
    "displaylogo": False,
    "showSendToCloud": False,
    "plotlyServerURL": "",
    "responsive": True,
    "toImageButtonOptions": {"format": "svg"},
}
# Plotted numbers keep this many significant digits: the page's JSON is half as long, and no
# plot or hover shows more.
DIGITS = 7
FONT = {"family": "system-ui, sans-serif", "size": 12}


def values(column: Iterable[Any]) -> list[float | None]:
    """Numbers as JSON takes them, to DIGITS significant digits: NaN and infinities (no value to
    plot) as null."""
    out: list[float | None] = []
    for value in column:
        number = float(value)
        out.append(float(f"{number:.{DIGITS}g}") if math.isfinite(number) else None)
    return out


def grid_layout(
    rows: int, cols: int, titles: int, shared_x: bool, shared_y: bool, spacing: tuple[float, float]
) -> dict[str, Any]:
    """The layout of a grid of panels as plotly's make_subplots lays it out (a test holds the two
    together): panel p's axes xaxis<p>, yaxis<p> over equal shares of the page, `spacing` (of
    the page's width, height) between them, row 1 on top; shared x axes follow the bottom row's,
    shared y axes the first column's, without their own tick labels; the first `titles` panels
    have a title above them. (make_subplots itself validates every property it sets: 45 ms for
    the first grid of a process, a third of a 10,000-case report.)"""
    across, down = spacing
    width = (1.0 - across * (cols - 1)) / cols
    height = (1.0 - down * (rows - 1)) / rows
    layout: dict[str, Any] = {}
    annotations = []
    for row in range(rows):
        for col in range(cols):
            panel = row * cols + col + 1
            suffix = _suffix(panel)
            left, top = col * (width + across), 1.0 - row * (height + down)
            x_axis: dict[str, Any] = {"anchor": "y" + suffix, "domain": [max(left, 0.0), min(left + width, 1.0)]}
            y_axis: dict[str, Any] = {"anchor": "x" + suffix, "domain": [max(top - height, 0.0), min(top, 1.0)]}
            if shared_x and row < rows - 1:
                x_axis.update(matches="x" + _suffix((rows - 1) * cols + col + 1), showticklabels=False)
            if shared_y and col > 0:
                y_axis.update(matches="y" + _suffix(row * cols + 1), showticklabels=False)
            layout["xaxis" + suffix], layout["yaxis" + suffix] = x_axis, y_axis
            if panel <= titles:
                annotations.append(
                    {
                        "font": {"size": 16},
                        "showarrow": False,
                        "text": f"title {panel - 1}",
                        "x": (x_axis["domain"][0] + x_axis["domain"][1]) / 2,
                        "xanchor": "center",
                        "xref": "paper",
                        "y": y_axis["domain"][1],
                        "yanchor": "bottom",
                        "yref": "paper",
                    }
                )
    if annotations:
        layout["annotations"] = annotations
    return layout


def grid(
    rows: int,
    cols: int,
    titles: Sequence[str] = (),
    shared_x: bool = False,
    shared_y: bool = False,
    spacing: tuple[float, float] = (0.08, 0.16),
) -> Figure:
    """An empty figure of rows x cols panels, numbered 1.. row by row; titles above the panels."""
    layout = grid_layout(rows, cols, len(titles), shared_x, shared_y, spacing)
    for annotation, title in zip(layout.get("annotations", []), titles, strict=True):
        annotation["text"] = title
        annotation["font"] = {"size": 12}
    return {"data": [], "layout": layout}


def nth(options: Sequence[str], index: int) -> str:
    """The index-th of a cycle of styles (COLOURS, SYMBOLS, DASHES)."""
    return options[index % len(options)]


def _suffix(panel: int) -> str:
    """Plotly's name ending for panel's axes: '' for panel 1 ('xaxis', 'x'), '2' for panel 2, ..."""
    return "" if panel == 1 else str(panel)


def axis(figure: Figure, panel: int, letter: str) -> dict[str, Any]:
    """The layout entry of panel's x or y axis (panel 1 is 'xaxis', panel 2 'xaxis2', ...)."""
    key = f"{letter}axis{_suffix(panel)}"
    entry: dict[str, Any] = figure["layout"].setdefault(key, {})
    return entry


def add(figure: Figure, panel: int, trace: dict[str, Any]) -> None:
    """Append a trace to a panel of the figure; one with nothing to draw is left out (plotly.js
    would draw an empty line as a path of NaNs and log an error)."""
    if not any(value is not None for value in trace.get("y", ())):
        return
    suffix = _suffix(panel)
    figure["data"].append({**trace, "xaxis": "x" + suffix, "yaxis": "y" + suffix})


def log_axis(entry: dict[str, Any]) -> None:
    """A log scale labelled 10⁻⁹ rather than 1e-09, its minor ticks unlabelled (plotly writes a
    bare 2 or 5 there, easily read as a value)."""
    entry.update(type="log", exponentformat="power", minorloglabels="none")


def count_axis(figure: Figure, panel: int, shared: bool = False) -> None:
    """Panel's y axis as a count of cases: from zero, and in whole steps where the counts are
    few (plotly would label 0.2, 0.4, ... cases). shared: the panels share this axis."""
    suffix = _suffix(panel)
    shown = [t for t in figure["data"] if shared or t.get("yaxis") == "y" + suffix]
    counts = [c for trace in shown for c in trace["y"] if c is not None]
    entry = axis(figure, panel, "y")
    entry.update(title={"text": "cases"}, rangemode="tozero")
    if counts and max(counts) <= 8:
        entry["dtick"] = 1


def _panels(layout: dict[str, Any]) -> list[str]:
    """The suffixes of the figure's panels ('', '2', ...), from its x axes."""
    return [key[len("xaxis") :] for key in layout if key.startswith("xaxis")]


def finish(figure: Figure, title: str, height: int, legend: bool = True, empty: str = "no feasible case") -> Figure:
    """The figure's title (none if empty), height, fonts and margins. A panel with nothing to
    draw says so, and why (`empty`; plotly.js would leave it out, axes and titles too)."""
    layout = figure["layout"]
    layout.update(
        height=height,
        font=FONT,
        margin={"l": 70, "r": 20, "t": 60 if title else 30, "b": 55},
        showlegend=legend,
        legend={"font": {"size": 11}},
    )
    if title:
        layout["title"] = {"text": title, "font": {"size": 13}, "x": 0.5, "xanchor": "center"}
    drawn = {trace.get("xaxis", "x") for trace in figure["data"]}
    for suffix in _panels(layout):
        if "x" + suffix in drawn:
            continue
        # an invisible point keeps the panel's axes; the note says why it is empty
        figure["data"].append(
            {"type": "scatter", "x": [None], "y": [None], "xaxis": "x" + suffix, "yaxis": "y" + suffix}
            | {"showlegend": False, "hoverinfo": "skip"}
        )
        layout.setdefault("annotations", []).append(
            {
                "text": f"nothing to plot ({empty})",
                "xref": f"x{suffix} domain",
                "yref": f"y{suffix} domain",
                "x": 0.5,
                "y": 0.5,
                "showarrow": False,
                "font": {"color": "#888"},
            }
        )
    for key, entry in layout.items():
        if key.startswith(("xaxis", "yaxis")):
            entry.setdefault("showline", True)
            entry.setdefault("linecolor", "#444")
            entry.setdefault("mirror", True)
            entry.setdefault("zeroline", False)
            entry.setdefault("title", {}).setdefault("font", {"size": 11})
    return figure


def histogram(
    data: Sequence[float] | np.ndarray,
    bins: np.ndarray | int,
    colour: str,
    shown: Callable[[np.ndarray], np.ndarray] | None = None,
    unit: str = "",
) -> dict[str, Any]:
    """A bar trace of counts per bin of the finite values, binned here (numpy) so the page carries
    the counts, not every value. shown: the bin edges as the hover shows them (e.g. 10**edges for
    a histogram of log10 values), in `unit`."""
    finite = np.asarray(data, dtype=float)
    finite = finite[np.isfinite(finite)]
    counts, edges = np.histogram(finite, bins=bins)
    ends = shown(edges) if shown else edges
    return {
        "type": "bar",
        "x": values((edges[:-1] + edges[1:]) / 2),
        "y": [int(c) for c in counts],
        "width": values(np.diff(edges)),
        "customdata": [values(pair) for pair in itertools.pairwise(ends)],
        "marker": {"color": colour},
        "showlegend": False,
        "hovertemplate": f"%{{customdata[0]:.3g}} to %{{customdata[1]:.3g}}{' ' + unit if unit else ''}: "
        "%{y} cases<extra></extra>",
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


# Plots are drawn as they come within a window's height of the view, and all before printing:
# drawn at once, fifty plots kept a report blank for seconds. plotly.js comes last in the page as
# text, and runs only after the first paint, so the text and tables show at once (compiled where
# it stood, its 4.8 MB held a small report blank for 1.7 s); plots that came into view before it
# was ready are drawn then.
DRAWING = """(function () {
  const pending = new Map(), due = new Set();
  let ready = false;
  function draw(id) {
    const figure = pending.get(id);
    if (figure === undefined) return;
    if (!ready) { due.add(id); return; }
    pending.delete(id);
    Plotly.newPlot(id, figure.data, figure.layout, figure.config);
  }
  const near = 'IntersectionObserver' in window ? new IntersectionObserver(entries => {
    for (const entry of entries) if (entry.isIntersecting) { near.unobserve(entry.target); draw(entry.target.id); }
  }, {rootMargin: '100% 0px'}) : null;
  window.nhstudyPlot = function (id, figure) {
    pending.set(id, figure);
    if (near) near.observe(document.getElementById(id)); else due.add(id);
  };
  function load() {  // plotly.js, kept as text until now: compiling it takes the browser a second
    if (ready) return;
    const library = document.createElement('script');
    library.text = document.getElementById('nhstudy-plotly').textContent;
    document.head.appendChild(library);  // runs it, here and now
    ready = true;
    for (const id of [...due]) draw(id);
    due.clear();
  }
  // After the first paint: the page shows its text and tables, then the plots come.
  window.nhstudyLoad = function () { requestAnimationFrame(() => setTimeout(load, 0)); };
  window.nhstudyDrawAll = function () { load(); for (const id of [...pending.keys()]) draw(id); };
  window.addEventListener('beforeprint', window.nhstudyDrawAll);
})();"""


def drawing_script() -> str:
    """The script that draws the plots as they come into view: before the first plot."""
    return f"<script>{DRAWING}</script>"


def library_script() -> str:
    """plotly.js (about 4.8 MB, the price of a report that works offline) at the end of the page,
    as text that the drawing script runs after the first paint (plotly.js holds no "</script")."""
    return f'<script type="text/plain" id="nhstudy-plotly">{get_plotlyjs()}</script><script>nhstudyLoad();</script>'


def embed(figure: Figure, div_id: str) -> str:
    """The figure as a <div> that the page's script draws (drawing_script must come first). Ids are
    given, not random, so that the same results give the same page."""
    height = int(figure["layout"].get("height", 450))
    # (plotly's encoder writes < and / as \\u escapes: no text of a study can close the script)
    specification = plotly.io.json.to_json_plotly({**figure, "config": CONFIG})
    return (
        f'<div id="{div_id}" class="plotly-graph-div" style="height:{height}px; width:100%;"></div>'
        f'<script>nhstudyPlot("{div_id}", {specification});</script>'
    )
