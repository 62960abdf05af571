"""The FMUs in the Modelica Association's own importer, stock: Reference-FMUs' fmusim 0.0.39.

fmusim is built from the Reference-FMUs sources with tools/build_fmusim.sh; the tests run when
$NHSTUDY_FMUSIM names the binary and are skipped with that reason otherwise (CI has no copy of
the Reference-FMUs sources)."""

from __future__ import annotations

import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description

from nhstudy.fmu import fmu_path

FMUSIM = os.environ.get("NHSTUDY_FMUSIM", "")
pytestmark = pytest.mark.skipif(
    not (FMUSIM and Path(FMUSIM).is_file()),
    reason="fmusim not available: build it with tools/build_fmusim.sh and set NHSTUDY_FMUSIM to the binary",
)

EXPERIMENTS = {1: (5.0, 15.0), 2: (20.0, 10.0)}
JOINTS = [f"theta{j}" for j in range(1, 5)]


def fmusim(fmu: Path, out: Path, *options: str) -> subprocess.CompletedProcess:
    command = [FMUSIM, "--stop-time", "20", "--output-interval", "0.1", "--output-file", str(out), *options, str(fmu)]
    return subprocess.run(command, capture_output=True, text=True, timeout=300)


def start_values(start_deg: float, goal_deg: float, **more: float) -> list[str]:
    """--start-value options: angles in rad (the FMU's unit), enumerations by number (fmusim
    0.0.39 parses no item names)."""
    values = {
        **{f"theta{j}_start": math.radians(start_deg) for j in range(1, 5)},
        **{f"theta{j}_goal": math.radians(goal_deg) for j in range(1, 5)},
        **more,
    }
    return [item for name, value in values.items() for item in ("--start-value", name, repr(value))]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("interface", ["cs", "me"])
@pytest.mark.parametrize("experiment", [1, 2])
def test_fmusim_reaches_the_goal(version, interface, experiment, tmp_path):
    fmu = fmu_path(version)
    options = ["--interface-type", interface]
    if interface == "me":
        # fmusim 0.0.39 reads the model description's default tolerance but does not use it
        # (its CVode then runs at 1e-4): pass the FMU's default, as a user of the FMU would.
        tolerance = read_model_description(str(fmu)).defaultExperiment.tolerance
        options += ["--solver", "cvode", "--tolerance", str(tolerance)]
    start, goal = EXPERIMENTS[experiment]
    out = tmp_path / "out.csv"
    result = fmusim(fmu, out, *options, *start_values(start, goal, planner_method=1))
    assert result.returncode == 0, result.stdout + result.stderr
    rows = pd.read_csv(out)
    assert rows["time"].iloc[-1] == pytest.approx(20.0)
    error = np.max(np.abs(rows[JOINTS].iloc[-1].to_numpy() - math.radians(goal)))
    assert error < (1e-8 if interface == "cs" else 1e-6), error


@pytest.mark.parametrize("version", [2, 3])
def test_fmusim_runs_an_infeasible_case_to_its_stop_time(version, tmp_path):
    """A plan that leaves the domain is a result: fmusim (which stops on any warning status) runs
    the case to the end with exit code 0, and the rows say the plan failed."""
    out = tmp_path / "infeasible.csv"
    result = fmusim(
        fmu_path(version),
        out,
        "--interface-type",
        "cs",
        *start_values(30.0, 150.0, planner_method=1, theta4_goal=math.radians(170.0)),
    )
    assert result.returncode == 0, result.stdout + result.stderr
    rows = pd.read_csv(out)
    assert rows["time"].iloc[-1] == pytest.approx(20.0) and len(rows) == 201
    assert (rows["plan_feasible"] == 0).all()
    np.testing.assert_allclose(rows[JOINTS].iloc[-1], math.radians(30.0), atol=1e-15)  # held still


def test_fmusim_refuses_a_bad_value_with_the_fmus_message(tmp_path):
    """The negative control: an invalid parameter does stop fmusim, with the FMU's own words."""
    result = fmusim(fmu_path(3), tmp_path / "bad.csv", "--start-value", "k", "0")
    assert result.returncode != 0
    assert "k = 0 (expected a number > 0)" in result.stdout + result.stderr


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("interface", ["cs", "me"])
def test_fmusim_runs_a_five_joint_homing_route(version, interface, tmp_path):
    """A homing route of pure motions (planner_method 7, robust's route for most five-joint pairs):
    fmusim steps it (or its CVode integrates it) to the goal like any plan."""
    fmu = fmu_path(version, joints=5)
    start, goal = [40.0, 60.0, 150.0, 30.0, 100.0], [130.0, 45.0, 80.0, 120.0, 20.0]
    values = {
        **{f"theta{j}_start": math.radians(a) for j, a in enumerate(start, 1)},
        **{f"theta{j}_goal": math.radians(a) for j, a in enumerate(goal, 1)},
        "planner_method": 7,
    }
    options = [item for name, value in values.items() for item in ("--start-value", name, repr(value))]
    if interface == "me":
        options += ["--solver", "cvode", "--tolerance", "1e-10"]
    out = tmp_path / "homing.csv"
    result = fmusim(fmu, out, "--interface-type", interface, *options)
    assert result.returncode == 0, result.stdout + result.stderr
    rows = pd.read_csv(out)
    assert (rows["plan_homing"] == 1).all() and rows["plan_segments"].iloc[-1] > 20
    error = np.max(np.abs(rows[[f"theta{j}" for j in range(1, 6)]].iloc[-1].to_numpy() - np.radians(goal)))
    assert error < (1e-8 if interface == "cs" else 1e-5), error
