"""The `family` planner (issue 6, first part): v2 cubic with b1 searched for the largest margin."""

from __future__ import annotations

import numpy as np
import pytest
from oracle import chained

from nhstudy import Case

# Pairs (degrees) on which the paper's Newton and the closed form both leave Eq. 10's domain.
HARD_PAIRS = [
    ([98.9, 53.4, 150.7, 20.3], [128.6, 124.1, 40.4, 63.2]),
    ([118.7, 149.2, 46.4, 153.3], [78.0, 71.8, 119.1, 136.1]),
    ([81.8, 137.8, 47.7, 61.2], [151.9, 90.0, 163.6, 32.2]),
    ([12.3, 159.3, 23.7, 145.2], [30.9, 92.3, 49.9, 64.9]),
]


@pytest.mark.parametrize(("start", "goal"), HARD_PAIRS)
def test_family_finds_a_verified_path_where_the_papers_methods_fail(manipulator, start, goal):
    for method in ("newton", "exact"):
        assert not manipulator.run(Case.from_degrees(start, goal, method=method), output_interval=20.0).plan.feasible
    result = manipulator.run(Case.from_degrees(start, goal, method="family"), output_interval=0.1)
    plan = result.plan
    assert plan.converged and plan.feasible and plan.domain_margin > 0
    assert plan.residual < 1e-10
    # Verified on the plant (Eq. 2) integrated by the FMU under the plan's commands.
    assert np.max(np.abs(result.error)) < 1e-8
    assert min(np.min(np.sin(result.column(f"theta{j}"))) for j in (1, 2, 3)) > 0


def test_family_is_deterministic(manipulator):
    case = Case.from_degrees(*HARD_PAIRS[0], method="family")
    first = manipulator.run(case)
    manipulator.run(Case.from_degrees(*HARD_PAIRS[1], method="family"))
    second = manipulator.run(case)
    np.testing.assert_array_equal(first.samples, second.samples)
    assert first.plan == second.plan


def test_family_reaches_the_papers_goals_too(manipulator):
    result = manipulator.run(Case.from_degrees([5] * 4, [15] * 4, method="family"))
    assert result.plan.feasible and np.max(np.abs(np.degrees(result.error))) < 1e-6
    b5 = manipulator.read(["b5"])[0]
    assert b5 != 0.0  # the cubic term is used
    # The plan's chained path ends at the goal's chained coordinates (Eq. 4).
    end = [result.column(f"z{c}")[-1] for c in (2, 3, 4, 5)]
    np.testing.assert_allclose(end, chained(0.5844, np.radians([15] * 4)), atol=1e-12)


def chain_end(b: np.ndarray, z_start: np.ndarray, T: float) -> np.ndarray:
    """z2..z5 at T under v1 = b1, v2 = b2 + b3 t + b4 t^2 + b5 t^3, by numpy's polynomial
    integration (independent of the FMU's chain and of its linear solve)."""
    from numpy.polynomial import Polynomial

    z = Polynomial(b[1:]).integ(k=z_start[0])  # z2
    ends = [z(T)]
    for start in z_start[1:]:
        z = (b[0] * z).integ(k=start)
        ends.append(z(T))
    return np.array(ends)


@pytest.mark.parametrize(("start", "goal"), HARD_PAIRS)
def test_family_coefficients_meet_the_end_conditions(manipulator, start, goal):
    """The family solves its end conditions for b2..b5 once per b1 (a factored matrix, planner.c):
    the coefficients it reports must put the chain on the goal, recomputed here from scratch."""
    case = Case.from_degrees(start, goal, method="family")
    assert manipulator.run(case, output_interval=20.0).plan.feasible
    b = np.array(manipulator.read([f"b{i}" for i in range(1, 6)]))
    z_start, z_goal = chained(case.k, case.theta_start), chained(case.k, case.theta_goal)
    np.testing.assert_allclose(chain_end(b, z_start, case.T), z_goal, rtol=0, atol=1e-9)
    # Negative control: a coefficient off by a millionth of itself misses by far more.
    off = b.copy()
    off[4] *= 1 + 1e-6
    assert np.max(np.abs(chain_end(off, z_start, case.T) - z_goal)) > 1e-6


def test_family_share_on_random_pairs(manipulator):
    """Random pairs uniform in [10, 170] deg^4: the family keeps far more than the paper's methods."""
    rng = np.random.default_rng(11)
    shares = {}
    pairs = list(zip(rng.uniform(10, 170, (120, 4)), rng.uniform(10, 170, (120, 4)), strict=True))
    for method in ("newton", "exact", "family"):
        shares[method] = np.mean(
            [
                manipulator.run(Case.from_degrees(s, g, method=method), output_interval=20.0).plan.feasible
                for s, g in pairs
            ]
        )
    assert shares["family"] > 0.55 and shares["family"] > shares["exact"] + 0.2 > shares["newton"] + 0.2


# Pairs (degrees) where no single member of the family stays in the domain, and robust finds a
# path through a via configuration (from seeded random pairs: 56 of the 69 such among 200).
VIA_PAIRS = [
    ([18.6, 71.3, 75.4, 17.2], [83.7, 96.9, 135.9, 169.9]),
    ([79.6, 165.9, 153.6, 145.1], [164.0, 152.9, 153.9, 74.4]),
    ([118.7, 149.2, 46.4, 153.3], [158.5, 130.1, 31.5, 113.3]),
    ([90.5, 79.9, 42.5, 62.0], [18.4, 72.5, 38.9, 116.4]),
]


@pytest.mark.parametrize(("start", "goal"), VIA_PAIRS)
def test_robust_goes_through_a_via_configuration_where_the_family_fails(manipulator, start, goal):
    for method in ("newton", "exact", "family"):
        assert not manipulator.run(Case.from_degrees(start, goal, method=method), output_interval=20.0).plan.feasible
    result = manipulator.run(Case.from_degrees(start, goal, method="robust"), output_interval=0.05)
    assert result.plan.feasible and result.plan.domain_margin > 0
    assert np.max(np.abs(result.error)) < 1e-7  # the plant, integrated through both segments
    for j in (1, 2, 3):  # and inside (0, pi) all along
        assert np.min(result.column(f"theta{j}")) > 0 and np.max(result.column(f"theta{j}")) < np.pi
    # The joints pass the via continuously: no jump between samples at the join (t = T/2).
    join = round(10.0 / 0.05)
    steps = np.abs(np.diff(result.column("theta3")))
    assert steps[join - 1] < 5 * np.median(steps[join - 20 : join + 20]) + 1e-9


def test_robust_is_the_family_where_the_family_succeeds(manipulator):
    case = Case.from_degrees(*HARD_PAIRS[0], method="robust")
    family = manipulator.run(Case.from_degrees(*HARD_PAIRS[0], method="family"))
    robust = manipulator.run(case)
    np.testing.assert_array_equal(family.samples, robust.samples)


def test_speed_limits_give_the_shortest_horizon_by_time_scaling(manipulator):
    """Along a fixed path speeds scale as 1/T: the shortest T within limits is a ratio, and
    planning with that T meets the binding limit exactly."""
    base = Case.from_degrees([5] * 4, [15] * 4, method="exact")
    free = manipulator.run(base, output_interval=20.0).plan
    assert free.horizon_min == pytest.approx(20.0)  # no limits: T itself
    limits = {"u1_limit": 0.05, "u2_limit": 0.2}
    limited = manipulator.run(Case.from_degrees([5] * 4, [15] * 4, method="exact", **limits), output_interval=20.0)
    expected = 20.0 * max(free.max_abs_u[0] / 0.05, free.max_abs_u[1] / 0.2)
    assert limited.plan.horizon_min == pytest.approx(expected, rel=1e-12)
    fastest = manipulator.run(
        Case.from_degrees([5] * 4, [15] * 4, method="exact", T=limited.plan.horizon_min),
        output_interval=limited.plan.horizon_min,
    ).plan
    assert max(fastest.max_abs_u[0] / 0.05, fastest.max_abs_u[1] / 0.2) == pytest.approx(1.0, rel=1e-6)
    assert fastest.s == pytest.approx(free.s, rel=1e-9)  # the same path


def test_study_sweeps_speed_limits(tmp_path):
    from nhstudy.study import load_study
    from nhstudy.sweep import load_results, run_study

    path = tmp_path / "limits.toml"
    path.write_text(
        '[sweep]\nmethod = "exact"\nu2_limit = [0.0, 0.02, 0.01]\n'
        "[starts]\nlist_deg = [[5, 5, 5, 5]]\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n"
    )
    run_study(load_study(path), tmp_path / "out", jobs=1)
    results = load_results(tmp_path / "out")
    assert list(results["u2_limit_rad_s"]) == [0.0, 0.02, 0.01]
    none, loose, tight = results["horizon_min_s"]
    assert none == pytest.approx(20.0) and tight == pytest.approx(2 * loose) and loose > 20.0
