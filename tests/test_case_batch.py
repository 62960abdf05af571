"""Summary-only cases in one native batch (Manipulator.run_summaries, nhstudy/native/case_batch.c).

The batch must give each case exactly what run(case, output_interval=T) gives it one at a time:
the plan, both samples, the FMU's messages filed under the right case, and the same FMUError
for a case the FMU refuses (the next case then runs normally). A sweep's results must not
depend on whether its cases ran batched.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pandas as pd
import pytest
from conftest import experiment

from nhstudy import Case, FMUError, Manipulator
from nhstudy.study import load_study
from nhstudy.sweep import load_results, run_study

ERROR = "theta1_start = 0 (expected an angle in (0, pi) rad"


def mixed_cases() -> list[Case]:
    """Feasible, infeasible and refused cases, with one k and with a ratio per disc, interleaved."""
    rng = np.random.default_rng(3)
    cases = [experiment(1), experiment(2, method="exact")]
    for i in range(24):
        start, goal = rng.uniform(10, 170, 4), rng.uniform(10, 170, 4)
        method = ("newton", "exact", "robust", "family")[i % 4]
        ratios = {"disc_ratios": (0.5, 0.6, 0.55)} if i % 5 == 2 else {}
        cases.append(Case.from_degrees(start, goal, method=method, T=float(rng.uniform(5, 40)), **ratios))
        if i % 7 == 3:  # the FMU refuses it at initialization
            cases.append(Case(theta_start=(0.0, 0.1, 0.1, 0.1), theta_goal=(0.2, 0.2, 0.2, 0.2)))
    return cases


def one_at_a_time(manipulator: Manipulator, case: Case):
    try:
        return manipulator.run(case, output_interval=case.T), list(manipulator.messages)
    except FMUError as error:
        return error, list(manipulator.messages)


def test_a_batch_gives_each_case_what_it_gets_alone(manipulator):
    cases = mixed_cases()
    alone = [one_at_a_time(manipulator, case) for case in cases]
    warned = [i for i, (result, messages) in enumerate(alone) if messages and not isinstance(result, FMUError)]
    cases.append(cases[warned[0]])  # the batch ends on a case with a message
    alone.append(alone[warned[0]])
    with Manipulator() as batched:
        outcomes = batched.run_summaries(cases)
        assert batched.messages == alone[-1][1]
        batched.run(cases[warned[1]])  # later runs, and their messages, leave the batch's results alone
        assert batched.messages == alone[warned[1]][1] != alone[-1][1]
    assert len(outcomes) == len(cases)
    kinds = set()
    for (outcome, seconds), (expected, messages) in zip(outcomes, alone, strict=True):
        assert seconds > 0.0
        if isinstance(expected, FMUError):
            kinds.add("refused")
            assert isinstance(outcome, FMUError) and str(outcome) == str(expected)
            assert ERROR in str(outcome)
            continue
        assert not isinstance(outcome, FMUError)
        kinds.add("feasible" if expected.plan.feasible else "infeasible")
        assert dataclasses.asdict(outcome.plan) == dataclasses.asdict(expected.plan)
        assert np.array_equal(outcome.samples, expected.samples, equal_nan=True)
        assert outcome.columns == expected.columns
        assert outcome.messages == messages == expected.messages
        kinds.add("with messages" if messages else "quiet")
    assert kinds == {"refused", "feasible", "infeasible", "with messages", "quiet"}


def test_the_comparison_tells_cases_apart():
    """The negative control: the same comparison between neighbouring cases fails."""
    cases = [case for case in mixed_cases() if case.theta_start[0] > 0.0][:6]
    with Manipulator() as batched:
        outcomes = [outcome for outcome, _ in batched.run_summaries(cases)]
    for first, second in itertools.pairwise(outcomes):
        assert dataclasses.asdict(first.plan) != dataclasses.asdict(second.plan)
        assert not np.array_equal(first.samples, second.samples)


def test_a_batch_refuses_what_run_refuses_before_any_call(manipulator):
    with pytest.raises(FMUError, match=r"output_interval = -1.0 \(expected a number > 0\)"):
        manipulator.run_summaries([experiment(1), dataclasses.replace(experiment(1), T=-1.0)])
    five = Case.from_degrees([20.0] * 5, [30.0] * 5)
    with pytest.raises(FMUError, match="the case has 5 joints but this FMU was built for 4"):
        manipulator.run_summaries([five])
    assert manipulator.run_summaries([]) == []
    # still usable, and a batch after an error starts from a reset
    ((outcome, _),) = manipulator.run_summaries([experiment(2)])
    assert outcome.plan.iterations == manipulator.run(experiment(2)).plan.iterations


STUDY = """
[study]
name = "batched"
[sweep]
k = [0.45, 0.5844]
T = [8.0, 20.0]
method = ["newton", "exact", "robust"]
u1_limit = [0.0, 0.3]
stretch = true
[starts]
list_deg = [[5, 5, 5, 5], [20, 20, 20, 20], [30, 120, 60, 90]]
[goals]
list_deg = [[15, 15, 15, 15], [10, 10, 10, 10], [100, 40, 150, 20]]
[output]
keep_trajectories = {{ first = {keep} }}
"""


def test_a_sweep_gives_the_same_rows_batched_or_one_case_at_a_time(tmp_path, monkeypatch):
    """Every column but the timing, for a study with feasible, infeasible and stretched cases,
    with and without kept trajectories (refused cases: the test above)."""
    from nhstudy import sweep

    path = tmp_path / "study.toml"
    path.write_text(STUDY.format(keep=4))
    study = load_study(path)
    batched_cases = []
    original = sweep._run_summaries

    def counted(chunk):
        ready = original(chunk)
        batched_cases.extend(ready)
        return ready

    monkeypatch.setattr(sweep, "_run_summaries", counted)
    run_study(study, tmp_path / "batched", jobs=1, report=False)
    assert len(batched_cases) == study.case_count - 4  # all but the kept trajectories
    monkeypatch.setattr(sweep, "_run_summaries", lambda chunk: {})
    run_study(study, tmp_path / "alone", jobs=1, report=False)
    batched, alone = (load_results(tmp_path / name).drop(columns=["elapsed_s"]) for name in ("batched", "alone"))
    pd.testing.assert_frame_equal(batched, alone)
    statuses = set(batched["status"])
    assert "ok" in statuses and len(statuses) >= 2
    assert (batched["T_used_s"].dropna() > batched.loc[batched["T_used_s"].notna(), "T_s"] * (1 + 1e-12)).any()
    assert (load_results(tmp_path / "batched")["elapsed_s"] > 0).all()


def test_after_a_fatal_status_the_rest_of_the_batch_runs_one_case_at_a_time(manipulator, monkeypatch):
    """The native loop ends a batch at a fatal status; its later cases then go through run(),
    each as it would alone. Here the loop is made to stop after the first case."""
    from nhstudy import runner

    real = runner._case_batch()

    def stops_after_one(functions, component, reset_first, batch):
        batch._obj.count = 1
        return real(functions, component, reset_first, batch)

    monkeypatch.setattr(runner, "_case_batch", lambda: stops_after_one)
    cases = [experiment(1), experiment(2), experiment(1, method="exact")]
    alone = [manipulator.run(case, output_interval=case.T) for case in cases]
    with Manipulator() as batched:
        outcomes = batched.run_summaries(cases)
    for (outcome, seconds), expected in zip(outcomes, alone, strict=True):
        assert seconds > 0.0 and dataclasses.asdict(outcome.plan) == dataclasses.asdict(expected.plan)
        assert np.array_equal(outcome.samples, expected.samples)
