"""The command line: degrees in, readable table or JSON out, one-line errors with exit code 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from nhstudy.cli import main

JSON_KEYS = {
    "method",
    "converged",
    "iterations",
    "residual",
    "b",
    "feasible",
    "domain_margin",
    "theta_final_deg",
    "error_deg",
    "max_abs_u_rad_s",
}


def run_cli(*args: str):
    """Run through main() as the console script does, so exit codes and stderr are real."""
    return CliRunner().invoke(main, list(args))


def test_plan_json_experiment_1():
    result = run_cli(
        "plan",
        "--start",
        "5,5,5,5",
        "--goal",
        "15,15,15,15",
        "--method",
        "newton",
        "--tolerance",
        "1e-6",
        "--end-error-limit",
        "1e-3",
        "--json",
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert set(data) >= JSON_KEYS
    assert data["method"] == "newton" and data["converged"] and data["feasible"]
    assert data["iterations"] == 9
    assert len(data["b"]) == 4 and data["b"][0] == pytest.approx(0.01518351, rel=1e-3)
    assert all(abs(value - 15.0) < 1e-5 for value in data["theta_final_deg"])
    assert max(abs(e) for e in data["error_deg"]) < 1e-5
    assert data["max_abs_u_rad_s"][0] == pytest.approx(data["b"][0])


def test_plan_table_and_csv_in_degrees(tmp_path):
    csv = tmp_path / "traj.csv"
    result = run_cli("plan", "--start", "20,20,20,20", "--goal", "10,10,10,10", "--method", "exact", "--csv", str(csv))
    assert result.exit_code == 0, result.output
    assert "method      exact (feasible)" in result.stdout
    assert "real roots 3" in result.stdout
    table = pd.read_csv(csv)
    assert {"time_s", "theta1_deg", "theta1_plan_deg", "u2_command_rad_s", "z2", "z5_deg"} <= set(table.columns)
    assert table["theta1_deg"].iloc[0] == pytest.approx(20.0)
    assert table["theta2_deg"].iloc[-1] == pytest.approx(10.0, abs=1e-6)
    assert len(table) == 201


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--start", "5,5,5", "--goal", "15,15,15,15"], "--goal has 4 angles but --start has 3 (expected one per"),
        (["--start", "5", "--goal", "15"], "has 1 angle (expected 2 to 8, one per joint, in degrees)"),
        (["--start", "5,5,x,5", "--goal", "15,15,15,15"], "is not comma-separated numbers (degrees, one per joint)"),
        (["--start", "5,5,5,5", "--goal", "15,180,15,15"], "joint 2 = 180 deg is outside (0, 180) deg"),
        (["--start", "0,5,5,5", "--goal", "15,15,15,15"], "joint 1 = 0 deg is outside (0, 180) deg"),
        # The option named, not the FMU variable (issue 14, finding 5): ranges from the parameter table.
        (["--start", "5,5,5,5", "--goal", "15,15,15,15", "--k", "-1"], "'--k': -1 (expected a number > 0)"),
        (["--start", "5,5,5,5", "--goal", "15,15,15,15", "--T", "0"], "'--T': 0 (expected a number > 0 s)"),
        # A newcomer's: the refusal named --interval, which they had not typed.
        (["--start", "5,5,5,5", "--goal", "15,15,15,15", "--T", "1e300"], "--T 1e+300: expected a horizon of at most"),
        (
            ["--start", "5,5,5,5", "--goal", "15,15,15,15", "--clearance", "95"],
            "'--clearance': 95 (expected an angle in [0, 90) deg)",
        ),
        (
            ["--start", "5,5,5,5", "--goal", "15,15,15,15", "--tolerance", "nan"],
            "'--tolerance': nan (expected a finite",
        ),
        (
            ["--start", "5,5,5,5", "--goal", "15,15,15,15", "--k", "abc"],
            "'abc' is not a number or comma-separated numbers",
        ),
        (["--start", "5,5,5,5", "--goal", "15,15,15,15", "--method", "magic"], "'magic' is not one of"),
        (
            ["--start", "5,5,5,5", "--goal", "15,15,15,15", "--max-iterations", "0"],
            "Invalid value for '--max-iterations': 0 (expected an integer in 1 .. 1000000)",
        ),
        (
            ["--start", "5,5,5,5", "--goal", "15,15,15,15", "--max-iterations", "1000000000000"],
            "'--max-iterations': 1000000000000 (expected an integer in 1 .. 1000000)",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message):
    result = run_cli("plan", *args)
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("Error: ") and message in lines[0]
    assert "Traceback" not in result.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-j", "0"], "'-j' / '--jobs': 0 (expected a whole number of worker processes, at least 1)"),
        (["--max-cases", "-3"], "'--max-cases': -3 (expected a whole number of cases, at least 1)"),
        (["-j", "two"], "'two' is not a valid integer"),
    ],
)
def test_run_refuses_bad_counts_in_one_line(tmp_path, args, message):
    result = run_cli("run", "paper", "-o", str(tmp_path / "out"), *args)
    assert result.exit_code == 2 and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_a_start_inside_the_clearance_is_not_planned_and_says_so():
    """A newcomer's: the table said "did not converge" and "the path leaves the domain", and the
    advice was a longer --T, for a start no method may plan from."""
    result = run_cli("plan", "--start", "1,5,5,5", "--goal", "15,15,15,15")
    assert result.exit_code == 1
    assert "(not planned: a start or goal angle lies within the clearance)" in result.stdout
    assert "did not converge" not in result.stdout and "leaves the domain" not in result.stdout
    assert "try a smaller --clearance" in result.stderr and "--T" not in result.stderr


def test_run_refuses_more_workers_than_the_machine_can_hold(tmp_path):
    """-j 100000 started worker processes (each with an FMU) until the out-of-memory killer ended
    the run: now one line names -j and the most this machine allows, before any worker starts."""
    result = run_cli("run", "paper", "-o", str(tmp_path / "out"), "-j", "100000")
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: -j 100000 (expected 1 to "), result.stderr
    assert "per core" in lines[0] and not (tmp_path / "out" / "results.csv").exists()


def test_help_says_degrees():
    result = run_cli("plan", "--help")
    assert result.exit_code == 0
    assert "degrees" in result.stdout
    assert "degrees" in run_cli("--help").stdout


def test_fmu_info_lists_variables_in_display_units():
    result = run_cli("fmu", "info")
    assert result.exit_code == 0
    assert "2.0 Co-Simulation" in result.stdout
    line = next(line for line in result.stdout.splitlines() if line.startswith("theta1_goal "))
    assert " 15 " in line and "deg" in line


def test_fmu_build_writes_a_loadable_fmu(tmp_path):
    from fmpy import read_model_description

    result = run_cli("fmu", "build", "--out", str(tmp_path / "out"))
    assert result.exit_code == 0
    fmi2, fmi3 = result.stdout.split()
    assert read_model_description(fmi2).fmiVersion == "2.0" and read_model_description(fmi3).fmiVersion == "3.0"
    for path in (fmi2, fmi3):
        assert read_model_description(path).coSimulation.modelIdentifier == "nhstudy"
        assert math.isclose(float(read_model_description(path).defaultExperiment.stopTime), 20.0)
    only3 = run_cli("fmu", "build", "--out", str(tmp_path / "three"), "--fmi", "3")
    assert only3.stdout.strip().endswith("nhstudy-fmi3.fmu")


def test_plan_robust_route_reports_its_segments_and_verification():
    """A pair on which newton, exact, family and scp all fail: robust goes through a via."""
    result = run_cli(
        "plan", "--start", "66.8,136.5,154.8,38.4", "--goal", "26.5,169.0,87.2,127.0", "--method", "robust", "--json"
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["feasible"] and data["segments"] > 2
    assert 0.0 < data["plan_end_error_rad"] <= 1e-8
    assert max(abs(e) for e in data["error_deg"]) < 1e-6
    assert data["min_sin"] >= math.sin(math.radians(2.0))
    table = run_cli("plan", "--start", "66.8,136.5,154.8,38.4", "--goal", "26.5,169.0,87.2,127.0", "--method", "robust")
    assert f"route       {data['segments']} segments, phi travels" in table.stdout


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--max-iterations", "4294967298"], "--max-iterations"),  # used to wrap to 2 and exit 0
        (["--interval", "1e-7"], "--interval 1e-07: expected a step > 0 s with at most 1,000,000 samples"),
        (["--interval", "0"], "--interval 0: expected a step > 0 s"),
    ],
)
def test_plan_refuses_out_of_range_numbers_in_one_line(arguments, message):
    result = CliRunner().invoke(main, ["plan", "--start", "5,5,5,5", "--goal", "15,15,15,15", *arguments])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_plan_defaults_to_robust_and_an_infeasible_plan_exits_1_with_a_way_out():
    """Issue 14, finding 5: the tool's default plans every reachable goal; a plan that is not
    feasible exits 1 (it used to exit 0), says why, and names the method that plans it."""
    default = run_cli("plan", "--start", "60,70,80,90", "--goal", "60.01,70,80,90.01", "--json")
    assert default.exit_code == 0 and json.loads(default.stdout)["method"] == "robust"
    newton = run_cli("plan", "--start", "60,70,80,90", "--goal", "60.01,70,80,90.01", "--method", "newton")
    assert newton.exit_code == 1
    assert "method      newton (converged, infeasible)" in newton.stdout
    last = newton.stderr.strip().splitlines()[-1]
    assert last.startswith("not feasible (plan infeasible") and last.endswith("--method robust plans it")


def test_help_texts_are_whole_sentences():
    """Click cut summaries at the first period ("integrate the plant (Eq."): every command's
    summary now ends where its sentence does."""
    for command in ([], ["fmu"]):
        listing = run_cli(*command, "--help").stdout
        lines = listing.split("Commands:")[1].strip().splitlines()
        assert lines and all(not line.rstrip().endswith(("...", "(Eq.")) for line in lines), listing


def test_fmu_info_speaks_the_clis_units_and_names():
    info = run_cli("fmu", "info").stdout
    rows = {line.split()[0]: line for line in info.splitlines()[7:] if line.strip()}
    assert " newton " in rows["planner_method"] and "gentle" in rows["planner_method"]  # names, not numbers
    assert " 0.1 " in rows["b1_initial"] and "rad/s" in rows["b1_initial"]  # as --b0 takes it
    assert " 2  0 .. 90 " in rows["joint_clearance"] and " deg " in rows["joint_clearance"]
    assert " 1 .. 1000000 " in rows["newton_max_iterations"]  # integers as integers
    assert "Model Exchange" in info.splitlines()[1]


def test_shipped_studies_are_listed_run_by_name_and_copied(tmp_path):
    """Issue 14, finding 7: an installed user has the studies to start from."""
    listing = run_cli("studies")
    names = [line.split()[0] for line in listing.stdout.splitlines()]
    assert names == ["closed_loop", "horizon_sweep", "joints_sweep", "k_sweep", "motor_loop", "paper", "random_goals"]
    assert "Newton planner" in listing.stdout
    ran = run_cli("run", "paper", "-o", str(tmp_path / "paper"), "-j", "1")
    assert ran.exit_code == 0 and "paper: 2 cases" in ran.stdout
    copied = run_cli("studies", "copy", "paper", "--to", str(tmp_path))
    assert copied.exit_code == 0 and (tmp_path / "paper.toml").read_text().startswith("#")
    again = run_cli("studies", "copy", "paper", "--to", str(tmp_path))
    assert again.exit_code == 2 and "exists" in again.stderr
    unknown = run_cli("run", "papr")
    assert unknown.exit_code == 2 and "no shipped study of that name (shipped: closed_loop" in unknown.stderr


def test_the_wheel_carries_the_studies(tmp_path, monkeypatch):
    """setup.py copies studies/*.toml into nhstudy/resources/studies; the catalog prefers that copy."""
    import nhstudy.catalog as catalog

    packaged = tmp_path / "resources" / "studies"
    packaged.mkdir(parents=True)
    (packaged / "only_here.toml").write_text('[study]\ndescription = "packaged"\n')
    monkeypatch.setattr(catalog, "PACKAGED", packaged)
    assert [s.name for s in catalog.shipped()] == ["only_here"]
    setup = (Path(__file__).resolve().parent.parent / "setup.py").read_text()
    assert 'ROOT / "studies"' in setup and '"studies"' in setup


def test_an_installed_package_has_the_studies_beside_its_fmus():
    """In an installed package (CI installs the wheel), the studies lie beside the packaged FMUs."""
    import nhstudy.catalog as catalog
    from nhstudy.fmu import PACKAGED_FMU

    if not PACKAGED_FMU.is_file():
        pytest.skip("a source checkout without an installed wheel: nothing packaged to look at")
    assert catalog.studies_dir() == catalog.PACKAGED
    assert sorted(path.stem for path in catalog.PACKAGED.glob("*.toml")) == [
        "closed_loop",
        "horizon_sweep",
        "joints_sweep",
        "k_sweep",
        "motor_loop",
        "paper",
        "random_goals",
    ]


def test_an_installed_package_ships_an_fmu_per_joint_count():
    """The wheel carries the FMI 2 and FMI 3 FMUs for 2 to 8 joints, each built for its n."""
    from nhstudy.fmu import PACKAGED_FMU, fmu_file_name, fmu_path, joint_count, model_description

    if not PACKAGED_FMU.is_file():
        pytest.skip("a source checkout without an installed wheel: nothing packaged to look at")
    for n in range(2, 9):
        for version in (2, 3):
            assert (PACKAGED_FMU.parent / fmu_file_name(version, n)).is_file()
        assert fmu_path(joints=n).parent == PACKAGED_FMU.parent
        assert joint_count(model_description(fmu_path(joints=n))) == n


def test_plan_writes_a_one_plan_report(tmp_path):
    """Issue 14, finding 5: `plan --report` writes the paper's Figs. 5 and 6 for that plan, its
    speeds and margins, self-contained."""
    import re

    page = tmp_path / "plan.html"
    result = run_cli("plan", "--start", "20,20,20,20", "--goal", "10,10,10,10", "--report", str(page))
    assert result.exit_code == 0 and f"report: {page}" in result.stdout
    html = page.read_text()
    for heading in ("Margins and speeds", "The path (the paper's Figs. 5 and 6)", "Motor speeds"):
        assert f"<h2>{heading}</h2>" in html
    assert len(re.findall(r'<div id="plot-\d+" class="plotly-graph-div"', html)) == 2
    assert "robust (feasible)" in html
    assert "holds still" not in html  # a feasible plan's commands are the plant's (found wrong once)
    infeasible = tmp_path / "infeasible.html"
    refused = run_cli(
        "plan", "--start", "20,20,20,20", "--goal", "160,20,160,20", "--method", "newton", "--report", str(infeasible)
    )
    assert refused.exit_code == 1
    text = infeasible.read_text()
    assert "holds still" in text and "not feasible (" in text
    missing = run_cli("plan", "--start", "20,20,20,20", "--goal", "10,10,10,10", "--report", "/nonexistent/p.html")
    assert missing.exit_code == 2 and "--report /nonexistent/p.html" in missing.stderr


def test_the_cli_refuses_before_python_control_is_imported():
    """python-control takes about 2 s to import: a refused study file waited 3 s for its one line.
    Only what builds or analyses a motor loop imports it now (a fresh interpreter, since this
    one has it loaded)."""
    code = (
        "import sys\n"
        "import nhstudy.cli, nhstudy.study, nhstudy.sweep, nhstudy.runner, nhstudy.motors\n"
        "print('control' in sys.modules)\n"
    )
    shown = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert shown.stdout.strip() == "False"


@pytest.mark.parametrize("extra", ["\r", "a\nb", "\u2028"])
def test_an_argument_with_a_line_break_is_refused_in_one_line(extra):
    """Hypothesis found `plan ... '\\r'`: click's message quoted the argument and broke the line."""
    result = CliRunner().invoke(main, ["plan", "--start", "5,5,5,5", "--goal", "15,15,15,15", extra])
    assert result.exit_code == 2
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "unexpected extra argument" in result.stderr
