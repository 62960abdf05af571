"""Closed-loop execution: the FMU's tracking controller (input mode ``tracking``), its correction
sequences, and the gentle planner."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import experiment

from nhstudy.case import Case
from nhstudy.cosim import TrackingSettings, cosimulate, track
from nhstudy.errors import FMUError
from nhstudy.motors import MotorParameters, speed_limit
from nhstudy.runner import Manipulator

DEFAULT_MOTORS = (MotorParameters(), MotorParameters())


def rest_error_deg(result) -> float:
    return float(np.max(np.abs(np.degrees(result.rest_error))))


def seeded_pair(index: int) -> Case:
    """The index-th of the seeded random pairs in [10, 170] deg^4 that the tuning used."""
    rng = np.random.default_rng(1)
    for _ in range(index + 1):
        start, goal = rng.uniform(10, 170, 4), rng.uniform(10, 170, 4)
    return Case.from_degrees(start, goal, method="robust")


def test_tracking_with_ideal_motors_reproduces_the_plan(manipulator):
    """Ideal motors: the closed loop follows the plan to the goal (the plan ends within 1e-8 rad).

    The schedule's ramps sit inside T and are symmetric, so at T/2 the arm is where the plan is
    at T/2 (the 0.01 s hold of the references is what is left)."""
    case = experiment(1)
    result = track(manipulator, case, None, settings=TrackingSettings(max_corrections=0))
    assert rest_error_deg(result) < 1e-4
    assert result.done_time == pytest.approx(case.T, abs=0.05)
    planned = manipulator.run(case, output_interval=0.01)
    half = round(0.5 * case.T / 0.01)
    names = ["phi", "theta1", "theta2", "theta3", "theta4"]
    plan_half = np.array([planned.column(name)[half] for name in names])
    assert np.max(np.abs(result.plant[half] - plan_half)) < 1e-4
    quarter = round(0.25 * case.T / 0.01)  # the negative control: elsewhere it is not
    assert np.max(np.abs(result.plant[quarter] - plan_half)) > 1e-2


def test_experiment_1_on_lagging_motors_reaches_the_goal(manipulator):
    tracked = track(manipulator, experiment(1), DEFAULT_MOTORS)
    opened = cosimulate(manipulator, experiment(1), DEFAULT_MOTORS, settle=5.0)
    assert rest_error_deg(tracked) < 1e-4
    # Open loop is still 0.025 deg off at T; tracking arrives within the planned time plus its ramp.
    assert float(np.max(np.abs(np.degrees(opened.final_error)))) > 0.02
    assert tracked.done_time <= experiment(1).T * 1.25


def test_tracking_reaches_a_goal_that_open_loop_misses_by_degrees(manipulator):
    """A hard pair (a 32-segment scp route): open loop ends 0.7 deg off, tracking within 1e-4 deg.

    The open-loop miss is the negative control: the same check fails without the controller.
    """
    case = seeded_pair(3)
    opened = cosimulate(manipulator, case, DEFAULT_MOTORS, settle=5.0)
    tracked = track(manipulator, case, DEFAULT_MOTORS, settle=8.0)
    assert rest_error_deg(opened) > 0.2
    assert rest_error_deg(tracked) < 1e-4
    assert tracked.done_time <= case.T * 1.25


@pytest.mark.parametrize("index", [3, 0, 5])
def test_correction_sequences_remove_what_the_route_leaves(manipulator, index):
    """The route alone ends some 1e-4 to 1e-3 deg off on lagging motors (the negative control);
    one sequence of pure motions, planned from where the arm comes to rest, takes it within
    1e-4 deg: the motors' lag does not enter a leg's travel."""
    case = seeded_pair(index)
    route_only = track(manipulator, case, DEFAULT_MOTORS, settle=8.0, settings=TrackingSettings(max_corrections=0))
    corrected = track(manipulator, case, DEFAULT_MOTORS, settle=8.0)
    assert route_only.corrections == 0 and rest_error_deg(route_only) > 2e-4
    assert corrected.corrections >= 1 and rest_error_deg(corrected) < 1e-4


def test_a_correction_sequence_is_exact_on_ideal_motors(manipulator):
    """With motors that turn as told, a sequence lands where Newton's method on the exact flows
    put it: one sequence takes a 5e-4 deg residual to the integrator's accuracy."""
    case = seeded_pair(3)
    route_only = track(manipulator, case, None, settle=8.0, settings=TrackingSettings(max_corrections=0))
    one = track(manipulator, case, None, settle=8.0, settings=TrackingSettings(max_corrections=1, goal_tolerance=1e-12))
    assert rest_error_deg(route_only) > 1e-4
    assert one.corrections == 1 and rest_error_deg(one) < 1e-9


def test_a_speed_limit_slows_the_path_instead_of_leaving_it(manipulator):
    case = experiment(1)
    free = track(manipulator, case, None)
    peak = float(np.max(np.abs(free.command[:, 1])))
    limited_case = Case(**{**case.__dict__, "u2_limit": 0.5 * peak})
    limited = track(manipulator, limited_case, None, settle=30.0)
    assert float(np.max(np.abs(limited.command[:, 1]))) <= 0.5 * peak * (1 + 1e-9)
    assert rest_error_deg(limited) < 1e-4  # still on the path to the goal
    assert limited.done_time > free.done_time + 1.0  # later


@pytest.mark.parametrize("save_at", [1000, 2050])
def test_fmu_state_saved_mid_tracking_continues_bit_identically(manipulator, save_at):
    """Saved halfway along the route, and during the first correction sequence (the motors that
    do not quite follow leave the route's end off the goal)."""
    case = experiment(1)
    manipulator.start(case, input_mode="tracking", overrides=TrackingSettings().parameters(None))
    names = ["u1_reference", "u2_reference", "phi", "theta1", "theta2", "theta3", "theta4"]

    def run(start_step: int, steps: int) -> list[list[float]]:
        rows = []
        for k in range(start_step, start_step + steps):
            u1, u2 = manipulator.read(["u1_reference", "u2_reference"])
            manipulator.set_inputs(0.9 * u1, 1.1 * u2)  # motors that do not quite follow
            manipulator.step(k * 0.01, 0.01)
            rows.append(manipulator.read(names))
        return rows

    run(0, save_at)
    saved = manipulator.save_state()
    first = run(save_at, 500)
    corrections = manipulator.read_integers(["tracking_corrections"])[0]
    manipulator.restore_state(saved)
    again = run(save_at, 500)
    manipulator.free_state(saved)
    assert first == again
    assert first[-1] != first[0]
    assert corrections == (0 if save_at < 2000 else 1)


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("tracking_gain", -1.0, "tracking_gain = -1 (expected a number > 0)"),
        ("ramp_time", 0.0, "ramp_time = 0 (expected a number > 0)"),
        ("motor_lag", -0.1, "motor_lag = -0.10000000000000001 (expected"),
        ("encoder_counts", 2, "encoder_counts = 2 (expected 0 (exact angles) or 4 .. 1073741824"),
        ("max_corrections", -1, "max_corrections = -1 (expected 0 .. 1000)"),
        ("correction_time", 0.0, "correction_time = 0 (expected a number > 0)"),
        ("goal_tolerance", -1e-6, "goal_tolerance = -9.9999999999999995e-07 (expected a number > 0)"),
    ],
)
def test_bad_tracking_settings_are_refused(manipulator, name, value, expected):
    with pytest.raises(FMUError, match=re.escape(expected)):
        manipulator.start(experiment(1), input_mode="tracking", overrides={name: value})


def test_gentle_answers_a_small_move_with_a_small_excursion(manipulator):
    """The issue's example: 0.01 deg on joints 1 and 4. The margin-maximising planners take a
    14.9 rad excursion; gentle goes out and back by about 1 rad, and the plant reaches the goal."""
    start, goal = [60, 70, 80, 90], [60.01, 70, 80, 90.01]
    family = manipulator.run(Case.from_degrees(start, goal, method="family"))
    gentle = manipulator.run(Case.from_degrees(start, goal, method="gentle"))
    assert gentle.plan.feasible and gentle.plan.segments == 2
    assert abs(gentle.plan.s) < 0.25 * abs(family.plan.s)  # s: the wheel's travel, out and back
    assert max(gentle.plan.max_abs_u) < 0.5 * max(family.plan.max_abs_u)
    assert float(np.max(np.abs(np.degrees(gentle.error)))) < 1e-6


def test_encoder_quantisation_limits_the_accuracy_to_a_few_counts(manipulator):
    """14-bit encoders on every angle: Experiment 1 still ends within two counts.

    Without the controller's dead band of two counts the quantised errors, fed back through
    gains of order 1 / b1^3 (b1 = 0.015 rad/s here), shook the arm to divergence.
    """
    counts = 16384
    result = track(manipulator, experiment(1), DEFAULT_MOTORS, settings=TrackingSettings(encoder_counts=counts))
    assert rest_error_deg(result) < 2 * 360.0 / counts
    exact = track(manipulator, experiment(1), DEFAULT_MOTORS)
    assert rest_error_deg(exact) < rest_error_deg(result)  # the quantisation is felt


@pytest.mark.parametrize("index", [3, 0])
def test_native_master_gives_the_python_masters_trajectories(manipulator, index):
    """The C loop (nhstudy/native/closed_loop.c) against the readable Python loop: same
    references, motor speeds and plant to 1e-12, same voltage figures. A motor with a supply
    limit low enough to saturate (the case's own speed limits, above the motor's reach, stop the
    controller from slowing down for it) exercises the anti-windup branch in both."""
    case = seeded_pair(index)
    weak = MotorParameters(supply_voltage=0.5)
    for motors in (DEFAULT_MOTORS, (weak, MotorParameters(mismatch=0.3, supply_voltage=0.5))):
        if motors is not DEFAULT_MOTORS:
            case = Case(**{**case.__dict__, "u1_limit": 5.0, "u2_limit": 5.0})
        python = track(manipulator, case, motors, settle=3.0, native=False)
        native = track(manipulator, case, motors, settle=3.0, native=True)
        for a, b in ((python.plant, native.plant), (python.command, native.command), (python.actual, native.actual)):
            assert np.max(np.abs(a - b)) <= 1e-12
        assert native.max_voltage == pytest.approx(python.max_voltage, abs=1e-12)
        assert native.saturated_time == pytest.approx(python.saturated_time, abs=1e-12)
    assert native.saturated_time > 0.0  # the weak motor saturated


def test_native_open_loop_gives_the_python_masters_trajectories(manipulator):
    """Open loop (input mode deviation) in the C loop against the Python loop, digital motors."""
    case = seeded_pair(3)
    motors = (MotorParameters(mismatch=0.3), MotorParameters(supply_voltage=0.5))
    python = cosimulate(manipulator, case, motors, settle=3.0, digital=True)
    native = cosimulate(manipulator, case, motors, settle=3.0, digital=True, native=True)
    for a, b in ((python.plant, native.plant), (python.command, native.command), (python.actual, native.actual)):
        assert a.shape == b.shape and np.max(np.abs(a - b)) <= 1e-12
    assert native.saturated_time == pytest.approx(python.saturated_time, abs=1e-12) and native.saturated_time > 0


@pytest.mark.parametrize("interval", [1e-3, 7e-4, 0.013, 0.25])
def test_any_communication_grid_steps_across_a_via_joint(manipulator, interval):
    """A via route (joint at T/2 = 10 s, where the commands jump): a grid whose summed clock lands
    1e-11 s short of the joint used to leave a sliver the integrator collapsed on (issue 11). Every
    grid now runs to the end and agrees with the default grid's plant within the plan's own
    accuracy (end_error_limit, 1e-8 rad; measured 0.9-1.8e-9 rad: different step sequences)."""
    case = Case.from_degrees([159.797, 70.461, 133.944, 16.491], [57.785, 122.415, 82.36, 152.377], method="robust")
    reference = manipulator.run(case, output_interval=0.1)
    assert reference.plan.segments == 2
    fine = manipulator.run(case, output_interval=interval)
    assert np.max(np.abs(fine.theta_final - reference.theta_final)) < case.end_error_limit


def test_robust_plans_within_the_motors_speed_limits(manipulator):
    """A pair whose margin-best plan needs 24 rad/s of motor 2: with the default motors' limits
    (9.55 rad/s) robust takes another verified route within them (the negative control: without
    limits the plan exceeds them, so the check can fail)."""
    limit = speed_limit(MotorParameters())
    rng = np.random.default_rng(1)
    for _ in range(24):
        start, goal = rng.uniform(10, 170, 4), rng.uniform(10, 170, 4)
    free = manipulator.run(Case.from_degrees(start, goal, method="robust"), output_interval=20.0)
    assert free.plan.feasible and free.plan.max_abs_u[1] > 2 * limit
    limited_case = Case.from_degrees(start, goal, method="robust", u1_limit=limit, u2_limit=limit)
    limited = manipulator.run(limited_case, output_interval=0.1)
    assert limited.plan.feasible and max(limited.plan.max_abs_u) <= limit
    assert manipulator.read_booleans(["plan_within_limits"]) == [True]
    assert float(np.max(np.abs(np.degrees(limited.error)))) < 1e-6  # verified on the plant as every plan


def test_tracking_lost_stops_the_motors_instead_of_driving_on(manipulator):
    """5 rad/s loops cannot follow this scp route at T = 20 s: it takes joint 1 within 2 deg of 0,
    where the chained coordinates hardly see that joint, and the lagging loop carries it past half
    the clearance. The controller says so and stops the motors (before the guard, joint 1 spun on
    at its speed limit to thousands of degrees in such cases); the loops' own lag still carries the
    joint on by some 35 deg (a speed loop stops about lag times its speed later)."""
    slow = (MotorParameters(bandwidth=5.0), MotorParameters(bandwidth=5.0))
    result = track(manipulator, seeded_pair(80), slow, settle=6.0)
    assert result.lost and math.isfinite(result.done_time)
    after = result.times > result.done_time + 0.01
    assert np.all(result.command[after] == 0.0)
    assert np.all((result.plant[:, 1:4] > -math.pi / 3) & (result.plant[:, 1:4] < 4 * math.pi / 3))
    moved = np.abs(np.diff(result.plant[after][:, 1:4], axis=0)).sum()
    assert moved < 1.0  # it comes to rest
    fast = track(manipulator, seeded_pair(80), DEFAULT_MOTORS, settle=6.0)
    assert not fast.lost and rest_error_deg(fast) < 1e-4  # the same route on 20 rad/s loops is followed


@pytest.mark.parametrize("method", ["newton", "exact", "family", "robust", "scp", "gentle"])
def test_tracking_a_goal_equal_to_the_start_is_finite_and_done(manipulator, method):
    """start = goal: some planners return b1 = 0 (phi does not move), which the tracker divided by
    (the exact plan's references were NaN and the FMU refused them as inputs)."""
    case = Case.from_degrees([60, 70, 80, 90], [60, 70, 80, 90], method=method)
    result = track(manipulator, case, DEFAULT_MOTORS, settle=8.0)
    assert np.isfinite(result.command).all() and np.isfinite(result.plant).all()
    assert not result.lost and rest_error_deg(result) < 1e-3


def test_tracking_measured_reads_the_angle_inputs_not_its_own_plant(manipulator):
    """Mode tracking_measured, for a plant outside the FMU: the controller (route and correction
    sequences) reads phi_measured, theta1..4_measured. Fed the FMU's own plant angles, it does what
    mode tracking does. Fed angles that read joint 4 1e-3 rad high from 1 s after T, during the first
    correction sequence (the negative control: a controller that read its own plant would not
    notice), the next sequence takes the measured joint 4 to the goal, so the FMU's plant ends
    1e-3 rad low. (An offset from the
    start loses the route at once: the path loop's gains of order 1 / b1^3 answer it at full
    strength.)"""
    case = seeded_pair(3)
    ideal = track(manipulator, case, None, settle=8.0)
    names = ["phi", "theta1", "theta2", "theta3", "theta4"]
    measured = ["phi_measured", *[f"theta{j}_measured" for j in range(1, 5)]]
    overrides = TrackingSettings().parameters(None)
    for bias in (0.0, 1e-3):
        manipulator.start(case, input_mode="tracking_measured", overrides=overrides)
        for k in range(len(ideal.times) - 1):
            angles = manipulator.read(names)
            u1, u2 = manipulator.read(["u1_reference", "u2_reference"])
            angles[4] += bias if ideal.times[k] >= case.T + 1.0 else 0.0  # during the first sequence
            manipulator._set({**dict(zip(measured, angles, strict=True)), "u1_external": u1, "u2_external": u2})
            manipulator.step(ideal.times[k], ideal.times[k + 1] - ideal.times[k])
        final = np.array(manipulator.read(names))
        error = final[1:] - np.array(case.theta_goal)
        if bias == 0.0:
            np.testing.assert_allclose(final, ideal.plant[-1], atol=1e-12)
        else:
            assert error[3] == pytest.approx(-bias, abs=1e-5)
            assert np.max(np.abs(error[:3])) < 1e-5


def test_a_plan_that_turns_theta1_alone_is_tracked():
    """From (15, 23, 99, 47, 93) deg no five-joint plan that moves phi keeps the clearance, and
    the closed form reaches (165, 23, 99, 47, 93) with its root s = 0: theta1 turns alone on a
    segment where phi stands still (robust, from five joints on, plans the same as one pure
    joint-1 motion: test_homing_fmu.py). The tracker once took such a segment for one with nothing to
    do and finished 150 deg off the goal (reporting done, not lost); it follows the segment's
    theta1 in time now. Ideal motors with no corrections end where the plan does; the default
    motors end within 1e-4 deg at rest, and a motor 2 clipped at 0.1 rad/s (a quarter of the
    plan's speed) is awaited and still gets there."""
    start, goal = [15.0, 23.0, 99.0, 47.0, 93.0], [165.0, 23.0, 99.0, 47.0, 93.0]
    case = Case.from_degrees(start, goal, method="exact")
    clipped = Case(**{**case.__dict__, "u2_limit": 0.1})
    with Manipulator(joints=5) as manipulator:
        for planned in (case, clipped):
            plan = manipulator.start(planned)
            assert plan.feasible and plan.s == 0.0 and plan.segments == 1 and not plan.homing
        assert plan.max_abs_u[1] > 0.1  # the clipped case's plan needs more than its limit
        ideal = track(manipulator, case, None, settings=TrackingSettings(max_corrections=0), settle=2.0)
        tracked = track(manipulator, case, DEFAULT_MOTORS, settle=8.0)
        slow = track(manipulator, clipped, DEFAULT_MOTORS, settle=30.0)
    assert rest_error_deg(ideal) < 1e-6
    assert not tracked.lost and rest_error_deg(tracked) < 1e-4
    assert float(np.max(np.abs(slow.command[:, 1]))) == pytest.approx(0.1, abs=1e-12)  # held at the limit
    assert not slow.lost and rest_error_deg(slow) < 1e-3
