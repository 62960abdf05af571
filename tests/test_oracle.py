"""The FMU's integrated plant against an independent oracle (SciPy on Eq. 2)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import experiment
from oracle import commands, integrate_plant


@pytest.mark.parametrize("number", [1, 2])
def test_fmu_plant_matches_scipy_oracle(manipulator, number):
    case = experiment(number)
    result = manipulator.run(case)
    times = result.column("time")
    oracle = integrate_plant(case.k, result.plan.b, np.array(case.theta_start), case.T, times)
    fmu = np.column_stack([result.column(name) for name in ("phi", "theta1", "theta2", "theta3", "theta4")])
    assert np.max(np.abs(fmu - oracle)) < 1e-8


def test_fmu_commands_match_oracle(manipulator):
    case = experiment(1)
    result = manipulator.run(case)
    times = result.column("time")[:-1]
    expected = np.array([commands(case.k, result.plan.b, np.array(case.theta_start), t)[1] for t in times])
    # u2 through Eq. 10 near 5 deg is ill-conditioned (about 1e7): round-off alone reaches 4e-9.
    np.testing.assert_allclose(result.column("u2_command")[:-1], expected, rtol=1e-7, atol=1e-13)


def test_oracle_can_tell_a_wrong_plant(manipulator):
    """The oracle is sharp: a 1e-6 change in k moves the plant well beyond the 1e-8 rad bound."""
    case = experiment(1)
    result = manipulator.run(case)
    times = result.column("time")
    oracle = integrate_plant(case.k * (1 + 1e-6), result.plan.b, np.array(case.theta_start), case.T, times)
    assert np.max(np.abs(result.column("theta4") - oracle[:, 4])) > 1e-8


def test_the_largest_motor_speed_counts_the_paths_end_when_the_last_sample_rounds_past_t(manipulator):
    """The scans sample t_i = T i / (N - 1); for this T, T (N - 1) / (N - 1) is an ulp above T,
    where the commands are zero. Experiment 2's path is fastest at its end: the largest u2 must be
    the oracle's over the samples with the last at T itself (the scans once left it out)."""
    from oracle import commands

    T = 28.24942988199905
    points = 1001
    assert T * (points - 1) / (points - 1) > T  # the setting: the naive last sample is past T
    case = experiment(2, T=T, tolerance=1e-12)
    plan = manipulator.start(case)
    assert plan.converged and plan.feasible
    times = [T * i / (points - 1) for i in range(points - 1)] + [T]
    speeds = [abs(commands(case.k, plan.b, case.theta_start, t)[1]) for t in times]
    assert plan.max_abs_u[1] == pytest.approx(max(speeds), rel=1e-9)
    assert max(speeds) == speeds[-1]
    # the negative control: without the end the largest speed is another number
    assert plan.max_abs_u[1] != pytest.approx(max(speeds[:-1]), rel=1e-4)
