"""Motor loops: analysis against analytic values, and the co-simulation with the FMU."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re

import control
import numpy as np
import pandas as pd
import pytest
from conftest import experiment

from nhstudy.cosim import cosimulate
from nhstudy.errors import UsageError
from nhstudy.loop_step import composed_step
from nhstudy.motors import (
    DigitalLoop,
    DiscreteLoop,
    MotorParameters,
    analyse,
    analyse_loop,
    digital_matrices,
    first_order,
    gains,
    group_delay,
    no_load_speed,
    speed_limit,
)

THREE_DB = math.sqrt(10 ** (3 / 10) - 1)  # |1 / (1 + j x)| = 10^(-3/20) at x = THREE_DB


def test_pole_cancelling_pi_gives_the_analytic_first_order_loop():
    """Without inductance the motor is first order and the PI cancels its pole: L(s) = wb / s."""
    bandwidth = 30.0
    p = MotorParameters(inductance=0.0, bandwidth=bandwidth)
    a = analyse_loop(p)
    gain, tau = first_order(p)
    kp, ki, _ = gains(p)
    assert kp == pytest.approx(bandwidth * tau / gain) and ki == pytest.approx(kp / tau)
    assert a.gain_crossover == pytest.approx(bandwidth, rel=1e-6)
    assert a.phase_margin_deg == pytest.approx(90.0, abs=1e-6)
    assert math.isinf(a.gain_margin)
    assert a.bandwidth == pytest.approx(bandwidth * THREE_DB, rel=1e-4)
    assert a.rise_time == pytest.approx(math.log(9) / bandwidth, rel=2e-2)
    assert a.settling_time == pytest.approx(math.log(50) / bandwidth, rel=2e-2)
    assert a.overshoot_percent == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize(("K", "tau"), [(4.0, 0.5), (10.0, 0.02)])
def test_first_order_loop_margins_and_bandwidth(K, tau):
    """L(s) = K / (tau s + 1): crossover sqrt(K^2 - 1) / tau, PM 180 - atan(w tau), no phase crossover."""
    loop = control.tf([K], [tau, 1])
    a = analyse(loop, control.feedback(loop, 1))
    crossover = math.sqrt(K**2 - 1) / tau
    assert a.gain_crossover == pytest.approx(crossover, rel=1e-6)
    assert a.phase_margin_deg == pytest.approx(180 - math.degrees(math.atan(crossover * tau)), abs=1e-4)
    assert math.isinf(a.gain_margin)
    assert a.bandwidth == pytest.approx((1 + K) / tau * THREE_DB, rel=1e-4)


def test_inductance_moves_the_bandwidth_only_a_little():
    a = analyse_loop(MotorParameters())
    assert a.bandwidth == pytest.approx(20.0 * THREE_DB, rel=0.02)
    assert a.phase_margin_deg > 80


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("inertia", -1e-6, "motors.inertia = -1e-06 (expected a number > 0)"),
        ("bandwidth", 0.0, "motors.bandwidth = 0.0 (expected a number > 0)"),
        ("resistance", math.nan, "motors.resistance = nan (expected a finite number)"),
        ("inductance", -1.0, "motors.inductance = -1.0 (expected a number >= 0)"),
    ],
)
def test_nonsensical_motor_values_are_refused(field, value, message):
    with pytest.raises(UsageError) as raised:
        MotorParameters(**{field: value})
    assert str(raised.value) == message


def test_ideal_motors_reproduce_planned_mode(manipulator):
    case = experiment(1)
    planned = manipulator.run(case, output_interval=0.01)
    ideal = cosimulate(manipulator, case, None, step=0.01)
    columns = [planned.columns.index(n) for n in ("phi", "theta1", "theta2", "theta3", "theta4")]
    assert np.max(np.abs(ideal.plant - planned.samples[:, columns])) < 1e-9
    np.testing.assert_array_equal(ideal.command, ideal.actual)


def test_final_error_falls_as_bandwidth_rises(manipulator):
    case = experiment(1)
    errors = []
    for bandwidth in (5.0, 20.0, 80.0, 320.0):
        p = MotorParameters(bandwidth=bandwidth)
        errors.append(np.max(np.abs(cosimulate(manipulator, case, (p, p)).final_error)))
    assert all(later < earlier / 2 for earlier, later in itertools.pairwise(errors)), errors


def test_replanning_cuts_the_final_error_tenfold_at_default_motors(manipulator):
    case = experiment(1)
    p = MotorParameters()
    open_loop = cosimulate(manipulator, case, (p, p), settle=2.0)
    replanned = cosimulate(manipulator, case, (p, p), replan_interval=0.5, settle=2.0)
    assert replanned.replans >= 30
    ratio = np.max(np.abs(open_loop.final_error)) / np.max(np.abs(replanned.final_error))
    assert ratio >= 10, ratio
    # After the motors settle the PI loops have made up their lag: open loop ends at the plan's own
    # accuracy, while the replanned motion, on time at T, overshoots by the motors' lag.
    assert np.max(np.abs(np.degrees(open_loop.rest_error))) < 1e-4
    assert np.max(np.abs(replanned.rest_error)) > np.max(np.abs(open_loop.rest_error))


def test_replanning_with_ideal_motors_keeps_the_plan(manipulator):
    """Replans from an on-plan configuration, warm-started from the shifted plan, change nothing."""
    case = experiment(1, tolerance=1e-12)
    replanned = cosimulate(manipulator, case, None, replan_interval=1.0)
    assert replanned.replans == 19
    assert np.max(np.abs(np.degrees(replanned.final_error))) < 1e-8
    assert np.max(np.abs(np.diff(replanned.command[: replanned.horizon_index, 1]))) < 1e-3


def test_tracking_metrics_and_different_motors(manipulator):
    case = experiment(1)
    slow = MotorParameters(bandwidth=5.0)
    fast = dataclasses.replace(slow, bandwidth=50.0)
    result = cosimulate(manipulator, case, (fast, slow), settle=2.0)
    rms, peak = result.tracking_rms(), result.tracking_max()
    assert np.all(rms > 0) and np.all(peak >= rms)
    assert peak[0] == pytest.approx(case_b1(manipulator, case), rel=1e-6)  # motor 1 starts from rest
    # Unequal lags distort the path: at rest the error is far above the equal-motor case.
    assert np.max(np.abs(np.degrees(result.rest_error))) > 1e-4


def case_b1(manipulator, case) -> float:
    return manipulator.run(case, output_interval=case.T).plan.b[0]


MOTOR_STUDY = """
[sweep]
pairing = "zip"
[starts]
list_deg = [[5, 5, 5, 5]]
[goals]
list_deg = [[15, 15, 15, 15]]
[motors]
bandwidth = [10.0, 40.0]
replan_interval = 0.5
{extra}
[output]
keep_trajectories = {{ first = 1 }}
"""


def test_motor_study_sweeps_bandwidth_and_reports(tmp_path):
    from click.testing import CliRunner

    from nhstudy.cli import main
    from nhstudy.sweep import load_results

    path = tmp_path / "motors.toml"
    path.write_text(MOTOR_STUDY.format(extra=""))
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out"), "-j", "1"])
    assert result.exit_code == 0, result.output
    results = load_results(tmp_path / "out")
    # Every bandwidth in every control mode the study names (open and replan by default)
    assert list(zip(results["bandwidth_rad_s"], results["control"], strict=True)) == [
        (10.0, "open"),
        (10.0, "replan"),
        (40.0, "open"),
        (40.0, "replan"),
    ]
    rows = {(row.bandwidth_rad_s, row.control): row for row in results.itertuples()}
    slow, fast = rows[10.0, "open"], rows[40.0, "open"]
    assert slow.error_at_T_deg > 3 * fast.error_at_T_deg
    assert rows[10.0, "replan"].error_at_T_deg < slow.error_at_T_deg and rows[10.0, "replan"].replans >= 30
    assert fast.m1_closed_bandwidth_rad_s == pytest.approx(40.0 * THREE_DB, rel=0.05)
    assert fast.m1_phase_margin_deg > 80 and fast.tracking_rms_u2_rad_s < slow.tracking_rms_u2_rad_s
    assert 0 < slow.max_voltage_V < 12.0 and slow.saturated_s == 0.0
    trajectory = pd.read_csv(tmp_path / "out" / slow.trajectory)
    assert {
        "u1_reference_rad_s",
        "u1_actual_rad_s",
        "u2_reference_rad_s",
        "u2_actual_rad_s",
        "theta1_motors_deg",
    } <= set(trajectory)
    # one time base: the plan's rows are the co-simulation's rows at its sample times
    both = trajectory.dropna(subset=["theta1_deg", "u1_actual_rad_s"])
    assert len(both) == len(trajectory.dropna(subset=["theta1_deg"]))
    html = (tmp_path / "out" / "report.html").read_text()
    assert "<h2>Motor loops</h2>" in html
    # distributions, the kept trajectory, errors by control, error against bandwidth, Bode plots, kept speeds
    assert html.count('class="plotly-graph-div"') == 6


def test_motor_study_control_axis_with_tracking_mismatch_and_encoders(tmp_path):
    from click.testing import CliRunner

    from nhstudy.cli import main
    from nhstudy.sweep import load_results

    path = tmp_path / "motors.toml"
    path.write_text(
        MOTOR_STUDY.format(extra='control = ["open", "track"]\nmismatch = [0.0, 0.3]\nencoder_counts = [0, 16384]')
        .replace("bandwidth = [10.0, 40.0]", "bandwidth = 20.0")
        .replace("first = 1", "all = true")
    )
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out"), "-j", "1"])
    assert result.exit_code == 0, result.output
    results = load_results(tmp_path / "out")
    # open loop reads no encoders: 2 mismatches x (1 open + 2 track)
    assert len(results) == 6 and sorted(set(results["control"])) == ["open", "track"]
    track = results[results["control"] == "track"]
    opened = results[results["control"] == "open"]
    assert track["rest_error_deg"].max() < 2 * 360 / 16384  # Experiment 1, within two counts
    assert track["rest_error_deg"].min() < 1e-4 < opened["error_at_T_deg"].min()
    assert (pd.to_numeric(track["extra_time_s"]) > 0).all() and (pd.to_numeric(track["extra_time_s"]) < 5).all()
    kept = pd.read_csv(tmp_path / "out" / track["trajectory"].iloc[0])
    progress = kept["path_progress"].dropna()
    assert progress.iloc[0] == 0.0 and progress.iloc[-1] == pytest.approx(1.0, abs=1e-6)
    assert kept["tracking_error"].dropna().max() > 0
    html = (tmp_path / "out" / "report.html").read_text()
    assert "<td>track</td>" in html or ">track<" in html
    assert "within 1e-3 deg" in html


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("[motors.motor1]\ninertia = -1e-6", "motors.motor1.inertia = -1e-06 (expected a number > 0)"),
        ("[motors.motor2]\nresistance = 0", "motors.motor2.resistance = 0 (expected a number > 0)"),
        ("[motors.motor1]\ninertial = 1", "unknown key motors.motor1.inertial"),
        ('control = "closed"', 'motors.control = "closed" (expected one of open, replan, track)'),
        ("encoder_counts = 2", "motors.encoder_counts = 2 (expected 0 (exact angles) or 4 .. 1073741824"),
        ("mismatch = [0.0, 2.0]", "motors.mismatch[1] = 2 (expected a number in [-0.9, 0.9])"),
        ("[motors.motor2]\nsupply_voltage = 0", "motors.motor2.supply_voltage = 0 (expected a number > 0)"),
    ],
)
def test_nonsensical_motor_section_is_exit_2_one_line(tmp_path, extra, message):
    from click.testing import CliRunner

    from nhstudy.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(MOTOR_STUDY.format(extra=extra))
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert not (tmp_path / "out").exists()


def test_zero_bandwidth_in_a_study_is_refused(tmp_path):
    from click.testing import CliRunner

    from nhstudy.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(MOTOR_STUDY.format(extra="").replace("bandwidth = [10.0, 40.0]", "bandwidth = [10.0, 0]"))
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and "motors.bandwidth[1] = 0 (expected a number > 0)" in result.stderr


def test_speed_feed_is_first_order_in_the_step(manipulator):
    """Why the master feeds deviations: feeding whole speeds (external mode, held over each step)
    errs by O(h) even with ideal motors, 1.6e-4 rad at h = 0.01 s, against 0 for deviations."""
    case = experiment(1)
    errors = []
    for step in (0.02, 0.01):
        planned = manipulator.run(case, output_interval=step)
        columns = [planned.columns.index(n) for n in ("phi", "theta1", "theta2", "theta3", "theta4")]
        ideal = cosimulate(manipulator, case, None, step=step, feed="speed")
        errors.append(np.max(np.abs(ideal.plant - planned.samples[:, columns])))
    assert errors[1] == pytest.approx(errors[0] / 2, rel=0.1)
    assert errors[1] > 1e-5


# ---- digital loops: supply limit, anti-windup, mismatch --------------------------------------


def _run(loop, references):
    return np.array([loop.advance(r) for r in references])


def test_digital_loop_without_limits_follows_the_linear_loop():
    """Unsaturated, the 1 kHz digital PI and the continuous loop (discretised exactly) agree."""
    p = MotorParameters(supply_voltage=None)
    references = np.sin(np.arange(300) * 0.01 * 2.0) * 2.0
    digital = _run(DigitalLoop(p, 0.01), references)
    linear = _run(DiscreteLoop(p, 0.01), references)
    assert np.max(np.abs(digital - linear)) < 0.01 * np.max(np.abs(linear))


def test_supply_voltage_caps_the_speed_at_the_no_load_speed():
    p = MotorParameters()
    expected = 12.0 * (p.torque_constant / p.gear_ratio) / (p.resistance * p.damping + p.torque_constant**2)
    assert no_load_speed(p) == pytest.approx(expected)
    assert speed_limit(p) == pytest.approx(0.8 * expected)
    loop = DigitalLoop(p, 0.01)
    _run(loop, [20.0] * 200)
    assert loop.speed(20.0) == pytest.approx(expected, rel=1e-6)
    assert loop.max_voltage == 12.0 and loop.saturated_time > 1.9
    unlimited = DigitalLoop(MotorParameters(supply_voltage=None), 0.01)
    _run(unlimited, [20.0] * 200)
    assert unlimited.speed(20.0) == pytest.approx(20.0, rel=1e-6)  # the negative control


def test_anti_windup_keeps_the_overshoot_after_saturation_small():
    """Saturated for a second, then a reachable reference: with the integral held while saturated
    the speed barely overshoots; a loop that winds up (the negative control) overshoots far more."""
    references = [20.0] * 100 + [5.0] * 100
    held = _run(DigitalLoop(MotorParameters(), 0.01), references)
    wound = _run(DigitalLoop(MotorParameters(), 0.01, anti_windup=False), references)
    assert np.max(held[100:]) < 12.0 and np.min(held[150:]) == pytest.approx(5.0, rel=0.01)
    assert np.max(np.abs(wound[110:] - 5.0)) > 3 * np.max(np.abs(held[110:] - 5.0))


def _substeps_only(p, step=0.01):
    loop = DigitalLoop(p, step)
    loop._composed = None  # every step by its substeps, as before the composed map
    return loop


@pytest.mark.parametrize(
    "p", [MotorParameters(), MotorParameters(inductance=0.0), MotorParameters(mismatch=0.3, supply_voltage=3.0)]
)
def test_composed_step_is_the_substeps_to_rounding_and_leaves_saturation_to_them(p):
    """The whole step from one linear map (ComposedStep) against the substeps it replaces, on a
    reference that saturates the supply for a while (3 V, 12 V at 30 rad/s) and is unsaturated
    before and after: the speeds agree to 1e-12, and the saturated time, the largest voltage and
    the anti-windup's integral are the substeps' exactly where they took over."""
    t = np.arange(400) * 0.01
    references = 4.0 * np.sin(2.0 * t) + np.where((t > 1.0) & (t < 1.5), 30.0, 0.0)
    composed, substeps = DigitalLoop(p, 0.01), _substeps_only(p)
    a, b = _run(composed, references), _run(substeps, references)
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))
    assert composed.saturated_time == pytest.approx(substeps.saturated_time, abs=1e-12) and substeps.saturated_time > 0
    assert composed.max_voltage == pytest.approx(substeps.max_voltage, rel=1e-12)
    assert composed.integral == pytest.approx(substeps.integral, rel=1e-9, abs=1e-12)


def test_composed_step_is_refused_near_saturation():
    """A step whose voltage would reach the limit is not composed (the negative control of the
    bound: with it removed the composed map would run the loop unsaturated, ignoring the supply)."""
    loop = DigitalLoop(MotorParameters(), 0.01)
    assert not loop._composed_step(60.0) and loop.x == [0.0, 0.0, 0.0]  # nothing changed
    rows, end, _bound = loop._composed
    loop._composed = (rows, end, float("inf"))
    assert loop._composed_step(60.0) and loop.max_voltage > 12.0  # what the bound prevents


def test_composed_step_leaves_a_pid_loop_to_the_substeps():
    assert composed_step(digital_matrices(MotorParameters(), 0.01)) is not None
    assert composed_step(digital_matrices(MotorParameters(kp=0.2, ki=20.0, kd=0.001), 0.01)) is None


def test_mismatch_slows_the_simulated_motor_but_not_its_gains():
    nominal = _run(DigitalLoop(MotorParameters(supply_voltage=None), 0.01), [1.0] * 20)
    heavy = _run(DigitalLoop(MotorParameters(supply_voltage=None, mismatch=0.3), 0.01), [1.0] * 20)
    assert heavy[2] < nominal[2]  # slower to rise: more inertia, less torque per amp
    assert heavy[-1] == pytest.approx(1.0, abs=0.05)  # the PI still reaches the reference


def test_group_delay_is_one_over_the_bandwidth_plus_half_a_control_period():
    for bandwidth in (5.0, 20.0, 80.0):
        p = MotorParameters(bandwidth=bandwidth)
        assert group_delay(p) == pytest.approx(1.0 / bandwidth + 0.5e-3, rel=1e-9)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mismatch", 0.95, "motors.mismatch = 0.95 (expected a number in [-0.9, 0.9])"),
        ("supply_voltage", -12.0, "motors.supply_voltage = -12.0 (expected a number > 0)"),
        ("control_period", 0.0, "motors.control_period = 0.0 (expected a number > 0)"),
    ],
)
def test_bad_digital_loop_settings_are_refused(field, value, message):
    with pytest.raises(UsageError, match=re.escape(message)):
        MotorParameters(**{field: value})
