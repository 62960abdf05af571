"""Issue 12's findings, each reproduced against the run's files and processes: the output
folder's lock, workers that die with the main process, SIGTERM and SIGINT, a journal that checks
itself, bad output folders in one line."""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from test_studies import write_study

from nhstudy.cli import main
from nhstudy.errors import UsageError
from nhstudy.results import DATA_COLUMNS, LOCK, RESULTS, RunLock, format_rows, load_results
from nhstudy.study import load_study
from nhstudy.sweep import TIMING_COLUMNS, run_study

COMMAND = [sys.executable, "-m", "nhstudy.cli", "run"]


def comparable(outdir: Path) -> pd.DataFrame:
    return load_results(outdir).drop(columns=TIMING_COLUMNS)


def wait_for_rows(results: Path, rows: int, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if results.is_file() and results.read_bytes().count(b"\n") > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"{results} did not reach {rows} rows")


def children_of(pid: int) -> list[int]:
    """Processes whose parent is pid (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                status = (entry / "status").read_text()
            except OSError:
                continue
            if f"\nPPid:\t{pid}\n" in status:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "\nState:\tZ" not in state


def test_a_second_run_into_the_same_folder_is_refused_naming_the_owner(tmp_path):
    """Finding 2: the lock holds the owner's pid; a live owner refuses the second run in one line,
    a dead one (kill -9) leaves a stale lock that the next run takes over."""
    study = write_study(tmp_path, count=2)
    out = tmp_path / "out"
    out.mkdir()
    owner = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / LOCK).write_text(f"{owner.pid} {os.uname().nodename}\n")
        refused = CliRunner().invoke(main, ["run", str(study), "-o", str(out)])
        assert refused.exit_code == 2
        assert f"being written by another nhstudy run (pid {owner.pid})" in refused.stderr
        assert len(refused.stderr.strip().splitlines()) == 1 and not (out / RESULTS).exists()
    finally:
        owner.kill()
        owner.wait()
    taken = CliRunner().invoke(main, ["run", str(study), "-o", str(out)])  # the owner is gone: stale
    assert taken.exit_code == 0, taken.output
    assert not (out / LOCK).exists()  # released at the end


def test_lock_is_released_when_the_run_fails(tmp_path):
    lock = RunLock(tmp_path)
    with pytest.raises(RuntimeError), lock:
        assert (tmp_path / LOCK).is_file()
        raise RuntimeError("boom")
    assert not (tmp_path / LOCK).exists()
    with RunLock(tmp_path), pytest.raises(UsageError, match="another nhstudy run"):
        # a lock held by a live process (this one, as seen from a second lock of another pid)
        (tmp_path / LOCK).write_text(f"{os.getppid()} {os.uname().nodename}\n")
        RunLock(tmp_path).acquire()


@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM"])
def test_workers_die_with_the_main_process(tmp_path, how):
    """Finding 3: after kill -9 (or SIGTERM) of the main process no worker stays alive."""
    path = write_study(tmp_path, count=400)
    out = tmp_path / "out"
    process = subprocess.Popen(
        [*COMMAND, str(path), "-o", str(out), "-j", "2", "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wait_for_rows(out / RESULTS, 100)
    workers = children_of(process.pid)
    assert workers, "the run should have worker processes"
    process.send_signal(getattr(signal, how))
    process.wait(timeout=30)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(pid) for pid in workers):
        time.sleep(0.1)
    assert not any(alive(pid) for pid in workers)


@pytest.mark.parametrize("how, code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_a_signal_stops_the_run_in_one_line_and_resume_finishes_it(tmp_path, how, code):
    """Finding 10: SIGTERM is handled like SIGINT: the journal keeps the finished cases, one line
    says how many and how to finish, exit 128 + signal; --resume then gives the whole run."""
    path = write_study(tmp_path, count=300)
    out = tmp_path / "out"
    process = subprocess.Popen(
        [*COMMAND, str(path), "-o", str(out), "-j", "2", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_for_rows(out / RESULTS, 100)
    process.send_signal(getattr(signal, how))
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr
    assert lines[0].startswith(f"{how}: stopped with ") and f"-o {out} --resume' finishes the run" in lines[0]
    done = int(lines[0].split("stopped with ")[1].split(" of ")[0].replace(",", ""))
    assert 0 < done < 2400 and load_results(out).shape[0] >= done
    assert not (out / LOCK).exists()
    subprocess.run([*COMMAND, str(path), "-o", str(out), "--resume", "--quiet"], check=True, capture_output=True)
    subprocess.run([*COMMAND, str(path), "-o", str(tmp_path / "whole"), "--quiet"], check=True, capture_output=True)
    pd.testing.assert_frame_equal(comparable(out), comparable(tmp_path / "whole"))


def test_damaged_duplicate_and_foreign_journal_rows_are_dropped_and_run_again(tmp_path):
    """Finding 4: a row cut in half, a garbled row, a repeated row and a row of another study
    count as not done: --resume says how many it dropped and runs those cases again."""
    study_path = write_study(tmp_path, count=4)  # 32 cases
    out = tmp_path / "out"
    run_study(load_study(study_path), out, jobs=1)
    whole = comparable(out)
    results = out / RESULTS
    lines = results.read_text().splitlines(keepends=True)
    header, rows = lines[0], lines[1:]
    garbled = rows[5].replace(",ok,", ",infeasible,", 1)
    fields = next(csv.reader([rows[6]]))[:-1]
    foreign = format_rows([{**dict(zip(DATA_COLUMNS, fields, strict=True)), "case_id": "0" * 16}])  # checksum ok
    damaged = [header, *rows[:5], garbled, foreign, rows[0], *rows[8:20], rows[20][: len(rows[20]) // 2]]
    results.write_text("".join(damaged))
    manifest = out / "manifest.json"
    manifest.write_text(manifest.read_text().replace('"complete": true', '"complete": false'))
    resumed = CliRunner().invoke(main, ["run", str(study_path), "-o", str(out), "--resume"])
    assert resumed.exit_code == 0, resumed.output
    assert "dropped 4 journal rows (2 damaged, 1 duplicate, 1 not of this study)" in resumed.stderr
    pd.testing.assert_frame_equal(comparable(out), whole)
    # The negative control: without the checksums a garbled row would have counted as done.
    assert garbled != rows[5]


def test_report_leaves_out_damaged_rows_and_says_so(tmp_path):
    out = tmp_path / "out"
    run_study(load_study(write_study(tmp_path, count=2)), out, jobs=1)
    results = out / RESULTS
    results.write_text(results.read_text() + "garbage,line\n" + "\n")
    made = CliRunner().invoke(main, ["report", str(out)])
    assert made.exit_code == 0, made.output
    assert "left out 2 damaged or duplicate rows" in made.stderr
    assert len(load_results(out)) == 16


@pytest.mark.parametrize(
    "damage",
    [
        "{not json",
        "[]",
        '{"study": "x"}',
        '{"study": "x", "path": "p", "digest": "d", "cases": "many", "complete": false}',
    ],
)
def test_a_damaged_manifest_is_refused_in_one_line(tmp_path, damage):
    study = write_study(tmp_path, count=2)
    out = tmp_path / "out"
    run_study(load_study(study), out, jobs=1)
    (out / "manifest.json").write_text(damage)
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(out), "--resume"])
    assert result.exit_code == 2 and "manifest" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_an_unwritable_output_folder_is_one_line(tmp_path):
    study = write_study(tmp_path, count=2)
    locked = tmp_path / "readonly"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root): nothing to refuse")
        result = CliRunner().invoke(main, ["run", str(study), "-o", str(locked)])
        assert result.exit_code == 2 and "cannot write there" in result.stderr
        inside = CliRunner().invoke(main, ["run", str(study), "-o", str(locked / "sub")])
        assert inside.exit_code == 2 and "cannot create the output directory" in inside.stderr
    finally:
        locked.chmod(0o700)
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(blocked / "sub")])
    assert result.exit_code == 2 and "-o" in result.stderr and "Traceback" not in result.output


def test_kill_and_resume_loop_ends_with_the_uninterrupted_results(tmp_path):
    """SIGKILL of the main process at seeded random moments, then --resume, three times over, then
    to the end: results.csv equals an uninterrupted run's (timing apart), and no process of the
    run is left alive after any kill."""
    import random

    path = write_study(tmp_path, count=300)  # 2400 cases
    out = tmp_path / "killed"
    moments = random.Random(12).sample(range(50, 1500), 3)
    for rows in sorted(moments):
        process = subprocess.Popen(
            [*COMMAND, str(path), "-o", str(out), "-j", "2", "--quiet", "--resume"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        with contextlib.suppress(AssertionError):  # the run got further already: kill it wherever it is
            wait_for_rows(out / RESULTS, rows)
        workers = children_of(process.pid)
        process.kill()
        process.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(alive(pid) for pid in workers):
            time.sleep(0.1)
        assert not any(alive(pid) for pid in workers)
    finished = subprocess.run(
        [*COMMAND, str(path), "-o", str(out), "--resume", "--quiet"], capture_output=True, text=True
    )
    assert finished.returncode == 0, finished.stderr
    subprocess.run([*COMMAND, str(path), "-o", str(tmp_path / "whole"), "--quiet"], check=True, capture_output=True)
    resumed = comparable(out)
    assert len(resumed) == 2400 and resumed["case_id"].is_unique
    pd.testing.assert_frame_equal(resumed, comparable(tmp_path / "whole"))


def test_load_results_reads_a_clean_journal_as_the_row_scan_does(tmp_path):
    """A clean results.csv is read without parsing each row (its checksums checked in bulk): the
    frame is the one the row-by-row scan keeps. Any damage (a flipped byte, a row cut short, a
    repeated row) sends it through the scan, which leaves the damage out."""
    from nhstudy import results as journal

    out = tmp_path / "out"
    run_study(load_study(write_study(tmp_path, count=2)), out, jobs=1, report=False)
    path = out / RESULTS
    clean = path.read_bytes()
    assert journal._intact(clean)
    kept: list[bytes] = []
    journal.scan_journal(path, keep=kept.append)
    assert b"".join(kept) == clean[len(journal.HEADER) :]  # the scan keeps every row
    whole = load_results(out)
    lines = clean.splitlines(keepends=True)
    flipped = lines[3][:5] + bytes([lines[3][5] ^ 1]) + lines[3][6:]  # one bit of one byte
    for damaged, left, intact in (
        (b"".join([*lines[:3], flipped, *lines[4:]]), 15, False),  # a checksum that no longer matches
        (clean[:-5], 15, False),  # the last row cut short
        (clean + lines[2], 16, True),  # a repeated row: every checksum matches, the id repeats
    ):
        assert journal._intact(damaged) == intact
        path.write_bytes(damaged)
        dropped: list[str] = []
        frame = load_results(out, on_dropped=dropped.append)
        assert len(frame) == left and len(dropped) == 1
        pd.testing.assert_frame_equal(frame, whole[whole["case_id"].isin(frame["case_id"])].reset_index(drop=True))


@pytest.mark.parametrize(
    "body",
    [
        b"1,2",  # too few fields
        b",".join([b"x"] * 100),  # too many
        b"1,\xff\xfe," + b",".join([b""] * 96),  # not UTF-8
        b'1,"open quote,' + b",".join([b""] * 96),  # a quote never closed: pandas would read on
    ],
    ids=["few fields", "many fields", "not utf-8", "open quote"],
)
def test_a_row_with_a_good_checksum_but_bad_fields_is_left_out(tmp_path, body):
    """Found by a fresh-eyes review of the bulk check: such rows passed it and then crashed
    pandas or came back as a row of NaNs. Now they are damage, as the row scan judges them."""
    import zlib

    from nhstudy import results as journal

    out = tmp_path / "out"
    run_study(load_study(write_study(tmp_path, count=2)), out, jobs=1, report=False)
    path = out / RESULTS
    whole = load_results(out)
    bad = body + b",%08x\n" % zlib.crc32(body)
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join([*lines[:3], bad, *lines[3:]]))
    assert not journal._intact(path.read_bytes())
    dropped: list[str] = []
    pd.testing.assert_frame_equal(load_results(out, on_dropped=dropped.append), whole)
    assert dropped == [f"{path}: left out 1 damaged or duplicate rows"]


def test_a_stopped_run_leaves_no_pool_thread_behind(tmp_path):
    """A stopped run kills its workers and returns; the pool's manager thread must be gone by
    then. Left running, it closes its wake-up pipe while the interpreter's exit hook writes to it
    (CPython 3.11's ProcessPoolExecutor): the run printed its stop line, then a traceback, or
    hung at exit."""
    import threading
    from concurrent.futures import process as pool_module

    from nhstudy.sweep import Interrupted

    study = load_study(write_study(tmp_path, count=300))
    stop = threading.Event()
    with pytest.raises(Interrupted):
        run_study(study, tmp_path / "out", jobs=2, chunk_size=8, on_progress=lambda count: stop.set(), stop=stop)
    managers = [t for t in threading.enumerate() if isinstance(t, pool_module._ExecutorManagerThread)]
    assert not any(t.is_alive() for t in managers)


def test_a_case_whose_motor_run_cannot_be_made_is_recorded_and_the_sweep_goes_on(tmp_path):
    """A five-joint homing route takes about 3.5 T to track: at a fine motors.step its run needs
    more steps than a run may allocate. That case is an error row keeping its plan's columns; the
    same pair's polynomial plan (robust takes the family's segment here) is co-simulated as usual.
    (It used to stop the whole run, exit 2.)"""
    study = tmp_path / "motors.toml"
    study.write_text(
        "[sweep]\njoints = 5\nmethod = ['robust', 'homing']\n"
        "[starts]\nrandom = { count = 1, seed = 3, low_deg = 40, high_deg = 140 }\n"
        "[goals]\nrandom = { count = 1, seed = 4, low_deg = 40, high_deg = 140 }\n"
        "[motors]\ncontrol = 'track'\nstep = 2.5e-5\nsettle = 1.0\n"
    )
    result = CliRunner().invoke(main, ["run", str(study), "-o", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    table = load_results(tmp_path / "out").set_index("method")
    assert table.loc["robust", "status"] == "ok" and not table.loc["robust", "homing"]
    assert np.isfinite(table.loc["robust", "rest_error_deg"])  # (settled for 1 s only)
    assert table.loc["homing", "status"] == "error" and bool(table.loc["homing", "feasible"])
    assert "motor co-simulation: the tracked run takes" in table.loc["homing", "message"]
    assert "a longer motors.step" in table.loc["homing", "message"]


def test_sorting_the_journal_keeps_good_rows_in_case_order_and_counts_them(tmp_path):
    """sort_journal reads a row without quotes by splitting it, one with quotes with the csv
    module: both must judge rows as _parse does. Out-of-order chunks, a quoted message with commas,
    a garbled row, a row with a field too many and a row cut short."""
    from nhstudy.results import HEADER, sort_journal

    def row(index, status, message=""):
        return format_rows([{"case_index": index, "case_id": f"{index:012x}", "status": status, "message": message}])

    good = {i: row(i, "ok") for i in range(6)}
    good[3] = row(3, "error", 'fmi2DoStep: "t = 3", off by 1e-3, 2 rad')
    garbled = row(7, "ok").replace(",ok,", ",infeasible,", 1)  # its checksum no longer matches
    extra = row(8, "ok")
    body = extra[: extra.rindex(",")]
    body = body.replace(",ok,", ",ok,,", 1)
    extra = f"{body},{zlib.crc32(body.encode()):08x}\n"  # a good checksum, one field too many
    cut = row(9, "ok")[:40]
    journal = tmp_path / "results.csv"
    journal.write_text(HEADER + good[4] + good[5] + garbled + good[0] + good[1] + extra + good[2] + good[3] + cut)
    counts = sort_journal(journal)
    assert counts == {"ok": 5, "error": 1}
    assert journal.read_text() == HEADER + "".join(good[i] for i in range(6))
    assert '"' in good[3]  # the negative control: the quoted row took the csv module's path


def test_a_fresh_runs_chunks_are_put_in_order_as_blocks_to_the_byte_of_the_row_sort(tmp_path):
    """order_blocks (a run's own chunks, each a stretch of consecutive cases) must write the file
    sort_journal writes. Chunks of three, four and one rows, appended out of order."""
    from nhstudy.results import HEADER, order_blocks, sort_journal

    def row(index, status="ok"):
        return format_rows([{"case_index": index, "case_id": f"{index:012x}", "status": status}])

    chunks = [list(range(3, 7)), [7], list(range(0, 3)), list(range(8, 11))]
    body, blocks, offset = "", [], len(HEADER)
    for chunk in chunks:
        text = "".join(row(i, "error" if i == 5 else "ok") for i in chunk)
        blocks.append((chunk[0], offset, len(text.encode())))
        body += text
        offset += len(text.encode())
    ordered, by_rows = tmp_path / "blocks.csv", tmp_path / "rows.csv"
    for path in (ordered, by_rows):
        path.write_text(HEADER + body)
    assert ordered.read_text() != HEADER + "".join(row(i, "error" if i == 5 else "ok") for i in range(11))
    order_blocks(ordered, blocks)
    counts = sort_journal(by_rows)
    assert ordered.read_bytes() == by_rows.read_bytes()
    assert counts == {"ok": 10, "error": 1}


def test_a_parallel_run_leaves_its_journal_as_the_row_sort_would(tmp_path):
    from nhstudy.results import sort_journal

    out = tmp_path / "out"
    summary = run_study(load_study(write_study(tmp_path, count=8)), out, jobs=2, chunk_size=3, report=False)
    before = (out / RESULTS).read_bytes()
    assert sort_journal(out / RESULTS) == summary.counts
    assert (out / RESULTS).read_bytes() == before
    assert summary.counts and sum(summary.counts.values()) == summary.total == 64
