"""The `nhstudy` command line: a thin layer over the importable API. Angles here are degrees."""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from nhstudy.case import (
    JOINTS,
    MAX_CASES,
    MAX_JOINTS,
    MAX_SAMPLES,
    MAX_VERIFY_STEPS,
    METHODS,
    MIN_JOINTS,
    Case,
    too_long_to_verify,
)
from nhstudy.errors import FMUError, UsageError, counted
from nhstudy.fmu import export_fmu, fmu_path, model_description
from nhstudy.parameters import BY_OPTION, in_users_words
from nhstudy.units import trajectory_in_degrees

# Every character str.splitlines breaks a line at: a message shows it escaped (an argument of
# "\r" once made click's "unexpected extra argument" message two lines).
_LINE_BREAKS = {
    chr(c): f"\\x{c:02x}" if c < 256 else f"\\u{c:04x}" for c in range(0x2030) if len(f"a{chr(c)}a".splitlines()) > 1
}


def _one_line(message: str) -> str:
    """The message with its line breaks escaped."""
    return "".join(_LINE_BREAKS.get(character, character) for character in message)


class OneLineErrors(click.Group):
    """Every error, click's own included, is one line on stderr and exit code 2: no traceback."""

    def main(self, args: Any = None, prog_name: str | None = None, **extra: Any) -> Any:  # type: ignore[override]
        try:
            result = super().main(args, prog_name, standalone_mode=False, **extra)
        except click.exceptions.Exit as done:
            sys.exit(done.exit_code)
        except click.ClickException as error:
            message = error.format_message()
            if isinstance(error, click.UsageError) and error.ctx is not None:
                help_hint = f"'{error.ctx.command_path} --help'"
                if message.endswith("?"):  # click's "Did you mean ...?"
                    message = f"{message} (see {help_hint})"
                else:
                    message = f"{message.rstrip('.')}; see {help_hint}"
            click.echo(_one_line(f"Error: {message}"), err=True)
            sys.exit(error.exit_code)
        except (UsageError, FMUError) as error:
            click.echo(_one_line(f"Error: {error}"), err=True)
            sys.exit(2)
        except ValueError as error:
            if "null byte" not in str(error):
                raise
            click.echo("Error: a file name holds a NUL byte (expected a path)", err=True)  # the OS refuses those
            sys.exit(2)
        except BrokenPipeError:  # `nhstudy fmu info | head`: the reader has what it wanted
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (for the interpreter's final flush)
            sys.exit(0)
        except OSError as error:  # a file or folder the command was told to use (full, missing, not writable)
            where = f"{error.filename}: " if error.filename else ""
            click.echo(f"Error: {where}{error.strerror or error}", err=True)
            sys.exit(2)
        except click.Abort:
            click.echo("Aborted!", err=True)
            sys.exit(1)
        sys.exit(result if isinstance(result, int) else 0)


def parse_angles(ctx: click.Context, param: click.Parameter, value: str | None) -> tuple[float, ...] | None:
    """'5,5,5,5' -> the joint angles in degrees, one per joint (2 to 8 of them: their number is the
    manipulator's n); joints 1..n-1 must lie in (0, 180) deg (Eq. 10's branch)."""
    if value is None:
        return None
    try:
        angles = tuple(float(part) for part in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r} is not comma-separated numbers (degrees, one per joint)") from None
    if not MIN_JOINTS <= len(angles) <= MAX_JOINTS:
        raise click.BadParameter(
            f"{value!r} has {counted(len(angles), 'angle')} "
            f"(expected {MIN_JOINTS} to {MAX_JOINTS}, one per joint, in degrees)"
        )
    for joint, angle in enumerate(angles[:-1], start=1):
        if not 0.0 < angle < 180.0:
            raise click.BadParameter(
                f"joint {joint} = {angle:g} deg is outside (0, 180) deg, where the chained transform is invertible"
            )
    if not math.isfinite(angles[-1]):
        raise click.BadParameter(f"joint {len(angles)} = {angles[-1]} deg is not finite")
    return angles


def parse_numbers(ctx: click.Context, param: click.Parameter, value: str | None) -> tuple[float, ...] | None:
    """'0.1,0.1,0.1,0.1' -> numbers; how many the plan needs (one per joint) is checked with --start."""
    if value is None:
        return None
    try:
        numbers = tuple(float(part) for part in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r} is not comma-separated numbers (one per joint)") from None
    if not all(math.isfinite(number) for number in numbers):
        raise click.BadParameter(f"{value!r} has a number that is not finite")
    return numbers


def parse_ratios(ctx: click.Context, param: click.Parameter, value: str) -> tuple[float, ...]:
    """'0.5844' -> one friction ratio for every disc; '0.5,0.6,0.55' -> one per disc (n - 1 of them,
    checked with --start), each in the table's range for k."""
    parameter = BY_OPTION["--k"]
    try:
        ratios = tuple(float(part) for part in str(value).split(","))
    except ValueError:
        raise click.BadParameter(
            f"{value!r} is not a number or comma-separated numbers (one ratio for every disc, or one per disc)"
        ) from None
    for ratio in ratios:
        refusal = parameter.refusal(ratio)
        if refusal:
            raise click.BadParameter(f"{ratio:g} (expected {refusal})")
    return ratios


def table_option(option: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """A `plan` option from the parameter table: its default, help and range (in display units),
    refused in one line naming the option, as the FMU would refuse the value."""
    parameter = BY_OPTION[option]

    def check(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        refusal = parameter.refusal(value)
        if refusal:
            shown = str(value) if isinstance(value, int) else f"{value:g}"  # an integer as typed, not 1e+12
            raise click.BadParameter(f"{shown} (expected {refusal})")
        return value

    return click.option(
        option,
        option.lstrip("-").replace("-", "_"),
        type=int if parameter.integer else float,
        default=parameter.default_display,
        show_default=True,
        callback=check,
        help=f"{parameter.help} Expected: {parameter.expectation()}.",
    )


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="nhstudy")
def main() -> None:
    """Plan and study the two-motor nonholonomic manipulator (2 to 8 joints) through its FMU.

    Angles on this command line are in degrees, as in the paper; the FMU itself works in SI
    units (rad, rad/s, s).
    """


@main.command()
@click.option(
    "--start",
    required=True,
    callback=parse_angles,
    metavar="DEG,...",
    help="Start joint angles th1..thn in degrees, th1..th(n-1) in (0, 180); their number (2 to 8) is the "
    "manipulator's joint count n (the paper's has 4).",
)
@click.option(
    "--goal",
    required=True,
    callback=parse_angles,
    metavar="DEG,...",
    help="Goal joint angles th1..thn in degrees, th1..th(n-1) in (0, 180); as many as --start.",
)
@click.option(
    "--k",
    "k",
    default=f"{BY_OPTION['--k'].default_display:g}",
    show_default=True,
    callback=parse_ratios,
    metavar="K[,...]",
    help="Friction ratio r/R of every disc, or one per disc (n - 1 numbers: disc i turns joint i + 1). "
    f"Expected: {BY_OPTION['--k'].expectation()}.",
)
@table_option("--T")
@click.option(
    "--method",
    type=click.Choice(METHODS),
    default="robust",
    show_default=True,
    help="robust: family, exact, scp, then via a configuration (plans every reachable goal; "
    "from five joints on, a homing route right after exact); "
    "newton: the paper's iteration from --b0 (studies/paper.toml uses it); exact: every real "
    "root of the closed form; family: v2 one degree higher, b1 searched; scp: convex steps with phi as the "
    "independent variable; gentle: the family member with the slowest motors; homing: pure "
    "motions of one motor at a time through the home configuration (any number of joints).",
)
@click.option(
    "--b0",
    callback=parse_numbers,
    default=None,
    metavar="B1,...,Bn",
    help="Newton starting guess b(0), one number per joint  [default: 0.1 each]",
)
@table_option("--tolerance")
@table_option("--clearance")
@table_option("--end-error-limit")
@table_option("--max-iterations")
@click.option(
    "--interval", type=float, default=0.1, show_default=True, help="Output (communication) interval in seconds."
)
@click.option(
    "--csv",
    "csv_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the trajectory here (angles in degrees, speeds in rad/s, each column named with its unit).",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the table.")
@click.option(
    "--report",
    "report_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write a one-plan HTML report here: the outcome, the paper's Figs. 5 and 6 for this plan, "
    "its motor speeds and margins.",
)
def plan(
    start: tuple[float, ...],
    goal: tuple[float, ...],
    k: tuple[float, ...],
    T: float,
    method: str,
    b0: tuple[float, ...] | None,
    tolerance: float,
    clearance: float,
    end_error_limit: float,
    max_iterations: int,
    interval: float,
    csv_path: Path | None,
    as_json: bool,
    report_path: Path | None,
) -> None:
    """Plan a motion from --start to --goal and check it on the plant.

    The plan is verified by integrating the plant (the paper's Eq. 2) under its commands. Exit
    code 0 for a feasible plan, 1 for one that is not (with its reason, and the method that
    would plan it where there is one), 2 for bad input.
    """
    from nhstudy.runner import plan_case

    for option, target in (("--csv", csv_path), ("--report", report_path)):
        if target is not None and not target.parent.is_dir():
            raise UsageError(
                f"{option} {target}: the folder {target.parent} does not exist (expected a file in an existing folder)"
            )
    if too_long_to_verify(T, Case.integrator_max_step):
        longest = MAX_VERIFY_STEPS * Case.integrator_max_step
        raise UsageError(
            f"--T {T:g}: expected a horizon of at most {longest:g} s (the plan's verification takes at most "
            f"{MAX_VERIFY_STEPS:,.0f} steps of {Case.integrator_max_step:g} s)"
        )
    if not (interval > 0 and math.isfinite(interval) and T / interval <= MAX_SAMPLES):
        raise UsageError(
            f"--interval {interval:g}: expected a step > 0 s with at most {MAX_SAMPLES:,} samples "
            f"over T = {T:g} s (>= {T / MAX_SAMPLES:.3g} s)"
        )
    if len(goal) != len(start):
        raise UsageError(f"--goal has {len(goal)} angles but --start has {len(start)} (expected one per joint in both)")
    if b0 is not None and len(b0) != len(start):
        raise UsageError(f"--b0 has {len(b0)} numbers (expected {len(start)}, one per joint)")
    if len(k) not in (1, len(start) - 1):
        per_disc = (
            f", or {len(start) - 1}, one per disc of {len(start)} joints"
            if len(start) > 2
            else ": two joints have one disc"
        )
        raise UsageError(f"--k has {len(k)} ratios (expected 1 for every disc{per_disc})")
    case = Case.from_degrees(
        start,
        goal,
        k=k[0] if len(k) == 1 else BY_OPTION["--k"].default,
        disc_ratios=k if len(k) > 1 else (),
        T=T,
        method=method,
        b_initial=b0 or (),
        tolerance=tolerance,
        max_iterations=max_iterations,
        joint_clearance=math.radians(clearance),
        end_error_limit=math.radians(end_error_limit),
    )
    result = plan_case(case, output_interval=interval)
    if csv_path is not None:
        trajectory_in_degrees(result.trajectory).to_csv(csv_path, index=False)
    summary = result.summary()
    verdict, status = "", None
    if not summary["feasible"]:
        reason = next((m for m in result.messages if m.startswith("Warning")), "Warning: the plan is not feasible")
        reason = in_users_words(reason.removeprefix("Warning: "), "cli")
        if reason.startswith("not planned"):  # a start or goal inside the clearance: no method can plan it
            status = "not planned: a start or goal angle lies within the clearance"
            verdict = f"not feasible ({reason}); no method plans it (try a smaller --clearance)"
        else:
            verdict = f"not feasible ({reason}){_alternative(case)}"
    if report_path is not None:
        from nhstudy.report import build_plan_report

        report_path.write_text(
            build_plan_report(summary, trajectory_in_degrees(result.trajectory), format_plan(summary, status), verdict)
        )
    if as_json:
        click.echo(json.dumps(summary))
        if not summary["feasible"]:
            sys.exit(1)
        return
    click.echo(format_plan(summary, status))
    if csv_path is not None:
        click.echo(f"trajectory: {csv_path}")
    if report_path is not None:
        click.echo(f"report: {report_path}")
    if not summary["feasible"]:
        click.echo(verdict, err=True)
        sys.exit(1)


def _alternative(case: Case) -> str:
    """Where the method asked for fails, whether another one plans the case: robust, else exact."""
    import dataclasses

    from nhstudy.runner import plan_case

    for method in ("robust", "exact"):
        if method == case.method:
            continue
        if plan_case(dataclasses.replace(case, method=method), output_interval=case.T).plan.feasible:
            return f"; --method {method} plans it"
    return "; no other method plans it at these settings (try a longer --T or a smaller --clearance)"


# What the FMU's plan_iterations counts, by method (variables.toml's description says it too).
_ITERATIONS = {"newton": "Newton steps", "exact": "a closed form: none", "homing": "a search over its choices: none"}


def format_plan(summary: dict[str, Any], status: str | None = None) -> str:
    """The human-readable table `nhstudy plan` prints; ``status`` says why there is no plan where the
    summary cannot (it is the planner's: converged or not)."""
    verdict = status or (
        "feasible" if summary["feasible"] else ("converged, infeasible" if summary["converged"] else "did not converge")
    )
    b = "  ".join(f"{value:.7g}" for value in summary["b"])
    lines = [
        f"method      {summary['method']} ({verdict})",
        f"iterations  {summary['iterations']} ({_ITERATIONS.get(summary['method'], 'candidates and steps tried')})"
        + (f"   real roots {summary['root_count']}" if summary["method"] == "exact" else ""),
        f"residual    {summary['residual']:.3g}   domain margin {summary['domain_margin']:.4g}   "
        + (
            f"plant end error {summary['plan_end_error_rad']:.3g} rad"
            if summary["feasible"] or summary["plan_end_error_rad"]
            else f"not run on the plant ({'not planned' if status else 'the path leaves the domain'})"
        ),
        (
            f"route       {summary['segments']} pure motions through home, the wheel turns "
            f"{summary['wheel_travel_rad']:.5g} rad (net s = {summary['s_rad']:.5f} rad)"
            if summary["homing"]
            else f"b           {b}   (s = b1*T = {summary['s_rad']:.5f})"
            if summary["segments"] == 1
            else f"route       {summary['segments']} segments, phi travels s = {summary['s_rad']:.5f} rad; first b {b}"
        ),
        f"max |u|     u1 {summary['max_abs_u_rad_s'][0]:.5g} rad/s   u2 {summary['max_abs_u_rad_s'][1]:.5g} rad/s",
        *(
            []
            if summary["k"] is not None
            else ["discs       " + "   ".join(f"k{i + 1} {r:g}" for i, r in enumerate(summary["disc_ratios"]))]
        ),
        "",
        "joint   start [deg]   goal [deg]   final [deg]   error [deg]",
    ]
    for j in range(len(summary["theta_start_deg"])):
        lines.append(
            f"{j + 1:>5}   {summary['theta_start_deg'][j]:>11.6g}   {summary['theta_goal_deg'][j]:>10.6g}"
            f"   {summary['theta_final_deg'][j]:>11.8f}   {summary['error_deg'][j]:>11.3e}"
        )
    return "\n".join(lines)


def at_least_one(what: str) -> Callable[[click.Context, click.Parameter, int | None], int | None]:
    """A callback refusing a count below one in the CLI's words: the value and what was expected
    (click's IntRange says 'not in the range x>=1')."""

    def check(ctx: click.Context, param: click.Parameter, value: int | None) -> int | None:
        if value is not None and value < 1:
            raise click.BadParameter(f"{value} (expected a whole number of {what}, at least 1)")
        return value

    return check


@main.command()
@click.argument("study_file", metavar="STUDY", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--outdir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Output directory (default: out/<study file name>).",
)
@click.option(
    "-j",
    "--jobs",
    type=int,
    callback=at_least_one("worker processes"),
    default=None,
    help="Worker processes, each with its own FMU instance (default: one per core).",
)
@click.option("--resume", is_flag=True, help="Finish an interrupted run in OUTDIR without repeating a case.")
@click.option("--overwrite", is_flag=True, help="Clear an earlier run in OUTDIR and run the study again.")
@click.option("--quiet", is_flag=True, help="No progress bar (it is also off when stderr is not a terminal).")
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Run the cases on an existing Dask distributed cluster, e.g. tcp://10.0.0.5:8786.",
)
@click.option(
    "--max-cases",
    type=int,
    callback=at_least_one("cases"),
    default=MAX_CASES,
    show_default=True,
    help="Refuse studies with more cases than this (counted from the axes before any is built).",
)
def run(
    study_file: Path,
    outdir: Path | None,
    jobs: int | None,
    resume: bool,
    overwrite: bool,
    quiet: bool,
    scheduler: str | None,
    max_cases: int,
) -> None:
    """Run a study: every case through the FMU, in parallel.

    STUDY is a study file, or the name of a shipped study ('nhstudy studies' lists them). Writes
    OUTDIR/results.csv, trajectories/ and report.html. Angles in study files are degrees.
    """
    from nhstudy.study import load_study
    from nhstudy.sweep import Interrupted, RunComplete, run_study

    if resume and overwrite:
        raise UsageError("--resume and --overwrite exclude each other (expected one of them)")
    from nhstudy.catalog import resolve

    given = str(study_file)  # what the user typed: the messages repeat it, not the installed path
    study_file = resolve(study_file)  # a file, or the name of a shipped study ('nhstudy studies')
    study = load_study(study_file, max_cases=max_cases, shown_as=given)
    outdir = outdir or Path("out") / study_file.stem
    show = not quiet and sys.stderr.isatty()
    done = _Count()
    stop, received = threading.Event(), list[int]()

    def interrupt(number: int, _frame: Any) -> None:
        """SIGINT and SIGTERM alike: the run stops after the chunk in hand; the journal keeps it."""
        received.append(number)
        stop.set()

    previous = {number: signal.signal(number, interrupt) for number in (signal.SIGINT, signal.SIGTERM)}
    # What both ways of running share; the progress bar adds its own progress callbacks.
    settings: dict[str, Any] = {
        "jobs": jobs,
        "resume": resume,
        "scheduler": scheduler,
        "overwrite": overwrite,
        "on_message": _note,
        "stop": stop,
    }
    try:
        if not show:
            summary = run_study(study, outdir, on_progress=done, on_resumed=done, **settings)
        else:
            with click.progressbar(
                length=study.case_count,
                label=study.name,
                show_eta=True,
                show_pos=True,
                item_show_func=lambda rate: rate,
                file=sys.stderr,
            ) as bar:
                rate = _Rate(bar)

                def progressed(count: int) -> None:
                    done(count)
                    rate(count)

                def resumed(count: int) -> None:
                    done(count)
                    bar.update(count)

                summary = run_study(study, outdir, on_progress=progressed, on_resumed=resumed, **settings)
    except RunComplete as complete:
        click.echo(str(complete))
        return
    except Interrupted:
        number = received[0] if received else signal.SIGINT
        name = signal.Signals(number).name
        where = outdir / "results.csv"
        newline = "\n" if show else ""  # past the progress bar
        click.echo(
            f"{newline}{name}: stopped with {done.count:,} of {study.case_count:,} cases in {where}; "
            f"'nhstudy run {given} -o {outdir} --resume' finishes the run",
            err=True,
        )
        sys.exit(128 + number)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    click.echo(summary.line())


def _note(line: str) -> None:
    click.echo(line, err=True)


class _Count:
    """How many cases the run's journal holds (resumed ones included)."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, count: int) -> None:
        self.count += count


class _Rate:
    """Advances the progress bar and shows the rate of this run (resumed cases excluded)."""

    def __init__(self, bar: Any) -> None:
        self.bar, self.count, self.started = bar, 0, time.perf_counter()

    def __call__(self, count: int) -> None:
        self.count += count
        elapsed = time.perf_counter() - self.started
        self.bar.update(count, current_item=f"{self.count / elapsed:,.0f} cases/s" if elapsed > 0 else "")


@main.command()
@click.argument("outdir", type=click.Path(file_okay=False, path_type=Path))
def report(outdir: Path) -> None:
    """Rebuild the HTML report of a run from its results.

    Reads OUTDIR/results.csv and writes OUTDIR/report.html; no case runs again.
    """
    from nhstudy.report import write_report

    click.echo(write_report(outdir, on_message=_note))


@main.group(invoke_without_command=True)
@click.pass_context
def studies(ctx: click.Context) -> None:
    """List the shipped studies, or copy one out to edit.

    'nhstudy run NAME' runs one of them by name.
    """
    from nhstudy.catalog import shipped

    if ctx.invoked_subcommand is None:
        for study in shipped():
            click.echo(f"{study.name:<14} {study.description}")


@studies.command("copy")
@click.argument("name")
@click.option(
    "--to",
    "destination",
    type=click.Path(path_type=Path),
    default=Path("."),
    show_default=True,
    help="A folder, or the .toml file to write.",
)
def studies_copy(name: str, destination: Path) -> None:
    """Write the shipped study NAME out as a file to edit; prints its path."""
    from nhstudy.catalog import copy_study

    click.echo(copy_study(name, destination))


def joints_option(help_text: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """--joints N (2 to 8, default 4): which FMU a command means."""
    return click.option(
        "--joints", type=click.IntRange(MIN_JOINTS, MAX_JOINTS), default=JOINTS, show_default=True, help=help_text
    )


@main.group()
def fmu() -> None:
    """The packaged FMUs (FMI 2.0 and 3.0, built from C).

    Each has Co-Simulation and Model Exchange.
    """


@fmu.command("build")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Directory to write the FMUs into (created if missing).",
)
@click.option(
    "--fmi",
    "versions",
    type=click.Choice(["2", "3", "all"]),
    default="all",
    show_default=True,
    help="2: nhstudy.fmu (FMI 2.0); 3: nhstudy-fmi3.fmu (FMI 3.0); each with Co-Simulation and Model Exchange.",
)
@joints_option("The manipulator's joint count n; other n than 4 are named so, e.g. nhstudy-6joints.fmu.")
def fmu_build(out_dir: Path, versions: str, joints: int) -> None:
    """Write the FMUs for use in other tools.

    Each carries its binary, its C sources and its documentation; prints their paths.
    """
    for version in (2, 3) if versions == "all" else (int(versions),):
        click.echo(export_fmu(out_dir, version, joints))


@fmu.command("info")
@joints_option("The joint count n of the FMU to describe.")
def fmu_info(joints: int) -> None:
    """Describe the packaged FMU: its identity, experiment and variables.

    Start values and ranges are shown in the CLI's units (degrees), enumerations by name.
    """
    path = fmu_path(joints=joints)
    md = model_description(path)
    interfaces = [
        name for name, present in (("Co-Simulation", md.coSimulation), ("Model Exchange", md.modelExchange)) if present
    ]
    click.echo(f"path        {path}")
    click.echo(
        f"FMI         {md.fmiVersion} {' and '.join(interfaces)}, model identifier {md.coSimulation.modelIdentifier}"
    )
    click.echo(f"GUID        {md.guid}")
    click.echo(f"generated   {md.generationTool}, {md.generationDateAndTime}; {md.copyright}, license {md.license}")
    experiment = md.defaultExperiment
    click.echo(
        f"experiment  {experiment.startTime} .. {experiment.stopTime} s, step {experiment.stepSize} s, "
        f"tolerance {experiment.tolerance}"
    )
    click.echo("")
    click.echo(f"{'name':<22} {'causality':<10} {'type':<11} {'start':>16}  {'range':<22} {'unit':<6} description")
    for variable in md.modelVariables:
        start, unit, low, high = variable.start, variable.unit or "", variable.min, variable.max
        # Angles in degrees, as the CLI takes them; other units as the FMU has them (--b0 is SI).
        if unit == "rad":
            to_cli = lambda v: f"{math.degrees(float(v)):.6g}"  # noqa: E731
        elif variable.type in ("Integer", "Int32", "Int64"):
            to_cli = lambda v: str(int(v))  # noqa: E731
        else:
            to_cli = lambda v: f"{float(v):.6g}"  # noqa: E731
        if unit == "rad":
            unit = "deg"
        if variable.type == "Enumeration" and start is not None and variable.declaredType is not None:
            names = {int(item.value): item.name for item in variable.declaredType.items}
            start = names.get(int(start), start)
            low, high = None, None
            shown_range = "|".join(names.values())
        else:
            if start is not None and variable.type in ("Real", "Float64"):
                start = to_cli(start)
            shown_range = (
                ""
                if low is None and high is None
                else f"{'' if low is None else to_cli(low)} .. {'' if high is None else to_cli(high)}"
            )
        click.echo(
            f"{variable.name:<22} {variable.causality:<10} {variable.type:<11} "
            f"{'' if start is None else str(start):>16}  {shown_range:<22} {unit:<6} {variable.description}"
        )


if __name__ == "__main__":  # pragma: no cover
    main()
