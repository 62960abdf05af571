"""The FMU as an FMI citizen: validation, other importers, independence of instances, errors."""

from __future__ import annotations

import math
import subprocess
import sys
import time
import zipfile

import numpy as np
import pandas as pd
import pytest
from conftest import experiment
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from nhstudy import Case, FMUError, Manipulator


def test_validate_fmu_reports_no_problems(fmu_file):
    assert validate_fmu(str(fmu_file)) == []


def test_fmu_carries_binary_and_sources(fmu_file):
    names = zipfile.ZipFile(fmu_file).namelist()
    assert "modelDescription.xml" in names
    assert any(name.startswith("binaries/") and name.endswith((".so", ".dylib", ".dll")) for name in names)
    for source in ("sources/model.c", "sources/planner.c", "sources/fmi2.c", "sources/variables.h"):
        assert source in names


def test_model_description_units_and_defaults(fmu_file):
    md = read_model_description(str(fmu_file))
    variables = {v.name: v for v in md.modelVariables}
    assert float(md.defaultExperiment.stopTime) == pytest.approx(20.0)
    assert variables["theta1_start"].unit == "rad" and variables["theta1_start"].displayUnit == "deg"
    assert float(variables["theta1_start"].start) == pytest.approx(math.radians(5.0))
    assert float(variables["theta4_goal"].start) == pytest.approx(math.radians(15.0))
    assert float(variables["k"].start) == pytest.approx(0.5844)
    assert variables["u1_command"].unit == "rad/s"
    assert all(v.description for v in md.modelVariables)
    declared = {unknown.variable.name for unknown in md.outputs}
    assert declared == {v.name for v in md.modelVariables if v.causality == "output"}
    assert {"theta1", "z5", "u2_command", "b4", "plan_feasible"} <= declared


def test_fmpy_simulate_cli_runs_exported_fmu(tmp_path):
    out = tmp_path / "fmu"
    printed = subprocess.run(
        [sys.executable, "-m", "nhstudy.cli", "fmu", "build", "--out", str(out), "--fmi", "2"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert printed.endswith("nhstudy.fmu")
    csv = tmp_path / "result.csv"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "fmpy.cli",
            "simulate",
            printed,
            "--output-file",
            str(csv),
            "--output-variables",
            "theta1",
            "theta4",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    data = pd.read_csv(csv)
    assert data["time"].iloc[-1] == pytest.approx(20.0)
    assert math.degrees(data["theta4"].iloc[-1]) == pytest.approx(15.0, abs=1e-5)


def test_simulate_fmu_default_experiment_is_experiment_1(fmu_file):
    """Defaults: Experiment 1 with Newton to 1e-12 (NOTES: 10 iterations), verified on the plant."""
    result = simulate_fmu(
        str(fmu_file),
        output=["theta1", "theta2", "theta3", "theta4", "plan_iterations", "plan_end_error", "plan_feasible"],
    )
    final = np.radians(15.0) - np.array([result[f"theta{j}"][-1] for j in range(1, 5)])
    assert np.max(np.abs(final)) < 1e-9
    assert result["plan_iterations"][-1] == 10
    assert result["plan_feasible"][-1]
    assert 0.0 < result["plan_end_error"][-1] < 1e-9
    # The check at initialization and the stepped run take different steps: equal to 1e-10 rad.
    assert result["plan_end_error"][-1] == pytest.approx(np.max(np.abs(final)), abs=1e-10)


def test_paper_tolerance_fails_the_default_plant_check(fmu_file):
    """At the paper's e < 1e-6 Experiment 1's plant ends about 7e-8 rad off: over 1e-8, refused."""
    result = simulate_fmu(
        str(fmu_file),
        start_values={"newton_tolerance": 1e-6},
        output=["theta1", "plan_iterations", "plan_end_error", "plan_feasible"],
    )
    assert result["plan_iterations"][-1] == 9
    assert not result["plan_feasible"][-1]
    assert 1e-8 < result["plan_end_error"][-1] < 1e-6
    assert result["theta1"][-1] == pytest.approx(np.radians(5.0))  # the plant held still


def test_instances_are_independent(manipulator):
    """Two instances stepped case by case in one process give what each gives alone."""
    a, b = experiment(1), experiment(2)
    alone_a = manipulator.run(a).samples
    alone_b = manipulator.run(b).samples
    with Manipulator(instance_name="second") as other:
        for _ in range(2):
            np.testing.assert_array_equal(manipulator.run(a).samples, alone_a)
            np.testing.assert_array_equal(other.run(b).samples, alone_b)


def test_reset_gives_identical_reruns(manipulator):
    first = manipulator.run(experiment(1)).samples
    manipulator.run(experiment(2, method="exact", T=7.0))
    np.testing.assert_array_equal(manipulator.run(experiment(1)).samples, first)


def test_python_and_native_stepping_loops_agree(manipulator):
    case = experiment(2)
    np.testing.assert_array_equal(manipulator.run(case).samples, manipulator.run(case, native=False).samples)


@pytest.mark.parametrize(
    ("settings", "fragment"),
    [
        ({"k": -1.0}, "k = -1 (expected a number > 0)"),
        ({"k": 0.0}, "k = 0 (expected a number > 0)"),
        ({"T": 0.0}, "T = 0 (expected a number > 0)"),
        ({"T": float("nan")}, "T = nan (expected a finite number)"),
        ({"tolerance": -1e-6}, "newton_tolerance = -9.9999999999999995e-07 (expected a number > 0)"),
        ({"integrator_max_step": float("inf")}, "integrator_max_step = inf (expected a finite number)"),
        ({"integrator_tolerance": 0.0}, "integrator_tolerance = 0 (expected a number > 0)"),
        ({"max_iterations": 0}, "newton_max_iterations = 0 (expected 1 .. 1000000)"),
        ({"domain_check_points": 1}, "domain_check_points = 1 (expected 2 .. 10000000)"),
        ({"theta_start": (0.0, 0.1, 0.1, 0.1)}, "theta1_start = 0 (expected an angle in (0, pi) rad"),
        ({"theta_goal": (0.1, 0.1, math.pi, 0.1)}, "theta3_goal = 3.1415926535897931 (expected an angle in (0, pi)"),
        ({"theta_goal": (0.1, 0.1, 0.1, float("nan"))}, "theta4_goal = nan (expected a finite number)"),
    ],
)
def test_bad_parameters_give_fmi_error_with_message(manipulator, settings, fragment):
    base = {"theta_start": (0.1, 0.1, 0.1, 0.1), "theta_goal": (0.2, 0.2, 0.2, 0.2)}
    case = Case(**{**base, **settings})
    with pytest.raises(FMUError, match=None) as raised:
        manipulator.run(case)
    assert fragment in str(raised.value)
    assert any(fragment in message and message.startswith("Error") for message in manipulator.messages)
    # The instance is still usable: the next good case runs.
    assert manipulator.run(experiment(1)).plan.iterations == 9


class RawFMU:
    """The FMU through fmpy's plain FMU2Slave, collecting log lines, for call-sequence tests."""

    def __init__(self, fmu_file, tmp_path):
        from fmpy import extract
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        self.md = read_model_description(str(fmu_file))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        unzip = extract(str(fmu_file), str(tmp_path / "unzip"))
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzip,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="raw",
        )
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, name, status, category, message: self.log.append((status, message.decode(), category.decode()))
        )
        self._callbacks = callbacks
        self.fmu.instantiate(callbacks=callbacks)

    def status(self, function, *args) -> int:
        try:
            return getattr(self.fmu, function)(*args) or 0
        except Exception as error:
            return error.status

    def close(self):
        self.fmu.freeInstance()


@pytest.fixture
def raw(fmu_file, tmp_path):
    instance = RawFMU(fmu_file, tmp_path)
    yield instance
    instance.close()


def test_call_sequence_is_checked(raw):
    assert raw.status("doStep", 0.0, 0.1) == 3
    assert "fmi2DoStep: not allowed in state 'instantiated'" in raw.log[-1][1]
    assert raw.status("setReal", [raw.vr["theta1"]], [0.5]) == 3
    assert "'theta1' is an output and cannot be set" in raw.log[-1][1]
    assert raw.status("reset") == 0
    raw.fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    raw.fmu.enterInitializationMode()
    raw.fmu.exitInitializationMode()
    assert raw.status("setReal", [raw.vr["k"]], [0.4]) == 3
    assert "parameter 'k' is fixed after initialization" in raw.log[-1][1]
    assert raw.status("reset") == 0
    raw.fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    raw.fmu.enterInitializationMode()
    raw.fmu.exitInitializationMode()
    assert raw.status("doStep", 0.5, 0.1) == 3
    assert "currentCommunicationPoint = 0.5 but the FMU is at t = 0" in raw.log[-1][1]
    raw.fmu.reset()
    raw.fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    raw.fmu.enterInitializationMode()
    raw.fmu.exitInitializationMode()
    assert raw.status("doStep", 0.0, 2.0) == 3
    assert "goes past stopTime = 1" in raw.log[-1][1]


def test_unknown_and_mistyped_references(raw):
    raw.fmu.setupExperiment(startTime=0.0)
    raw.fmu.enterInitializationMode()
    assert raw.status("getReal", [999]) == 3
    assert "unknown value reference 999" in raw.log[-1][1]
    raw.fmu.reset()
    raw.fmu.enterInitializationMode()
    assert raw.status("getReal", [raw.vr["planner_method"]]) == 3
    assert "value reference 20 is Integer 'planner_method', not Real" in raw.log[-1][1]
    raw.fmu.reset()
    assert raw.status("setInteger", [raw.vr["planner_method"]], [9]) == 3
    expected = (
        "planner_method = 9 (expected 1 (newton), 2 (exact), 3 (family), 4 (robust), 5 (scp), 6 (gentle) or 7 (homing))"
    )
    assert expected in raw.log[-1][1]


def test_infeasible_plan_is_flagged_and_finite(raw):
    """A pair where the paper's Newton leaves Eq. 10's domain: a flag and a margin, never NaN."""
    start, goal = np.radians([30, 150, 30, 10]), np.radians([150, 30, 150, 170])
    names = [f"theta{j}_start" for j in range(1, 5)] + [f"theta{j}_goal" for j in range(1, 5)]
    raw.fmu.setReal([raw.vr[n] for n in names], [*start, *goal])
    raw.fmu.setupExperiment(startTime=0.0, stopTime=20.0)
    raw.fmu.enterInitializationMode()
    # A failed plan is a result, not a failed call (importers such as fmusim stop on a warning
    # status): fmi2OK, with the reason logged as a warning.
    assert raw.status("exitInitializationMode") == 0
    assert raw.log[-1][0] == 1 and raw.log[-1][2] == "logStatusWarning" and "plan infeasible" in raw.log[-1][1]
    (feasible,) = raw.fmu.getBoolean([raw.vr["plan_feasible"]])
    (margin,) = raw.fmu.getReal([raw.vr["domain_margin"]])
    assert not feasible and margin < 0
    outputs = [v.valueReference for v in raw.md.modelVariables if v.causality == "output" and v.type == "Real"]
    for i in range(200):
        raw.fmu.doStep(i * 0.1, 0.1)
        assert np.all(np.isfinite(raw.fmu.getReal(outputs)))
    final = raw.fmu.getReal([raw.vr[f"theta{j}"] for j in range(1, 5)])
    np.testing.assert_array_equal(final, start)  # commands are zero: the plant held still


def test_external_inputs_drive_the_plant(raw):
    """External mode integrates Eq. 2 under the inputs; checked against the closed form."""
    raw.fmu.setInteger([raw.vr["input_mode"]], [2])
    raw.fmu.setupExperiment(startTime=0.0, stopTime=2.0)
    raw.fmu.enterInitializationMode()
    raw.fmu.exitInitializationMode()
    u1, u2 = 0.0, 0.3  # only joint 1 moves, linearly
    raw.fmu.setReal([raw.vr["u1_external"], raw.vr["u2_external"]], [u1, u2])
    for i in range(20):
        raw.fmu.doStep(i * 0.1, 0.1)
    theta1, theta2 = raw.fmu.getReal([raw.vr["theta1"], raw.vr["theta2"]])
    assert theta1 == pytest.approx(math.radians(5.0) + 0.6, abs=1e-13)
    assert theta2 == pytest.approx(math.radians(5.0), abs=1e-15)
    (command,) = raw.fmu.getReal([raw.vr["u1_command"]])
    assert command != 0.0  # the plan's command is still an output in external mode


def test_integrator_gives_up_with_a_message_instead_of_running_for_hours(raw):
    """Calls that would need millions of internal steps fail fast with a reason: the plan's
    verification at initialization, then a communication step."""
    raw.fmu.setReal([raw.vr["integrator_max_step"], raw.vr["u1_external"]], [5e-6, 0.01])
    raw.fmu.setInteger([raw.vr["input_mode"]], [2])  # external: the plant moves without a plan
    raw.fmu.setupExperiment(startTime=0.0, stopTime=20.0)
    raw.fmu.enterInitializationMode()
    started = time.perf_counter()
    assert raw.status("exitInitializationMode") == 0  # no usable plan: a result, logged as a warning
    assert "integrating the plant under its commands failed" in raw.log[-1][1]
    assert raw.status("doStep", 0.0, 15.0) == 3
    assert time.perf_counter() - started < 30
    assert "attempts used" in raw.log[-1][1]


def test_initialization_refuses_a_horizon_that_needs_too_many_steps(raw):
    raw.fmu.setReal([raw.vr["integrator_max_step"]], [1e-6])
    raw.fmu.setupExperiment(startTime=0.0, stopTime=20.0)
    raw.fmu.enterInitializationMode()
    assert raw.status("exitInitializationMode") == 3
    assert "verifying the plan over T = 20 s needs more than 10000000 internal steps" in raw.log[-1][1]


def test_an_integer_beyond_32_bits_is_refused_not_wrapped(manipulator):
    """ctypes would hand 2**32 + 2 to the FMU as 2 (issue 12, finding 7)."""
    from conftest import experiment

    from nhstudy.errors import FMUError

    with pytest.raises(FMUError, match=r"newton_max_iterations = 4294967298 \(expected a 32-bit integer\)"):
        manipulator.start(experiment(1), overrides={"newton_max_iterations": 2**32 + 2})


@pytest.mark.parametrize(
    ("interval", "stop", "message"),
    [
        (1e-7, None, r"output_interval = 1e-07 s gives 200,000,000 samples over 20 s \(expected at most 1,000,000\)"),
        (0.1, 1e12, r"output_interval = 0.1 s gives 10,000,000,000,000 samples over 1e\+12 s"),
        (0.1, float("inf"), r"stop_time = inf \(expected a time > 0 s\)"),
        (0.0, None, r"output_interval = 0.0 \(expected a number > 0\)"),
    ],
)
def test_a_run_refuses_more_samples_than_it_may_allocate(manipulator, interval, stop, message):
    """The samples array is bounded before it is allocated (and before the FMU plans)."""
    from conftest import experiment

    from nhstudy.errors import FMUError

    with pytest.raises(FMUError, match=message):
        manipulator.run(experiment(1), output_interval=interval, stop_time=stop)
    assert manipulator.run(experiment(1), output_interval=1.0).plan.feasible  # the instance goes on


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"newton_max_iterations": 2.5}, r"newton_max_iterations = 2.5 \(expected a 32-bit integer\)"),
        ({"newton_max_iterations": True}, r"newton_max_iterations = True \(expected a 32-bit integer\)"),
        ({"integrator_tolerance": "tight"}, r"integrator_tolerance = 'tight' \(expected a number\)"),
        ({"integrator_tolerance": "1e-12"}, r"integrator_tolerance = '1e-12' \(expected a number\)"),
        ({"integrator_tolerance": True}, r"integrator_tolerance = True \(expected a number\)"),
        ({"integrator_tolerance": 10**400}, r"integrator_tolerance = 1000000000.* \(expected a number\)"),
        (
            {"integrator_max_step": np.float32(0.5), "integrator_tolerance": "x"},
            r"^integrator_tolerance = 'x' \(expected a number\)",
        ),
        ({"no_such_parameter": 1.0}, r"no_such_parameter: not a Real or Integer variable of this FMU"),
        ({"plan_feasible": 1}, r"plan_feasible: not a Real or Integer variable of this FMU"),
    ],
)
def test_values_are_set_by_the_variables_declared_type(manipulator, override, message):
    """The runner sets each variable through the setter of its type in the model description,
    not of the Python value's: a value of another type is refused by name before any FMI call,
    and the instance still runs the next case."""
    from conftest import experiment

    from nhstudy.errors import FMUError

    with pytest.raises(FMUError, match=message):
        manipulator.start(experiment(1), overrides=override)
    numpy_values = {"newton_max_iterations": np.int64(50), "integrator_tolerance": np.float64(1e-12)}
    plan = manipulator.start(experiment(1), overrides=numpy_values)
    assert plan.feasible


def test_outputs_computed_when_read_match_outputs_read_all_at_once(fmu_file, tmp_path):
    """After a step the costlier outputs are computed when read, group by group: reading them
    one group at a time, in any order, gives what reading all of them at once gives, and a step
    makes them stale again (each read below is after a step that moved them)."""
    names = ["z1", "theta2_plan", "u2_command", "z3_plant", "controllability_det", "der(theta3)", "theta3"]
    instances = [RawFMU(fmu_file, tmp_path / name) for name in ("piecemeal", "whole")]
    try:
        for raw in instances:
            raw.fmu.setupExperiment(startTime=0.0, stopTime=2.0)
            raw.fmu.enterInitializationMode()
            raw.fmu.exitInitializationMode()
        piecemeal, whole = instances
        seen = []
        for i in range(4):
            for raw in instances:
                raw.fmu.doStep(i * 0.5, 0.5)
            order = names[i:] + names[:i]  # a different group first each time
            one_by_one = {name: piecemeal.fmu.getReal([piecemeal.vr[name]])[0] for name in order}
            at_once = dict(zip(names, whole.fmu.getReal([whole.vr[name] for name in names]), strict=True))
            assert one_by_one == at_once
            seen.append(at_once)
        for name in names:  # every one of them moves over the steps: none is left at a stale value
            assert len({values[name] for values in seen}) == len(seen), name
    finally:
        for raw in instances:
            raw.close()


def test_an_fmu_given_by_path_needs_no_default_fmu(fmu_file, tmp_path, monkeypatch):
    """Manipulator(path) reads its enumerations from that FMU: with the default FMU's build made
    to fail (a broken source tree, another n), a case still starts and plans."""
    import nhstudy.fmu
    import nhstudy.runner

    copied = tmp_path / "mine.fmu"
    copied.write_bytes(fmu_file.read_bytes())

    def no_default(*_args, **_kwargs):
        raise AssertionError("the default FMU was asked for")

    monkeypatch.setattr(nhstudy.fmu, "fmu_path", no_default)
    nhstudy.runner._enumeration.cache_clear()  # earlier tests filled it from the default FMU
    with Manipulator(copied) as mine:
        plan = mine.start(experiment(1))
    assert plan.feasible and plan.end_error < 1e-6  # Experiment 1 runs at the paper's tolerance
    nhstudy.runner._enumeration.cache_clear()
