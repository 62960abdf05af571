"""The `scp` planner and the robust method built on it (issue 6): paths for the pairs on which
the paper's methods and the polynomial family all fail, each verified on the plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nhstudy import Case
from nhstudy.errors import FMUError

# Pairs (degrees) from seeded random ones in [10, 170] deg^4 on which newton, exact and the
# family all leave the domain, and scp alone finds a path.
SCP_PAIRS = [
    ([136.4, 77.7, 39.4, 131.3], [89.1, 156.3, 88.4, 144.2]),
    ([153.3, 127.0, 45.6, 25.2], [122.0, 159.4, 86.7, 25.8]),
    ([36.8, 166.2, 130.6, 36.6], [60.1, 11.3, 111.7, 10.2]),
]
# ... and pairs on which scp alone fails too: robust goes through a via configuration, with a
# family or scp leg on each side.
VIA_SCP_PAIRS = [
    ([66.8, 136.5, 154.8, 38.4], [26.5, 169.0, 87.2, 127.0]),
    ([32.1, 14.0, 89.1, 22.2], [10.3, 22.8, 70.0, 10.2]),
    ([27.6, 156.5, 109.5, 128.4], [145.7, 12.3, 62.2, 83.3]),
]
CLEARANCE = math.radians(2.0)


def assert_verified_path(result, clearance: float = CLEARANCE) -> None:
    """The plan's own check and the plant run by the FMU agree: at the goal, clear of 0 and pi."""
    plan = result.plan
    assert plan.converged and plan.feasible
    assert 0.0 < plan.end_error <= 1e-8
    assert np.max(np.abs(result.error)) <= 1e-8  # the plant stepped over the horizon
    assert plan.min_sin >= math.sin(clearance)
    for j in (1, 2, 3):
        theta = result.column(f"theta{j}")
        assert np.min(np.sin(theta)) >= math.sin(clearance) - 1e-6, j
        assert np.min(theta) > 0 and np.max(theta) < np.pi


@pytest.mark.parametrize(("start", "goal"), SCP_PAIRS)
def test_scp_finds_a_verified_path_where_the_paper_and_the_family_fail(manipulator, start, goal):
    for method in ("newton", "exact", "family"):
        assert not manipulator.run(Case.from_degrees(start, goal, method=method), output_interval=20.0).plan.feasible
    result = manipulator.run(Case.from_degrees(start, goal, method="scp"), output_interval=0.05)
    assert_verified_path(result)
    # phi is the independent variable: u1 = S / T throughout, so phi travels exactly S.
    u1 = result.column("u1_command")[:-1]
    np.testing.assert_allclose(u1, result.plan.s / 20.0, rtol=1e-12)
    phi = result.column("phi")
    assert phi[-1] - phi[0] == pytest.approx(result.plan.s, rel=1e-9)
    assert abs(result.plan.s) >= 4.0  # long excursions: short ones cannot avoid the singularities


@pytest.mark.parametrize(("start", "goal"), SCP_PAIRS + VIA_SCP_PAIRS)
def test_robust_finds_a_verified_path(manipulator, start, goal):
    result = manipulator.run(Case.from_degrees(start, goal, method="robust"), output_interval=0.05)
    assert_verified_path(result)
    # The plan's joint angles (Eq. 10 along the route, through every join of its segments)
    # are followed by the plant all along: no jump at a join.
    for j in range(1, 5):
        np.testing.assert_allclose(result.column(f"theta{j}_plan"), result.column(f"theta{j}"), atol=1e-7)


@pytest.mark.parametrize(("start", "goal"), VIA_SCP_PAIRS)
def test_via_pairs_defeat_every_single_stage(manipulator, start, goal):
    for method in ("newton", "exact", "family", "scp"):
        assert not manipulator.run(Case.from_degrees(start, goal, method=method), output_interval=20.0).plan.feasible


def test_planning_is_deterministic(manipulator):
    for method in ("scp", "robust"):
        case = Case.from_degrees(*VIA_SCP_PAIRS[0], method=method)
        first = manipulator.run(case, output_interval=0.5)
        manipulator.run(Case.from_degrees(*SCP_PAIRS[1], method=method), output_interval=5.0)
        second = manipulator.run(case, output_interval=0.5)
        np.testing.assert_array_equal(first.samples, second.samples)
        assert first.plan == second.plan


def test_a_wider_clearance_is_kept(manipulator):
    wide = math.radians(8.0)
    result = manipulator.run(
        Case.from_degrees(*SCP_PAIRS[0], method="robust", joint_clearance=wide), output_interval=0.05
    )
    assert_verified_path(result, clearance=wide)


def test_a_goal_inside_the_clearance_is_not_attempted(manipulator):
    result = manipulator.run(
        Case.from_degrees([30] * 4, [30, 30, 175, 30], method="robust", joint_clearance=math.radians(10.0)),
        output_interval=20.0,
    )
    assert not result.plan.feasible and not result.plan.converged and result.plan.iterations == 0
    warning = next(m for m in result.messages if "not planned" in m)
    assert "theta3_goal = 175 deg is within joint_clearance = 10 deg of 0 or 180 deg" in warning
    np.testing.assert_allclose(result.theta_final, np.radians([30] * 4))  # nothing moved


@pytest.mark.parametrize(
    "angles",
    [
        ([0.0, 90, 90, 90], [45] * 4),
        ([90] * 4, [45, 180.0, 45, 45]),
        ([90] * 4, [45, 45, 200.0, 45]),
        ([90, 90, -5.0, 90], [45] * 4),
    ],
)
def test_start_or_goal_outside_the_open_region_is_refused(manipulator, angles):
    start, goal = angles
    with pytest.raises(FMUError, match=r"theta\d_(start|goal) = .* \(expected an angle in \(0, pi\) rad"):
        manipulator.run(Case.from_degrees(start, goal, method="robust"))


def test_speed_limits_scale_an_scp_route_in_time(manipulator):
    """The route's path depends on phi only, so speeds scale as 1/T: planning again with
    horizon_min meets the binding limit exactly, on the same path."""
    limits = {"u1_limit": 0.2, "u2_limit": 0.5}
    base = Case.from_degrees(*SCP_PAIRS[0], method="scp", **limits)
    limited = manipulator.run(base, output_interval=20.0).plan
    ratio = max(limited.max_abs_u[0] / 0.2, limited.max_abs_u[1] / 0.5)
    assert limited.horizon_min == pytest.approx(20.0 * ratio, rel=1e-12)
    fastest = manipulator.run(
        Case.from_degrees(*SCP_PAIRS[0], method="scp", T=limited.horizon_min, **limits),
        output_interval=limited.horizon_min,
    ).plan
    assert fastest.feasible and fastest.s == limited.s
    assert max(fastest.max_abs_u[0] / 0.2, fastest.max_abs_u[1] / 0.5) == pytest.approx(1.0, rel=1e-9)


def test_a_route_runs_under_motor_loops(manipulator):
    """Ideal motors reproduce planned mode through every segment join. Real ones lag, and a route's
    long phi excursions turn the lag into degrees at T (6.3 deg here at T = 20 s with 20 rad/s
    loops); time scaling, a longer T for the same path, cuts it."""
    from nhstudy.cosim import cosimulate
    from nhstudy.motors import MotorParameters

    case = Case.from_degrees(*VIA_SCP_PAIRS[0], method="robust")
    planned = manipulator.run(case, output_interval=0.01)
    ideal = cosimulate(manipulator, case, None, step=0.01)
    columns = [planned.columns.index(n) for n in ("phi", "theta1", "theta2", "theta3", "theta4")]
    assert np.max(np.abs(ideal.plant - planned.samples[:, columns])) < 1e-9
    motors = (MotorParameters(), MotorParameters())
    errors = [
        np.max(
            np.abs(
                cosimulate(
                    manipulator, Case.from_degrees(*VIA_SCP_PAIRS[0], method="robust", T=T), motors, step=0.01
                ).final_error
            )
        )
        for T in (20.0, 80.0)
    ]
    assert np.radians(1.0) < errors[0] < np.radians(20.0)
    assert errors[1] < 0.6 * errors[0]
