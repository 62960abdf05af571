"""Run a study's cases through the FMU, in parallel, appending results as they complete.

results.csv doubles as the journal: every completed case is a row, flushed as its chunk
finishes, so a killed run loses at most the cases in flight and --resume runs only the rest.
When the run completes, the rows are put in case order, so the file does not depend on how
many workers there were or whether the run was interrupted.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from nhstudy.case import JOINTS, CaseResult
from nhstudy.errors import FMUError, UsageError
from nhstudy.study import CASE_COLUMNS, PlannedCase, Study, case_inputs
from nhstudy.units import trajectory_in_degrees

RESULT_COLUMNS = [
    "case_index", "case_id", *CASE_COLUMNS,
    "status", "converged", "feasible", "iterations", "residual", "b1", "b2", "b3", "b4", "s", "root_count",
    "domain_margin", "min_sin", "plan_end_error", "segments", "max_abs_u1", "max_abs_u2", "horizon_min",
    *[f"final{j}_deg" for j in range(1, JOINTS + 1)], *[f"error{j}_deg" for j in range(1, JOINTS + 1)],
    "max_abs_error_deg", "T_used_s",
    # with [motors]: the loops' analysis, tracking, and the co-simulated final errors
    *[f"m{m}_{name}" for m in (1, 2) for name in ("kp", "ki", "gain_margin", "phase_margin_deg", "gain_crossover",
                                                  "closed_bandwidth")],
    "tracking_rms_u1_rad_s", "tracking_rms_u2_rad_s", "tracking_max_u1_rad_s", "tracking_max_u2_rad_s",
    "error_at_T_deg", "rest_error_deg", "chained_error", "extra_time_s", "max_voltage_V", "saturated_s",
    "replans", "corrections", "tracking_lost",
    "trajectory", "elapsed_s", "message",
]
TIMING_COLUMNS = ["elapsed_s"]
TEXT_COLUMNS = ["case_id", "method", "status", "trajectory", "message"]
RESULTS = "results.csv"
MANIFEST = "manifest.json"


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
        counts = ", ".join(f"{self.counts.get(s, 0)} {s.replace('_', ' ')}"
                           for s in ("ok", "infeasible", "not_converged", "error"))
        resumed = f" ({self.resumed_from} from the earlier run)" if self.resumed_from else ""
        return (f"{self.study}: {self.total} cases{resumed}: {counts}; "
                f"results in {self.outdir / RESULTS}, report in {self.outdir / 'report.html'}")


# -- one case -------------------------------------------------------------------------------------

def case_row(planned: PlannedCase, result: CaseResult | None, elapsed: float, message: str = "") -> dict[str, Any]:
    """The results.csv row of a case: its inputs, the plan's outcome, the plant's final errors."""
    row = case_inputs(planned.index, planned.case_id, planned.case, planned.start_deg, planned.goal_deg,
                      planned.motors)
    if result is None:
        row.update({"status": "error", "message": message, "elapsed_s": elapsed})
        return {column: row.get(column, "") for column in RESULT_COLUMNS}
    plan = result.plan
    status = "ok" if plan.feasible else ("infeasible" if plan.converged else "not_converged")
    errors = [math.degrees(e) for e in result.error]
    row.update({
        "T_used_s": result.case.T,
        "status": status, "converged": plan.converged, "feasible": plan.feasible, "iterations": plan.iterations,
        "residual": plan.residual, "b1": plan.b[0], "b2": plan.b[1], "b3": plan.b[2], "b4": plan.b[3],
        "s": plan.s, "root_count": plan.root_count, "domain_margin": plan.domain_margin,
        "min_sin": plan.min_sin, "plan_end_error": plan.end_error, "segments": plan.segments,
        "max_abs_u1": plan.max_abs_u[0], "max_abs_u2": plan.max_abs_u[1], "horizon_min": plan.horizon_min,
        "max_abs_error_deg": max(abs(e) for e in errors),
        "trajectory": f"trajectories/{planned.case_id}.csv" if planned.keep_trajectory else "",
        "elapsed_s": elapsed,
        "message": next((m for m in result.messages if m.startswith("Warning")), ""),
    })
    for j in range(JOINTS):
        row[f"final{j + 1}_deg"] = math.degrees(result.theta_final[j])
        row[f"error{j + 1}_deg"] = errors[j]
    return row


_local = threading.local()  # one FMU instance per worker thread (Dask workers may run threads)


def _manipulator() -> Any:
    from nhstudy.runner import Manipulator

    if getattr(_local, "manipulator", None) is None:
        _local.manipulator = Manipulator()
    return _local.manipulator


@dataclass
class ChunkResult:
    """A chunk's rows, already as CSV text (formatting is done by the workers, in parallel)."""

    rows: list[dict[str, Any]]
    csv_text: str
    trajectories: dict[str, pd.DataFrame]  # relative path -> trajectory in degrees


def run_chunk(chunk: list[PlannedCase], sample_interval: float) -> ChunkResult:
    """Run cases on this worker's FMU instance; a failing case becomes an error row, the rest go on."""
    outcomes = run_cases(chunk, sample_interval)
    buffer = io.StringIO()
    csv.DictWriter(buffer, fieldnames=RESULT_COLUMNS, lineterminator="\n").writerows(row for row, _ in outcomes)
    trajectories = {row["trajectory"]: trajectory for row, trajectory in outcomes if trajectory is not None}
    return ChunkResult(rows=[row for row, _ in outcomes], csv_text=buffer.getvalue(), trajectories=trajectories)


def run_cases(chunk: list[PlannedCase], sample_interval: float) -> list[tuple[dict[str, Any], pd.DataFrame | None]]:
    """Each case's row and, where the study keeps it, its trajectory."""
    out: list[tuple[dict[str, Any], pd.DataFrame | None]] = []
    for planned in chunk:
        started = time.perf_counter()
        try:
            interval = sample_interval if planned.keep_trajectory else planned.case.T
            result = _manipulator().run(planned.case, output_interval=interval)
            if planned.stretch and result.plan.feasible and result.plan.horizon_min > planned.case.T:
                # Over the speed limits at T: the same path fits them at horizon_min (speeds scale
                # as 1/T), and planning there may find one that fits outright.
                stretched = dataclasses.replace(planned.case, T=result.plan.horizon_min * (1.0 + 1e-9))
                interval = sample_interval if planned.keep_trajectory else stretched.T
                result = _manipulator().run(stretched, output_interval=interval)
        except FMUError as error:
            out.append((case_row(planned, None, time.perf_counter() - started, str(error)), None))
            continue
        except Exception as error:  # an unexpected failure must not stop the sweep: record, renew, go on
            _local.manipulator = None
            message = f"{type(error).__name__}: {error}"
            out.append((case_row(planned, None, time.perf_counter() - started, message), None))
            continue
        trajectory = trajectory_in_degrees(result.trajectory) if planned.keep_trajectory else None
        row = case_row(planned, result, time.perf_counter() - started)
        if planned.motors is not None and result.plan.feasible:
            # the co-simulation runs the case as planned (at its stretched horizon, if any)
            motor_trajectory = _motor_columns(dataclasses.replace(planned, case=result.case), row)
            if trajectory is not None and motor_trajectory is not None:
                # One time base: the plan's samples fall on co-simulation steps once both are rounded
                # (0.1 and 10 x 0.01 differ in the last bit).
                trajectory = trajectory.assign(time_s=np.round(trajectory["time_s"], 9)).merge(
                    motor_trajectory, on="time_s", how="outer")
            row["elapsed_s"] = time.perf_counter() - started
        out.append((row, trajectory))
    return out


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
        row[f"m{m}_kp"], row[f"m{m}_ki"] = analysis["kp"], analysis["ki"]
        row[f"m{m}_gain_margin"] = analysis["gain_margin"]
        row[f"m{m}_phase_margin_deg"] = analysis["phase_margin_deg"]
        row[f"m{m}_gain_crossover"] = analysis["gain_crossover"]
        row[f"m{m}_closed_bandwidth"] = analysis["bandwidth"]
    motors = (setup.motor1, setup.motor2)
    manipulator = _manipulator()
    if setup.control == "track":
        result = track(manipulator, planned.case, motors, step=setup.step, settle=setup.settle,
                       settings=TrackingSettings(encoder_counts=setup.encoder_counts))
    else:
        interval = setup.replan_interval if setup.control == "replan" else None
        result = cosimulate(manipulator, planned.case, motors, step=setup.step, replan_interval=interval,
                            settle=setup.settle, digital=True, native=True)
    rms, peak = result.tracking_rms(), result.tracking_max()
    row.update({"tracking_rms_u1_rad_s": rms[0], "tracking_rms_u2_rad_s": rms[1],
                "tracking_max_u1_rad_s": peak[0], "tracking_max_u2_rad_s": peak[1],
                "error_at_T_deg": float(np.max(np.abs(np.degrees(result.final_error)))),
                "rest_error_deg": float(np.max(np.abs(np.degrees(result.rest_error)))),
                "chained_error": float(np.max(np.abs(result.final_chained_error))),
                "extra_time_s": result.done_time - planned.case.T if math.isfinite(result.done_time) else "",
                "max_voltage_V": result.max_voltage, "saturated_s": result.saturated_time,
                "replans": result.replans, "corrections": result.corrections,
                "tracking_lost": result.lost if setup.control == "track" else ""})
    if not planned.keep_trajectory:
        return None
    columns: dict[str, Any] = {"time_s": np.round(result.times, 9), "u1_reference_rad_s": result.command[:, 0],
               "u1_actual_rad_s": result.actual[:, 0], "u2_reference_rad_s": result.command[:, 1],
               "u2_actual_rad_s": result.actual[:, 1]}
    for j in range(JOINTS):
        columns[f"theta{j + 1}_motors_deg"] = np.degrees(result.plant[:, j + 1])
    if result.path_error is not None:
        columns["path_progress"] = result.progress
        columns["tracking_error"] = result.path_error
    return pd.DataFrame(columns)


# -- the journal ------------------------------------------------------------------------------------

def completed_ids(results: Path) -> set[str]:
    """Ids of the cases results.csv already holds; a half-written last line (a kill) is cut off."""
    if not results.is_file():
        return set()
    with open(results, "rb+") as handle:
        data = handle.read()
        if data and not data.endswith(b"\n"):
            handle.truncate(data.rfind(b"\n") + 1)
    with open(results, newline="") as handle:
        return {row["case_id"] for row in csv.DictReader(handle)}


class RunComplete(Exception):  # noqa: N818 (not an error: the run is done)
    """The output directory already holds the complete run of this very study: nothing to do."""


def _read_manifest(path: Path) -> dict[str, Any]:
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise UsageError(f"{path} is not a readable nhstudy manifest ({error}); choose another -o") from None
    missing = [key for key in ("study", "path", "digest", "cases", "complete") if key not in manifest] \
        if isinstance(manifest, dict) else ["study"]
    if missing:
        raise UsageError(f"{path} lacks {', '.join(missing)}: not an nhstudy manifest; choose another -o")
    return manifest


def _clear_run(outdir: Path) -> None:
    """Remove what a run wrote into outdir (and nothing else)."""
    import shutil

    for name in (RESULTS, MANIFEST, "study.toml", "report.html", RESULTS + ".tmp"):
        (outdir / name).unlink(missing_ok=True)
    shutil.rmtree(outdir / "trajectories", ignore_errors=True)


def _prepare_outdir(study: Study, outdir: Path, resume: bool, overwrite: bool = False) -> None:
    manifest_path = outdir / MANIFEST
    if manifest_path.is_file() and overwrite:
        _read_manifest(manifest_path)  # only an nhstudy run is cleared
        _clear_run(outdir)
    if manifest_path.is_file():
        manifest = _read_manifest(manifest_path)
        if manifest["complete"] and manifest["digest"] == study.digest and not resume:
            raise RunComplete(f"{outdir} already holds the complete run of study '{manifest['study']}' "
                              f"({manifest['cases']} cases): see {outdir / 'report.html'}; --overwrite runs it again")
        if not resume:
            raise UsageError(f"{outdir} already holds a run of study '{manifest['study']}': pass --resume to "
                             "finish it, --overwrite to start over, or choose another output directory with -o")
        if manifest["digest"] != study.digest:
            raise UsageError(f"refusing to resume: {outdir} holds study '{manifest['study']}' "
                             f"({manifest['path']}), not the study in {study.path} (they differ)")
        return
    if (outdir / RESULTS).exists():
        raise UsageError(f"{outdir / RESULTS} exists without {MANIFEST}: not an nhstudy run; choose another -o")
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "study.toml").write_text(study.text)
    manifest = {"study": study.name, "path": str(study.path), "digest": study.digest, "cases": len(study.cases),
                "complete": False}
    _write_atomic(manifest_path, json.dumps(manifest, indent=2) + "\n")


def _write_atomic(path: Path, text: str) -> None:
    temporary = path.with_suffix(path.suffix + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def _finish(outdir: Path) -> pd.DataFrame:
    """Put the journal's rows in case order, atomically, and mark the run complete."""
    results = outdir / RESULTS
    with open(results, newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], rows[1:]
    body.sort(key=lambda row: int(row[0]))
    temporary = results.with_suffix(".csv.tmp")
    with open(temporary, "w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(body)
    os.replace(temporary, results)
    manifest_path = outdir / MANIFEST
    manifest = json.loads(manifest_path.read_text())
    manifest["complete"] = True
    _write_atomic(manifest_path, json.dumps(manifest, indent=2) + "\n")
    return load_results(outdir)


# -- executing chunks ---------------------------------------------------------------------------------

Chunk = list[PlannedCase]
Outcome = ChunkResult


def _chunks(cases: list[PlannedCase], size: int) -> list[Chunk]:
    return [cases[i:i + size] for i in range(0, len(cases), size)]


def _run_local(chunks: list[Chunk], sample_interval: float, jobs: int) -> Iterator[Outcome]:
    if jobs == 1:
        for chunk in chunks:
            yield run_chunk(chunk, sample_interval)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(run_chunk, chunk, sample_interval) for chunk in chunks]
        for future in as_completed(futures):
            yield future.result()


def _run_dask(chunks: list[Chunk], sample_interval: float, scheduler: str) -> Iterator[Outcome]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install 'nhstudy[dask]'") from None
    try:
        client = Client(scheduler, timeout="10s")
    except OSError as error:
        raise UsageError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({error})") from None
    with client:
        futures = client.map(run_chunk, chunks, sample_interval=sample_interval, pure=False)
        for future in dask_completed(futures):
            yield future.result()


def run_study(study: Study, outdir: Path | str, jobs: int | None = None, resume: bool = False,
              scheduler: str | None = None, chunk_size: int | None = None,
              on_progress: Callable[[int], None] | None = None, report: bool = True,
              on_resumed: Callable[[int], None] | None = None, overwrite: bool = False) -> RunSummary:
    """Run every case of the study not yet in OUTDIR/results.csv; write the results and the report.

    on_resumed hears once how many cases an earlier run finished; on_progress, how many each
    finished chunk adds. overwrite: clear an earlier run of OUTDIR first. Raises RunComplete when
    OUTDIR already holds the complete run of this study.
    """
    from nhstudy.report import write_report

    started = time.perf_counter()
    outdir = Path(outdir)
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1:
        raise UsageError(f"-j {jobs} (expected a number of workers >= 1)")
    _prepare_outdir(study, outdir, resume, overwrite)
    results = outdir / RESULTS
    done = completed_ids(results)
    pending = [case for case in study.cases if case.case_id not in done]
    if on_resumed:
        on_resumed(len(study.cases) - len(pending))
    workers = 1 if scheduler is None and jobs == 1 else max(jobs, 2)
    # Several chunks per worker keep them all busy to the end; bounded so a kill loses little.
    size = chunk_size or max(1, min(256, math.ceil(len(pending) / (4 * workers)) if pending else 1))
    chunks = _chunks(pending, size)
    source: Iterable[Outcome] = (_run_dask(chunks, study.sample_interval, scheduler) if scheduler
                                 else _run_local(chunks, study.sample_interval, jobs))
    (outdir / "trajectories").mkdir(exist_ok=True)
    new_file = not results.is_file() or results.stat().st_size == 0
    with open(results, "a", newline="") as handle:
        if new_file:
            csv.writer(handle, lineterminator="\n").writerow(RESULT_COLUMNS)
            handle.flush()
        for outcome in source:
            for relative, trajectory in outcome.trajectories.items():
                path = outdir / relative  # the trajectory first: a row promises its file exists
                trajectory.to_csv(path.with_suffix(".tmp"), index=False)
                os.replace(path.with_suffix(".tmp"), path)
            handle.write(outcome.csv_text)
            handle.flush()
            if on_progress:
                on_progress(len(outcome.rows))
    table = _finish(outdir)
    if report:
        write_report(outdir)
    counts = table["status"].value_counts().to_dict()
    return RunSummary(study=study.name, outdir=outdir, total=len(study.cases), ran=len(pending),
                      resumed_from=len(done), counts={str(k): int(v) for k, v in counts.items()},
                      seconds=time.perf_counter() - started)


def load_results(outdir: Path | str) -> pd.DataFrame:
    """results.csv of a run: text columns as strings ("" when empty), empty numbers as NaN."""
    path = Path(outdir) / RESULTS
    if not path.is_file():
        raise UsageError(f"{outdir}: no {RESULTS} here (expected the output directory of 'nhstudy run')")
    frame = pd.read_csv(path, keep_default_na=False, na_values=[""], dtype={c: str for c in TEXT_COLUMNS})
    for column in TEXT_COLUMNS:
        frame[column] = frame[column].fillna("")
    return frame


__all__ = ["RESULT_COLUMNS", "TIMING_COLUMNS", "RunSummary", "completed_ids", "load_results", "run_study"]
