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
