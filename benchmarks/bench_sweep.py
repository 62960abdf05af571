"""Sweep throughput: summary-only cases on N workers, with peak memory, against the naive way.

The study: both paper experiments x 2 methods x a grid x grid of k and T (4 grid^2 cases),
nearly all feasible, so every case plans and integrates the plant over its horizon. Sizes of
about 2,500, 20,000 and 200,000 cases by default, each in a fresh process: the main process's
peak memory must not grow with the study (issue 12: at most 1.2 times from 20k to 200k).
Naive: one fmpy.simulate_fmu call per case, in one process (timed on a sample of cases).
Run: python benchmarks/bench_sweep.py [--jobs 2] [--cases 2500,20000,200000]
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmpy import simulate_fmu

from nhstudy import Manipulator
from nhstudy.fmu import fmu_path
from nhstudy.report import write_report
from nhstudy.study import load_study
from nhstudy.sweep import load_results, run_study

STUDY = """
[study]
name = "bench"
[sweep]
pairing = "zip"
k = {{ from = 0.4, to = 0.8, count = {grid} }}
T = {{ from = 5.0, to = 60.0, count = {grid} }}
method = ["newton", "exact"]
[starts]
list_deg = [[5, 5, 5, 5], [20, 20, 20, 20]]
[goals]
list_deg = [[15, 15, 15, 15], [10, 10, 10, 10]]
"""


def peak_rss_mb() -> tuple[float, float]:
    """Peak resident memory of this process and of its largest finished child (Linux: KiB)."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return own, children


def sweep(grid: int, jobs: int, work: Path) -> tuple[int, float, float, int, float]:
    """Cases, seconds for the sweep itself (results sorted, no report), seconds for the report, the
    feasible cases and the main process's peak memory (MB) before the report."""
    path = work / f"bench-{grid}.toml"
    path.write_text(STUDY.format(grid=grid))
    started = time.perf_counter()
    study = load_study(path)  # builds no case: the workers build each as they run it
    run_study(study, work / f"out-{grid}", jobs=jobs, report=False)
    seconds = time.perf_counter() - started
    sweep_peak = peak_rss_mb()[0]
    started = time.perf_counter()
    write_report(work / f"out-{grid}", journal_checked=True)  # as run_study's own report: after its sort
    report_seconds = time.perf_counter() - started
    feasible = int((load_results(work / f"out-{grid}")["status"] == "ok").sum())
    return study.case_count, seconds, report_seconds, feasible, sweep_peak


def naive_rate(count: int) -> float:
    study = load_study(Path(__file__).resolve().parent.parent / "studies" / "horizon_sweep.toml")
    path = str(fmu_path())
    cases = study.cases_for(range(min(count, study.case_count)))
    started = time.perf_counter()
    for planned in cases:
        simulate_fmu(
            path,
            stop_time=planned.case.T,
            output_interval=planned.case.T,
            start_values=Manipulator.parameters_for(planned.case),
            output=["theta1"],
            logger=lambda *args: None,
        )
    return len(cases) / (time.perf_counter() - started)


def one_size(grid: int, jobs: int) -> None:
    """Run one sweep in this (fresh) process and print its figures, memory included."""
    with tempfile.TemporaryDirectory() as work:
        cases, seconds, report, feasible, sweep_peak = sweep(grid, jobs, Path(work))
    own, workers = peak_rss_mb()
    print(
        f"{cases:7d} summary-only cases on {jobs} workers: {seconds:6.2f} s, {cases / seconds:6.0f} cases/s "
        f"({feasible} feasible); + report {report:5.2f} s: {cases / (seconds + report):6.0f} cases/s end to "
        f"end; peak RSS: main {sweep_peak:.0f} MB ({own:.0f} MB with the report), largest worker {workers:.0f} MB",
        flush=True,
    )
    print("RESULT " + json.dumps({"cases": cases, "main_mb": sweep_peak, "report_mb": own}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument(
        "--cases", default="2500,20000,200000", help="study sizes (rounded to 4 grid^2), each run in a fresh process"
    )
    parser.add_argument("--naive-cases", type=int, default=200)
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)  # internal: one sweep, fresh process
    args = parser.parse_args()
    if args.one:
        one_size(args.one, args.jobs)
        return
    # Each size in a fresh process, so that peak memory is that run's own.
    memory = {}
    for count in (int(c) for c in args.cases.split(",")):
        grid = max(2, round(math.sqrt(count / 4)))
        run = subprocess.run(
            [sys.executable, __file__, "--one", str(grid), "--jobs", str(args.jobs)],
            check=True,
            capture_output=True,
            text=True,
        )
        for line in run.stdout.splitlines():
            if line.startswith("RESULT "):
                result = json.loads(line[7:])
                memory[result["cases"]] = (result["main_mb"], result["report_mb"])
            else:
                print(line)
    if len(memory) >= 2:
        small, large = sorted(memory)[-2:]
        for what, at in (("the sweep", 0), ("sweep and report", 1)):
            print(
                f"main process peak RSS, {what}: {memory[small][at]:.0f} MB at {small:,} cases, "
                f"{memory[large][at]:.0f} MB at {large:,}: ratio {memory[large][at] / memory[small][at]:.2f}"
            )
    naive = naive_rate(args.naive_cases)
    print(f"naive (fmpy.simulate_fmu per case, 1 process): {naive:.1f} cases/s")


if __name__ == "__main__":
    main()
