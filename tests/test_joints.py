"""n joints end to end (issue 13): each n's FMU against an independent oracle, the CLI, studies.

The oracle (tests/oracle_joints.py) integrates the n-joint plant with SciPy under the plan's
input v2(t), with the input transform from SymPy; it shares no code with the C model.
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


def planned_inside(manipulator: Manipulator, n: int, seed: int):
    """A family plan (one polynomial segment) that keeps inside the domain, for a small seeded move."""
    rng = np.random.default_rng(seed)
    for _ in range(80):
        start = rng.uniform(math.radians(60), math.radians(120), n)
        goal = start + rng.uniform(-0.2, 0.2, n)
        case = Case(tuple(start), tuple(goal), method="family")
        result = manipulator.run(case, output_interval=0.25)
        if result.plan.domain_margin > 0.05 and result.plan.segments == 1:
            return case, result
    raise AssertionError(f"no seeded move of {n} joints that the family plans inside the domain")


@pytest.mark.parametrize("n", [2, 3, 5, 6, 7])
def test_each_fmu_plan_and_plant_match_the_scipy_oracle(n):
    with Manipulator(joints=n) as manipulator:
        case, result = planned_inside(manipulator, n, seed=n)
        b = [*result.plan.b, manipulator.read([f"b{n + 1}"])[0]]  # the family's extra coefficient
    times = result.column("time")
    names = ["phi", *[f"theta{j}" for j in range(1, n + 1)]]
    fmu = np.column_stack([result.column(name) for name in names])
    oracle = integrate_plant(case.k, b, np.array(case.theta_start), case.T, times)
    assert np.max(np.abs(fmu - oracle)) < 1e-8
    # the negative control: a friction ratio 1e-6 off moves the last joint past the bound
    wrong = integrate_plant(case.k * (1 + 1e-6), b, np.array(case.theta_start), case.T, times)
    assert np.max(np.abs(fmu[:, -1] - wrong[:, -1])) > 1e-8


@pytest.mark.parametrize("n", range(2, 9))
def test_each_fmu_plant_follows_external_speeds_as_scipy_integrates_them(n):
    """Eq. 2 for n joints: the FMU's plant under motor speeds held over each step (input mode
    external) against SciPy's integration of theta' = (u1, u2, k cos theta_i u1)."""
    step, steps = 0.1, 60
    speeds = [(0.8 * math.sin(0.3 * i), 0.5 * math.cos(0.2 * i)) for i in range(steps)]
    start = tuple(math.radians(60 + 10 * j) for j in range(n))
    with Manipulator(joints=n) as manipulator:
        manipulator.start(Case(start, start, T=steps * step), input_mode="external")
        names = ["phi", *[f"theta{j}" for j in range(1, n + 1)]]
        fmu = [manipulator.read(names)]
        for i, (u1, u2) in enumerate(speeds):
            manipulator.set_inputs(u1, u2)
            manipulator.step(i * step, step)
            fmu.append(manipulator.read(names))
    expected = integrate_held_speeds(Case(start, start).k, start, speeds, step)
    assert np.max(np.abs(np.array(fmu) - np.array(expected))) < 1e-8
    assert np.ptp(np.array(fmu)[:, 1:], axis=0).min() > 1e-3  # every joint did move


def test_the_cli_plans_as_many_joints_as_it_is_given():
    runner = CliRunner()
    result = runner.invoke(main, ["plan", "--start", "60,70,80,90,100", "--goal", "50,75,80,95,110"])
    assert result.exit_code == 0, result.output
    rows = [line.split() for line in result.output.splitlines() if line.strip()[:1].isdigit()]
    assert [row[0] for row in rows] == ["1", "2", "3", "4", "5"]
    assert all(abs(float(row[4])) < 1e-6 for row in rows)  # error [deg]
    for arguments, expected in (
        (["--start", "60,70,80", "--goal", "50,75"], "--goal has 2 angles but --start has 3"),
        (["--start", "60", "--goal", "50"], "has 1 angle (expected 2 to 8"),
        (["--start", "60,70,80", "--goal", "50,75,80", "--b0", "0.1,0.1"], "--b0 has 2 numbers (expected 3"),
    ):
        refused = runner.invoke(main, ["plan", *arguments])
        assert refused.exit_code == 2 and expected in refused.output, refused.output
        assert "Traceback" not in refused.output


def test_a_joints_sweep_runs_each_n_and_records_it(tmp_path):
    study = tmp_path / "joints.toml"
    study.write_text(
        """
[study]
name = "joints"
[sweep]
joints = [2, 3, 5]
method = "robust"
pairing = "zip"
[starts]
random = { count = 3, seed = 1, low_deg = 40, high_deg = 140 }
[goals]
random = { count = 3, seed = 2, low_deg = 40, high_deg = 140 }
"""
    )
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    assert table["joints"].tolist() == [2, 2, 2, 3, 3, 3, 5, 5, 5]
    assert table.loc[table["joints"] == 3, "start3_deg"].notna().all()
    assert table.loc[table["joints"] == 3, "start4_deg"].isna().all()
    assert table.loc[table["joints"] == 5, "goal5_deg"].between(40, 140).all()
    feasible = table[table["feasible"]]
    for _, row in feasible.iterrows():  # a feasible plan ends at its goal on every one of its joints
        errors = [row[f"error{j}_deg"] for j in range(1, int(row["joints"]) + 1)]
        assert max(abs(e) for e in errors) < 1e-5


@pytest.mark.parametrize(
    ("sweep", "configurations", "expected"),
    [
        ("joints = 9", "random = { count = 2, seed = 1 }", "sweep.joints = 9 (expected an integer joint count in 2"),
        ("joints = [3, 4]", "list_deg = [[60, 70, 80]]", "one joint count where configurations are listed"),
        ("joints = 5", "list_deg = [[60, 70, 80]]", "(expected 5 joint angles in degrees"),
    ],
)
def test_a_bad_joints_axis_is_refused_in_one_line(tmp_path, sweep, configurations, expected):
    study = tmp_path / "bad.toml"
    study.write_text(f"[sweep]\n{sweep}\n[starts]\n{configurations}\n[goals]\n{configurations}\n")
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and expected in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1


@pytest.mark.parametrize("n", [3, 5, 6])
def test_tracking_brings_n_joints_to_rest_at_the_goal_on_lagging_motors(n):
    """The closed loop for n joints (n poles on the path error, correction sequences of n - 1
    pulses; for five and six, a homing route of 75 or 167 motions run motion by motion, which
    takes 3.5 or 7.5 T within the motors' limits: track runs it for the FMU's bound): the default
    motors end within 1e-4 deg at rest, where open loop misses by more than 0.1 deg (the
    negative control)."""
    from nhstudy.cosim import cosimulate, track
    from nhstudy.motors import MotorParameters

    motors = (MotorParameters(), MotorParameters())
    rng = np.random.default_rng(n)
    with Manipulator(joints=n) as manipulator:
        method = "homing" if n >= 5 else "robust"
        case = Case.from_degrees(rng.uniform(30, 150, n), rng.uniform(30, 150, n), method=method)
        plan = manipulator.start(case)
        tracked = track(manipulator, case, motors, settle=8.0)  # a homing route's run: the FMU's bound
        opened = cosimulate(manipulator, case, motors, settle=5.0)
    assert plan.homing == (n >= 5) and plan.segments > (50 if n >= 5 else 0)
    assert not tracked.lost and tracked.corrections >= 1 and tracked.done_time < tracked.times[-1]
    assert float(np.max(np.abs(np.degrees(tracked.rest_error)))) < 1e-4
    assert float(np.max(np.abs(np.degrees(opened.final_error)))) > 0.1
    assert len(tracked.rest_error) == n


@pytest.mark.parametrize("n", range(2, 9))
def test_every_method_answers_for_every_joint_count(n):
    """Each planner runs for each n (the sanitizer pass runs this through instrumented FMUs): a
    plan or an honest refusal, never a crash; what is feasible ends at its goal."""
    from nhstudy import METHODS

    rng = np.random.default_rng(40 + n)
    pairs = [(rng.uniform(30, 150, n), rng.uniform(30, 150, n)) for _ in range(2)]
    with Manipulator(joints=n) as manipulator:
        for method in METHODS:
            for start, goal in pairs:
                case = Case.from_degrees(start, goal, method=method)
                result = manipulator.run(case, output_interval=case.T)
                assert len(result.plan.b) == n and math.isfinite(result.plan.residual)
                if result.plan.feasible:
                    assert np.max(np.abs(result.error)) < 1e-7
