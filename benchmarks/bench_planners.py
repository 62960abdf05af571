"""Planner methods on seeded random start/goal pairs: feasible share, plan time, end error, failures.

Each pair is planned by the FMU, which verifies every plan by integrating the plant (Eq. 2)
under its commands: feasible means inside Eq. 10's domain with sin th1..th3 >= sin(clearance)
all along, and the plant within --end-error-limit of the goal. The benchmark then steps the FMU
over the horizon and checks the plant's end error there too. Newton runs at its default
tolerance 1e-12 (at the paper's 1e-6 its plans miss the 1e-8 rad limit).
Plan time is the FMU's initialization (planning and verification), timed from Python; the
Python/ctypes share of it is the "baseline" row (a plan the FMU refuses at once).
With --joints N (or a list, e.g. --joints 2,3,4,5,6,7,8) the pairs have N angles and each N
runs through its own FMU; the table then says N and the median friction-wheel excursion |S|.
Run: python benchmarks/bench_planners.py [--pairs 10000] [--low 10] [--high 170] [--k 0.5844] [--T 20]
     [--joints 4]
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import time

import numpy as np

from nhstudy import METHODS, Case, Manipulator
from nhstudy.errors import FMUError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pairs", type=int, default=10_000)
    parser.add_argument("--low", type=float, default=10.0, help="deg")
    parser.add_argument("--high", type=float, default=170.0, help="deg")
    parser.add_argument("--k", type=float, default=0.5844)
    parser.add_argument("--T", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--clearance", type=float, default=2.0, help="deg")
    parser.add_argument("--end-error-limit", type=float, default=1e-8, help="rad")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--joints", default="4", help="joint count n, or a comma-separated list of them")
    args = parser.parse_args()
    for n in (int(value) for value in args.joints.split(",")):
        run(args, n)


def run(args: argparse.Namespace, n: int) -> None:
    rng = np.random.default_rng(args.seed)
    starts = rng.uniform(args.low, args.high, (args.pairs, n))
    goals = rng.uniform(args.low, args.high, (args.pairs, n))
    settings = {
        "k": args.k,
        "T": args.T,
        "joint_clearance": np.radians(args.clearance),
        "end_error_limit": args.end_error_limit,
    }
    methods = args.methods.split(",")
    print(
        f"{args.pairs} pairs uniform in [{args.low:g}, {args.high:g}] deg^{n}, k = {args.k}, T = {args.T} s, "
        f"seed {args.seed}, clearance {args.clearance:g} deg, end error limit {args.end_error_limit:g} rad"
    )
    print(
        "| n | method | feasible | median plan time | p99 plan time | worst plan time | median abs S (feasible) "
        "| median wheel travel (feasible) | homing routes | median end error (verified) | failures |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    feasible_by_method = {}
    limit = args.end_error_limit
    with Manipulator(joints=n) as manipulator:
        for method in methods:
            times, errors, reasons, feasible, excursions = [], [], collections.Counter(), [], []
            travels, homing = [], 0
            for start, goal in zip(starts, goals, strict=True):
                case = Case.from_degrees(start, goal, method=method, **settings)
                began = time.perf_counter()
                plan = manipulator.start(case, stop_time=args.T)
                times.append(time.perf_counter() - began)
                if plan.feasible:
                    manipulator.step(0.0, args.T)
                    final = np.array(manipulator.read([f"theta{j}" for j in range(1, n + 1)]))
                    stepped = np.max(np.abs(final - np.radians(goal)))
                    if not stepped <= limit:  # the FMU's own check and its run must agree
                        raise SystemExit(
                            f"{method}: verified {plan.end_error:.3g} rad but ran to {stepped:.3g} "
                            f"rad for {start} -> {goal}"
                        )
                    errors.append(plan.end_error)
                    excursions.append(abs(plan.s))
                    travels.append(plan.wheel_travel)
                    homing += plan.homing
                    feasible.append(True)
                else:
                    reasons[failure_reason(plan, case)] += 1
                    feasible.append(False)
            feasible_by_method[method] = np.array(feasible)
            failures = ", ".join(f"{n} {r}" for r, n in reasons.most_common()) or "none"
            median_error = f"{np.median(errors):.1e} rad" if errors else "-"
            median_excursion = f"{np.median(excursions):.1f} rad" if excursions else "-"
            median_travel = f"{np.median(travels):.1f} rad" if travels else "-"
            print(
                f"| {n} | {method} | {np.mean(feasible):.2%} | {1e3 * np.median(times):.3f} ms | "
                f"{1e3 * np.percentile(times, 99):.2f} ms | {1e3 * np.max(times):.1f} ms | {median_excursion} | "
                f"{median_travel} | {homing} | {median_error} | {failures} |",
                flush=True,
            )
        baseline = []
        for _ in range(200):  # theta1 at 0: refused by the parameter check before any planning
            began = time.perf_counter()
            with contextlib.suppress(FMUError):  # the refusal is the point
                manipulator.start(Case(theta_start=(0.0,) + (1.0,) * (n - 1), theta_goal=(1.0,) * n), stop_time=args.T)
            baseline.append(time.perf_counter() - began)
        print(
            f"| {n} | baseline (refused at once) | - | {1e3 * np.median(baseline):.3f} ms | "
            f"{1e3 * np.percentile(baseline, 99):.2f} ms | {1e3 * np.max(baseline):.1f} ms | - | - | - | - | - |"
        )
    for method in ("family", "scp", "robust"):
        for paper in ("newton", "exact"):
            if method in feasible_by_method and paper in feasible_by_method:
                lost = int(np.sum(feasible_by_method[paper] & ~feasible_by_method[method]))
                print(f"pairs feasible for {paper} but not for {method}: {lost}")


def failure_reason(plan, case: Case) -> str:
    """Why the FMU refused a plan, from its outputs, in the order it checks."""
    if not plan.converged:
        return "did not converge"
    if plan.domain_margin <= 0:
        return "leaves Eq. 10's domain"
    if plan.min_sin < np.sin(case.joint_clearance):
        return "inside the clearance"
    if plan.end_error < 0:
        return "plant integration failed"
    return "plant misses the goal"


if __name__ == "__main__":
    main()
