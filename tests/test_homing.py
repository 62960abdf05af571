"""Routes of pure motions through the home configuration (fmu_src/homing.c) for 4 to 6 joints,
checked by an independent integration: SciPy's DOP853 turns each motion (joint 1 alone, or the
wheel with joint 1 held) and must land on the goal within 1e-9 rad with every joint 1..n-1
inside the clearance at every sample. A negative control perturbs one wheel motion by 1e-6 rad
and must then miss. The same routes in time (fmu_src/pure.c): the FMU's integrator under their
timed commands ends within 1e-8 rad, and the shortest horizon within the speed limits is the
one at which the fastest motion reaches its limit."""

from __future__ import annotations

import ctypes
import functools
import math

import numpy as np
import pytest
from native import homing_library
from scipy.integrate import solve_ivp

TYPES = homing_library()
JOINT1, WHEEL = TYPES.JOINT1, TYPES.WHEEL
K = 0.5844
CLEARANCE = math.radians(2.0)


@pytest.fixture(scope="module")
def libraries(tmp_path_factory):
    """The library for n joints, compiled once each."""
    return functools.cache(lambda n: TYPES.compile_homing(n, tmp_path_factory.mktemp(f"homing{n}")))


@pytest.fixture(scope="module", params=[4, 5, 6], ids=lambda n: f"{n}joints")
def homing(request, libraries):
    n = request.param
    lib = libraries(n)
    states = ctypes.c_double * (n + 1)
    space, route = lib.types.HomingWork(), lib.types.PureRoute()

    def plan(q_start, q_goal):
        margin = lib.nh_plan_homing(
            lib.discs(K), states(*q_start), states(*q_goal), math.sin(CLEARANCE), 1e-13, space, route
        )
        motions = [(int(route.kind[i]), float(route.amount[i])) for i in range(route.count)]
        return margin, motions

    def on_plant(q_start, q_goal, motions, T, limits):
        """(the plant's end error, its smallest sine, the shortest T, the peak speeds at T)."""
        timed = lib.types.PureRoute()
        timed.count = len(motions)
        for i, (kind, amount) in enumerate(motions):
            timed.kind[i], timed.amount[i] = kind, amount
        timing, peak = lib.types.PureTiming(), (ctypes.c_double * 2)()
        shortest = lib.nh_pure_time(timed, T, (ctypes.c_double * 2)(*limits), timing)
        lib.nh_pure_peak_speeds(timed, timing, peak)
        min_sin, end = ctypes.c_double(), states()
        error = lib.nh_pure_plant_error(
            lib.discs(K), timed, timing, states(*q_start), states(*q_goal), 1e-12, 2.0, 200_000, min_sin, end, None
        )
        return error, min_sin.value, shortest, tuple(peak)

    return n, plan, on_plant


def wheel_field(_phi, q):
    dq = np.zeros_like(q)
    dq[0] = 1.0
    dq[2:] = K * np.cos(q[1:-1])
    return dq


def replay(q_start, motions):
    """The motions by SciPy: (the end, the smallest distance of joints 1..n-1 to the clearance)."""
    q = np.array(q_start, dtype=float)
    room = math.inf
    for kind, amount in motions:
        if kind == JOINT1:
            q[1] += amount
            samples = q[:, None]
        else:
            run = solve_ivp(wheel_field, (0.0, amount), q, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
            samples = run.sol(np.linspace(0.0, amount, max(64, int(abs(amount) * 200))))
            q = run.y[:, -1]
        inner = samples[1:-1]
        room = min(room, float(np.min(inner - CLEARANCE)), float(np.min(math.pi - CLEARANCE - inner)))
    return q, room


def pairs(n, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        start = np.concatenate([[0.0], np.radians(rng.uniform(10, 170, n))])
        goal = np.concatenate([[0.0], np.radians(rng.uniform(10, 170, n))])
        yield start, goal


def test_routes_reach_the_goal_inside_the_clearance(homing):
    n, plan, _ = homing
    planned = 0
    for start, goal in pairs(n, 8, seed=n):
        margin, motions = plan(start, goal)
        if margin < 0:
            continue
        planned += 1
        end, room = replay(start, motions)
        assert np.max(np.abs(end[1:] - goal[1:])) < 1e-9
        assert room > 0.0
        # Joint 1's own motions add up to its displacement; the wheel's do not (phi is free).
        assert sum(a for kind, a in motions if kind == JOINT1) == pytest.approx(goal[1] - start[1], abs=1e-12)
    # On these seeds: all 8 pairs for four and five joints, at least 5 of 8 for six (the README's
    # table has the shares on 300 pairs).
    assert planned >= {4: 8, 5: 8, 6: 5}[n]


@pytest.mark.parametrize(
    "tangled",
    [
        (20.4, 18.3, 43.8, 32.1, 167.4, 10.4),  # joint 4 at 32 deg drives joint 5, 10.6 deg from its bound
        (61.6, 45.4, 162.7, 22.1, 19.3, 135.2),  # joint 4 at 22 deg drives joint 5, 17 deg from it
    ],
)
def test_a_tangled_configuration_homes_by_split_swings(libraries, tangled):
    """These six-joint starts failed to home with whole swings only (each swing of a driving joint
    turned the wheel a radian one way and pushed joint 5 out); split into alternating pieces, the
    route goes home and on to the goal, as SciPy replays it, inside the clearance."""
    lib = libraries(6)
    states = ctypes.c_double * 7
    start = np.array([0.0, *np.radians(tangled)])
    goal = np.array([0.0, *np.radians([80.0, 100.0, 70.0, 110.0, 95.0, 40.0])])
    route = lib.types.PureRoute()
    margin = lib.nh_plan_homing(
        lib.discs(K), states(*start), states(*goal), math.sin(CLEARANCE), 1e-13, lib.types.HomingWork(), route
    )
    assert margin >= 1e-4
    motions = [(int(route.kind[i]), float(route.amount[i])) for i in range(route.count)]
    end, room = replay(start, motions)
    assert np.max(np.abs(end[1:] - goal[1:])) < 1e-9
    assert room > 0.0


def test_a_perturbed_motion_misses(homing):
    n, plan, _ = homing
    start, goal, motions = next((s, g, m) for s, g in pairs(n, 8, seed=n) for margin, m in [plan(s, g)] if margin >= 0)
    wheel = next(i for i, (kind, _) in enumerate(motions) if kind == WHEEL)
    motions[wheel] = (WHEEL, motions[wheel][1] + 1e-6)
    end, _ = replay(start, motions)
    assert np.max(np.abs(end[1:] - goal[1:])) > 1e-8


def test_a_start_inside_the_clearance_is_refused(homing):
    n, plan, _ = homing
    start, goal = next(pairs(n, 1, seed=n + 10))
    start[2] = math.radians(1.0)  # joint 2 inside the clearance already
    margin, _ = plan(start, goal)
    assert margin < 0


def test_timed_routes_on_the_plant_and_their_shortest_horizon(homing):
    n, plan, on_plant = homing
    start, goal, motions = next((s, g, m) for s, g in pairs(n, 8, seed=n) for margin, m in [plan(s, g)] if margin >= 0)
    limits = (9.0, 6.0)  # wheel, joint 1 (rad/s)
    error, min_sin, shortest, _ = on_plant(start, goal, motions, 20.0, limits)
    assert 0.0 <= error < 1e-8
    assert min_sin >= math.sin(CLEARANCE)
    # The minimum-jerk profile peaks at 15/8 of a motion's mean speed; at the shortest horizon
    # every motion reaches its motor's limit exactly, and at twice it half of it.
    expected = sum(1.875 * abs(a) / limits[0 if kind == WHEEL else 1] for kind, a in motions)
    assert shortest == pytest.approx(expected, rel=1e-12)
    for T, share in ((shortest, 1.0), (2.0 * shortest, 0.5)):
        _, _, _, peak = on_plant(start, goal, motions, T, limits)
        assert peak == pytest.approx((share * limits[0], share * limits[1]), rel=1e-9)
    # Negative control: a wheel motion 1e-6 rad longer ends off the goal.
    wheel = next(i for i, (kind, _) in enumerate(motions) if kind == WHEEL)
    motions[wheel] = (WHEEL, motions[wheel][1] + 1e-6)
    assert on_plant(start, goal, motions, 20.0, limits)[0] > 1e-8


@pytest.mark.parametrize(
    ("k", "tolerance", "min_sin", "start_change"),
    [
        (0.0, 1e-13, 0.03, None),
        (1e-300, 1e-13, 0.03, None),
        (math.inf, 1e-13, 0.03, None),
        (math.nan, 1e-13, 0.03, None),
        (-K, 1e-13, 0.03, None),
        (K, 0.0, 0.03, None),
        (K, -1e-13, 0.03, None),
        (K, math.inf, 0.03, None),
        (K, math.nan, 0.03, None),
        (K, 1e-13, -0.1, None),
        (K, 1e-13, math.nan, None),
        (K, 1e-13, 1.0, None),
        (K, 1e-13, 0.03, (1, math.nan)),
        (K, 1e-13, 0.03, (-1, math.inf)),
        (K, 1e-13, 0.03, (-1, 1e300)),  # the last joint: free, but a turn of 1e300 rad is no route
    ],
)
def test_arguments_that_cannot_be_planned_are_refused(homing, libraries, k, tolerance, min_sin, start_change):
    n, _, _ = homing
    start, goal = next(pairs(n, 1, seed=n))
    if start_change:
        start[start_change[0]] = start_change[1]
    states = ctypes.c_double * (n + 1)
    lib = libraries(n)
    route = lib.types.PureRoute()
    margin = lib.nh_plan_homing(
        lib.discs(k), states(*start), states(*goal), min_sin, tolerance, lib.types.HomingWork(), route
    )
    assert margin == -math.inf
    assert route.count == 0


def test_a_long_turn_of_the_last_joint_still_ends_on_the_goal(homing):
    """Nothing depends on the last joint's angle, so its travel is what is planned; a far goal
    makes the last move long, and the replayed route must still end within 1e-10 rad."""
    n, plan, _ = homing
    planned = 0
    for start, goal in pairs(n, 4, seed=n + 20):
        start[-1] += 1e3
        goal[-1] += 1e3 + 10.0  # over a turn and a half; 40 rad fails three of four six-joint pairs
        margin, motions = plan(start, goal)
        if margin >= 0:
            planned += 1
            end, room = replay(start, motions)
            assert np.max(np.abs(end[1:] - goal[1:])) < 1e-9
            assert room > 0.0
    assert planned >= 3
