"""Closed-loop execution on real motor loops: open loop, replanning and the FMU's tracking controller.

Seeded random pairs in [10, 170] deg^4, robust plans, T = 20 s, the default motors (12 V supply,
digital PI speed loops at 1 kHz), 0.01 s communication steps. Prints, for each setting, the
largest joint error at rest at the end of the run (min / median / p90 / max and the shares within
1e-3 and 1e-2 deg), the extra time tracking takes after T (until done, median and max), the
cases lost, how many plans stay within the motors' speed limits, and the cases/s of the native
and the Python masters on the same cases. Each row runs `settle` seconds past T (slower loops
need longer for their correction sequences; the row says how long).

    python benchmarks/bench_closed_loop.py --pairs 1000 --subset 200 --replan 50 --speed 100 --runs 5
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import sys
import time
from collections.abc import Callable

import numpy as np

from nhstudy.case import Case
from nhstudy.cosim import CosimResult, TrackingSettings, cosimulate, track, tracking_parameters
from nhstudy.errors import FMUError
from nhstudy.motors import MotorParameters, speed_limit
from nhstudy.runner import Manipulator

SETTLE = 8.0


def rest_error(result: CosimResult) -> float:
    return float(np.max(np.abs(np.degrees(result.rest_error))))


def row(label: str, results: list[CosimResult], seconds: float, settle: float, tracked: bool) -> str:
    e = np.array([rest_error(r) for r in results])
    extra = np.array([r.done_time - r.case.T for r in results if math.isfinite(r.done_time) and not r.lost])
    timing = f"{np.median(extra):.2f} / {extra.max():.2f}" if tracked and len(extra) else ""
    lost = str(sum(r.lost for r in results)) if tracked else ""
    return (
        f"| {label} | {len(e)} | {settle:g} | {e.min():.2g} | {np.median(e):.2g} | {np.percentile(e, 90):.2g} | "
        f"{e.max():.2g} | {np.mean(e < 1e-3):.1%} | {np.mean(e < 1e-2):.1%} | {timing} | {lost} | "
        f"{len(e) / seconds:.0f} |"
    )


failures: list[str] = []


def measure(
    label: str, cases: list[Case], run: Callable[[Case], CosimResult], settle: float = SETTLE, tracked: bool = True
) -> tuple[str, list[CosimResult]]:
    results = []
    begin = time.perf_counter()
    for i, case in enumerate(cases):
        try:
            results.append(run(case))
        except FMUError as error:  # counted, not hidden: the row says how many
            failures.append(f"{label}: {error}")
        print(f"\r{label}: {i + 1}/{len(cases)}", end="", flush=True, file=sys.stderr)
    seconds = time.perf_counter() - begin
    print("\r" + " " * 70 + "\r", end="", file=sys.stderr)
    return row(label, results, seconds, settle, tracked), results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=1000)
    parser.add_argument("--subset", type=int, default=200, help="pairs for the bandwidth, mismatch and encoder rows")
    parser.add_argument("--replan", type=int, default=50, help="pairs for the (Python) replanning row")
    parser.add_argument("--python", type=int, default=20, help="pairs for the Python masters' rate")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--speed", type=int, default=100, help="pairs for the native master's rate, timed --runs times")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    nominal = MotorParameters()
    motors = (nominal, nominal)
    limits = (speed_limit(nominal), speed_limit(nominal))
    with Manipulator() as manipulator:
        cases, within, within_planned = [], 0, 0
        for _ in range(args.pairs):
            case = Case.from_degrees(rng.uniform(10, 170, 4), rng.uniform(10, 170, 4), method="robust")
            plan = manipulator.start(case)
            if plan.feasible:
                cases.append(case)
                within += plan.max_abs_u[0] <= limits[0] and plan.max_abs_u[1] <= limits[1]
                limited = manipulator.start(dataclasses.replace(case, u1_limit=limits[0], u2_limit=limits[1]))
                within_planned += limited.feasible and max(limited.max_abs_u) <= limits[0]
        print(
            f"{len(cases)} of {args.pairs} pairs planned. Within the default motors' speed limits ({limits[0]:.2f} "
            f"rad/s, 80% of the no-load speed at 12 V): {within} ({within / len(cases):.1%}) planned without "
            f"them, {within_planned} ({within_planned / len(cases):.1%}) planned with them (as tracking does); "
            "the tracking controller slows the rest at the limits"
        )
        print(
            "\n| control, motors | cases | run past T (s) | min | median | p90 | max | within 1e-3 deg | "
            "within 1e-2 deg | done after T, median / max (s) | lost | cases/s |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        line, tracked = measure("track, 20 rad/s", cases, lambda c: track(manipulator, c, motors, settle=SETTLE))
        print(line, flush=True)
        print(
            measure(
                "open loop, 20 rad/s",
                cases,
                lambda c: cosimulate(manipulator, c, motors, settle=SETTLE, digital=True, native=True),
                tracked=False,
            )[0],
            flush=True,
        )
        subset = cases[: args.subset]
        encoders = TrackingSettings(encoder_counts=16384)
        for label, pair, settings, settle in (
            ("track, 5 rad/s", (MotorParameters(bandwidth=5.0),) * 2, None, 4 * SETTLE),
            ("track, 80 rad/s", (MotorParameters(bandwidth=80.0),) * 2, None, SETTLE),
            ("track, 20 rad/s, inertia +30%, torque constant -30%", (MotorParameters(mismatch=0.3),) * 2, None, SETTLE),
            ("track, 20 rad/s, 14-bit encoders", motors, encoders, SETTLE),
        ):
            run = functools.partial(track, manipulator, motors=pair, settle=settle, settings=settings)
            line, results = measure(label, subset, run, settle=settle)
            print(line, flush=True)
            if settings is encoders:
                counts = 360.0 / 16384
                share = float(np.mean(np.array([rest_error(r) for r in results]) < 2 * counts))
                encoder_line = f"14-bit encoders: {share:.1%} within 2 counts ({2 * counts:.4f} deg)"
        print(
            measure(
                "replan every 0.5 s, 20 rad/s (Python master)",
                cases[: args.replan],
                lambda c: cosimulate(manipulator, c, motors, settle=SETTLE, digital=True, replan_interval=0.5),
                tracked=False,
            )[0]
        )
        print(f"\n{encoder_line}")
        few = cases[: args.python]
        print(
            "\n| masters on the same cases | cases | run past T (s) | min | median | p90 | max | within 1e-3 deg | "
            "within 1e-2 deg | done after T, median / max (s) | lost | cases/s |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        line, _ = measure(
            "track, Python master (same cases)",
            few,
            lambda c: track(manipulator, c, motors, settle=SETTLE, native=False),
        )
        print(line)
        line, _ = measure(
            "track, native master (same cases)", few, lambda c: track(manipulator, c, motors, settle=SETTLE)
        )
        print(line)
        extra = np.array([r.done_time - r.case.T for r in tracked if math.isfinite(r.done_time) and not r.lost])
        sequences = np.bincount([r.corrections for r in tracked])
        print(
            f"\ntracking, 20 rad/s: done {len(extra)} of {len(tracked)}; extra time after T median "
            f"{np.median(extra):.2f} s, max {extra.max():.2f} s (25% of T = {0.25 * 20:.0f} s); correction "
            f"sequences per case: {dict(enumerate(sequences.tolist()))}; integrator tolerance "
            f"{cases[0].integrator_tolerance:g}"
        )
        # The machine's speed drifts by up to a factor 2 within minutes: the rate of the same
        # cases, run several times, as minimum / median / maximum.
        # Run as long as the table's rows, and as long as issue 10 allows a case to take (T + 25%:
        # every case at 20 rad/s is done by then), alternately.
        timed = cases[: args.speed]
        rates: dict[float, list[float]] = {SETTLE: [], 0.25 * 20.0: []}
        for _ in range(args.runs):
            for settle, measured in rates.items():
                begin = time.perf_counter()
                for case in timed:
                    track(manipulator, case, motors, settle=settle)
                measured.append(len(timed) / (time.perf_counter() - begin))
        for settle, measured in rates.items():
            print(
                f"native master, tracking at 20 rad/s, {len(timed)} cases run {args.runs} times (planning included, "
                f"{settle:g} s past T at 0.01 s steps): {min(measured):.0f} / {np.median(measured):.0f} / "
                f"{max(measured):.0f} cases/s (min / median / max)"
            )
        begin = time.perf_counter()
        for case in few:  # as tracking plans: within the motors' speed limits
            overrides = tracking_parameters(case, motors, TrackingSettings())
            manipulator.start(case, input_mode="tracking", overrides=overrides)
        print(
            f"planning alone (within the limits, as tracking plans): "
            f"{len(few) / (time.perf_counter() - begin):.0f} cases/s on these cases"
        )
        one = Case.from_degrees([5.0] * 4, [15.0] * 4, tolerance=1e-6, end_error_limit=math.radians(1e-3))
        tracked_one = track(manipulator, one, motors, settle=SETTLE)
        opened_one = cosimulate(manipulator, one, motors, settle=SETTLE, digital=True, native=True)
        print(
            f"Experiment 1 ({one.method}), 20 rad/s: tracking {rest_error(tracked_one):.2g} deg at rest, done "
            f"{tracked_one.done_time - one.T:.2f} s after T; open loop "
            f"{float(np.max(np.abs(np.degrees(opened_one.final_error)))):.2g} deg at T, "
            f"{rest_error(opened_one):.2g} at rest"
        )
        print(f"{len(failures)} co-simulations failed" + "".join(f"\n  {f}" for f in failures[:5]))


if __name__ == "__main__":
    main()
