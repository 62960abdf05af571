"""The self-contained HTML report of a run: tables from pandas, plots drawn by plotly.js in the page."""

from __future__ import annotations

import html
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from nhstudy import plots
from nhstudy.errors import UsageError
from nhstudy.fmu import joints_of
from nhstudy.plots import Figure
from nhstudy.results import MANIFEST, load_results, read_manifest

MAX_TRAJECTORY_PLOTS = 24
MAX_FAILURE_ROWS = 30  # the rest are in results.csv; the table says how many it shows
STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f3; } pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; }
.figure { margin: 0.6em 0; } .note { color: #666; font-size: 0.9em; }
.wide { max-width: 100%; overflow-x: auto; } td { white-space: nowrap; }
td:last-child { white-space: normal; text-align: left; }
"""


# -- plots ------------------------------------------------------------------------------------------


@dataclass
class _Plot:
    """A plot of the report: its figure specification (see nhstudy.plots), embedded as the page
    is assembled, when its place in the page gives it its id."""

    figure: Figure


def _table(frame: pd.DataFrame, index: bool = True) -> str:
    """An HTML table that scrolls sideways inside the page rather than widen it."""
    frame = frame.rename_axis(index=None, columns=None)  # no extra header row for the index's name
    table = frame.to_html(index=index, float_format=lambda v: f"{v:.6g}", border=0, na_rep="")
    return f"<div class='wide'>{table}</div>"


def group_summary(results: pd.DataFrame, by: str) -> pd.DataFrame:
    """Per value of `by`: cases, feasible share, median/max end error and max motor speeds (feasible cases)."""
    shown = ["max_abs_error_deg", "max_abs_u1_rad_s", "max_abs_u2_rad_s"]
    results = results[[by, "status", *shown]]  # grouping copies every column of the frame it groups
    feasible = results[results["status"] == "ok"]
    grouped = results.groupby(by)
    summary = pd.DataFrame(
        {
            "cases": grouped.size(),
            # (a mean of booleans per group, not a Python function applied to each group)
            "feasible_share": (results["status"] == "ok").astype(float).groupby(results[by]).mean(),
        }
    )
    by_feasible = feasible.groupby(by)
    summary["median_error_deg"] = by_feasible["max_abs_error_deg"].median()
    summary["max_error_deg"] = by_feasible["max_abs_error_deg"].max()
    summary["max_abs_u1_rad_s"] = by_feasible["max_abs_u1_rad_s"].max()
    summary["max_abs_u2_rad_s"] = by_feasible["max_abs_u2_rad_s"].max()
    return summary


# The swept inputs a study can have, and how to label them.
AXES = {
    "joints": "joint count n",
    "k": "friction ratio k",
    "T_s": "horizon T [s]",
    "u1_limit_rad_s": "motor 1 speed limit [rad/s]",
    "u2_limit_rad_s": "motor 2 speed limit [rad/s]",
    "mismatch": "motor mismatch",
    "encoder_counts": "encoder counts per revolution",
}
# What is shown against each axis: (column, label, aggregate over the cases at one value, log scale).
AGAINST = [
    ("feasible", "feasible share", "mean", False),
    ("max_abs_error_deg", "median end error [deg]", "median", True),
    ("s_rad", "median |S|, friction wheel travel [rad]", "median", True),
    ("max_abs_u1_rad_s", "largest motor 1 speed [rad/s]", "max", True),
    ("max_abs_u2_rad_s", "largest motor 2 speed [rad/s]", "max", True),
    ("elapsed_s", "median time per case [s]", "median", True),
]


# Against the motors' own axes, what the motors change: the co-simulated outcome.
AGAINST_MOTORS = [
    ("rest_error_deg", "median error at rest [deg]", "median", True),
    ("error_at_T_deg", "median error at T [deg] (track: still moving)", "median", True),
    ("extra_time_s", "median time past T until done [s]", "median", False),
    ("max_voltage_V", "largest motor voltage [V]", "max", False),
    ("saturated_s", "median time at the supply limit [s]", "median", False),
    ("elapsed_s", "median time per case [s]", "median", True),
]
MOTOR_AXES = {"mismatch", "encoder_counts"}


def _p90(values: pd.Series) -> float:
    return float(values.quantile(0.9))


# Against the joint count, the paper's question: how feasibility, excursion, speed, time and the
# end error on real motors grow with n.
AGAINST_JOINTS: list[tuple[str, str, Any, bool]] = [
    ("feasible", "feasible share", "mean", False),
    # A homing route's net |S| is small while its wheel turns back and forth: its travel counts.
    ("wheel_travel_rad", "median wheel travel, back and forth [rad]", "median", True),
    ("wheel_travel_rad", "90th percentile of the wheel travel [rad]", _p90, True),
    ("max_abs_u2_rad_s", "largest motor 2 speed [rad/s]", "max", True),
    ("elapsed_s", "median time per case [s]", "median", True),
    ("max_abs_error_deg", "median end error [deg] (ideal plant)", "median", True),
]


def ratio_text(row: pd.Series) -> str:
    """The case's friction ratios: k = 0.5844 for every disc, else each disc's (k1 = ..., ...)."""
    k = pd.to_numeric(pd.Series([row.get("k")]), errors="coerce").iloc[0]
    if np.isfinite(k):
        return f"k = {k:g}"
    discs = pd.to_numeric(row.filter(regex=r"^k\d$"), errors="coerce").dropna()
    return ", ".join(f"{name} = {ratio:g}" for name, ratio in discs.items()) or "k unknown"


def swept_axes(results: pd.DataFrame) -> list[str]:
    """The axes of the study with more than one value."""
    return [axis for axis in AXES if axis in results and pd.to_numeric(results[axis], errors="coerce").nunique() > 1]


def _against_plot(results: pd.DataFrame, axis: str) -> Figure:
    """Every outcome against one swept axis, a line per method (per control mode where there are motors)."""
    shown_against = AGAINST_MOTORS if axis in MOTOR_AXES else (AGAINST_JOINTS if axis == "joints" else AGAINST)
    wanted = {axis, "status", "method", "control", "s_rad", "wheel_travel_rad", "rest_error_deg"}
    wanted |= {column for column, *_ in shown_against}
    # only the columns plotted: grouping copies every column of the frame it groups
    results = results[[c for c in results.columns if c in wanted]]
    excursion = pd.to_numeric(results["s_rad"], errors="coerce").abs()
    # results written before the wheel's travel was recorded: the excursion is what there is
    travel = pd.to_numeric(results.get("wheel_travel_rad", excursion), errors="coerce").fillna(excursion)
    frame = results.assign(feasible=(results["status"] == "ok").astype(float), s_rad=excursion, wheel_travel_rad=travel)
    frame[axis] = pd.to_numeric(frame[axis], errors="coerce")
    series = ["method", "control"] if frame["control"].astype(str).str.len().gt(0).any() else ["method"]
    if axis == "joints" and pd.to_numeric(frame["rest_error_deg"], errors="coerce").notna().any():
        shown_against = [
            *shown_against[:-1],
            ("rest_error_deg", "median error at rest on the motors [deg]", "median", True),
        ]
    figure = plots.grid(2, 3, spacing=(0.11, 0.2))
    for panel, (column, label, how, log) in enumerate(shown_against, start=1):
        plotted = []  # the scale follows what is drawn, not the infeasible cases' values
        for number, (key, group) in enumerate(frame.groupby(series)):
            values = group if column == "feasible" else group[group["status"] == "ok"]
            line = pd.to_numeric(values[column], errors="coerce").groupby(values[axis]).agg(how).dropna()
            plotted.append(line)
            name = key if isinstance(key, str) else ", ".join(str(k) for k in key)
            plots.add(
                figure,
                panel,
                plots.line(
                    line.index,
                    line.to_numpy(),
                    name,
                    mode="lines+markers",
                    legendgroup=name,
                    showlegend=panel == 1,
                    line={"color": plots.nth(plots.COLOURS, number), "dash": plots.nth(plots.DASHES, number)},
                    marker={"symbol": plots.nth(plots.SYMBOLS, number), "size": 7},
                ),
            )
        plots.axis(figure, panel, "x").update(title={"text": AXES[axis]})
        y_axis = plots.axis(figure, panel, "y")
        y_axis.update(title={"text": label, "font": {"size": 11}}, exponentformat="power")
        shown = pd.concat(plotted) if plotted else pd.Series(dtype=float)
        shown = shown[shown > 0]
        if log and len(shown) and shown.max() > 20 * shown.min():  # log only where values span decades
            plots.log_axis(y_axis)
        elif column != "feasible":
            y_axis.update(rangemode="tozero")  # a constant looks constant, not like a jump of 1e-7
        if column == "feasible":
            y_axis.update(range=[-0.05, 1.05])
    what = (
        "co-simulated with the motor loops"
        if axis in MOTOR_AXES
        else "the share over all cases, the rest over the feasible ones"
    )
    return plots.finish(figure, f"against {AXES[axis]} ({what})", height=620)


def feasibility_map(results: pd.DataFrame) -> pd.DataFrame:
    """Feasible share of the cases at each (k, T)."""
    # (grouped as a series: adding a column to results.csv's frame of a hundred unconsolidated
    # columns copied them all and warned the user that it is "highly fragmented")
    feasible = (results["status"] == "ok").astype(float)
    return feasible.groupby([results["k"], results["T_s"]]).mean().unstack()


def _feasibility_plot(grid: pd.DataFrame) -> Figure:
    heatmap = {
        "type": "heatmap",
        "z": [plots.values(row) for row in grid.to_numpy(dtype=float)],
        # as categories, one cell per value whatever the spacing of the grid
        "x": [f"{v:.10g}" for v in grid.columns],
        "y": [f"{v:.10g}" for v in grid.index],
        "zmin": 0,
        "zmax": 1,
        "colorscale": "Viridis",
        "colorbar": {"title": {"text": "feasible share"}},
        "hovertemplate": "T = %{x} s, k = %{y}: %{z:.3f} feasible<extra></extra>",
    }
    figure = plots.grid(1, 1)
    plots.add(figure, 1, heatmap)
    plots.axis(figure, 1, "x").update(type="category", title={"text": "horizon T [s]"})
    plots.axis(figure, 1, "y").update(type="category", title={"text": "friction ratio k"})
    return plots.finish(figure, "feasible share", height=480, legend=False)


def _distribution_plots(results: pd.DataFrame) -> Figure:
    figure = plots.grid(1, 2, spacing=(0.14, 0.1))
    errors = pd.to_numeric(results.loc[results["status"] == "ok", "max_abs_error_deg"], errors="coerce")
    errors = errors[np.isfinite(errors)]
    if len(errors):
        logs = np.log10(np.maximum(errors, 1e-16))
        plots.add(figure, 1, plots.histogram(logs, 30, "#4477aa", shown=lambda e: 10.0**e, unit="deg"))
    plots.axis(figure, 1, "x").update(title={"text": "log10 largest end error [deg], feasible cases"})
    margins = pd.to_numeric(results["domain_margin"], errors="coerce")
    margins = margins[np.isfinite(margins)]
    if len(margins):
        plots.add(figure, 2, plots.histogram(np.clip(margins, -1.0, 1.0), 30, "#aa7744"))
    figure["layout"]["shapes"] = [  # the domain's edge
        {"type": "line", "xref": "x2", "yref": "y2 domain", "x0": 0, "x1": 0, "y0": 0, "y1": 1, "line": {"width": 1}}
    ]
    plots.axis(figure, 2, "x").update(title={"text": "domain margin (clipped to ±1; < 0: outside Eq. 10)"})
    for panel in (1, 2):
        plots.count_axis(figure, panel)
    return plots.finish(figure, "", height=400, legend=False)


def _trajectory_plot(row: pd.Series, trajectory: pd.DataFrame) -> Figure:
    """The paper's Figs. 5/6: (a) the chained variables, (b) the joints (plant solid, plan dashed)."""
    trajectory = trajectory.dropna(subset=["z2"])  # rows of a co-simulation carry no plan values
    time = trajectory["time_s"]
    joints = joints_of(trajectory.columns, "_deg")
    plant = trajectory[[f"theta{j}_deg" for j in range(1, joints + 1)]].to_numpy()
    plan = trajectory[[f"theta{j}_plan_deg" for j in range(1, joints + 1)]].to_numpy()
    title = "b) joints (plant solid, plan dashed)"
    runs_off = bool(np.nanmax(np.abs(plan)) > 2 * max(360.0, np.nanmax(np.abs(plant))))
    if runs_off:
        title += "; the planned path runs off the scale"
    figure = plots.grid(1, 2, titles=(f"a) chained variables z2..z{joints + 1}", title), spacing=(0.1, 0.1))
    for c in range(2, joints + 2):
        # The last chained coordinate is an angle (z5 = th4 for four joints), stored in degrees
        # like every angle; the paper plots it in rad beside the dimensionless others.
        chained = trajectory[f"z{c}"] if f"z{c}" in trajectory else np.radians(trajectory[f"z{c}_deg"])
        plots.add(figure, 1, plots.line(time, chained, f"z{c}", legendgroup="z", legendgrouptitle={"text": "a)"}))
    for j in range(1, joints + 1):
        colour = plots.nth(plots.COLOURS, j - 1)
        plots.add(
            figure,
            2,
            plots.line(
                time,
                trajectory[f"theta{j}_deg"],
                f"θ{j}",
                # curves that lie on one another (equal joints) stay apart by their markers
                mode="lines+markers",
                line={"color": colour, "width": 2},
                marker={"symbol": plots.nth(plots.SYMBOLS, j - 1), "size": 6, "maxdisplayed": 12},
                legendgroup=f"theta{j}",
                **({"legendgrouptitle": {"text": "b)"}} if j == 1 else {}),
            ),
        )
        plots.add(
            figure,
            2,
            plots.line(
                time,
                trajectory[f"theta{j}_plan_deg"],
                f"θ{j} planned",
                line={"color": colour, "width": 1, "dash": "dash"},
                legendgroup=f"theta{j}",
                showlegend=False,
            ),
        )
    plots.axis(figure, 1, "x").update(title={"text": "t [s]"})
    plots.axis(figure, 1, "y").update(title={"text": f"z (z{joints + 1} = θ{joints} in rad; the others dimensionless)"})
    plots.axis(figure, 2, "x").update(title={"text": "t [s]"})
    right = plots.axis(figure, 2, "y")
    right.update(title={"text": "joint angle [deg]"})
    if runs_off:  # an infeasible plan's path can run off to 1e5 deg: keep the plant readable
        low, high = float(np.nanmin(plant)), float(np.nanmax(plant))
        right.update(range=[low - 0.1 * (high - low + 10), high + 0.1 * (high - low + 10)])
    return plots.finish(
        figure,
        f"case {row['case_index']} ({row['case_id']}): {row['method']}, {ratio_text(row)}, "
        f"T = {row['T_s']:g} s, {row['status']}",
        height=420,
    )


def _motor_section(results: pd.DataFrame, outdir: Path, kept: pd.DataFrame) -> list[str | _Plot]:
    """Errors per control mode (distribution, against bandwidth), loop analysis, Bode plots, the
    kept cases' speeds and tracking error."""
    from nhstudy.motors import analyse_loop
    from nhstudy.study import load_study

    motors = results[pd.to_numeric(results["rest_error_deg"], errors="coerce").notna()].copy()
    for column in ("rest_error_deg", "error_at_T_deg", "max_voltage_V"):
        motors[column] = pd.to_numeric(motors[column], errors="coerce")
    motors["control"] = motors["control"].astype(str)
    controls = [c for c in ("open", "replan", "track") if c in set(motors["control"])]
    parts: list[str | _Plot] = [
        "<h2>Motor loops</h2>",
        "<p>Largest joint error (deg) against the goal at t = T and at rest (after the study's settling "
        "time), per control mode: <b>open</b> runs the plan's commands, <b>replan</b> replans from the "
        "measured configuration at the study's interval, <b>track</b> is the FMU's tracking controller "
        "(closed loop on the measured configuration). Every mode drives the same digital motor loops "
        "(supply limit, mismatch).</p>",
    ]
    summary = pd.DataFrame(
        {
            control: {
                "cases": len(group),
                "median at T [deg]": group["error_at_T_deg"].median(),
                "median at rest [deg]": group["rest_error_deg"].median(),
                "p90 at rest [deg]": group["rest_error_deg"].quantile(0.9),
                "max at rest [deg]": group["rest_error_deg"].max(),
                "within 1e-3 deg": f"{(group['rest_error_deg'] < 1e-3).mean():.0%}",
                "within 1e-2 deg": f"{(group['rest_error_deg'] < 1e-2).mean():.0%}",
                "median extra time [s]": pd.to_numeric(group["extra_time_s"], errors="coerce").median(),
                "max voltage [V]": group["max_voltage_V"].max(),
            }
            for control, group in motors.groupby("control", sort=False)
        }
    ).T.loc[controls]
    parts.append(_table(summary))
    rest = motors["rest_error_deg"].where(np.isfinite(motors["rest_error_deg"]))
    errors = {c: np.log10(rest[motors["control"] == c].dropna().clip(lower=1e-12)) for c in controls}
    found = [e for e in errors.values() if len(e)] or [pd.Series([0.0])]  # (no case at rest: empty panels)
    low = min(e.min() for e in found)
    high = max(e.max() for e in found)
    bins = np.linspace(np.floor(low), np.ceil(high) if np.ceil(high) > np.floor(low) else np.floor(low) + 1, 25)
    figure = plots.grid(1, len(controls), titles=controls, shared_y=True, spacing=(0.04, 0.1))
    for panel, control in enumerate(controls, start=1):
        colour = "#1f77b4" if control == "track" else "#7f7f7f"
        if len(errors[control]):  # (else the panel says there is nothing to plot)
            plots.add(
                figure, panel, plots.histogram(errors[control], bins, colour, shown=lambda e: 10.0**e, unit="deg")
            )
        plots.axis(figure, panel, "x").update(title={"text": "log10 error at rest [deg]"})
    plots.count_axis(figure, 1, shared=True)
    empty = "no case with a finite error at rest"
    parts.append(
        _Plot(plots.finish(figure, "end error at rest, by control mode", height=360, legend=False, empty=empty))
    )
    bandwidths = pd.to_numeric(motors["bandwidth_rad_s"], errors="coerce")
    if bandwidths.nunique() > 1:
        figure = plots.grid(1, 1)
        for number, control in enumerate(controls):
            rows = motors[motors["control"] == control]
            median = rows.groupby(bandwidths[rows.index])["rest_error_deg"].median()
            style = {"mode": "lines+markers", "marker": {"symbol": plots.nth(plots.SYMBOLS, number), "size": 7}}
            colour = plots.nth(plots.COLOURS, number)
            plots.add(
                figure, 1, plots.line(median.index, median, f"{control}, at rest", line={"color": colour}, **style)
            )
            if control != "track":  # tracking is still on its final ramp at T: only its error at rest counts
                at_t = rows.groupby(bandwidths[rows.index])["error_at_T_deg"].median()
                at_t_line = {"color": colour, "dash": "dot"}
                plots.add(figure, 1, plots.line(at_t.index, at_t, f"{control}, at T", line=at_t_line, **style))
        plots.log_axis(plots.axis(figure, 1, "x"))
        plots.log_axis(plots.axis(figure, 1, "y"))
        plots.axis(figure, 1, "x")["title"] = {"text": "motor loop bandwidth [rad/s]"}
        plots.axis(figure, 1, "y")["title"] = {"text": "median largest joint error [deg]"}
        parts.append(_Plot(plots.finish(figure, "end error against bandwidth", height=440)))
        analysis_columns = [
            "m1_kp_V_s_per_rad",
            "m1_ki_V_per_rad",
            "m1_gain_margin",
            "m1_phase_margin_deg",
            "m1_gain_crossover_rad_s",
            "m1_closed_bandwidth_rad_s",
            "m2_phase_margin_deg",
            "m2_closed_bandwidth_rad_s",
        ]
        parts.append(
            "<p>The loops per bandwidth (python-control: gains, margins, crossover, -3 dB bandwidth; rad/s):</p>"
        )
        parts.append(_table(motors.groupby(bandwidths)[analysis_columns].median().T))
    study_file = outdir / "study.toml"
    setups = [m for m in load_study(study_file).motors if m is not None] if study_file.is_file() else []
    # One Bode curve per distinct loop: control modes and encoders do not change the loops.
    setups = list({(s.motor1, s.motor2): s for s in setups}.values())
    if setups:
        figure = plots.grid(2, 1, shared_x=True, spacing=(0.1, 0.06))
        for number, setup in enumerate(setups):
            for name, parameters in (("motor 1", setup.motor1), ("motor 2", setup.motor2)):
                analysis = analyse_loop(parameters)
                label = f"{name}, {setup.bandwidth:g} rad/s" if setup.bandwidth else name
                if setup.mismatch:  # the simulated motor is off the tuned one: another loop
                    label += f", mismatch {setup.mismatch:+g}"
                # one colour per setup, motor 2 dashed
                stroke = {"color": plots.nth(plots.COLOURS, number), "dash": "solid" if name == "motor 1" else "dash"}
                plots.add(
                    figure, 1, plots.line(analysis.omega, analysis.magnitude_db, label, line=stroke, legendgroup=label)
                )
                plots.add(
                    figure,
                    2,
                    plots.line(
                        analysis.omega, analysis.phase_deg, label, line=stroke, legendgroup=label, showlegend=False
                    ),
                )
        figure["layout"]["shapes"] = [  # 0 dB: where the loop gain crosses over
            {"type": "line", "xref": "x domain", "yref": "y", "x0": 0, "x1": 1, "y0": 0, "y1": 0, "line": {"width": 1}}
        ]
        for panel in (1, 2):
            plots.log_axis(plots.axis(figure, panel, "x"))
        plots.axis(figure, 1, "y")["title"] = {"text": "open loop |L| [dB]"}
        plots.axis(figure, 2, "y")["title"] = {"text": "phase [deg]"}
        plots.axis(figure, 2, "x")["title"] = {"text": "omega [rad/s]"}
        parts.append(_Plot(plots.finish(figure, "Bode plots of the velocity loops (controller x motor)", height=600)))
    # The kept cases' speeds, shared out among the control modes so that each shows.
    modes = kept.assign(control=kept["control"].astype(str))
    share = max(1, MAX_TRAJECTORY_PLOTS // max(1, modes["control"].nunique()))
    for _, row in modes.groupby("control", sort=False).head(share).iterrows():
        path = outdir / row["trajectory"]
        if not path.is_file():
            continue
        trajectory = pd.read_csv(path)
        if "u1_actual_rad_s" not in trajectory:
            continue
        cosim = trajectory.dropna(subset=["u1_actual_rad_s"])
        tracked = "tracking_error" in cosim and cosim["tracking_error"].notna().any()
        swept = str(row["bandwidth_rad_s"]) not in ("", "nan")
        bandwidth = f"{float(row['bandwidth_rad_s']):g} rad/s bandwidth" if swept else "fixed gains"
        titles = ("", "", "tracking error along the path") if tracked else ()
        figure = plots.grid(1, 3 if tracked else 2, titles=titles, spacing=(0.1, 0.1))
        for panel, motor in enumerate(("u1", "u2"), start=1):
            for name, column, dash in (("reference", "reference", "solid"), ("actual", "actual", "dash")):
                plots.add(
                    figure,
                    panel,
                    plots.line(
                        cosim["time_s"],
                        cosim[f"{motor}_{column}_rad_s"],
                        name,
                        line={"color": plots.COLOURS[0 if name == "reference" else 1], "dash": dash},
                        legendgroup=name,
                        showlegend=panel == 1,
                    ),
                )
            plots.axis(figure, panel, "x")["title"] = {"text": "t [s]"}
            plots.axis(figure, panel, "y")["title"] = {"text": f"{motor} [rad/s]"}
        if tracked:
            error = cosim["tracking_error"].clip(lower=1e-16)
            plots.add(figure, 3, plots.line(cosim["time_s"], error, "tracking error", showlegend=False))
            plots.log_axis(plots.axis(figure, 3, "y"))
            plots.axis(figure, 3, "x")["title"] = {"text": "t [s]"}
            plots.axis(figure, 3, "y")["title"] = {"text": "max |z - z_ref|"}
        title = f"case {row['case_index']} ({row['control']}): motor speeds at {bandwidth}"
        parts.append(_Plot(plots.finish(figure, title, height=380)))
    return parts


def build_report(results: pd.DataFrame, study_text: str, name: str, outdir: Path) -> str:
    """The report as one HTML string; trajectories are read from outdir where results name them."""
    counts = results["status"].value_counts()
    outcome = pd.DataFrame(
        {"cases": [int(counts.get(s, 0)) for s in ("ok", "infeasible", "not_converged", "error")]},
        index=["ok (feasible)", "infeasible", "not converged", "error"],
    )
    share = float((results["status"] == "ok").mean()) if len(results) else 0.0
    parts: list[str | _Plot] = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>nhstudy report: {html.escape(name)}</title><style>{STYLE}</style></head><body>",
        f"<h1>Study {html.escape(name)}</h1>",
        f"<p>{len(results):,} cases, {int((results['status'] == 'ok').sum()):,} of them feasible ({100 * share:.1f}%). "
        "Angles in degrees, speeds in rad/s.</p>",
        "<h2>Outcome</h2>",
        _table(outcome),
        "<h2>By method</h2>",
        _table(group_summary(results, "method")),
    ]
    axes = swept_axes(results)
    for axis in axes:  # what the study asked: every outcome against each axis it sweeps
        parts += [f"<h2>Against {html.escape(AXES[axis])}</h2>", _Plot(_against_plot(results, axis))]
        if axis not in MOTOR_AXES:  # the plans do not depend on the motors' axes: no table of them
            summary = group_summary(results, axis)
            summary.index = [
                f"{axis} = {value:.6g}" if isinstance(value, float) else f"{axis} = {value}" for value in summary.index
            ]
            parts.append(_table(summary.T))
    if not axes:
        parts.append("<p class='note'>The study sweeps no axis (one k, one T): no plots against them.</p>")
    if "k" in axes and "T_s" in axes:
        grid = feasibility_map(results)
        parts += ["<h2>Feasibility map over k × T</h2>", _Plot(_feasibility_plot(grid))]
    parts += ["<h2>Error distributions</h2>", _Plot(_distribution_plots(results))]
    kept = results[results["trajectory"] != ""]
    parts.append("<h2>Trajectories</h2>")
    if kept.empty:
        parts.append("<p class='note'>No case of this study keeps its trajectory (output.keep_trajectories).</p>")
    for _, row in kept.head(MAX_TRAJECTORY_PLOTS).iterrows():
        path = outdir / row["trajectory"]
        if path.is_file():
            parts.append(_Plot(_trajectory_plot(row, pd.read_csv(path))))
    if len(kept) > MAX_TRAJECTORY_PLOTS:
        parts.append(f"<p class='note'>{len(kept) - MAX_TRAJECTORY_PLOTS} more trajectories are in trajectories/.</p>")
    if "rest_error_deg" in results and pd.to_numeric(results["rest_error_deg"], errors="coerce").notna().any():
        parts += _motor_section(results, outdir, kept)
    failed = results[results["status"] != "ok"]
    parts.append("<h2>Cases that did not succeed</h2>")
    if failed.empty:
        parts.append("<p>None.</p>")
    else:
        columns = ["case_index", "case_id", "method", "joints", "k", "T_s", "status", "domain_margin", "residual"]
        columns.append("message")
        shown = failed[columns].head(MAX_FAILURE_ROWS)
        parts.append(
            f"<p>{len(shown):,} of {len(failed):,} shown"
            + ("; every one is in results.csv" if len(failed) > len(shown) else "")
            + ".</p>"
        )
        parts.append(_table(shown, index=False))
    parts += ["<h2>Study file</h2>", f"<pre>{html.escape(study_text)}</pre>", "</body></html>"]
    return _assemble(parts)


def _assemble(parts: list[str | _Plot]) -> str:
    """The page: its parts in order, each plot given the next id; where the page has plots, the
    drawing script before the first and plotly.js at the end of the body."""
    page: list[str] = []
    count = 0
    for part in parts:
        if isinstance(part, _Plot):
            if count == 0:
                page.append(plots.drawing_script())
            count += 1
            page.append(f"<div class='figure'>{plots.embed(part.figure, f'plot-{count}')}</div>")
        else:
            page.append(part)
    if count:
        end = next((i for i in range(len(page) - 1, -1, -1) if page[i].endswith("</body></html>")), len(page))
        page.insert(end, plots.library_script())
    return "\n".join(page)


def _speeds_plot(trajectory: pd.DataFrame) -> Figure:
    """The plan's motor speeds over time (what motors would have to turn)."""
    figure = plots.grid(1, 1)
    for number, (name, dash) in enumerate((("u1_command_rad_s", "solid"), ("u2_command_rad_s", "dash"))):
        style = {"color": plots.COLOURS[number], "dash": dash}
        plots.add(
            figure, 1, plots.line(trajectory["time_s"], trajectory[name], name.removesuffix("_rad_s"), line=style)
        )
    plots.axis(figure, 1, "x")["title"] = {"text": "t [s]"}
    plots.axis(figure, 1, "y")["title"] = {"text": "motor speed [rad/s]"}
    return plots.finish(figure, "c) the plan's motor speeds u1 (friction wheel), u2 (joint 1)", height=340)


def build_plan_report(summary: dict[str, Any], trajectory: pd.DataFrame, text: str, verdict: str = "") -> str:
    """One plan as a page: its outcome, the paper's Figs. 5 and 6 for it, its speeds and margins.

    summary: CaseResult.summary(); trajectory: trajectory_in_degrees() of its outputs; text: the
    table `nhstudy plan` prints."""
    status = "feasible" if summary["feasible"] else "not feasible"
    row = pd.Series(
        {
            "case_index": 0,
            "case_id": "plan",
            "method": summary["method"],
            "k": summary["k"],
            **{f"k{i + 1}": ratio for i, ratio in enumerate(summary["disc_ratios"])},
            "T_s": summary["T_s"],
            "status": status,
        }
    )
    margins = pd.DataFrame(
        {
            "value": [
                summary["domain_margin"],
                summary["min_sin"],
                summary["plan_end_error_rad"],
                summary["max_abs_u_rad_s"][0],
                summary["max_abs_u_rad_s"][1],
            ]
        },
        index=[
            "domain margin (> 0: inside Eq. 10's domain)",
            "smallest sin th1..th(n-1)",
            "plant end error [rad]",
            "largest |u1| of the plan [rad/s]",
            "largest |u2| of the plan [rad/s]",
        ],
    )
    parts: list[str | _Plot] = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>nhstudy plan: {html.escape(summary['method'])}</title><style>{STYLE}</style></head><body>",
        f"<h1>Plan: {html.escape(summary['method'])}, {status}</h1>",
        f"<pre>{html.escape(text)}</pre>",
        # (only a plan that is not feasible stands still: its commands are not applied)
        f"<p><b>{html.escape(verdict or status)}</b>; its commands are not applied, so the plant holds still "
        "and the speeds below are zero.</p>"
        if not summary["feasible"]
        else "",
        "<h2>Margins and speeds</h2>",
        _table(margins),
        "<h2>The path (the paper's Figs. 5 and 6)</h2>",
        _Plot(_trajectory_plot(row, trajectory)),
        "<h2>Motor speeds</h2>",
        _Plot(_speeds_plot(trajectory)),
        "</body></html>",
    ]
    return _assemble(parts)


def write_report(
    outdir: Path | str, on_message: Callable[[str], None] | None = None, journal_checked: bool = False
) -> Path:
    """Build OUTDIR/report.html from OUTDIR/results.csv (no case is rerun). on_message hears one
    line if damaged or duplicate rows were left out. journal_checked: the run has just sorted
    the journal, which verified every row."""
    outdir = Path(outdir)
    results = load_results(outdir, on_dropped=on_message, checked=journal_checked)
    manifest = read_manifest(outdir / MANIFEST) if (outdir / MANIFEST).is_file() else {}
    study_text = (outdir / "study.toml").read_text(errors="replace") if (outdir / "study.toml").is_file() else ""
    if results.empty:
        raise UsageError(f"{outdir}: results.csv has no cases yet")
    path = outdir / "report.html"
    try:
        path.write_text(build_report(results, study_text, manifest.get("study", outdir.name), outdir))
    except OSError as error:
        raise UsageError(f"{path}: cannot write the report ({error.strerror})") from None
    return path
