"""Routes of pure motions through the home configuration (fmu_src/homing.c) for n joints.

On seeded random pairs uniform in [--low, --high]^n deg (k = 0.5844, the 2 deg clearance): the
share planned, plan time (minimum / median / p99 / maximum), motions per route and their wheel
travel. Each route is then timed over --T (fmu_src/pure.c: minimum-jerk profiles, durations
shared for the default motors' speed limits) and verified as the FMU verifies a plan: the plant
integrated by the FMU's DOP853 at 1e-12 under the timed commands must end within 1e-8 rad of the
goal with joints 1..n-1 inside the clearance. Printed: the share verified, the median largest
motor speeds at --T, and the median shortest horizon within the motors' limits. The planner is
not in the FMU yet: this benchmark compiles it alone.
Run: python benchmarks/bench_homing.py [--joints 4,5,6,7,8] [--pairs 300] [--pairs-above-6 40]
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SOURCES = Path(__file__).resolve().parent.parent / "fmu_src"
K = 0.5844


def homing_library():
    """fmu_src/homing_library.py (homing.c and pure.c alone, with their ctypes types)."""
    spec = importlib.util.spec_from_file_location("homing_library", SOURCES / "homing_library.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


TYPES = homing_library()


def run(n: int, pairs: int, args: argparse.Namespace, work: Path) -> str:
    lib = TYPES.compile_homing(n, work)
    states = ctypes.c_double * (n + 1)
    space, route = lib.types.HomingWork(), lib.types.PureRoute()
    min_sin = math.sin(math.radians(args.clearance))
    rng = np.random.default_rng(args.seed)
    times, motions, travel, errors = [], [], [], []
    timing, limits = lib.types.PureTiming(), (ctypes.c_double * 2)(args.speed_limit, args.speed_limit)
    peaks, shortest = [], []
    planned = verified = 0
    for done in range(1, pairs + 1):
        start = np.concatenate([[0.0], np.radians(rng.uniform(args.low, args.high, n))])
        goal = np.concatenate([[0.0], np.radians(rng.uniform(args.low, args.high, n))])
        begin = time.perf_counter()
        margin = lib.nh_plan_homing(lib.discs(K), states(*start), states(*goal), min_sin, 1e-13, space, route)
        times.append(time.perf_counter() - begin)
        if margin >= 0.0:
            q = states(*start)
            lib.nh_homing_apply(lib.discs(K), route, 0, route.count, min_sin, 1e-13, q)
            errors.append(float(np.max(np.abs(np.array(q[1:]) - goal[1:]))))
            planned += 1
            motions.append(route.count)
            wheel = [abs(route.amount[i]) for i in range(route.count) if route.kind[i] == TYPES.WHEEL]
            travel.append(sum(wheel))
            shortest.append(lib.nh_pure_time(route, args.T, limits, timing))
            peak, plant_min_sin, end = (ctypes.c_double * 2)(), ctypes.c_double(), states()
            lib.nh_pure_peak_speeds(route, timing, peak)
            peaks.append(tuple(peak))
            ends = states(*start), states(*goal)
            error = lib.nh_pure_plant_error(
                lib.discs(K), route, timing, *ends, 1e-12, 2.0, 200_000, plant_min_sin, end, None
            )
            verified += 0.0 <= error <= 1e-8 and plant_min_sin.value >= min_sin
        if done % max(1, pairs // 10) == 0:
            print(f"  {n} joints: {done} of {pairs} pairs, {planned} planned", file=sys.stderr, flush=True)
    ms = np.array(times) * 1e3
    return (
        f"| {n} | {pairs} | {planned / pairs:.1%} | {ms.min():.2g} / {np.median(ms):.3g} / "
        f"{np.percentile(ms, 99):.3g} / {ms.max():.3g} ms | {np.median(motions) if motions else 0:.0f} | "
        f"{np.median(travel) if travel else 0:.0f} rad | {max(errors) if errors else 0:.1e} rad | "
        f"{verified / pairs:.1%} | {median(peaks, 0):.3g} / {median(peaks, 1):.3g} rad/s | {median(shortest):.3g} s |"
    )


def median(values: list, column: int | None = None) -> float:
    if not values:
        return math.nan
    return float(np.median([v[column] for v in values] if column is not None else values))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--joints", default="4,5,6,7,8")
    parser.add_argument("--pairs", type=int, default=300)
    parser.add_argument("--pairs-above-6", type=int, default=40, help="pairs for 7 and 8 joints (seconds a plan)")
    parser.add_argument("--low", type=float, default=10.0, help="deg")
    parser.add_argument("--high", type=float, default=170.0, help="deg")
    parser.add_argument("--clearance", type=float, default=2.0, help="deg")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--T", type=float, default=20.0, help="s")
    parser.add_argument(
        "--speed-limit", type=float, default=None, help="rad/s, both motors (default: the default motors' limit)"
    )
    args = parser.parse_args()
    if args.speed_limit is None:
        from nhstudy.motors import MotorParameters, speed_limit

        args.speed_limit = speed_limit(MotorParameters())
    lines = [
        "| n | pairs | planned | plan time, min / median / p99 / max | motions (median) "
        f"| wheel travel (median) | largest end error | verified at T = {args.T:g} s | largest u1 / u2 (median) "
        f"| shortest T within {args.speed_limit:.3g} rad/s (median) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory(prefix="bench-homing-") as work:
        for n in (int(x) for x in args.joints.split(",")):
            lines.append(run(n, args.pairs if n <= 6 else args.pairs_above_6, args, Path(work)))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
