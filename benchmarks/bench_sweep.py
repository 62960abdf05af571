"""Sweep throughput: summary-only cases on N workers, with peak memory, against the naive way.

The study: both paper experiments x 2 methods x a 50 x 50 grid of k and T (10,000 cases),
nearly all feasible, so every case plans and integrates the plant over its horizon.
Naive: one fmpy.simulate_fmu call per case, in one process (timed on a sample of cases).
Run: python benchmarks/bench_sweep.py [--jobs 2] [--grid 50]
"""

from __future__ import annotations

import argparse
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


def sweep(grid: int, jobs: int, work: Path) -> tuple[int, float, float, int]:
    """Cases, seconds for the sweep itself (results sorted, no report), seconds for the report."""
    path = work / f"bench-{grid}.toml"
    path.write_text(STUDY.format(grid=grid))
    study = load_study(path)
    started = time.perf_counter()
    run_study(study, work / f"out-{grid}", jobs=jobs, report=False)
    seconds = time.perf_counter() - started
    started = time.perf_counter()
    write_report(work / f"out-{grid}")
    report_seconds = time.perf_counter() - started
    feasible = int((load_results(work / f"out-{grid}")["status"] == "ok").sum())
    return len(study.cases), seconds, report_seconds, feasible


def naive_rate(count: int) -> float:
    study = load_study(Path(__file__).resolve().parent.parent / "studies" / "horizon_sweep.toml")
    path = str(fmu_path())
    cases = study.cases[:count]
    started = time.perf_counter()
    for planned in cases:
        simulate_fmu(path, stop_time=planned.case.T, output_interval=planned.case.T,
                     start_values=Manipulator.parameters_for(planned.case), output=["theta1"],
                     logger=lambda *args: None)
    return len(cases) / (time.perf_counter() - started)


def one_size(grid: int, jobs: int) -> None:
    """Run one sweep in this (fresh) process and print its figures, memory included."""
    with tempfile.TemporaryDirectory() as work:
        cases, seconds, report, feasible = sweep(grid, jobs, Path(work))
    own, workers = peak_rss_mb()
    print(f"{cases:6d} summary-only cases on {jobs} workers: {seconds:5.2f} s, {cases / seconds:6.0f} cases/s "
          f"({feasible} feasible); + report {report:4.2f} s: {cases / (seconds + report):6.0f} cases/s end to "
          f"end; peak RSS: main {own:.0f} MB, largest worker {workers:.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--grid", type=int, default=50, help="k and T values each: 4 * grid^2 cases")
    parser.add_argument("--naive-cases", type=int, default=200)
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)  # internal: one sweep, fresh process
    args = parser.parse_args()
    if args.one:
        one_size(args.one, args.jobs)
        return
    # Each size in a fresh process, so that peak memory is that run's own.
    for grid in (max(2, args.grid // 4), max(2, args.grid // 2), args.grid):
        subprocess.run([sys.executable, __file__, "--one", str(grid), "--jobs", str(args.jobs)], check=True)
    naive = naive_rate(args.naive_cases)
    print(f"naive (fmpy.simulate_fmu per case, 1 process): {naive:.1f} cases/s")


if __name__ == "__main__":
    main()
