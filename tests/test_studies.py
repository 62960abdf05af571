"""Batch studies: the shipped study files, identical results however they run, bad files refused."""

from __future__ import annotations

import csv
import os
import pty
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import REPO

from nhstudy.cli import main
from nhstudy.study import load_study
from nhstudy.sweep import TIMING_COLUMNS, load_results, run_cases, run_study

STUDIES = REPO / "studies"
SWEEP = """
[study]
name = "small"

[sweep]
pairing = "zip"
k = [0.5, 0.5844]
T = [10.0, 20.0]
method = ["newton", "exact"]

[starts]
random = {{ count = {count}, seed = 3, low_deg = 10, high_deg = 170 }}

[goals]
random = {{ count = {count}, seed = 4, low_deg = 10, high_deg = 170 }}

[output]
keep_trajectories = {{ first = 3 }}
"""


def write_study(tmp_path: Path, count: int = 8, name: str = "small.toml") -> Path:
    path = tmp_path / name
    path.write_text(SWEEP.format(count=count))
    return path


def comparable(outdir: Path) -> pd.DataFrame:
    return load_results(outdir).drop(columns=TIMING_COLUMNS)


def test_paper_study_reproduces_the_experiments(tmp_path):
    summary = run_study(load_study(STUDIES / "paper.toml"), tmp_path / "paper", jobs=1)
    assert summary.counts == {"ok": 2}
    results = load_results(tmp_path / "paper")
    first, second = results.iloc[0], results.iloc[1]
    assert (first["start1_deg"], first["goal1_deg"], second["start1_deg"], second["goal1_deg"]) == (5, 15, 20, 10)
    assert (first["iterations"], second["iterations"]) == (9, 8)
    assert first["b1_rad_s"] == pytest.approx(0.01518351, rel=1e-3)
    assert first["b2_per_s"] == pytest.approx(7.582247e-4, rel=1e-3)
    assert first["b3_per_s2"] == pytest.approx(7.719416e-5, rel=1e-3)
    assert abs(first["b4_per_s3"] - -6.578771e-7) < 1e-8
    assert second["b1_rad_s"] == pytest.approx(-0.01548192, rel=1e-3)
    assert second["b2_per_s"] == pytest.approx(-2.496127e-3, rel=1e-3)
    assert second["b3_per_s2"] == pytest.approx(3.239011e-5, rel=1e-3)
    assert abs(second["b4_per_s3"] - 9.058188e-7) < 1e-8
    assert first["max_abs_error_deg"] < 1e-5
    assert second["max_abs_error_deg"] < 1e-3
    for row in (first, second):  # both trajectories kept, in degrees, ending at the goal
        trajectory = pd.read_csv(tmp_path / "paper" / row["trajectory"])
        assert len(trajectory) == 201
        assert trajectory["theta3_deg"].iloc[-1] == pytest.approx(row["goal3_deg"], abs=1e-5)


@pytest.mark.parametrize("name", ["k_sweep", "horizon_sweep", "random_goals", "paper", "joints_sweep"])
def test_shipped_studies_are_valid(name):
    study = load_study(STUDIES / f"{name}.toml")
    assert study.cases and study.name == name
    assert len({c.case_id for c in study.cases}) == len(study.cases)


def test_random_goals_measures_the_open_problem():
    """docs/model.md: about 15% of random pairs for Newton, 33% for the best root; robust closes the
    gap (first 300 pairs here)."""
    study = load_study(STUDIES / "random_goals.toml")
    pairs = len(study.starts[4])
    first_pairs = [c for c in study.cases if c.index % pairs < 300]  # 300 pairs x 3 methods
    rows = [row for row, _ in run_cases(first_pairs, 0.1)]
    share = pd.DataFrame(rows).groupby("method")["status"].apply(lambda s: (s == "ok").mean())
    assert 0.08 < share["newton"] < 0.22
    assert 0.25 < share["exact"] < 0.42
    assert share["robust"] >= 0.99


def test_same_csv_for_one_and_two_workers_and_dask(tmp_path):
    study = load_study(write_study(tmp_path))
    run_study(study, tmp_path / "j1", jobs=1)
    run_study(study, tmp_path / "j2", jobs=2, chunk_size=3)
    one = comparable(tmp_path / "j1")
    assert len(one) == 64 and (one["status"] == "ok").sum() > 0
    pd.testing.assert_frame_equal(one, comparable(tmp_path / "j2"))
    assert (tmp_path / "j1" / "results.csv").read_text().count("\n") == 65
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        run_study(study, tmp_path / "dask", scheduler=cluster.scheduler_address, chunk_size=5)
    pd.testing.assert_frame_equal(one, comparable(tmp_path / "dask"))
    for name in ("j1", "j2", "dask"):
        kept = sorted(p.name for p in (tmp_path / name / "trajectories").iterdir())
        assert len(kept) == 3


def test_a_scheduler_run_that_cannot_start_writes_nothing(tmp_path, monkeypatch):
    """Without dask.distributed, --scheduler fails before the output directory exists: a plain
    rerun is then not refused as "already holds a run"."""
    path = write_study(tmp_path)
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out"), "--scheduler", "tcp://x:1"])
    assert result.exit_code == 2 and "needs dask.distributed" in result.output
    assert not (tmp_path / "out").exists()
    monkeypatch.undo()
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out"), "--quiet", "-j", "1"])
    assert result.exit_code == 0, result.output
    assert len(load_results(tmp_path / "out")) == 64


def test_killed_run_resumes_without_losing_or_repeating(tmp_path):
    path = write_study(tmp_path, count=400)  # 3200 cases: long enough to be killed part-way
    command = [sys.executable, "-m", "nhstudy.cli", "run", str(path), "-j", "2", "--quiet"]
    killed = tmp_path / "killed"
    process = subprocess.Popen(
        [*command, "-o", str(killed)], start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    results = killed / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.is_file() and results.read_bytes().count(b"\n") > 200:
            break
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    rows_at_kill = results.read_bytes().count(b"\n") - 1
    assert 0 < rows_at_kill < 3200, "the kill should land part-way"
    subprocess.run([*command, "-o", str(killed), "--resume"], check=True, capture_output=True)
    subprocess.run([*command, "-o", str(tmp_path / "whole")], check=True, capture_output=True)
    resumed, whole = comparable(killed), comparable(tmp_path / "whole")
    assert len(resumed) == 3200 and resumed["case_id"].is_unique
    pd.testing.assert_frame_equal(resumed, whole)


def test_resume_reports_the_earlier_cases_once_then_the_new_ones(tmp_path):
    """What the progress bar hears: the cases an earlier run finished, then each chunk."""
    study = load_study(write_study(tmp_path, count=2))  # 16 cases
    run_study(study, tmp_path / "out", jobs=1)
    results = tmp_path / "out" / "results.csv"
    lines = results.read_text().splitlines(keepends=True)
    results.write_text("".join(lines[:11]))  # header + 10 cases: as if killed
    resumed, progress = [], []
    run_study(
        study,
        tmp_path / "out",
        jobs=1,
        resume=True,
        chunk_size=2,
        on_resumed=resumed.append,
        on_progress=progress.append,
    )
    assert resumed == [10] and progress == [2, 2, 2]
    assert len(load_results(tmp_path / "out")) == 16


def test_resume_refuses_a_different_study(tmp_path):
    first = write_study(tmp_path, count=2)
    run_study(load_study(first), tmp_path / "out", jobs=1)
    other = tmp_path / "other.toml"
    other.write_text(SWEEP.format(count=3))
    result = CliRunner().invoke(main, ["run", str(other), "-o", str(tmp_path / "out"), "--resume"])
    assert result.exit_code == 2
    assert "refusing to resume" in result.stderr and "differ" in result.stderr
    # The same study again on its complete run: one line that says so, exit 0 (the Quick start
    # typed twice); --resume reports it as resumed; --overwrite runs it again from scratch.
    again = CliRunner().invoke(main, ["run", str(first), "-o", str(tmp_path / "out")])
    assert again.exit_code == 0 and "already holds the complete run" in again.stdout
    assert len(again.stdout.strip().splitlines()) == 1
    done = CliRunner().invoke(main, ["run", str(first), "-o", str(tmp_path / "out"), "--resume"])
    assert done.exit_code == 0 and "16 cases (16 from the earlier run)" in done.stdout
    (tmp_path / "out" / "trajectories" / "stale.csv").write_text("x\n")
    fresh = CliRunner().invoke(main, ["run", str(first), "-o", str(tmp_path / "out"), "--overwrite"])
    assert fresh.exit_code == 0 and "16 cases" in fresh.stdout and "earlier run" not in fresh.stdout
    assert not (tmp_path / "out" / "trajectories" / "stale.csv").exists()
    both = CliRunner().invoke(main, ["run", str(first), "-o", str(tmp_path / "out"), "--overwrite", "--resume"])
    assert both.exit_code == 2 and "exclude each other" in both.stderr


def test_an_interrupted_run_without_resume_is_refused_in_one_line(tmp_path):
    study = write_study(tmp_path, count=2)
    run_study(load_study(study), tmp_path / "out", jobs=1)
    manifest = tmp_path / "out" / "manifest.json"
    manifest.write_text(manifest.read_text().replace('"complete": true', '"complete": false'))
    again = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out")])
    assert again.exit_code == 2 and "pass --resume" in again.stderr
    manifest.write_text("{not json")
    broken = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out")])
    assert broken.exit_code == 2 and "not a readable nhstudy manifest" in broken.stderr
    assert len(broken.stderr.strip().splitlines()) == 1


def test_failing_case_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    """A case whose FMU call fails, and one that fails unexpectedly, are error rows; the rest runs.
    (Every input the FMU would refuse is refused when the study loads, so the failures are made
    here: they stand for a crashing importer, a full /tmp, a bug.)"""
    from nhstudy.errors import FMUError
    from nhstudy.runner import Manipulator

    real_run, real_batch = Manipulator.run, Manipulator.run_summaries

    def run(self, case, *args, **kwargs):
        if case.T == 30.0:
            raise FMUError("fmi2DoStep: the integrator could not advance past t = 3 (made up)")
        if case.T == 40.0:
            raise ZeroDivisionError("made up")
        return real_run(self, case, *args, **kwargs)

    def run_summaries(self, cases):  # the same faults in a batch: an FMU error, an unexpected failure
        if any(case.T == 40.0 for case in cases):
            raise ZeroDivisionError("made up")  # (its cases then run one by one, and fail so again)
        outcomes = real_batch(self, cases)
        failed = FMUError("fmi2DoStep: the integrator could not advance past t = 3 (made up)")
        return [(failed, 0.0) if case.T == 30.0 else outcome for case, outcome in zip(cases, outcomes, strict=True)]

    monkeypatch.setattr(Manipulator, "run", run)
    monkeypatch.setattr(Manipulator, "run_summaries", run_summaries)
    path = tmp_path / "failing.toml"
    path.write_text("""
[sweep]
T = [20.0, 30.0, 40.0]
[starts]
list_deg = [[5, 5, 5, 5]]
[goals]
list_deg = [[15, 15, 15, 15]]
""")
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out"), "-j", "1"])
    assert result.exit_code == 0, result.output
    assert "1 ok" in result.stdout and "2 error" in result.stdout
    results = load_results(tmp_path / "out").set_index("T_s")
    assert "could not advance" in results.loc[30.0, "message"]
    assert results.loc[40.0, "message"] == "ZeroDivisionError: made up"
    assert results.loc[20.0, "status"] == "ok"


BAD_STUDIES = [
    (
        "[sweep]\nT = 1e5\n[planner]\nintegrator_max_step = 0.001\n",
        "sweep.T = 100000 (expected a horizon of at most 10,000,000 x planner.integrator_max_step = 10000 s)",
    ),
    ("[sweep]\nT = 1e300\n", "sweep.T = 1e+300 (expected a horizon of at most"),
    (
        "[sweep]\nkk = 0.5\n",
        "unknown key sweep.kk (expected one of: T, joints, k, method, pairing, stretch, u1_limit, u2_limit)",
    ),
    ('[sweep]\nk = "big"\n', 'sweep.k = "big" (expected a number)'),
    ("[sweep]\nk = [0.5, -1]\n", "sweep.k[1] = -1 (expected a number > 0)"),
    ("[sweep]\nT = 0\n", "sweep.T = 0 (expected a number > 0 s)"),
    ("[sweep]\nk = []\n", "sweep.k = [] (expected a non-empty list)"),
    (
        '[sweep]\nmethod = "magic"\n',
        'sweep.method = "magic" (expected one of newton, exact, family, scp, robust, gentle, homing)',
    ),
    ("[sweep]\nmethod = []\n", "sweep.method = [] (expected a non-empty list)"),
]
SETS = "[starts]\nlist_deg = [[5, 5, 5, 5]]\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        *[(bad + SETS, message) for bad, message in BAD_STUDIES],
        (
            "[starts]\nlist_deg = [[5, 190, 5, 5]]\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n",
            "starts.list_deg[0][1] = 190 (expected an angle in (0, 180) deg for joints 1..3)",
        ),
        (
            "[starts]\nlist_deg = []\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n",
            "starts.list_deg = [] (expected a non-empty list of configurations)",
        ),
        (
            "[starts]\nlist_deg = [[5, 5, 5, 5]]\n[goals]\ngrid_deg = [[10, 20], 0, 15, 15]\n",
            "goals.grid_deg[1] = 0 (expected an angle in (0, 180) deg for joints 1..3)",
        ),
        (
            "[starts]\nrandom = { count = 0, seed = 1 }\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n",
            "starts.random.count = 0 (expected a number > 0)",
        ),
        ("[starts]\nlist_deg = [[5, 5, 5, 5]]\n", "missing table [goals]"),
        (
            '[output]\nkeep_trajectories = { where = "nonsense ==" }\n' + SETS,
            'output.keep_trajectories.where = "nonsense ==" (expected a filter over',
        ),
        ("[sweep\n", "invalid TOML"),
        # values the FMU would refuse, refused before anything runs (issue 12, findings 7 and 8)
        (
            "[planner]\nmax_iterations = 4294967298\n" + SETS,
            "planner.max_iterations = 4294967298 (expected an integer in 1 .. 1000000)",
        ),
        (
            "[planner]\njoint_clearance_deg = 95\n" + SETS,
            "planner.joint_clearance_deg = 95 (expected an angle in [0, 90)",
        ),
        (
            "[planner]\njoint_clearance_deg = -5\n" + SETS,
            "planner.joint_clearance_deg = -5 (expected an angle in [0, 90)",
        ),
        (
            "[planner]\ndomain_check_points = 1000000000\n" + SETS,
            "planner.domain_check_points = 1000000000 (expected an integer in 2 .. 10000000)",
        ),
        (
            "[output]\nsample_interval = 1e-7\n" + SETS,
            "output.sample_interval = 1e-07 (expected at most 1,000,000 samples",
        ),
    ],
)
def test_bad_study_file_is_one_line_exit_2_nothing_written(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    outdir = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(outdir)])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"Error: {path}: ") and message in lines[0], lines[0]
    assert not outdir.exists()


def test_report_is_one_file_with_the_tables_and_plots(tmp_path):
    study = load_study(write_study(tmp_path, count=6))
    run_study(study, tmp_path / "out", jobs=1)
    html = (tmp_path / "out" / "report.html").read_text()
    # What the study asked (issue 14, finding 2): each swept axis gets its plots (k and T here).
    for heading in (
        "Outcome",
        "By method",
        "Against friction ratio k",
        "Against horizon T [s]",
        "Feasibility map over k × T",
        "Error distributions",
        "Trajectories",
        "Cases that did not succeed",
        "Study file",
    ):
        assert f"<h2>{heading}</h2>" in html
    # against k and T, feasibility map, distributions, three trajectories: each drawn by plotly.js
    plots = re.findall(r'<div id="(plot-\d+)" class="plotly-graph-div"', html)
    assert plots == [f"plot-{i}" for i in range(1, 2 + 1 + 1 + 3 + 1)]
    assert all(f'<script>nhstudyPlot("{plot}", ' in html for plot in plots)
    assert html.count("<script>") == 1 + len(plots) + 1  # the drawing, each plot, the library's start
    # self-contained: nothing outside plotly.js (whose own strings name sites) loads from elsewhere
    start = html.index('<script type="text/plain" id="nhstudy-plotly">/**\n* plotly.js')
    library = start, html.index("</script>", start) + len("</script>")
    assert library[1] - library[0] > 1_000_000
    assert not re.search(r'(src|href)="(https?:|//|file:)', html[: library[0]] + html[library[1] :])
    results = load_results(tmp_path / "out")
    share = (results.loc[results["k"] == 0.5, "status"] == "ok").mean()
    assert f"<td>{share:.6g}</td>" in html
    failed = int((results["status"] != "ok").sum())
    assert f"{min(failed, 30):,} of {failed:,} shown" in html  # the failure table says what it shows
    (tmp_path / "out" / "report.html").unlink()
    rebuilt = CliRunner().invoke(main, ["report", str(tmp_path / "out")])
    assert rebuilt.exit_code == 0
    assert (tmp_path / "out" / "report.html").read_text() == html


def test_results_columns_and_failed_row_reasons(tmp_path):
    study = load_study(write_study(tmp_path, count=6))
    run_study(study, tmp_path / "out", jobs=1)
    with open(tmp_path / "out" / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["case_index"]) for r in rows] == list(range(48))
    for row in rows:
        if row["status"] == "infeasible":
            assert "plan infeasible" in row["message"] and float(row["domain_margin"]) <= 0
        if row["status"] == "ok":
            assert float(row["domain_margin"]) > 0 and row["message"] == ""


def test_progress_bar_on_a_terminal(tmp_path):
    path = write_study(tmp_path, count=40)
    leader, follower = pty.openpty()
    process = subprocess.Popen(
        [sys.executable, "-m", "nhstudy.cli", "run", str(path), "-o", str(tmp_path / "o"), "-j", "1"],
        stdout=subprocess.PIPE,
        stderr=follower,
    )
    os.close(follower)
    output = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:
            break
        if not chunk:
            break
        output += chunk
    process.wait()
    text = output.decode(errors="replace")
    assert process.returncode == 0
    assert "small" in text and "320/320" in text and "cases/s" in text


STRETCH = """
[sweep]
pairing = "zip"
method = "robust"
u1_limit = 2.0
u2_limit = 2.0
{stretch}
[starts]
random = {{ count = 12, seed = 1, low_deg = 10, high_deg = 170 }}
[goals]
random = {{ count = 12, seed = 2, low_deg = 10, high_deg = 170 }}
"""


def test_stretch_runs_plans_over_the_speed_limits_at_the_shortest_horizon_within_them(tmp_path):
    """[sweep] stretch: a case whose plan needs more than the limits at T runs at its horizon_min;
    without it (the negative control) some plans exceed the limits."""
    results = {}
    for flag in ("", "stretch = true"):
        path = tmp_path / f"s{len(flag)}.toml"
        path.write_text(STRETCH.format(stretch=flag))
        out = tmp_path / f"out{len(flag)}"
        run_study(load_study(path), out, jobs=1)
        results[flag] = load_results(out)
    plain, stretched = results[""], results["stretch = true"]
    assert (plain[["max_abs_u1_rad_s", "max_abs_u2_rad_s"]].max(axis=1) > 2.0 * (1 + 1e-6)).any()
    assert (stretched[["max_abs_u1_rad_s", "max_abs_u2_rad_s"]].max(axis=1) <= 2.0 * (1 + 1e-6)).all()
    longer = stretched["T_used_s"] > stretched["T_s"]
    assert longer.any() and (stretched.loc[~longer, "T_used_s"] == 20.0).all()
    assert (stretched["status"] == "ok").all()


def test_shipped_sweeps_count_near_perfect_plans_as_plans():
    """Issue 14, finding 6: Newton plans of k_sweep that end 1.1e-8 and 2.9e-8 rad off the goal
    were 'infeasible' under the default 1e-8 rad limit; the study's own limit counts them, and a
    message names the study's keys beside the FMU's variables."""
    from nhstudy.sweep import in_study_words

    study = load_study(STUDIES / "k_sweep.toml")
    rows = [row for row, _ in run_cases(study.cases, 20.0)]
    assert all(row["status"] == "ok" for row in rows), [
        (r["k"], r["method"], r["message"]) for r in rows if r["status"] != "ok"
    ]
    assert max(row["plan_end_error_rad"] for row in rows) > 1e-8  # the negative control: the default limit fails
    words = in_study_words("plan infeasible (end_error_limit = 1e-08; a smaller newton_tolerance gets closer)")
    assert words.endswith(
        "[in the study file: newton_tolerance is planner.tolerance, end_error_limit is "
        "planner.end_error_limit_deg (in deg)]"
    )


def test_readme_lists_every_results_column():
    """Issue 14, finding 4: the README's table of columns is the code's, no more, no less."""
    import re

    from nhstudy.results import RESULT_COLUMNS

    text = (REPO / "README.md").read_text()
    table = text.split("<!-- columns -->")[1].split("<!-- /columns -->")[0]
    listed = []
    for line in table.splitlines()[2:]:
        for name in re.findall(r"`([^`]+)`", line.split("|")[1]):
            if "{d}" in name:  # k{d}, d = 1..7: the discs
                listed += [name.format(d=d) for d in range(1, 8)]
            elif "{i" in name:  # b{i}_per_s{i-1}, i = 3..8
                listed += [name.replace("{i-1}", str(i - 1)).replace("{i}", str(i)) for i in range(3, 9)]
            elif "{" in name:
                listed += [name.format(j=j, m=m) for j in range(1, 9) for m in (1, 2)]
            else:
                listed.append(name)
    assert set(listed) == set(RESULT_COLUMNS)
    units = {"_deg", "_rad", "_rad_s", "_s", "_V", "_per_rad", "_per_s", *(f"_per_s{p}" for p in range(2, 8))}
    assert all(any(c.endswith(u) for u in units) or c in DIMENSIONLESS for c in RESULT_COLUMNS), [
        c for c in RESULT_COLUMNS if not any(c.endswith(u) for u in units) and c not in DIMENSIONLESS
    ]


# Columns without a unit: counts, flags, ratios and text.
DIMENSIONLESS = {
    "case_index",
    "case_id",
    "k",
    *(f"k{d}" for d in range(1, 8)),
    "method",
    "joints",
    "control",
    "mismatch",
    "encoder_counts",
    "status",
    "converged",
    "feasible",
    "iterations",
    "residual",
    "root_count",
    "domain_margin",
    "min_sin",
    "segments",
    "homing",
    "m1_gain_margin",
    "m2_gain_margin",
    "chained_error",
    "replans",
    "corrections",
    "tracking_lost",
    "trajectory",
    "message",
    "row_crc32",
}


def test_readme_table_of_shipped_studies_is_what_they_give():
    """Issue 14, finding 8: the README's numbers are the shipped studies' own (run here, in full)."""
    import collections

    text = (REPO / "README.md").read_text()
    table = text.split("<!-- shipped -->")[1].split("<!-- /shipped -->")[0].strip().splitlines()[2:]
    claimed = {}
    for line in table:
        study, method, cases, feasible = (cell.strip() for cell in line.strip("|").split("|"))
        claimed[study, method] = (int(cases), int(feasible))
    measured: dict[tuple[str, str], list[int]] = collections.defaultdict(lambda: [0, 0])
    for name in sorted({study for study, _ in claimed}):
        study = load_study(STUDIES / f"{name}.toml")
        for row, _ in run_cases(study.cases_for(range(study.case_count)), 1e9):
            measured[name, row["method"]][0] += 1
            measured[name, row["method"]][1] += row["status"] == "ok"
    assert {key: tuple(value) for key, value in measured.items()} == claimed
