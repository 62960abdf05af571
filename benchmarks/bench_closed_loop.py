"""Closed-loop execution on real motor loops: open loop against the FMU's tracking controller.

Seeded random pairs in [10, 170] deg^4, robust plans, T = 20 s, the default motors (20 rad/s
speed loops), the Python co-simulation master at 0.01 s steps. Prints the largest joint error
at rest for each control mode (min / median / p90 / max, and the shares within 1e-3 and 1e-2
deg), the extra time tracking takes after T, and the cases/s of each.

    python benchmarks/bench_closed_loop.py --pairs 100 --bandwidth 20
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nhstudy.case import Case
from nhstudy.cosim import cosimulate, track
from nhstudy.motors import MotorParameters
from nhstudy.runner import Manipulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--bandwidth", type=float, default=20.0, help="rad/s of both speed loops")
    parser.add_argument("--settle", type=float, default=8.0, help="s after T")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    motors = (MotorParameters(bandwidth=args.bandwidth), MotorParameters(bandwidth=args.bandwidth))
    errors: dict[str, list[float]] = {"open": [], "track": []}
    seconds = {"open": 0.0, "track": 0.0}
    extra: list[float] = []
    planned = 0
    with Manipulator() as manipulator:
        for i in range(args.pairs):
            case = Case.from_degrees(rng.uniform(10, 170, 4), rng.uniform(10, 170, 4), method="robust")
            if not manipulator.start(case).feasible:
                continue
            planned += 1
            begin = time.perf_counter()
            opened = cosimulate(manipulator, case, motors, settle=args.settle)
            seconds["open"] += time.perf_counter() - begin
            begin = time.perf_counter()
            tracked = track(manipulator, case, motors, settle=args.settle)
            seconds["track"] += time.perf_counter() - begin
            errors["open"].append(float(np.max(np.abs(np.degrees(opened.rest_error)))))
            errors["track"].append(float(np.max(np.abs(np.degrees(tracked.rest_error)))))
            extra.append(tracked.done_time - case.T)
            print(f"\r{i + 1}/{args.pairs}", end="", flush=True)
    print(f"\n{planned} of {args.pairs} pairs planned; bandwidth {args.bandwidth} rad/s; error at rest (deg):")
    print("| control | min | median | p90 | max | within 1e-3 deg | within 1e-2 deg | cases/s |")
    print("|---|---|---|---|---|---|---|---|")
    for mode, values in errors.items():
        e = np.array(values)
        print(f"| {mode} | {e.min():.2g} | {np.median(e):.2g} | {np.percentile(e, 90):.2g} | {e.max():.2g} | "
              f"{np.mean(e < 1e-3):.0%} | {np.mean(e < 1e-2):.0%} | {len(e) / seconds[mode]:.1f} |")
    finite = np.array([x for x in extra if np.isfinite(x)])
    if finite.size:
        print(f"tracking: extra time after T median {np.median(finite):.2f} s, max {finite.max():.2f} s "
              f"({finite.size} of {len(extra)} said done)")


if __name__ == "__main__":
    main()
