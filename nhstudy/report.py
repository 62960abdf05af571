"""The self-contained HTML report of a run: tables from pandas, plots embedded as PNG."""

from __future__ import annotations

import base64
import html
import io
import multiprocessing
import os
import re
import sys
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # reports are written without a display

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import LogFormatter

from nhstudy.errors import UsageError
from nhstudy.fmu import joints_of
from nhstudy.results import MANIFEST, load_results, read_manifest
from nhstudy.workers import die_with_parent

MAX_TRAJECTORY_PLOTS = 24
MAX_FAILURE_ROWS = 30  # the rest are in results.csv; the table says how many it shows
STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f3; } pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; }
img { max-width: 100%; } .note { color: #666; font-size: 0.9em; }
.wide { max-width: 100%; overflow-x: auto; } td { white-space: nowrap; }
td:last-child { white-space: normal; text-align: left; }
"""


class PlainLogLabels(LogFormatter):
    """Log-axis tick labels such as 10⁻⁹ and 2×10⁻⁹ in plain text (Unicode superscripts).

    Matplotlib's default writes them in mathtext, and parsing it was a third of the report's time
    for a study of 10,000 cases; plain text looks the same to a reader.
    """

    def __call__(self, x: float, pos: int | None = None) -> str:
        return superscript_exponent(super().__call__(x, pos))


_SUPERSCRIPTS = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")
_E_NOTATION = re.compile(r"(\d+(?:\.\d+)?)e([+\-−]?)0*(\d+)")


def superscript_exponent(label: str) -> str:
    """'1e−09' as '10⁻⁹', '2e+05' as '2×10⁵'; any other label as it is."""
    match = _E_NOTATION.fullmatch(label)
    if match is None:
        return label
    mantissa, sign, exponent = match.groups()
    power = "10" + ("⁻" if sign in ("-", "−") else "") + exponent.translate(_SUPERSCRIPTS)
    return power if mantissa == "1" else f"{mantissa}×{power}"


def _png(figure: plt.Figure, tight_layout: bool = False) -> str:
    """The figure as an embedded PNG; its log axes labelled in plain text, laid out tight if asked."""
    for axes in figure.axes:
        for axis in (axes.xaxis, axes.yaxis):
            if axis.get_scale() == "log":
                axis.set_major_formatter(PlainLogLabels())
                axis.set_minor_formatter(PlainLogLabels(labelOnlyBase=False))
    buffer = io.BytesIO()
    if tight_layout:  # laid out to fit: cropping it again would cost one more drawing of it
        figure.tight_layout()
        figure.savefig(buffer, format="png", dpi=90)
    else:
        figure.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    plt.close(figure)
    return f'<img alt="plot" src="data:image/png;base64,{base64.b64encode(buffer.getvalue()).decode()}">'


# -- rendering plots side by side ----------------------------------------------------------------


@dataclass
class _Plot:
    """A plot of the report not drawn yet: the function that returns its <img> and its arguments.
    The report's plots are independent, so they can be drawn in parallel."""

    render: Callable[..., str]
    args: tuple[Any, ...]


# The plots being drawn, for the forked workers to read by index: a fork hands them the data
# without pickling a study's results once per plot.
_pending: list[_Plot] = []


def _draw_pending(index: int) -> str:
    plot = _pending[index]
    return plot.render(*plot.args)


def _can_fork() -> bool:
    """Forking copies only the calling thread: safe here only while no other thread runs (and
    only Linux is known to be fine with a forked matplotlib)."""
    return sys.platform.startswith("linux") and threading.active_count() == 1


def _warm_up() -> None:
    """Load the fonts and the renderer's caches by drawing a small figure with text."""
    figure = plt.figure(figsize=(1, 1))
    figure.text(0.5, 0.5, "0.1 [deg]")
    figure.canvas.draw()
    plt.close(figure)


def draw_plots(plots: list[_Plot], jobs: int | None = None) -> list[str]:
    """Each plot's <img>, in order; on up to `jobs` forked processes (default: one per core)."""
    global _pending
    jobs = min(jobs or os.cpu_count() or 1, len(plots))
    if jobs < 2 or not _can_fork():
        return [plot.render(*plot.args) for plot in plots]
    _warm_up()  # once here rather than in every worker
    _pending = plots
    try:
        context = multiprocessing.get_context("fork")
        parent = (os.getpid(),)  # killed or interrupted, the report's workers end with it
        with ProcessPoolExecutor(jobs, mp_context=context, initializer=die_with_parent, initargs=parent) as pool:
            return list(pool.map(_draw_pending, range(len(plots))))
    finally:
        _pending = []


def _table(frame: pd.DataFrame, index: bool = True) -> str:
    """An HTML table that scrolls sideways inside the page rather than widen it."""
    frame = frame.rename_axis(index=None, columns=None)  # no extra header row for the index's name
    table = frame.to_html(index=index, float_format=lambda v: f"{v:.6g}", border=0, na_rep="")
    return f"<div class='wide'>{table}</div>"


def group_summary(results: pd.DataFrame, by: str) -> pd.DataFrame:
    """Per value of `by`: cases, feasible share, median/max end error and max motor speeds (feasible cases)."""
    feasible = results[results["status"] == "ok"]
    grouped = results.groupby(by)
    summary = pd.DataFrame(
        {
            "cases": grouped.size(),
            "feasible_share": grouped["status"].apply(lambda s: float((s == "ok").mean())),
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


def swept_axes(results: pd.DataFrame) -> list[str]:
    """The axes of the study with more than one value."""
    return [axis for axis in AXES if axis in results and pd.to_numeric(results[axis], errors="coerce").nunique() > 1]


def _against_plot(results: pd.DataFrame, axis: str) -> str:
    """Every outcome against one swept axis, a line per method (per control mode where there are motors)."""
    excursion = pd.to_numeric(results["s_rad"], errors="coerce").abs()
    # results written before the wheel's travel was recorded: the excursion is what there is
    travel = pd.to_numeric(results.get("wheel_travel_rad", excursion), errors="coerce").fillna(excursion)
    frame = results.assign(feasible=(results["status"] == "ok").astype(float), s_rad=excursion, wheel_travel_rad=travel)
    frame[axis] = pd.to_numeric(frame[axis], errors="coerce")
    series = ["method", "control"] if frame["control"].astype(str).str.len().gt(0).any() else ["method"]
    figure, panels = plt.subplots(2, 3, figsize=(12, 6.4))
    shown_against = AGAINST_MOTORS if axis in MOTOR_AXES else (AGAINST_JOINTS if axis == "joints" else AGAINST)
    if axis == "joints" and pd.to_numeric(frame["rest_error_deg"], errors="coerce").notna().any():
        shown_against = [
            *shown_against[:-1],
            ("rest_error_deg", "median error at rest on the motors [deg]", "median", True),
        ]
    for panel, (column, label, how, log) in zip(panels.flat, shown_against, strict=True):
        plotted = []  # the scale follows what is drawn, not the infeasible cases' values
        for number, (key, group) in enumerate(frame.groupby(series)):
            values = group if column == "feasible" else group[group["status"] == "ok"]
            line = pd.to_numeric(values[column], errors="coerce").groupby(values[axis]).agg(how).dropna()
            plotted.append(line)
            name = key if isinstance(key, str) else ", ".join(str(k) for k in key)
            panel.plot(
                line.index,
                line.to_numpy(),
                marker="osD^v<>"[number % 7],
                ls=("-", "--", ":", "-.")[number % 4],
                label=name,
            )
        panel.set_xlabel(AXES[axis])
        panel.set_ylabel(label, fontsize=9)
        shown = pd.concat(plotted) if plotted else pd.Series(dtype=float)
        shown = shown[shown > 0]
        if log and len(shown) and shown.max() > 20 * shown.min():  # log only where values span decades
            panel.set_yscale("log")
        else:
            panel.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
            if len(shown) and column != "feasible":
                panel.set_ylim(bottom=0)  # a constant looks constant, not like a jump of 1e-7
        if column == "feasible":
            panel.set_ylim(-0.05, 1.05)
    panels.flat[0].legend(fontsize=8)
    what = (
        "co-simulated with the motor loops"
        if axis in MOTOR_AXES
        else "the share over all cases, the rest over the feasible ones"
    )
    figure.suptitle(f"against {AXES[axis]} ({what})", fontsize=10)
    return _png(figure, tight_layout=True)


def feasibility_map(results: pd.DataFrame) -> pd.DataFrame:
    """Feasible share of the cases at each (k, T)."""
    return results.assign(feasible_case=(results["status"] == "ok").astype(float)).pivot_table(
        index="k", columns="T_s", values="feasible_case", aggfunc="mean"
    )


def _feasibility_plot(grid: pd.DataFrame) -> str:
    figure, axes = plt.subplots(figsize=(6.5, 4.5))
    image = axes.imshow(grid.to_numpy(), origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis")
    # At most about a dozen labels per axis: thirty rotated ones run into each other.
    every_x, every_y = max(1, len(grid.columns) // 12), max(1, len(grid.index) // 12)
    axes.set_xticks(range(0, len(grid.columns), every_x), [f"{v:g}" for v in grid.columns[::every_x]], rotation=45)
    axes.set_yticks(range(0, len(grid.index), every_y), [f"{v:g}" for v in grid.index[::every_y]])
    axes.set_xlabel("horizon T [s]")
    axes.set_ylabel("friction ratio k")
    axes.set_title("feasible share")
    figure.colorbar(image, ax=axes)
    return _png(figure)


def _distribution_plots(results: pd.DataFrame) -> str:
    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 3.8))
    errors = results.loc[results["status"] == "ok", "max_abs_error_deg"].astype(float)
    if len(errors):
        left.hist(np.log10(np.maximum(errors, 1e-16)), bins=30, color="#4477aa")
    left.set_xlabel("log10 largest final joint error [deg] (feasible cases)")
    left.set_ylabel("cases")
    for axis in (left, right):
        axis.yaxis.set_major_locator(plt.MaxNLocator(integer=True))  # cases are whole
        axis.xaxis.set_major_locator(plt.MaxNLocator(8))  # tick labels that do not collide
    margins = results["domain_margin"].dropna().astype(float)
    if len(margins):
        right.hist(np.clip(margins, -1.0, 1.0), bins=30, color="#aa7744")
    right.axvline(0.0, color="k", lw=1)
    right.set_xlabel("domain margin (clipped to [-1, 1]; < 0 leaves Eq. 10's domain)")
    right.set_ylabel("cases")
    return _png(figure)


def _trajectory_plot(row: pd.Series, trajectory: pd.DataFrame) -> str:
    """The paper's Figs. 5/6: (a) the chained variables, (b) the joints (plant solid, plan dashed)."""
    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 3.8))
    trajectory = trajectory.dropna(subset=["z2"])  # rows of a co-simulation carry no plan values
    time = trajectory["time_s"]
    joints = joints_of(trajectory.columns, "_deg")
    for c in range(2, joints + 2):
        # The last chained coordinate is an angle (z5 = th4 for four joints), stored in degrees
        # like every angle; the paper plots it in rad beside the dimensionless others.
        values = trajectory[f"z{c}"] if f"z{c}" in trajectory else np.radians(trajectory[f"z{c}_deg"])
        left.plot(time, values, label=f"z{c}")
    left.set_xlabel("t [s]")
    left.set_ylabel(f"z (z{joints + 1} = θ{joints} in rad; the others dimensionless)")
    left.set_title(f"a) chained variables z2..z{joints + 1}")
    left.legend(fontsize=8)
    markers = "os^Dv<>p"  # curves that lie on one another (equal joints) stay apart by their markers
    every = max(1, len(time) // 12)
    for j in range(1, joints + 1):
        (line,) = right.plot(
            time,
            trajectory[f"theta{j}_deg"],
            label=f"θ{j}",
            marker=markers[j - 1],
            markevery=(j * every // joints, every),
            markersize=5,
            lw=1.6,
        )
        right.plot(time, trajectory[f"theta{j}_plan_deg"], ls="--", color=line.get_color(), lw=1)
    plant = trajectory[[f"theta{j}_deg" for j in range(1, joints + 1)]].to_numpy()
    plan = trajectory[[f"theta{j}_plan_deg" for j in range(1, joints + 1)]].to_numpy()
    title = "b) joints (plant solid, plan dashed)"
    if np.nanmax(np.abs(plan)) > 2 * max(360.0, np.nanmax(np.abs(plant))):
        # an infeasible plan's path can run off to 1e5 deg: keep the plant readable
        low, high = np.nanmin(plant), np.nanmax(plant)
        right.set_ylim(low - 0.1 * (high - low + 10), high + 0.1 * (high - low + 10))
        title += "; the planned path runs off the scale"
    right.set_xlabel("t [s]")
    right.set_ylabel("joint angle [deg]")
    right.set_title(title, fontsize=10)
    right.legend(fontsize=8)
    figure.suptitle(
        f"case {row['case_index']} ({row['case_id']}): {row['method']}, k = {row['k']:g}, "
        f"T = {row['T_s']:g} s, {row['status']}",
        fontsize=10,
    )
    return _png(figure)


def _motor_section(results: pd.DataFrame, outdir: Path, kept: pd.DataFrame) -> list[str]:
    """Errors per control mode (distribution, against bandwidth), loop analysis, Bode plots, the
    kept cases' speeds and tracking error."""
    from nhstudy.motors import analyse_loop
    from nhstudy.study import load_study

    motors = results[pd.to_numeric(results["rest_error_deg"], errors="coerce").notna()].copy()
    for column in ("rest_error_deg", "error_at_T_deg", "max_voltage_V"):
        motors[column] = pd.to_numeric(motors[column], errors="coerce")
    motors["control"] = motors["control"].astype(str)
    controls = [c for c in ("open", "replan", "track") if c in set(motors["control"])]
    parts = [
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
    errors = {
        c: np.log10(motors.loc[motors["control"] == c, "rest_error_deg"].astype(float).clip(lower=1e-12))
        for c in controls
    }
    figure, axes = plt.subplots(1, len(controls), figsize=(3.6 * len(controls), 3.2), sharey=True, squeeze=False)
    low = min(e.min() for e in errors.values())
    high = max(e.max() for e in errors.values())
    bins = np.linspace(np.floor(low), np.ceil(high) if np.ceil(high) > np.floor(low) else np.floor(low) + 1, 25)
    for axis, control in zip(axes[0], controls, strict=True):
        axis.hist(errors[control], bins=bins, color="tab:blue" if control == "track" else "tab:gray")
        axis.set_title(control)
        axis.set_xlabel("log10 error at rest [deg]")
        axis.yaxis.set_major_locator(plt.MaxNLocator(integer=True))
    axes[0][0].set_ylabel("cases")
    figure.suptitle("end error at rest, by control mode", fontsize=10)
    parts.append(_png(figure, tight_layout=True))
    bandwidths = pd.to_numeric(motors["bandwidth_rad_s"], errors="coerce")
    if bandwidths.nunique() > 1:
        figure, plot = plt.subplots(figsize=(6.5, 4.2))
        for control, marker in zip(controls, "osD", strict=False):
            rows = motors[motors["control"] == control]
            median = rows.groupby(bandwidths[rows.index])["rest_error_deg"].median()
            plot.loglog(median.index, median.to_numpy(dtype=float), marker=marker, label=f"{control}, at rest")
            if control != "track":  # tracking is still on its final ramp at T: only its error at rest counts
                at_t = rows.groupby(bandwidths[rows.index])["error_at_T_deg"].median()
                plot.loglog(at_t.index, at_t.to_numpy(dtype=float), marker=marker, ls=":", label=f"{control}, at T")
        plot.set_xlabel("motor loop bandwidth [rad/s]")
        plot.set_ylabel("median largest joint error [deg]")
        plot.set_title("end error against bandwidth")
        plot.legend(fontsize=8)
        parts.append(_png(figure))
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
        figure, (magnitude, phase) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for setup in setups:
            for name, parameters in (("motor 1", setup.motor1), ("motor 2", setup.motor2)):
                analysis = analyse_loop(parameters)
                label = f"{name}, {setup.bandwidth:g} rad/s" if setup.bandwidth else name
                magnitude.semilogx(analysis.omega, analysis.magnitude_db, label=label)
                phase.semilogx(analysis.omega, analysis.phase_deg)
        magnitude.axhline(0, color="k", lw=0.5)
        magnitude.set_ylabel("open loop |L| [dB]")
        magnitude.legend(fontsize=7, ncol=2)
        phase.set_ylabel("phase [deg]")
        phase.set_xlabel("omega [rad/s]")
        figure.suptitle("Bode plots of the velocity loops (controller x motor)", fontsize=10)
        parts.append(_png(figure))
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
        figure, axes = plt.subplots(1, 3 if tracked else 2, figsize=(15 if tracked else 11, 3.4))
        for axis, motor in zip(axes, ("u1", "u2"), strict=False):
            axis.plot(cosim["time_s"], cosim[f"{motor}_reference_rad_s"], label="reference")
            axis.plot(cosim["time_s"], cosim[f"{motor}_actual_rad_s"], ls="--", label="actual")
            axis.set_xlabel("t [s]")
            axis.set_ylabel(f"{motor} [rad/s]")
            axis.legend(fontsize=8)
        if tracked:
            axes[2].semilogy(cosim["time_s"], cosim["tracking_error"].clip(lower=1e-16))
            axes[2].set_xlabel("t [s]")
            axes[2].set_ylabel("path error max |z - z_ref| (z2..z(n+1))")
            axes[2].set_title("tracking error along the path", fontsize=9)
        swept = str(row["bandwidth_rad_s"]) not in ("", "nan")
        bandwidth = f"{float(row['bandwidth_rad_s']):g} rad/s bandwidth" if swept else "fixed gains"
        figure.suptitle(f"case {row['case_index']} ({row['control']}): motor speeds at {bandwidth}", fontsize=10)
        parts.append(_png(figure, tight_layout=True))
    return parts


def build_report(results: pd.DataFrame, study_text: str, name: str, outdir: Path, jobs: int | None = None) -> str:
    """The report as one HTML string; trajectories are read from outdir where results name them.
    The plots against the axes, of the errors and of the kept trajectories are drawn on up to
    `jobs` processes (default: one per core)."""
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
        parts += [f"<h2>Against {html.escape(AXES[axis])}</h2>", _Plot(_against_plot, (results, axis))]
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
        parts += ["<h2>Feasibility map over k × T</h2>", _Plot(_feasibility_plot, (grid,))]
    parts += ["<h2>Error distributions</h2>", _Plot(_distribution_plots, (results,))]
    kept = results[results["trajectory"] != ""]
    parts.append("<h2>Trajectories</h2>")
    if kept.empty:
        parts.append("<p class='note'>No case of this study keeps its trajectory (output.keep_trajectories).</p>")
    for _, row in kept.head(MAX_TRAJECTORY_PLOTS).iterrows():
        path = outdir / row["trajectory"]
        if path.is_file():
            parts.append(_Plot(_trajectory_plot, (row, pd.read_csv(path))))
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
    drawn = iter(draw_plots([part for part in parts if isinstance(part, _Plot)], jobs))
    return "\n".join(next(drawn) if isinstance(part, _Plot) else part for part in parts)


def _speeds_plot(trajectory: pd.DataFrame) -> str:
    """The plan's motor speeds over time (what motors would have to turn)."""
    figure, axes = plt.subplots(figsize=(11, 3.2))
    for name, style in (("u1_command_rad_s", "-"), ("u2_command_rad_s", "--")):
        axes.plot(trajectory["time_s"], trajectory[name], ls=style, label=name.removesuffix("_rad_s"))
    axes.set_xlabel("t [s]")
    axes.set_ylabel("motor speed [rad/s]")
    axes.set_title("c) the plan's motor speeds u1 (friction wheel), u2 (joint 1)", fontsize=10)
    axes.legend(fontsize=8)
    return _png(figure)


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
    parts = [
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
        _trajectory_plot(row, trajectory),
        "<h2>Motor speeds</h2>",
        _speeds_plot(trajectory),
        "</body></html>",
    ]
    return "\n".join(parts)


def write_report(outdir: Path | str, on_message: Callable[[str], None] | None = None, jobs: int | None = None) -> Path:
    """Build OUTDIR/report.html from OUTDIR/results.csv (no case is rerun). on_message hears one
    line if damaged or duplicate rows were left out; the plots are drawn on up to `jobs`
    processes (default: one per core)."""
    outdir = Path(outdir)
    results = load_results(outdir, on_dropped=on_message)
    manifest = read_manifest(outdir / MANIFEST) if (outdir / MANIFEST).is_file() else {}
    study_text = (outdir / "study.toml").read_text(errors="replace") if (outdir / "study.toml").is_file() else ""
    if results.empty:
        raise UsageError(f"{outdir}: results.csv has no cases yet")
    path = outdir / "report.html"
    try:
        path.write_text(build_report(results, study_text, manifest.get("study", outdir.name), outdir, jobs))
    except OSError as error:
        raise UsageError(f"{path}: cannot write the report ({error.strerror})") from None
    return path
