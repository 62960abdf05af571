"""Routes of pure motions through the home configuration (fmu_src/homing.c) for n joints.

On seeded random pairs uniform in [--low, --high]^n deg (k = 0.5844, the 2 deg clearance): the
share planned, plan time (minimum / median / p99 / maximum), motions per route and their wheel
travel. Each planned route is replayed by the plant's own flows from the start, and its end
error reported (it must be far below the 1e-8 rad that a plan may miss by). The planner is not
in the FMU yet: this benchmark compiles it alone.
Run: python benchmarks/bench_homing.py [--joints 4,5,6,7,8] [--pairs 300] [--pairs-above-6 40]
"""

from __future__ import annotations

import argparse
import ctypes
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SOURCES = Path(__file__).resolve().parent.parent / "fmu_src"
MAX_MOTIONS = 4096  # NH_PURE_MAX_MOTIONS in homing.h
K = 0.5844


class PureRoute(ctypes.Structure):
    _fields_ = [
        ("count", ctypes.c_int),
        ("kind", ctypes.c_ubyte * MAX_MOTIONS),
        ("amount", ctypes.c_double * MAX_MOTIONS),
    ]


class HomingWork(ctypes.Structure):
    _fields_ = [(name, PureRoute) for name in ("start_home", "goal_home", "last", "scratch", "prefix")]


def library(n: int, work: Path) -> ctypes.CDLL:
    (work / "variables.h").write_text(f"#define NH_JOINTS {n}\n")
    target = work / f"homing{n}.so"
    sources = [str(SOURCES / name) for name in ("homing.c", "flow.c")]
    command = ["cc", "-std=c99", "-O2", "-fPIC", "-shared", f"-I{work}", f"-I{SOURCES}", *sources, "-o", str(target)]
    subprocess.run([*command, "-lm"], check=True)
    lib = ctypes.CDLL(str(target))
    states = ctypes.c_double * (n + 1)
    lib.nh_plan_homing.restype = ctypes.c_double
    lib.nh_plan_homing.argtypes = [ctypes.c_double, states, states, ctypes.c_double, ctypes.c_double]
    lib.nh_plan_homing.argtypes += [ctypes.POINTER(HomingWork), ctypes.POINTER(PureRoute)]
    lib.nh_homing_apply.restype = ctypes.c_double
    lib.nh_homing_apply.argtypes = [ctypes.c_double, ctypes.POINTER(PureRoute), ctypes.c_int, ctypes.c_int]
    lib.nh_homing_apply.argtypes += [ctypes.c_double, ctypes.c_double, states]
    return lib


def run(n: int, pairs: int, args: argparse.Namespace, work: Path) -> str:
    lib = library(n, work)
    states = ctypes.c_double * (n + 1)
    space, route = HomingWork(), PureRoute()
    min_sin = math.sin(math.radians(args.clearance))
    rng = np.random.default_rng(args.seed)
    times, motions, travel, errors = [], [], [], []
    planned = 0
    for done in range(1, pairs + 1):
        start = np.concatenate([[0.0], np.radians(rng.uniform(args.low, args.high, n))])
        goal = np.concatenate([[0.0], np.radians(rng.uniform(args.low, args.high, n))])
        begin = time.perf_counter()
        margin = lib.nh_plan_homing(K, states(*start), states(*goal), min_sin, 1e-13, space, route)
        times.append(time.perf_counter() - begin)
        if margin >= 0.0:
            q = states(*start)
            lib.nh_homing_apply(K, route, 0, route.count, min_sin, 1e-13, q)
            errors.append(float(np.max(np.abs(np.array(q[1:]) - goal[1:]))))
            planned += 1
            motions.append(route.count)
            wheel = [abs(route.amount[i]) for i in range(route.count) if route.kind[i] == 1]
            travel.append(sum(wheel))
        if done % max(1, pairs // 10) == 0:
            print(f"  {n} joints: {done} of {pairs} pairs, {planned} planned", file=sys.stderr, flush=True)
    ms = np.array(times) * 1e3
    return (
        f"| {n} | {pairs} | {planned / pairs:.1%} | {ms.min():.2g} / {np.median(ms):.3g} / "
        f"{np.percentile(ms, 99):.3g} / {ms.max():.3g} ms | {np.median(motions) if motions else 0:.0f} | "
        f"{np.median(travel) if travel else 0:.0f} rad | {max(errors) if errors else 0:.1e} rad |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--joints", default="4,5,6,7,8")
    parser.add_argument("--pairs", type=int, default=300)
    parser.add_argument("--pairs-above-6", type=int, default=40, help="pairs for 7 and 8 joints (seconds a plan)")
    parser.add_argument("--low", type=float, default=10.0, help="deg")
    parser.add_argument("--high", type=float, default=170.0, help="deg")
    parser.add_argument("--clearance", type=float, default=2.0, help="deg")
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    lines = [
        "| n | pairs | planned | plan time, min / median / p99 / max | motions (median) "
        "| wheel travel (median) | largest end error |",
        "|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory(prefix="bench-homing-") as work:
        for n in (int(x) for x in args.joints.split(",")):
            lines.append(run(n, args.pairs if n <= 6 else args.pairs_above_6, args, Path(work)))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
