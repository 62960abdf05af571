"""Homing routes in the FMU (method homing, and robust from five joints on), against oracles that
share none of the FMU's integration: SciPy's DOP853 integrates Eq. 2 in time under the timed
commands (the minimum-jerk profile written out here) of the route that homing.c plans for the
same request, and must agree with the FMU's plant at every communication point within 1e-8 rad;
a wheel motion 1e-6 rad off must not (the negative control). Saving and restoring the FMU's
state mid-route, other communication grids and the deviation mode's DOP853 must all give the
same plant; the tracking controller runs such a route motion by motion."""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import math

import numpy as np
import pytest
from native import homing_library
from scipy.integrate import solve_ivp

from nhstudy import Case, Manipulator

TYPES = homing_library()
K = 0.5844
LIMITS = (9.0, 7.0)  # rad/s: u1 (the wheel), u2 (joint 1)


@functools.cache
def library(n: int, work: str):
    from pathlib import Path

    return TYPES.compile_homing(n, Path(work))


def seeded_case(n: int, seed: int, method: str = "homing", limits: tuple[float, float] = LIMITS) -> Case:
    rng = np.random.default_rng(seed)
    start, goal = rng.uniform(20, 160, n), rng.uniform(20, 160, n)
    return Case.from_degrees(start, goal, method=method, k=K, u1_limit=limits[0], u2_limit=limits[1])


def planned_route(lib, case: Case):
    """The motions and their offsets in time, as homing.c and pure.c make them for the case."""
    n = case.joints
    states = ctypes.c_double * (n + 1)
    route, timing, work = lib.types.PureRoute(), lib.types.PureTiming(), lib.types.HomingWork()
    start, goal = states(0.0, *case.theta_start), states(0.0, *case.theta_goal)
    margin = lib.nh_plan_homing(lib.discs(case.ratios), start, goal, math.sin(case.joint_clearance), 1e-13, work, route)
    assert margin > 0.0
    lib.nh_pure_time(route, case.T, (ctypes.c_double * 2)(*LIMITS), timing)
    motions = [(int(route.kind[i]), float(route.amount[i])) for i in range(route.count)]
    return motions, [timing.offset[i] for i in range(route.count + 1)]


def commands(motions, offsets, t: float) -> tuple[float, float]:
    """u1, u2 at t: the motion in force turns its motor along 10 r^3 - 15 r^4 + 6 r^5."""
    i = int(np.searchsorted(offsets, t, side="right")) - 1
    if i < 0 or i >= len(motions):
        return 0.0, 0.0
    duration = offsets[i + 1] - offsets[i]
    r = (t - offsets[i]) / duration
    speed = motions[i][1] * 30.0 * r * r * (1.0 - r) ** 2 / duration
    return (speed, 0.0) if motions[i][0] == TYPES.WHEEL else (0.0, speed)


def scipy_plant(case: Case, motions, offsets, times) -> np.ndarray:
    """phi, theta1..thetan at `times` by SciPy, motion by motion (no step across a join)."""
    q = np.array([0.0, *case.theta_start])
    out = np.empty((len(times), len(q)))
    ratios = np.array(case.ratios)

    def derivative(t, x):
        u1, u2 = commands(motions, offsets, min(max(t, offsets[i]), offsets[i + 1] - 1e-15))
        return [u1, u2, *(ratios * np.cos(x[1:-1]) * u1)]

    times = np.asarray(times)
    for i in range(len(motions)):
        inside = (times >= offsets[i]) & (times <= offsets[i + 1])
        if offsets[i + 1] > offsets[i]:
            run = solve_ivp(
                derivative, (offsets[i], offsets[i + 1]), q, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True
            )
            if inside.any():
                out[inside] = run.sol(times[inside]).T
            q = run.y[:, -1]
    out[times >= offsets[-1]] = q
    return out


@pytest.fixture(scope="module")
def five(tmp_path_factory):
    """A five-joint homing case, its route, the FMU's run and SciPy's."""
    case = seeded_case(5, seed=13)
    lib = library(5, str(tmp_path_factory.mktemp("homing5")))
    motions, offsets = planned_route(lib, case)
    with Manipulator(joints=5) as manipulator:
        result = manipulator.run(case, output_interval=0.05)
    times = result.column("time")
    oracle = scipy_plant(case, motions, offsets, times)
    return case, motions, offsets, result, oracle


def test_the_fmu_plans_the_route_homing_c_plans(five):
    case, motions, _, result, _ = five
    plan = result.plan
    assert plan.homing and plan.feasible and plan.segments == len(motions) > 20
    assert plan.b == (0.0,) * 5
    wheel = [abs(a) for kind, a in motions if kind == TYPES.WHEEL]
    assert plan.wheel_travel == pytest.approx(sum(wheel), rel=1e-12)
    # every motion reaches the same share of its motor's limit: the fastest motor is at the ratio
    shortest = sum(1.875 * abs(a) / LIMITS[kind == TYPES.JOINT1] for kind, a in motions)
    assert plan.horizon_min == pytest.approx(shortest, rel=1e-12)
    assert max(plan.max_abs_u) == pytest.approx(max(LIMITS) * shortest / case.T, rel=1e-9)


def test_the_fmu_plant_agrees_with_scipy_under_the_timed_commands(five):
    case, motions, offsets, result, oracle = five
    names = ["phi", *[f"theta{j}" for j in range(1, 6)]]
    fmu = np.column_stack([result.column(name) for name in names])
    assert np.max(np.abs(fmu - oracle)) < 1e-8
    assert np.max(np.abs(fmu[-1, 1:] - np.array(case.theta_goal))) < 1e-8
    # the commands the FMU reports are the profile's
    times = result.column("time")
    expected = np.array([commands(motions, offsets, t) for t in times])
    reported = np.column_stack([result.column("u1_command"), result.column("u2_command")])
    assert np.max(np.abs(reported - expected)) < 1e-9
    # planned mode's plant is the planned configuration
    planned = np.column_stack([result.column(f"theta{j}_plan") for j in range(1, 6)])
    assert np.max(np.abs(planned - fmu[:, 1:])) < 1e-12


def test_a_wheel_motion_off_by_a_micro_radian_misses(five):
    """The negative control: the same comparison sees a route with one wheel motion changed."""
    case, motions, offsets, result, _ = five
    wheel = next(i for i, (kind, _) in enumerate(motions) if kind == TYPES.WHEEL)
    changed = list(motions)
    changed[wheel] = (TYPES.WHEEL, motions[wheel][1] + 1e-6)
    times = result.column("time")
    wrong = scipy_plant(case, changed, offsets, times)
    fmu = np.column_stack([result.column(f"theta{j}") for j in range(1, 6)])
    assert np.max(np.abs(fmu - wrong[:, 1:])) > 1e-8


def test_a_route_for_a_ratio_per_disc_agrees_with_scipy(tmp_path):
    """homing.c moves joint j at disc j-1's rate: with one ratio per disc the FMU's route ends on
    the goal, and SciPy's plant under its timed commands agrees; under the paper's single k the
    same commands miss."""
    ratios = (0.62, 0.48, 0.7, 0.52)
    case = dataclasses.replace(seeded_case(5, seed=13), disc_ratios=ratios)
    motions, offsets = planned_route(library(5, str(tmp_path)), case)
    with Manipulator(joints=5) as manipulator:
        result = manipulator.run(case, output_interval=0.1)
    assert result.plan.homing and result.plan.feasible and result.plan.segments == len(motions)
    times = result.column("time")
    fmu = np.column_stack([result.column(name) for name in ["phi", *[f"theta{j}" for j in range(1, 6)]]])
    assert np.max(np.abs(fmu - scipy_plant(case, motions, offsets, times))) < 1e-8
    assert np.max(np.abs(fmu[-1, 1:] - np.array(case.theta_goal))) < 1e-8
    single = dataclasses.replace(case, disc_ratios=())
    assert np.max(np.abs(fmu - scipy_plant(single, motions, offsets, times))) > 1e-3


def test_other_grids_and_the_deviation_mode_see_the_same_plant(five):
    case, motions, offsets, result, oracle = five
    with Manipulator(joints=5) as manipulator:
        coarse = manipulator.run(case, output_interval=0.37)
        manipulator.start(case, input_mode="deviation")
        deviated = [manipulator.read(["theta5"])[0]]
        for step in range(int(case.T / 0.5)):
            manipulator.set_inputs(0.0, 0.0)
            manipulator.step(step * 0.5, 0.5)
            deviated.append(manipulator.read(["theta5"])[0])
    coarse_oracle = scipy_plant(case, motions, offsets, coarse.column("time"))
    assert np.max(np.abs(coarse.column("theta5") - coarse_oracle[:, 5])) < 1e-8
    fine_times = result.column("time")
    for t, theta5 in zip(coarse.column("time"), coarse.column("theta5"), strict=True):
        at = np.flatnonzero(np.isclose(fine_times, t, rtol=0.0, atol=1e-12))
        if at.size:  # the same flows on either grid, to rounding
            assert abs(theta5 - result.column("theta5")[at[0]]) < 1e-12
    # deviation mode integrates the same commands with DOP853 (zero deviation)
    assert abs(deviated[-1] - oracle[-1, 5]) < 1e-7


def test_a_state_saved_mid_route_restores_the_same_run():
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from nhstudy.fmu import fmu_path

    path = fmu_path(joints=5)
    description = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(
        guid=description.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName="saved",
    )
    fmu.instantiate()
    case = seeded_case(5, seed=13)
    fmu.setupExperiment(startTime=0.0)
    fmu.setInteger([vr["planner_method_number"]], [7])
    fmu.setReal([vr[f"theta{j}_start"] for j in range(1, 6)], list(case.theta_start))
    fmu.setReal([vr[f"theta{j}_goal"] for j in range(1, 6)], list(case.theta_goal))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    names = [vr[f"theta{j}"] for j in range(1, 6)] + [vr["theta5_plan"], vr["u1_command"]]

    def finish(t: float) -> list[list[float]]:
        rows = []
        while t < 20.0 - 1e-9:
            fmu.doStep(t, 0.25)
            t += 0.25
            rows.append(fmu.getReal(names))
        return rows

    t = 0.0
    for _ in range(29):
        fmu.doStep(t, 0.25)
        t += 0.25
    state = fmu.getFMUstate()
    first = finish(t)
    fmu.setFMUstate(state)
    again = finish(t)
    fmu.freeFMUstate(state)
    fmu.terminate()
    fmu.freeInstance()
    assert first == again
    assert max(abs(a - b) for a, b in zip(first[-1][:5], case.theta_goal, strict=True)) < 1e-8


@pytest.mark.parametrize("n", [4, 6])
def test_robust_takes_a_homing_route_from_five_joints_on(n):
    """(Without speed limits: with them, see below.)"""
    with Manipulator(joints=n) as manipulator:
        plans = [manipulator.start(seeded_case(n, seed, method="robust", limits=(0.0, 0.0))) for seed in range(3)]
    assert all(plan.feasible for plan in plans)
    assert all(plan.homing == (n >= 5) for plan in plans)


def test_a_homing_route_that_turns_theta1_alone_is_one_motion():
    """Robust's answer for five joints where only theta1 differs: one joint-1 motion (not a tour
    through home), which the tracking controller runs and ends within 1e-4 deg at rest."""
    from nhstudy.cosim import track
    from nhstudy.motors import MotorParameters

    case = Case.from_degrees([15.0, 23.0, 99.0, 47.0, 93.0], [165.0, 23.0, 99.0, 47.0, 93.0], method="robust")
    with Manipulator(joints=5) as manipulator:
        plan = manipulator.start(case)
        tracked = track(manipulator, case, (MotorParameters(), MotorParameters()), settle=10.0)
    assert plan.homing and plan.segments == 1 and plan.wheel_travel == 0.0
    assert not tracked.lost
    assert float(np.max(np.abs(np.degrees(tracked.rest_error)))) < 1e-4


def timed(lib, motions, T: float = 20.0):
    route, timing = lib.types.PureRoute(), lib.types.PureTiming()
    route.count = len(motions)
    for i, (kind, amount) in enumerate(motions):
        route.kind[i], route.amount[i] = kind, amount
    lib.nh_pure_time(route, T, (ctypes.c_double * 2)(*LIMITS), timing)
    return route, timing


def test_a_restored_route_is_checked_for_its_whole_wheel_travel(tmp_path):
    """A review found that a crafted state of 4,096 wheel motions of 1e4 rad each passed the
    check and made one step take 84 s; a route's travel is bounded as the planner bounds it."""
    lib = library(5, str(tmp_path))
    cursor = lib.cursor_type()
    planned = [(TYPES.WHEEL, 3.0 * (-1) ** i) for i in range(100)]
    assert lib.nh_pure_consistent(*timed(lib, planned), cursor)
    crafted = [(TYPES.WHEEL, 1e4 * (-1) ** i) for i in range(lib.types.MAX_MOTIONS)]
    assert not lib.nh_pure_consistent(*timed(lib, crafted), cursor)
    assert not lib.nh_pure_consistent(
        *timed(lib, [(TYPES.WHEEL, 1.0e4), (TYPES.WHEEL, -1.0e4), (TYPES.WHEEL, 1.0)]), cursor
    )


def test_a_route_ending_in_a_motion_of_no_length_passes_its_own_check(tmp_path):
    """Its last offset once rounded past T and the FMU refused its own saved state (4,880 of
    100,000 random such routes in the review); the offsets stay within T."""
    lib = library(5, str(tmp_path))
    cursor = lib.cursor_type()
    rng = np.random.default_rng(3)
    for _ in range(2000):
        motions = [(int(kind), float(a)) for kind, a in zip(rng.integers(0, 2, 7), rng.uniform(-3, 3, 7), strict=True)]
        route, timing = timed(lib, [*motions, (TYPES.JOINT1, 0.0)], T=float(rng.uniform(1, 100)))
        assert max(timing.offset[i] for i in range(route.count + 1)) <= timing.T
        assert lib.nh_pure_consistent(route, timing, cursor)


def test_robust_takes_the_route_that_needs_the_shorter_horizon_within_speed_limits():
    """With speed limits a homing route over them is not taken where a polynomial route needs a
    shorter horizon (a review found 34 of 100 five-joint pairs at 9 and 7 rad/s regressed so)."""
    shorter = 0
    with Manipulator(joints=5) as manipulator:
        for seed in range(50, 62):
            robust = manipulator.start(seeded_case(5, seed, method="robust"))
            homing = manipulator.start(seeded_case(5, seed, method="homing"))
            assert robust.feasible
            if homing.feasible:
                assert robust.horizon_min <= homing.horizon_min * (1 + 1e-12)
                shorter += robust.horizon_min < 0.9 * homing.horizon_min and not robust.homing
    assert shorter >= 3


def test_a_homing_route_with_nothing_to_do_is_done_at_once():
    """Start = goal: an empty route, which the tracker finishes (it once stayed idle, never done)."""
    from nhstudy.cosim import track

    angles = [40.0, 70.0, 100.0, 130.0, 20.0]
    case = Case.from_degrees(angles, angles, method="homing")
    with Manipulator(joints=5) as manipulator:
        plan = manipulator.start(case)
        tracked = track(manipulator, case, None, settle=2.0)
    assert plan.homing and plan.feasible and plan.segments == 0
    assert not tracked.lost and math.isfinite(tracked.done_time) and tracked.done_time <= case.T + 2.0
    assert float(np.max(np.abs(tracked.rest_error))) == 0.0
