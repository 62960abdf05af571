"""Planner methods on seeded random start/goal pairs: feasible share, plan time, end error, failures.

Each pair is planned by the FMU (Newton, closed form, family) and verified by integrating the
plant (Eq. 2) under the plan's commands inside the FMU; the end error is the plant's.
Plan time is the FMU's initialization (fmi2ExitInitializationMode), timed from Python.
Run: python benchmarks/bench_planners.py [--pairs 10000] [--low 10] [--high 170] [--k 0.5844] [--T 20]
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np

from nhstudy import METHODS, Case, Manipulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pairs", type=int, default=10_000)
    parser.add_argument("--low", type=float, default=10.0, help="deg")
    parser.add_argument("--high", type=float, default=170.0, help="deg")
    parser.add_argument("--k", type=float, default=0.5844)
    parser.add_argument("--T", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    starts = rng.uniform(args.low, args.high, (args.pairs, 4))
    goals = rng.uniform(args.low, args.high, (args.pairs, 4))
    print(f"{args.pairs} pairs uniform in [{args.low:g}, {args.high:g}] deg^4, k = {args.k}, T = {args.T} s, "
          f"seed {args.seed}")
    print("| method | feasible | median plan time | p99 plan time | median end error (verified) | failures |")
    print("|---|---|---|---|---|---|")
    feasible_by_method = {}
    with Manipulator() as manipulator:
        for method in METHODS:
            times, errors, reasons, feasible = [], [], collections.Counter(), []
            for start, goal in zip(starts, goals, strict=True):
                case = Case.from_degrees(start, goal, k=args.k, T=args.T, method=method)
                began = time.perf_counter()
                plan = manipulator.start(case, stop_time=args.T)
                times.append(time.perf_counter() - began)
                if plan.feasible:
                    manipulator.step(0.0, args.T)
                    final = np.array(manipulator.read([f"theta{j}" for j in range(1, 5)]))
                    errors.append(np.max(np.abs(final - np.radians(goal))))
                    feasible.append(True)
                else:
                    reasons["did not converge" if not plan.converged else "leaves Eq. 10's domain"] += 1
                    feasible.append(False)
            feasible_by_method[method] = np.array(feasible)
            failures = ", ".join(f"{n} {r}" for r, n in reasons.most_common()) or "none"
            print(f"| {method} | {np.mean(feasible):.1%} | {1e3 * np.median(times):.3f} ms | "
                  f"{1e3 * np.percentile(times, 99):.3f} ms | {np.median(errors):.1e} rad | {failures} |")
    for method in ("family", "robust"):
        for paper in ("newton", "exact"):
            lost = int(np.sum(feasible_by_method[paper] & ~feasible_by_method[method]))
            print(f"pairs feasible for {paper} but not for {method}: {lost}")


if __name__ == "__main__":
    main()
