"""Cases per second through the FMU: instance reused (native and Python stepping) vs fmpy.simulate_fmu.

Each case plans (Newton, paper settings) and integrates the plant over T = 20 s with a 200-point
trajectory (output interval 0.1 s). Run: python benchmarks/bench_cases.py [--cases 1000]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from fmpy import simulate_fmu

from nhstudy import Case, Manipulator
from nhstudy.fmu import fmu_path


def cases(count: int, seed: int = 1) -> list[Case]:
    """Experiments 1 and 2 with k and the (common) goal angle varied: distinct, mostly feasible.

    Random per-joint goals would mostly be infeasible for the paper's planner, and an infeasible
    plan holds the plant still, which is cheaper and would flatter the figures.
    """
    rng = np.random.default_rng(seed)
    batch = []
    for i in range(count):
        start, goal = ((5.0, rng.uniform(12.0, 18.0)), (20.0, rng.uniform(8.0, 12.0)))[i % 2]
        batch.append(Case.from_degrees([start] * 4, [goal] * 4, k=rng.uniform(0.55, 0.62)))
    return batch


def rate(run, batch: list[Case]) -> tuple[float, list[float]]:
    start = time.perf_counter()
    finals = [run(case) for case in batch]
    return len(batch) / (time.perf_counter() - start), finals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--naive-cases", type=int, default=100, help="simulate_fmu is slow: fewer cases")
    args = parser.parse_args()
    batch = cases(args.cases)
    path = str(fmu_path())
    with Manipulator() as manipulator:
        manipulator.run(batch[0])  # warm-up: first-call costs are not per case
        feasible = sum(manipulator.run(c).plan.feasible for c in batch)
        native, finals_native = rate(lambda c: manipulator.run(c).samples[-1, 2], batch)
        python, _ = rate(lambda c: manipulator.run(c, native=False).samples[-1, 2], batch)

    def quiet(*_args: object) -> None:  # the same warnings would print for every infeasible case
        return None

    def naive_run(case: Case) -> float:
        values = Manipulator.parameters_for(case)
        result = simulate_fmu(
            path,
            start_time=0.0,
            stop_time=case.T,
            output_interval=0.1,
            start_values=values,
            output=["theta1"],
            logger=quiet,
        )
        return float(result["theta1"][-1])

    naive, finals_naive = rate(naive_run, batch[: args.naive_cases])
    agree = max(abs(a - b) for a, b in zip(finals_native, finals_naive, strict=False))
    print(
        f"cases: {args.cases} (naive: {args.naive_cases}), {feasible} feasible, 200-point trajectories, "
        "T = 20 s, one core"
    )
    print(f"  reused instance, native stepping loop : {native:8.0f} cases/s")
    print(f"  reused instance, Python stepping loop : {python:8.0f} cases/s")
    print(f"  fmpy.simulate_fmu per case (naive)    : {naive:8.1f} cases/s")
    print(f"  ratio native / naive                  : {native / naive:8.1f}x")
    print(f"  ratio Python loop / naive             : {python / naive:8.1f}x")
    print(f"  largest final theta1 difference native vs naive: {agree:.2e} rad")
    assert math.isfinite(agree)


if __name__ == "__main__":
    main()
