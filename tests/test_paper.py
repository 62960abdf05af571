"""The paper's two experiments, reproduced through the FMU (numbers from docs/model.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import experiment, max_error_deg

# docs/model.md, "Reproduced numbers": re-derived b for k = 0.5844, b(0) = 0.1, e < 1e-6
EXPERIMENT_1_B = (0.01518351, 7.582247e-4, 7.719416e-5, -6.578771e-7)
EXPERIMENT_2_B = (-0.01548192, -2.496127e-3, 3.239011e-5, 9.058188e-7)


@pytest.mark.parametrize(
    ("number", "iterations", "expected_b", "joint_tolerance_deg"),
    [
        (1, 9, EXPERIMENT_1_B, 1e-5),
        (2, 8, EXPERIMENT_2_B, 1e-3),
    ],
)
def test_experiment_reproduces_paper(manipulator, number, iterations, expected_b, joint_tolerance_deg):
    result = manipulator.run(experiment(number))
    plan = result.plan
    assert plan.converged and plan.feasible
    assert plan.iterations == iterations
    assert plan.residual < 1e-6
    for value, expected in zip(plan.b[:3], expected_b[:3], strict=True):
        assert value == pytest.approx(expected, rel=1e-3)
    assert abs(plan.b[3] - expected_b[3]) < 1e-8
    # The plant integrated inside the FMU, not the chained form, reaches the goal.
    assert result.column("time")[-1] == pytest.approx(20.0)
    assert max_error_deg(result) < joint_tolerance_deg


def test_experiment_2_joint_1_is_the_sensitive_one(manipulator):
    """docs/model.md: near 10-20 deg a residual in z2 is amplified about 1/(k^3 s1 s2 s3) on joint 1."""
    errors = np.abs(manipulator.run(experiment(2)).error)
    assert np.argmax(errors) == 0
    assert errors[0] > 10 * errors[1:].max()


@pytest.mark.parametrize(("number", "iterations"), [(1, 10), (2, 9)])
def test_tight_tolerance_reaches_goal_to_1e8_deg(manipulator, number, iterations):
    result = manipulator.run(experiment(number, tolerance=1e-12))
    assert result.plan.iterations == iterations
    assert max_error_deg(result) < 1e-8


def test_exact_method_finds_the_papers_root(manipulator):
    result = manipulator.run(experiment(1, method="exact"))
    plan = result.plan
    assert plan.root_count == 3  # docs/model.md: s = 0.30367, -13.040, 14.580
    assert plan.s == pytest.approx(0.30367, abs=5e-6)
    assert plan.b[0] == pytest.approx(plan.s / 20.0)
    assert plan.feasible and plan.residual < 1e-12
    assert max_error_deg(result) < 1e-8


def test_exact_and_newton_agree_on_the_papers_branch(manipulator):
    exact = manipulator.run(experiment(2, method="exact")).plan
    newton = manipulator.run(experiment(2, tolerance=1e-13)).plan
    np.testing.assert_allclose(exact.b, newton.b, rtol=1e-6, atol=1e-12)


def test_plan_outputs_follow_eq10_and_plant_follows_plan(manipulator):
    """theta_plan (Eq. 10 on the planned z) starts at the start, ends at the goal, and the plant tracks it."""
    result = manipulator.run(experiment(1, tolerance=1e-12))
    plan_angles = np.column_stack([result.column(f"theta{j}_plan") for j in range(1, 5)])
    plant_angles = np.column_stack([result.column(f"theta{j}") for j in range(1, 5)])
    np.testing.assert_allclose(plan_angles[0], np.radians([5.0] * 4), atol=1e-12)
    np.testing.assert_allclose(plan_angles[-1], np.radians([15.0] * 4), atol=1e-10)
    assert np.max(np.abs(plan_angles - plant_angles)) < 1e-9
    # z1 = phi grows linearly at b1 (v1 = b1), and u1 = b1 throughout the horizon.
    np.testing.assert_allclose(result.column("z1"), result.plan.b[0] * result.column("time"), atol=1e-14)
    np.testing.assert_allclose(result.column("u1_command")[:-1], result.plan.b[0], rtol=0, atol=0)


def test_controllability_determinant_output(manipulator):
    result = manipulator.run(experiment(1))
    th = [result.column(f"theta{j}")[0] for j in (1, 2, 3)]
    k = 0.5844
    expected = k**6 * math.sin(th[0]) ** 3 * math.sin(th[1]) ** 2 * math.sin(th[2])
    assert result.column("controllability_det")[0] == pytest.approx(expected, rel=1e-12)


def test_path_in_z_does_not_depend_on_T(manipulator):
    """docs/model.md: s = b1 t reparametrises the path, so T only scales the speeds."""
    short = manipulator.run(experiment(1, T=10.0, tolerance=1e-12), output_interval=0.05)
    long = manipulator.run(experiment(1, T=20.0, tolerance=1e-12), output_interval=0.1)
    assert short.plan.s == pytest.approx(long.plan.s, rel=1e-9)
    for j in range(1, 5):
        np.testing.assert_allclose(short.column(f"theta{j}_plan"), long.column(f"theta{j}_plan"), atol=1e-9)
    assert short.plan.max_abs_u[0] == pytest.approx(2 * long.plan.max_abs_u[0], rel=1e-9)
