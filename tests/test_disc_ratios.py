"""One friction ratio per disc (issue 13, item 1): k_i in the FMU, its planners and plant, the
CLI and studies, each against an independent oracle (SymPy and SciPy, tests/oracle_joints.py).

Disc i turns joint i + 1: theta_(i+1)' = k_i cos(theta_i) u1. The FMU's parameters k1..k(n-1)
override k where set; 0, their default, means k.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from nhstudy import Case, Manipulator
from nhstudy.cli import main

pytest.importorskip("sympy")
from oracle_joints import integrate_held_speeds, integrate_plant  # (needs SymPy)

RATIOS = {3: (0.45, 0.7), 4: (0.5, 0.65, 0.55), 5: (0.62, 0.48, 0.7, 0.52), 8: (0.5, 0.7, 0.45, 0.6, 0.55, 0.65, 0.4)}


def family_plan_inside(manipulator: Manipulator, ratios: tuple[float, ...], seed: int):
    """A family plan (one polynomial segment) well inside the domain, for a small seeded move."""
    n = len(ratios) + 1
    rng = np.random.default_rng(seed)
    for _ in range(80):
        start = rng.uniform(math.radians(60), math.radians(120), n)
        goal = start + rng.uniform(-0.2, 0.2, n)
        case = Case(tuple(start), tuple(goal), method="family", disc_ratios=ratios)
        result = manipulator.run(case, output_interval=0.25)
        if result.plan.domain_margin > 0.05 and result.plan.segments == 1:
            return case, result
    raise AssertionError(f"no seeded move of {n} joints that the family plans inside the domain")


@pytest.mark.parametrize("n", [3, 5])
def test_a_plan_with_a_ratio_per_disc_matches_the_scipy_oracle(n):
    """The FMU plans in its chained form for these ratios and drives its plant through its
    inverse; SciPy integrates the plant with SymPy's transform for the same ratios."""
    ratios = RATIOS[n]
    with Manipulator(joints=n) as manipulator:
        case, result = family_plan_inside(manipulator, ratios, seed=n)
        b = [*result.plan.b, manipulator.read([f"b{n + 1}"])[0]]  # the family's extra coefficient
    assert result.plan.feasible and np.max(np.abs(result.error)) < 1e-8
    times = result.column("time")
    names = ["phi", *[f"theta{j}" for j in range(1, n + 1)]]
    fmu = np.column_stack([result.column(name) for name in names])
    oracle = integrate_plant(ratios, b, np.array(case.theta_start), case.T, times)
    assert np.max(np.abs(fmu - oracle)) < 1e-8
    # the negative controls: the paper's single k, and the same ratios in the other order, part
    for wrong in (case.k, ratios[::-1]):
        other = integrate_plant(wrong, b, np.array(case.theta_start), case.T, times)
        # (where the wrong transform's e vanishes on the way, SciPy stops early: that parts too)
        assert other.shape != fmu.shape or np.max(np.abs(fmu - other)) > 1e-4


@pytest.mark.parametrize("n", [4, 8])
def test_the_plant_follows_external_speeds_with_a_ratio_per_disc(n):
    ratios = np.array(RATIOS[n])
    step, steps = 0.1, 50
    speeds = [(0.8 * math.sin(0.3 * i), 0.5 * math.cos(0.2 * i)) for i in range(steps)]
    start = tuple(math.radians(60 + 10 * j) for j in range(n))
    with Manipulator(joints=n) as manipulator:
        manipulator.start(Case(start, start, T=steps * step, disc_ratios=tuple(ratios)), input_mode="external")
        names = ["phi", *[f"theta{j}" for j in range(1, n + 1)]]
        fmu = [manipulator.read(names)]
        for i, (u1, u2) in enumerate(speeds):
            manipulator.set_inputs(u1, u2)
            manipulator.step(i * step, step)
            fmu.append(manipulator.read(names))

    assert np.max(np.abs(np.array(fmu) - integrate_held_speeds(ratios, start, speeds, step))) < 1e-8
    reversed_ratios = integrate_held_speeds(ratios[::-1], start, speeds, step)
    assert np.max(np.abs(np.array(fmu) - reversed_ratios)) > 1e-3  # the negative control


def test_equal_ratios_per_disc_are_the_single_k_to_the_bit():
    """k1..k(n-1) all set to k plan and run exactly as k alone (the paper's Experiment 1)."""
    start, goal = (5.0, 5.0, 5.0, 5.0), (15.0, 15.0, 15.0, 15.0)
    with Manipulator() as manipulator:
        single = manipulator.run(Case.from_degrees(start, goal), output_interval=0.5)
        each = manipulator.run(Case.from_degrees(start, goal, disc_ratios=(0.5844,) * 3), output_interval=0.5)
        other = manipulator.run(Case.from_degrees(start, goal, disc_ratios=(0.5844, 0.6, 0.5844)), output_interval=0.5)
    assert np.array_equal(single.samples, each.samples)
    assert single.plan.b == each.plan.b
    assert other.plan.b != single.plan.b  # one disc changed changes the plan


def test_the_controllability_determinant_is_sympys_with_a_ratio_per_disc():
    """det[f1, f2, [f1, f2], [f1, [f1, f2]], [f1, [f1, [f1, f2]]]] from SymPy's brackets of the
    two motors' fields, against the FMU's output at its start."""
    import sympy as sp

    theta = sp.symbols("theta1:5", real=True)
    k = sp.symbols("k1:4", positive=True)
    state = [sp.Symbol("phi"), *theta]
    wheel = sp.Matrix([1, 0, *[k[i] * sp.cos(theta[i]) for i in range(3)]])
    joint1 = sp.Matrix([0, 1, 0, 0, 0])

    def bracket(f, g):
        return g.jacobian(state) * f - f.jacobian(state) * g

    columns = [wheel, joint1, bracket(wheel, joint1)]
    while len(columns) < 5:
        columns.append(bracket(wheel, columns[-1]))
    det = sp.Matrix.hstack(*columns).det()
    ratios = RATIOS[4]
    start = tuple(math.radians(a) for a in (40.0, 70.0, 110.0, 20.0))
    expected = float(det.subs({**dict(zip(k, ratios, strict=True)), **dict(zip(theta, start, strict=True))}))
    with Manipulator() as manipulator:
        result = manipulator.run(Case(start, start, disc_ratios=ratios, method="family"), output_interval=10.0)
    reported = result.column("controllability_det")[0]
    assert abs(reported) == pytest.approx(abs(expected), rel=1e-12)
    assert abs(expected) != pytest.approx(0.5844**6 * np.prod(np.sin(start[:3]) ** [3, 2, 1]), rel=1e-3)


def test_the_fmu_refuses_a_negative_disc_ratio_by_name(manipulator):
    from nhstudy.errors import FMUError

    with pytest.raises(FMUError, match=r"k2.*a ratio >= 0 \(0: k\)"):
        manipulator.start(Case.from_degrees((40, 50, 60, 70), (50, 60, 70, 80)), overrides={"k2": -0.1})


def test_the_cli_takes_one_ratio_per_disc(tmp_path):
    runner = CliRunner()
    arguments = ["plan", "--start", "60,70,80,90", "--goal", "50,75,80,95"]
    report = tmp_path / "plan.html"
    result = runner.invoke(main, [*arguments, "--k", "0.5,0.65,0.55", "--report", str(report)])
    assert result.exit_code == 0, result.output
    assert "k1 = 0.5, k2 = 0.65, k3 = 0.55" in report.read_text()  # the report names them
    assert "discs       k1 0.5   k2 0.65   k3 0.55" in result.output
    rows = [line.split() for line in result.output.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) == 4 and all(abs(float(row[4])) < 1e-6 for row in rows)
    for ratios, expected in (
        ("0.5,0.6", "--k has 2 ratios (expected 1 for every disc, or 3, one per disc of 4 joints)"),
        ("0.5,0,0.6", "0 (expected a number > 0)"),
        ("0.5,x,0.6", "is not a number or comma-separated numbers"),
    ):
        refused = runner.invoke(main, [*arguments, "--k", ratios])
        assert refused.exit_code == 2 and expected in refused.output, refused.output
        assert "Traceback" not in refused.output


STUDY = """
[study]
name = "discs"
[sweep]
k = {k}
method = "robust"
pairing = "zip"
[starts]
list_deg = [[60, 70, 80, 90], [100, 60, 120, 30]]
[goals]
list_deg = [[50, 75, 80, 95], [80, 100, 60, 10]]
"""


def test_a_study_sweeps_ratios_per_disc_beside_a_single_k(tmp_path):
    study = tmp_path / "discs.toml"
    study.write_text(STUDY.format(k="[0.5844, [0.5, 0.65, 0.55]]"))
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    assert len(table) == 4 and table["feasible"].all()
    single, each = table.iloc[:2], table.iloc[2:]
    assert (single["k"] == 0.5844).all() and each["k"].isna().all()
    assert (single[["k1", "k2", "k3"]] == 0.5844).all().all()
    assert each[["k1", "k2", "k3"]].values.tolist() == [[0.5, 0.65, 0.55]] * 2
    assert table[["k4", "k5", "k6", "k7"]].isna().all().all()
    assert set(single["case_id"]).isdisjoint(each["case_id"])
    # a case with one k keeps the id it had before ratios per disc existed
    alone = tmp_path / "alone.toml"
    alone.write_text(STUDY.format(k="0.5844"))
    result = CliRunner().invoke(main, ["run", str(alone), "-o", str(tmp_path / "alone"), "--quiet"])
    assert result.exit_code == 0, result.output
    assert pd.read_csv(tmp_path / "alone" / "results.csv")["case_id"].tolist() == single["case_id"].tolist()
    # the report names each case's ratios
    report = CliRunner().invoke(main, ["report", str(tmp_path / "out")])
    assert report.exit_code == 0, report.output


@pytest.mark.parametrize(
    ("k", "expected"),
    [
        ("[[0.5, 0.6]]", "sweep.k[0] = [0.5, 0.6] (expected 3 ratios, one per disc of 4 like starts.list_deg[0]"),
        ("[0.5, [0.5, -0.6, 0.5]]", "sweep.k[1][1] = -0.6 (expected a number > 0)"),
        ('[[0.5, "x", 0.5]]', 'sweep.k[0][1] = "x" (expected a number)'),
        ("[-1, [0.5, 0.6, 0.5]]", "sweep.k[0] = -1 (expected a number > 0, or a list of one per disc)"),
    ],
)
def test_a_bad_ratio_per_disc_is_refused_in_one_line(tmp_path, k, expected):
    study = tmp_path / "bad.toml"
    study.write_text(STUDY.format(k=k))
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and expected in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1


def test_ratios_per_disc_need_one_joint_count(tmp_path):
    study = tmp_path / "bad.toml"
    study.write_text(
        "[sweep]\njoints = [3, 4]\nk = [[0.5, 0.6]]\n"
        "[starts]\nrandom = { count = 2, seed = 1 }\n[goals]\nrandom = { count = 2, seed = 2 }\n"
    )
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and "a list of one ratio per disc needs one joint count" in result.output


@pytest.mark.parametrize("n", [4, 5])
def test_tracking_on_lagging_motors_ends_at_the_goal_with_a_ratio_per_disc(n):
    """The closed loop (its path error, correction sequences and, for five joints, a homing route
    run motion by motion) with one ratio per disc: the default motors end within 1e-4 deg at
    rest, where open loop misses by more than 0.1 deg (the negative control)."""
    from nhstudy.cosim import cosimulate, track
    from nhstudy.motors import MotorParameters

    motors = (MotorParameters(), MotorParameters())
    rng = np.random.default_rng(n)
    with Manipulator(joints=n) as manipulator:
        method = "homing" if n >= 5 else "robust"
        start, goal = rng.uniform(30, 150, n), rng.uniform(30, 150, n)
        case = Case.from_degrees(start, goal, method=method, disc_ratios=RATIOS[n])
        plan = manipulator.start(case)
        tracked = track(manipulator, case, motors, settle=8.0)
        opened = cosimulate(manipulator, case, motors, settle=5.0)
    assert plan.feasible and plan.homing == (n >= 5)
    assert not tracked.lost and tracked.done_time < tracked.times[-1]
    assert float(np.max(np.abs(np.degrees(tracked.rest_error)))) < 1e-4
    assert float(np.max(np.abs(np.degrees(opened.final_error)))) > 0.1
