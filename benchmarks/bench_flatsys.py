"""Our planners beside what a user would pick instead: python-control's flatsys.point_to_point.

The chained form (z1 = phi, z2' = v2, z_{c+1}' = z_c v1) is differentially flat with the flat
outputs y1 = z1 and y2 = z5: with v1 = y1' != 0, z4 = y2' / y1', z3 = z4' / y1', z2 = z3' / y1'
and v2 = z2'. The benchmark derives that map with SymPy once, hands it to flatsys as a FlatSystem
and asks point_to_point for a path from each start to each goal in T, with a polynomial basis.
phi's end is free in our problem but a state flatsys must be given, so each pair tries a list of
friction-wheel travels s (z1 at T) with v1 = s / T at both ends. The first that passes is taken.
The timer covers point_to_point over every try (not the Python verification between tries).
Once with no constraints (a linear solve), once with the joints held
inside the 2 deg clearance at the collocation points (scipy's SLSQP, much slower, on fewer pairs).

Every flatsys plan is verified as our own are: the plant (Eq. 2) is integrated under the motor
speeds the plan commands (u1 = v1, u2 from the corrected input transform at the planned angles)
by SciPy's DOP853 at 1e-12. It must end within 1e-8 rad of the goal and keep every sample within
the clearance. The FMU's planners (newton, exact, robust) run on the same seeded pairs, verified
by the FMU itself. Prints valid share, median and p90 plan time.

    python benchmarks/bench_flatsys.py --pairs 200 --constrained-pairs 30
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import control.flatsys as flatsys
import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import NonlinearConstraint

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from oracle import chained, inverse, u2_corrected  # the tests' independent NumPy model

from nhstudy.case import Case
from nhstudy.runner import Manipulator

ORDER = 5  # derivatives of each flat output in its flag: y2 needs up to the 4th (v2 enters there)
# rad of phi tried, in this order: a user's sweep from small to large (flatsys's valid paths on
# random pairs mostly need 8 or 16 rad)
TRAVELS = (0.25, -0.25, 0.5, -0.5, 1.0, -1.0, 2.0, -2.0, 4.0, -4.0, 8.0, -8.0, 16.0, -16.0)
END_ERROR = 1e-8  # rad, as our plans' end_error_limit
CLEARANCE = math.radians(2.0)
SAMPLES = 400  # along the path, for the clearance check


def flat_maps():
    """forward(x, u) -> flag and reverse(flag) -> (x, u), derived symbolically once."""
    t = sp.symbols("t")
    y1, y2 = sp.Function("y1")(t), sp.Function("y2")(t)
    v1 = y1.diff(t)
    z4 = y2.diff(t) / v1
    z3 = z4.diff(t) / v1
    z2 = z3.diff(t) / v1
    v2 = z2.diff(t)
    flags = [sp.symbols(f"a0:{ORDER}"), sp.symbols(f"b0:{ORDER}")]
    substitutions = {}
    for function, symbols in zip((y1, y2), flags, strict=True):
        for order in range(ORDER - 1, 0, -1):  # highest first, so no lower derivative is caught inside
            substitutions[function.diff(t, order)] = symbols[order]
        substitutions[function] = symbols[0]
    expressions = [sp.simplify(e.subs(substitutions)) for e in (y1, z2, z3, z4, y2, v1, v2)]
    reverse_numeric = sp.lambdify([*flags[0], *flags[1]], expressions, "math")

    def forward(x, u, params=None):
        z1, z2_, z3_, z4_, z5 = x
        a, b = u
        return [np.array([z1, a, 0.0, 0.0, 0.0]), np.array([z5, z4_ * a, z3_ * a**2, z2_ * a**3, b * a**3])]

    def reverse(flag, params=None):
        values = reverse_numeric(*flag[0], *flag[1])
        return np.array(values[:5]), np.array(values[5:])

    return forward, reverse


def verified(k: float, start: np.ndarray, goal: np.ndarray, trajectory, T: float) -> bool:
    """Integrate the plant under the plan's motor speeds: ends within END_ERROR, keeps the clearance."""
    times = np.linspace(0.0, T, SAMPLES)
    x, _ = trajectory.eval(times)
    with np.errstate(invalid="ignore"):  # outside Eq. 10's arccos range: NaN, caught below
        planned = [inverse(k, x[1:, i]) for i in range(SAMPLES)]
    if not np.all(np.isfinite(planned)):
        return False  # the planned z leaves the range of Eq. 10's arccos: outside the domain
    planned_angles = np.array(planned)[:, :3]
    if np.any(planned_angles < CLEARANCE) or np.any(planned_angles > math.pi - CLEARANCE):
        return False

    def derivative(t, q):
        z, v = trajectory.eval(np.array([t]))
        u1 = float(v[0, 0])
        u2 = u2_corrected(k, inverse(k, z[1:, 0]), u1, float(v[1, 0]))
        return [u1, u2, k * math.cos(q[1]) * u1, k * math.cos(q[2]) * u1, k * math.cos(q[3]) * u1]

    solution = solve_ivp(derivative, (0.0, T), [0.0, *start], method="DOP853", rtol=1e-12, atol=1e-14)
    if not solution.success:
        return False
    return float(np.max(np.abs(solution.y[1:, -1] - goal))) <= END_ERROR


def flatsys_plan(system, k, start, goal, T, constrained: bool) -> tuple[bool, float]:
    """Whether a try passes, and the seconds point_to_point took over all tries (the Python
    verification between tries is not counted: ours runs in C inside the plan time)."""
    z_start, z_goal = chained(k, start), chained(k, goal)
    low, high = math.cos(math.pi - CLEARANCE), math.cos(CLEARANCE)

    def joint_cosines(x, u):  # the arccos arguments of Eq. 10: inside [cos 178, cos 2] keeps the clearance
        z2, z3, z4 = x[1], x[2], x[3]
        c3 = z4 / k
        s3 = math.sqrt(max(1e-12, 1.0 - c3 * c3))
        c2 = -z3 / (k**2 * s3)
        s2 = math.sqrt(max(1e-12, 1.0 - c2 * c2))
        return [(z2 / k**3 + c3 * c2**2) / (s2 * s3), c2, c3]

    planning = 0.0
    for travel in TRAVELS:
        speed = travel / T
        options = {}
        if constrained:
            options = {
                "basis": flatsys.PolyFamily(12, T),
                "timepts": np.linspace(0.0, T, 30),
                "trajectory_constraints": [(NonlinearConstraint, joint_cosines, [low] * 3, [high] * 3)],
            }
        else:
            options = {"basis": flatsys.PolyFamily(2 * ORDER, T), "timepts": T}
        began = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                trajectory = flatsys.point_to_point(
                    system,
                    options.pop("timepts"),
                    [0.0, *z_start],
                    [speed, 0.0],
                    [travel, *z_goal],
                    [speed, 0.0],
                    **options,
                )
        except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
            planning += time.perf_counter() - began
            continue
        planning += time.perf_counter() - began
        if verified(k, start, goal, trajectory, T):
            return True, planning
    return False, planning


def self_check(system, k: float, T: float) -> None:
    """The positive control: given the end speeds of our exact plan for the paper's Experiment 2,
    flatsys's unique degree-9 interpolant is that plan (its flat outputs are polynomials of degree
    1 and 6), and the verification passes it; so a 0% below is flatsys's, not the harness's."""
    case = Case.from_degrees([20.0] * 4, [10.0] * 4, k=k, T=T, method="exact")
    with Manipulator() as manipulator:
        b1, b2, b3, b4 = manipulator.start(case).b[:4]
    start, goal = np.array(case.theta_start), np.array(case.theta_goal)
    trajectory = flatsys.point_to_point(
        system,
        T,
        [0.0, *chained(k, start)],
        [b1, b2],
        [b1 * T, *chained(k, goal)],
        [b1, b2 + b3 * T + b4 * T**2],
        basis=flatsys.PolyFamily(2 * ORDER, T),
    )
    if not verified(k, start, goal, trajectory, T):
        raise SystemExit("self-check failed: flatsys did not reproduce the exact plan of Experiment 2")
    print("self-check: given our exact plan's end speeds, flatsys reproduces Experiment 2's plan and it verifies")


def summary(label: str, valid: list[bool], seconds: list[float]) -> str:
    ms = 1e3 * np.array(seconds)
    return (
        f"| {label} | {len(valid)} | {np.mean(valid):.1%} | {np.median(ms):.3g} ms | {np.percentile(ms, 90):.3g} ms |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=200)
    parser.add_argument("--constrained-pairs", type=int, default=30)
    parser.add_argument("--seed", type=int, default=99)
    parser.add_argument("--k", type=float, default=0.5844)
    parser.add_argument("--T", type=float, default=20.0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    pairs = [(np.radians(rng.uniform(10, 170, 4)), np.radians(rng.uniform(10, 170, 4))) for _ in range(args.pairs)]
    forward, reverse = flat_maps()
    system = flatsys.FlatSystem(forward, reverse, inputs=2, states=5)
    self_check(system, args.k, args.T)
    print(
        f"{args.pairs} seeded pairs (seed {args.seed}) in [10, 170] deg^4, k = {args.k}, T = {args.T} s; "
        f"valid: the plant ends within {END_ERROR:g} rad and keeps the 2 deg clearance"
    )
    print("| planner | pairs | valid | median plan time | p90 plan time |")
    print("|---|---|---|---|---|")
    with Manipulator() as manipulator:
        for method in ("newton", "exact", "robust"):
            valid, seconds = [], []
            for start, goal in pairs:
                case = Case(theta_start=tuple(start), theta_goal=tuple(goal), k=args.k, T=args.T, method=method)
                began = time.perf_counter()
                plan = manipulator.start(case)
                seconds.append(time.perf_counter() - began)
                valid.append(plan.feasible)
            print(summary(method, valid, seconds), flush=True)
    for label, count, constrained in (
        ("flatsys, no constraints", args.pairs, False),
        ("flatsys, clearance constraints (SLSQP)", args.constrained_pairs, True),
    ):
        valid, seconds = [], []
        for i, (start, goal) in enumerate(pairs[:count]):
            ok, planning = flatsys_plan(system, args.k, start, goal, args.T, constrained)
            valid.append(ok)
            seconds.append(planning)
            print(f"\r{label}: {i + 1}/{count}", end="", file=sys.stderr, flush=True)
        print("\r" + " " * 60 + "\r", end="", file=sys.stderr)
        print(summary(label, valid, seconds), flush=True)


if __name__ == "__main__":
    main()
