"""Run a study's cases through the FMU, in parallel, appending results as they complete.

The files of a run (the journal results.csv, the manifest, the lock) belong to nhstudy.results:
a killed run loses at most the cases in flight, and --resume runs only the rest.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from nhstudy.case import CaseResult
from nhstudy.errors import FMUError, UsageError
from nhstudy.parameters import in_users_words
from nhstudy.results import (
    COEFFICIENT_COLUMNS,
    MANIFEST,
    RESULT_COLUMNS,
    RESULTS,
    TIMING_COLUMNS,
    RunLock,
    empty_row,
    format_rows,
    load_results,
    order_blocks,
    read_manifest,
    scan_journal,
    sort_journal,
    start_journal,
    write_manifest,
)
from nhstudy.study import PlannedCase, Study, case_inputs
from nhstudy.units import trajectory_in_degrees
from nhstudy.workers import die_with_parent

MAX_JOBS_PER_CORE = 4  # local worker processes per core at most (each holds an FMU, about 150 MB)


@dataclass
class RunSummary:
    """What a run did: counts by status and where the results are."""

    study: str
    outdir: Path
    total: int
    ran: int
    resumed_from: int
    counts: dict[str, int]
    seconds: float

    def line(self) -> str:
        counts = ", ".join(
            f"{self.counts.get(s, 0)} {s.replace('_', ' ')}" for s in ("ok", "infeasible", "not_converged", "error")
        )
        resumed = f" ({self.resumed_from} from the earlier run)" if self.resumed_from else ""
        return (
            f"{self.study}: {self.total} cases{resumed}: {counts}; "
            f"results in {self.outdir / RESULTS}, report in {self.outdir / 'report.html'}"
        )


# -- one case -------------------------------------------------------------------------------------


def case_row(planned: PlannedCase, result: CaseResult | None, elapsed: float, message: str = "") -> dict[str, Any]:
    """The results.csv row of a case: its inputs, the plan's outcome, the plant's final errors."""
    row = empty_row()
    row.update(
        case_inputs(planned.index, planned.case_id, planned.case, planned.start_deg, planned.goal_deg, planned.motors)
    )
    if result is None:
        row.update({"status": "error", "message": message, "elapsed_s": elapsed})
        return row
    plan = result.plan
    status = "ok" if plan.feasible else ("infeasible" if plan.converged else "not_converged")
    errors = [math.degrees(e) for e in result.error]
    row.update(
        {
            "T_used_s": result.case.T,
            "status": status,
            "converged": plan.converged,
            "feasible": plan.feasible,
            "iterations": plan.iterations,
            "residual": plan.residual,
            **dict(zip(COEFFICIENT_COLUMNS, plan.b, strict=False)),
            "s_rad": plan.s,
            "root_count": plan.root_count,
            "domain_margin": plan.domain_margin,
            "min_sin": plan.min_sin,
            "plan_end_error_rad": plan.end_error,
            "segments": plan.segments,
            "homing": plan.homing,
            "wheel_travel_rad": plan.wheel_travel,
            "max_abs_u1_rad_s": plan.max_abs_u[0],
            "max_abs_u2_rad_s": plan.max_abs_u[1],
            "horizon_min_s": plan.horizon_min,
            "max_abs_error_deg": max(abs(e) for e in errors),
            "trajectory": f"trajectories/{planned.case_id}.csv" if planned.keep_trajectory else "",
            "elapsed_s": elapsed,
            "message": in_study_words(next((m for m in result.messages if m.startswith("Warning")), "")),
        }
    )
    for j in range(planned.case.joints):
        row[f"final{j + 1}_deg"] = math.degrees(result.theta_final[j])
        row[f"error{j + 1}_deg"] = errors[j]
    return row


def in_study_words(message: str) -> str:
    """The FMU's message with the study keys of the variables it names."""
    return in_users_words(message, "study")


_local = threading.local()  # one FMU instance per worker thread (Dask workers may run threads)


def _manipulator(joints: int) -> Any:
    """This worker's FMU instance for n joints (one per n it has met: each n is its own FMU)."""
    from nhstudy.runner import Manipulator

    if getattr(_local, "manipulators", None) is None:
        _local.manipulators = {}
    if joints not in _local.manipulators:
        _local.manipulators[joints] = Manipulator(joints=joints)
    return _local.manipulators[joints]


@dataclass
class ChunkResult:
    """A chunk's rows, already as CSV text (formatting is done by the workers, in parallel)."""

    count: int
    csv_text: str  # journal lines, with their checksums
    trajectories: dict[str, pd.DataFrame]  # relative path -> trajectory in degrees
    first_index: int = -1  # the chunk's first case (its rows are in case order)
    counts: dict[str, int] = dataclasses.field(default_factory=dict)  # rows by status


def run_chunk(chunk: list[PlannedCase], sample_interval: float) -> ChunkResult:
    """Run cases on this worker's FMU instance; a failing case becomes an error row, the rest go on."""
    outcomes = run_cases(chunk, sample_interval)
    trajectories = {row["trajectory"]: trajectory for row, trajectory in outcomes if trajectory is not None}
    counts: dict[str, int] = {}
    for row, _ in outcomes:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return ChunkResult(
        count=len(outcomes),
        csv_text=format_rows(row for row, _ in outcomes),
        trajectories=trajectories,
        first_index=chunk[0].index if chunk else -1,
        counts=counts,
    )


def run_cases(chunk: list[PlannedCase], sample_interval: float) -> list[tuple[dict[str, Any], pd.DataFrame | None]]:
    """Each case's row and, where the study keeps it, its trajectory."""
    ready = _run_summaries(chunk)
    return [_run_case(planned, sample_interval, ready.get(position)) for position, planned in enumerate(chunk)]


Ready = tuple[CaseResult | FMUError, float]  # a case's first run, done in a batch, and its seconds


def _run_summaries(chunk: list[PlannedCase]) -> dict[int, Ready]:
    """The first run of every case whose trajectory is not kept (a summary-only run over its
    horizon), by position in the chunk: each joint count's cases in one native batch. A batch
    that fails unexpectedly leaves its cases to run one by one."""
    by_joints: dict[int, list[int]] = {}
    for position, planned in enumerate(chunk):
        if not planned.keep_trajectory:
            by_joints.setdefault(planned.case.joints, []).append(position)
    ready: dict[int, Ready] = {}
    for joints, positions in by_joints.items():
        started = time.perf_counter()
        try:
            outcomes = _manipulator(joints).run_summaries([chunk[position].case for position in positions])
        except Exception:  # e.g. a case the batch refuses as a whole: each then runs, and fails, alone
            _local.manipulators = None
            continue
        # each case's share of the batch's Python work, beside its own FMI calls
        python_share = (time.perf_counter() - started - sum(seconds for _, seconds in outcomes)) / len(positions)
        for position, (outcome, seconds) in zip(positions, outcomes, strict=True):
            ready[position] = (outcome, seconds + python_share)
    return ready


def _run_case(planned: PlannedCase, sample_interval: float, ready: Ready | None) -> tuple[dict[str, Any], Any]:
    """One case's row and trajectory; `ready`: its first run, done already."""
    started = time.perf_counter()
    before = ready[1] if ready else 0.0  # seconds spent on it in the batch
    try:
        if ready is None:
            interval = sample_interval if planned.keep_trajectory else planned.case.T
            result = _manipulator(planned.case.joints).run(planned.case, output_interval=interval)
        elif isinstance(ready[0], FMUError):
            raise ready[0]
        else:
            result = ready[0]
        if planned.stretch and result.plan.feasible and result.plan.horizon_min > planned.case.T:
            # Over the speed limits at T: the same path fits them at horizon_min (speeds scale
            # as 1/T), and planning there may find one that fits outright.
            stretched = dataclasses.replace(planned.case, T=result.plan.horizon_min * (1.0 + 1e-9))
            interval = sample_interval if planned.keep_trajectory else stretched.T
            result = _manipulator(stretched.joints).run(stretched, output_interval=interval)
    except FMUError as error:
        return case_row(planned, None, before + time.perf_counter() - started, str(error)), None
    except Exception as error:  # an unexpected failure must not stop the sweep: record, renew, go on
        _local.manipulators = None
        message = f"{type(error).__name__}: {error}"
        return case_row(planned, None, before + time.perf_counter() - started, message), None
    trajectory = trajectory_in_degrees(result.trajectory) if planned.keep_trajectory else None
    row = case_row(planned, result, before + time.perf_counter() - started)
    if planned.motors is not None and result.plan.feasible:
        # the co-simulation runs the case as planned (at its stretched horizon, if any); where it
        # cannot, the case is an error that keeps its plan's columns, and the sweep goes on
        try:
            motor_trajectory = _motor_columns(dataclasses.replace(planned, case=result.case), row)
        except Exception as error:
            if not isinstance(error, FMUError):
                _local.manipulators = None
            detail = str(error) if isinstance(error, FMUError) else f"{type(error).__name__}: {error}"
            row.update({"status": "error", "message": f"motor co-simulation: {detail}"})
            motor_trajectory = None
        if trajectory is not None and motor_trajectory is not None:
            # One time base: the plan's samples fall on co-simulation steps once both are rounded
            # (0.1 and 10 x 0.01 differ in the last bit).
            trajectory = trajectory.assign(time_s=np.round(trajectory["time_s"], 9)).merge(
                motor_trajectory, on="time_s", how="outer"
            )
        row["elapsed_s"] = before + time.perf_counter() - started
    return row, trajectory


@lru_cache(maxsize=256)
def _loop_analysis(parameters: Any) -> dict[str, float]:
    from nhstudy.motors import analyse_loop

    return analyse_loop(parameters).summary()


def _motor_columns(planned: PlannedCase, row: dict[str, Any]) -> pd.DataFrame | None:
    """Co-simulate with the motor loops in the case's control mode; fill the motor columns.

    open: the plan's commands; replan: replanned from the measured configuration at the interval;
    track: the FMU's tracking controller. All three drive digital motor loops (supply limit,
    mismatch), so the modes meet the same motors.
    """
    from nhstudy.cosim import TrackingSettings, cosimulate, track

    setup = planned.motors
    assert setup is not None
    for m, parameters in ((1, setup.motor1), (2, setup.motor2)):
        analysis = _loop_analysis(parameters)
        row[f"m{m}_kp_V_s_per_rad"], row[f"m{m}_ki_V_per_rad"] = analysis["kp"], analysis["ki"]
        row[f"m{m}_gain_margin"] = analysis["gain_margin"]
        row[f"m{m}_phase_margin_deg"] = analysis["phase_margin_deg"]
        row[f"m{m}_gain_crossover_rad_s"] = analysis["gain_crossover"]
        row[f"m{m}_closed_bandwidth_rad_s"] = analysis["bandwidth"]
    motors = (setup.motor1, setup.motor2)
    manipulator = _manipulator(planned.case.joints)
    if setup.control == "track":
        result = track(
            manipulator,
            planned.case,
            motors,
            step=setup.step,
            settle=setup.settle,
            settings=TrackingSettings(encoder_counts=setup.encoder_counts),
        )
    else:
        interval = setup.replan_interval if setup.control == "replan" else None
        result = cosimulate(
            manipulator,
            planned.case,
            motors,
            step=setup.step,
            replan_interval=interval,
            settle=setup.settle,
            digital=True,
            native=True,
        )
    rms, peak = result.tracking_rms(), result.tracking_max()
    row.update(
        {
            "tracking_rms_u1_rad_s": rms[0],
            "tracking_rms_u2_rad_s": rms[1],
            "tracking_max_u1_rad_s": peak[0],
            "tracking_max_u2_rad_s": peak[1],
            "error_at_T_deg": float(np.max(np.abs(np.degrees(result.final_error)))),
            "rest_error_deg": float(np.max(np.abs(np.degrees(result.rest_error)))),
            "chained_error": float(np.max(np.abs(result.final_chained_error))),
            "extra_time_s": result.done_time - planned.case.T if math.isfinite(result.done_time) else "",
            "max_voltage_V": result.max_voltage,
            "saturated_s": result.saturated_time,
            "replans": result.replans,
            "corrections": result.corrections,
            "tracking_lost": result.lost if setup.control == "track" else "",
        }
    )
    if not planned.keep_trajectory:
        return None
    columns: dict[str, Any] = {
        "time_s": np.round(result.times, 9),
        "u1_reference_rad_s": result.command[:, 0],
        "u1_actual_rad_s": result.actual[:, 0],
        "u2_reference_rad_s": result.command[:, 1],
        "u2_actual_rad_s": result.actual[:, 1],
    }
    for j in range(planned.case.joints):
        columns[f"theta{j + 1}_motors_deg"] = np.degrees(result.plant[:, j + 1])
    if result.path_error is not None:
        columns["path_progress"] = result.progress
        columns["tracking_error"] = result.path_error
    return pd.DataFrame(columns)


# -- the output directory ---------------------------------------------------------------------------


class RunComplete(Exception):  # noqa: N818 (not an error: the run is done)
    """The output directory already holds the complete run of this very study: nothing to do."""


def _clear_run(outdir: Path) -> None:
    """Remove what a run wrote into outdir (and nothing else)."""
    import shutil

    for name in (RESULTS, MANIFEST, "study.toml", "report.html", RESULTS + ".tmp", RESULTS[:-4] + ".csv.repair"):
        (outdir / name).unlink(missing_ok=True)
    shutil.rmtree(outdir / "trajectories", ignore_errors=True)


def _prepare_outdir(study: Study, outdir: Path, resume: bool, overwrite: bool = False) -> None:
    manifest_path = outdir / MANIFEST
    if manifest_path.is_file() and overwrite:
        read_manifest(manifest_path)  # only an nhstudy run is cleared
        _clear_run(outdir)
    if manifest_path.is_file():
        manifest = read_manifest(manifest_path)
        if manifest["complete"] and manifest["digest"] == study.digest and not resume:
            raise RunComplete(
                f"{outdir} already holds the complete run of study '{manifest['study']}' "
                f"({manifest['cases']} cases): see {outdir / 'report.html'}; --overwrite runs it again"
            )
        if not resume:
            raise UsageError(
                f"{outdir} already holds a run of study '{manifest['study']}': pass --resume to "
                "finish it, --overwrite to start over, or choose another output directory with -o"
            )
        if manifest["digest"] != study.digest:
            raise UsageError(
                f"refusing to resume: {outdir} holds study '{manifest['study']}' "
                f"({manifest['path']}), not the study in {study.path} (they differ)"
            )
        return
    if (outdir / RESULTS).exists():
        raise UsageError(f"{outdir / RESULTS} exists without {MANIFEST}: not an nhstudy run; choose another -o")
    (outdir / "study.toml").write_text(study.text)
    write_manifest(
        manifest_path,
        {
            "study": study.name,
            "path": str(study.path),
            "digest": study.digest,
            "cases": study.case_count,
            "complete": False,
        },
    )


def _finish(outdir: Path, written: Written | None = None) -> dict[str, int]:
    """Put the journal's rows in case order, atomically, and mark the run complete; the counts of
    each status (the rows are streamed, never all in memory). written: the chunks this run wrote,
    when they are the whole journal (no earlier run's rows): they are put in order as blocks."""
    if written is None:
        counts = sort_journal(outdir / RESULTS)
    else:
        order_blocks(outdir / RESULTS, written.blocks)
        counts = written.counts
    manifest_path = outdir / MANIFEST
    manifest = read_manifest(manifest_path)
    manifest["complete"] = True
    write_manifest(manifest_path, manifest)
    return counts


@dataclass
class Written:
    """The chunks a run appended to its journal: (first case, byte offset, byte length) each, and
    their rows' statuses counted."""

    blocks: list[tuple[int, int, int]] = dataclasses.field(default_factory=list)
    counts: dict[str, int] = dataclasses.field(default_factory=dict)

    def add(self, outcome: ChunkResult, offset: int, length: int) -> None:
        if outcome.count:
            self.blocks.append((outcome.first_index, offset, length))
        for status, count in outcome.counts.items():
            self.counts[status] = self.counts.get(status, 0) + count


# -- executing chunks ---------------------------------------------------------------------------------

Outcome = ChunkResult


def _chunks(indices: Iterator[int], size: int) -> Iterator[list[int]]:
    while chunk := list(itertools.islice(indices, size)):
        yield chunk


_worker: dict[str, Study] = {}  # in each worker process: the study it runs cases of (set once, at start)


def run_indices(study: Study, indices: list[int], sample_interval: float) -> ChunkResult:
    """Build the cases at these indices (here, in the worker) and run them."""
    return run_chunk(study.cases_for(indices), sample_interval)


def _run_in_worker(indices: list[int], sample_interval: float) -> ChunkResult:
    return run_indices(_worker["study"], indices, sample_interval)


def _start_worker(parent: int, study: Study) -> None:
    _worker["study"] = study
    die_with_parent(parent)


class Interrupted(Exception):  # noqa: N818 (a request to stop, not an error)
    """The run stopped because its stop event was set (a signal); the journal holds what finished."""


def _check(stop: threading.Event | None) -> None:
    if stop is not None and stop.is_set():
        raise Interrupted


def _resolve_fmus(study: Study) -> None:
    """Find (in a checkout: build) each FMU the study needs and read its model description here,
    once: forked workers inherit both instead of each doing it again (in a source checkout that
    was a third of a small study's run) and never race to build the same FMU."""
    from nhstudy.fmu import fmu_path, model_description

    for joints in study.joints:
        model_description(fmu_path(joints=joints))


def _run_local(
    study: Study, chunks: Iterator[list[int]], sample_interval: float, jobs: int, stop: threading.Event | None = None
) -> Iterator[Outcome]:
    if jobs == 1:
        for chunk in chunks:
            _check(stop)
            yield run_indices(study, chunk, sample_interval)
        return
    # A bounded window of chunks in flight: finished results are handed on and dropped, so the main
    # process's memory does not grow with the study. Each worker gets the study once and builds
    # the cases of the index chunks it is sent.
    _resolve_fmus(study)
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_start_worker, initargs=(os.getpid(), study))
    pending: set[Any] = set()
    try:
        # The stop event is looked at between short waits: a signal handler only sets it, so no
        # exception ever lands inside the executor's own locking.
        for chunk in chunks:
            pending.add(pool.submit(_run_in_worker, chunk, sample_interval))
            while len(pending) >= 2 * jobs:
                _check(stop)
                finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield future.result()
        while pending:
            _check(stop)
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
        pool.shutdown(wait=True)
    finally:
        if pending:  # interrupted: what is running now is lost anyway, and resumes later
            # The pool's manager thread must be gone before the interpreter exits: left running it
            # closes its wake-up pipe while the exit hook writes to it (CPython 3.11's
            # ProcessPoolExecutor has no lock there), and the stopped run printed a traceback or
            # hung at exit. With the workers killed it ends in milliseconds. (shutdown forgets it.)
            manager = getattr(pool, "_executor_manager_thread", None)
            for process in list(getattr(pool, "_processes", {}).values()):
                process.kill()
            pool.shutdown(wait=False, cancel_futures=True)
            if manager is not None:
                manager.join(timeout=10.0)


def _dask_client(scheduler: str) -> Any:
    """A client of the Dask scheduler at `scheduler`, before anything is written: a run that cannot
    start must not leave an output directory that a plain rerun would then refuse."""
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install 'nhstudy[dask]'") from None
    try:
        return Client(scheduler, timeout="10s")
    except OSError as error:
        raise UsageError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({error})") from None


def _run_dask(study: Study, chunks: Iterator[list[int]], sample_interval: float, client: Any) -> Iterator[Outcome]:
    from distributed import as_completed as dask_completed

    shared = client.scatter(study, broadcast=True)  # once to every worker, not once per chunk
    chunk_list = list(chunks)
    futures = client.map(
        run_indices, [shared] * len(chunk_list), chunk_list, sample_interval=sample_interval, pure=False
    )
    for future in dask_completed(futures):
        yield future.result()
        future.release()


def run_study(
    study: Study,
    outdir: Path | str,
    jobs: int | None = None,
    resume: bool = False,
    scheduler: str | None = None,
    chunk_size: int | None = None,
    on_progress: Callable[[int], None] | None = None,
    report: bool = True,
    on_resumed: Callable[[int], None] | None = None,
    overwrite: bool = False,
    on_message: Callable[[str], None] | None = None,
    stop: threading.Event | None = None,
) -> RunSummary:
    """Run every case of the study not yet in OUTDIR/results.csv; write the results and the report.

    on_resumed hears once how many cases an earlier run finished; on_progress, how many each
    finished chunk adds; on_message, one line about journal rows dropped on resume. overwrite:
    clear an earlier run of OUTDIR first. stop: when set (e.g. by a signal handler), the run
    ends after the chunk in hand with Interrupted; the journal keeps every finished case. Raises
    RunComplete when OUTDIR already holds the complete run of this study; UsageError when
    another run is writing OUTDIR.
    """
    started = time.perf_counter()
    outdir = Path(outdir)
    cores = os.cpu_count() or 1
    jobs = jobs or cores
    if not 1 <= jobs <= MAX_JOBS_PER_CORE * cores:
        # -j 100000 started workers until the kernel's out-of-memory killer ended the run.
        raise UsageError(
            f"-j {jobs} (expected 1 to {MAX_JOBS_PER_CORE * cores} worker processes: at most "
            f"{MAX_JOBS_PER_CORE} per core on this machine's {cores} cores)"
        )
    client = _dask_client(scheduler) if scheduler else None
    try:
        try:
            outdir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise UsageError(f"-o {outdir}: cannot create the output directory ({error.strerror})") from None
        with RunLock(outdir):
            return _run_locked(
                study,
                outdir,
                jobs,
                resume,
                client,
                chunk_size,
                on_progress,
                report,
                on_resumed,
                overwrite,
                on_message,
                stop,
                started,
            )
    finally:
        if client is not None:
            client.close()


def _run_locked(
    study: Study,
    outdir: Path,
    jobs: int,
    resume: bool,
    client: Any,
    chunk_size: int | None,
    on_progress: Callable[[int], None] | None,
    report: bool,
    on_resumed: Callable[[int], None] | None,
    overwrite: bool,
    on_message: Callable[[str], None] | None,
    stop: threading.Event | None,
    started: float,
) -> RunSummary:
    from nhstudy.report import write_report

    _prepare_outdir(study, outdir, resume, overwrite)
    results = outdir / RESULTS

    def known(index: int, identifier: str) -> bool:  # a row of this study: its index gives its id
        return 0 <= index < study.case_count and study.case_id_at(index) == identifier

    scan = scan_journal(results, known=known, repair=True)
    if scan.dropped and on_message:
        on_message(scan.line(results))
    done = scan.indices
    remaining = study.case_count - len(done)
    if on_resumed:
        on_resumed(len(done))
    running = max(1, min(jobs, remaining))  # no worker without a case to run
    workers = 1 if client is None and running == 1 else max(running, 2)
    # Several chunks per worker keep them all busy to the end; bounded so a kill loses little.
    size = chunk_size or max(1, min(256, math.ceil(remaining / (4 * workers)) if remaining else 1))
    chunks = _chunks((index for index in range(study.case_count) if index not in done), size)
    source: Iterable[Outcome] = (
        _run_dask(study, chunks, study.sample_interval, client)
        if client is not None
        else _run_local(study, chunks, study.sample_interval, running, stop)
    )
    # A journal of this run's chunks alone is put in order chunk by chunk: each is a stretch of
    # consecutive cases, in order (a resumed run's rows go through the row by row sort).
    written = Written() if not done else None
    try:
        (outdir / "trajectories").mkdir(exist_ok=True)
        start_journal(results)
        with open(results, "ab") as handle:
            for outcome in source:
                for relative, trajectory in outcome.trajectories.items():
                    path = outdir / relative  # the trajectory first: a row promises its file exists
                    trajectory.to_csv(path.with_suffix(".tmp"), index=False)
                    os.replace(path.with_suffix(".tmp"), path)
                text = outcome.csv_text.encode()
                offset = handle.tell()
                handle.write(text)
                handle.flush()
                if written is not None:
                    written.add(outcome, offset, len(text))
                if on_progress:
                    on_progress(outcome.count)
        counts = _finish(outdir, written)
        if report:
            # every row is good: sorted row by row, each was checked; in blocks, this process wrote them
            write_report(outdir, journal_checked=True)
    except OSError as error:  # a full disk, a folder made read-only underneath
        where = f" ({error.filename})" if error.filename else ""
        raise UsageError(
            f"cannot write the results in {outdir}{where}: {error.strerror or error}; once that is "
            "fixed, 'nhstudy run ... --resume' finishes the run"
        ) from None
    return RunSummary(
        study=study.name,
        outdir=outdir,
        total=study.case_count,
        ran=remaining,
        resumed_from=len(done),
        counts=counts,
        seconds=time.perf_counter() - started,
    )


__all__ = ["RESULT_COLUMNS", "TIMING_COLUMNS", "Interrupted", "RunComplete", "RunSummary", "load_results", "run_study"]
