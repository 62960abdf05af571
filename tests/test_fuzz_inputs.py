"""Untrusted input, generated: random study files (random TOML structure, keys, types and values,
and bytes that are not TOML or not UTF-8) and random command lines. Whatever they hold, the CLI
ends with exit code 0 or 2, never a traceback; a refusal is one line on stderr; and each call
stays within bounded time and memory (the studies are capped by --max-cases)."""

from __future__ import annotations

import math
import resource
import time

import pytest
from click.testing import CliRunner

from nhstudy.cli import main
from nhstudy.study import SCHEMA

hypothesis = pytest.importorskip("hypothesis")
tomli_w = pytest.importorskip("tomli_w")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

KEYS = sorted({key for keys in SCHEMA.values() for key in keys} | {"", "x", "__class__", "@Path", "eval"})
SCALARS = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, 1, 2, 3, -1, 10**9, 2**31, 2**32 + 2, 4, 100]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-12, 1e300, 0.5844, 20.0, 180.0, 90.0, math.nan, math.inf]),
    st.text(max_size=20),
    st.sampled_from(["robust", "newton", "zip", "product", "track", "open", "k > 0", "@x", "__import__('os')"]),
    st.booleans(),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(st.sampled_from(KEYS), inner, max_size=5)),
    max_leaves=25,
)
SECTIONS = st.dictionaries(
    st.sampled_from([*sorted(SCHEMA[""]), "other"]),
    st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=6),
    max_size=7,
)
# A start every case can plan, so that valid files run (a few cases, capped by --max-cases).
BASE = {"starts": {"list_deg": [[5, 5, 5, 5]]}, "goals": {"list_deg": [[15, 15, 15, 15]]}}


def check(result, seconds: float, started: float) -> None:
    assert result.exit_code in (0, 2), (result.exit_code, result.output, result.exception)
    if result.exception is not None:
        assert isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    if result.exit_code == 2:
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert time.perf_counter() - started < seconds


def test_random_study_files_end_in_zero_or_one_line(tmp_path_factory):
    runner = CliRunner()
    calls = {"n": 0, "ran": 0}

    @settings(max_examples=250, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(SECTIONS, st.booleans())
    def one(document, with_base):
        work = tmp_path_factory.mktemp("study")
        path = work / "random.toml"
        path.write_text(tomli_w.dumps({**(BASE if with_base else {}), **document}))
        started = time.perf_counter()
        result = runner.invoke(
            main, ["run", str(path), "-o", str(work / "out"), "-j", "1", "--quiet", "--max-cases", "8"]
        )
        check(result, 60.0, started)
        calls["n"] += 1
        calls["ran"] += result.exit_code == 0

    one()
    assert calls["n"] >= 250 and calls["ran"] >= 1  # some files were valid and ran


@pytest.mark.parametrize(
    "content",
    [
        b"\xff\xfe[sweep]\nk = 1\n",
        b"[sweep\n",
        b"\x00" * 100,
        b"k = 'a" * 1000,
        b"[[starts]]\n",
        b"a = 1\na = 2\n",
        '[study]\nname = "\u00e9\u00e8"\n'.encode(),
    ],
)
def test_study_bytes_that_are_not_toml_are_one_line(tmp_path, content):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    started = time.perf_counter()
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out"), "--quiet"])
    check(result, 30.0, started)
    assert result.exit_code == 2


PLAN_OPTIONS = [
    "--start",
    "--goal",
    "--k",
    "--T",
    "--method",
    "--b0",
    "--tolerance",
    "--clearance",
    "--end-error-limit",
    "--max-iterations",
    "--interval",
    "--csv",
    "--json",
    "--bogus",
]
TOKENS = st.one_of(
    st.sampled_from(PLAN_OPTIONS),
    st.sampled_from(
        [
            "5,5,5,5",
            "15,15,15,15",
            "0,0,0,0",
            "nan",
            "inf",
            "-1",
            "1e-300",
            "1e300",
            "4294967298",
            "robust",
            "exact",
            "1,2,3",
            "",
            "/nonexistent/dir/x.csv",
            "180,1,1,1",
            "0.1",
            "50",
        ]
    ),
    st.text(max_size=12),
)


def test_random_plan_command_lines_end_in_zero_or_one_line(tmp_path):
    runner = CliRunner()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    @settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(st.lists(TOKENS, max_size=10))
    def one(tokens):
        started = time.perf_counter()
        check(runner.invoke(main, ["plan", *tokens]), 60.0, started)

    one()
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mb < 500  # no input made it allocate without bound


STUDY_HEAD = "[starts]\nlist_deg = [[5, 5, 5, 5]]\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n"


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "[starts]\nrandom = { count = 1000000000, seed = 1 }\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n",
            "starts.random.count = 1000000000 (expected at most 1,000,000 configurations)",
        ),
        (
            "[starts]\nrandom = { count = 1e9, seed = 1 }\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n",
            "starts.random.count = 1000000000 (expected an integer)",
        ),
        (
            "[starts]\ngrid_deg = [{from = 1, to = 179, count = 100}, {from = 1, to = 179, count = 100}, "
            "{from = 1, to = 179, count = 100}, {from = 1, to = 179, count = 100}]\n"
            "[goals]\nlist_deg = [[15, 15, 15, 15]]\n",
            "100 x 100 x 100 x 100 = 100,000,000 configurations",
        ),
        (
            "[sweep]\nk = {from = 0.1, to = 1, step = 1e-12}\n" + STUDY_HEAD,
            "sweep.k.step = 1e-12 (expected a step giving",
        ),
        ("[motors]\nstep = 1e-12\n" + STUDY_HEAD, "motors.step = 1e-12 (expected a step giving at most 1,000,000"),
        (
            "[sweep]\nk = {from = 0.1, to = 1, count = 100000}\nT = {from = 1, to = 100, count = 100000}\n"
            + STUDY_HEAD,
            "10,000,000,000 cases (expected at most 10,000,000 in one study",
        ),
        (  # a newcomer's: 22 s and 1 GB before the refusal (the digest wrote every draw out as text)
            "[starts]\nrandom = {count = 1000000, seed = 1}\n[goals]\nrandom = {count = 1000000, seed = 2}\n",
            "1,000,000,000,000 cases (expected at most 10,000,000 in one study",
        ),
    ],
)
def test_sizes_are_refused_before_anything_is_built(tmp_path, text, expected):
    """Finding 5 and 6: each of these used to allocate gigabytes (or build millions of cases)
    before a check; now it is one line within a second."""
    path = tmp_path / "big.toml"
    path.write_text(text)
    started = time.perf_counter()
    result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out")])
    check(result, 5.0, started)
    assert result.exit_code == 2 and expected in result.stderr, result.stderr


@pytest.mark.parametrize(
    "arguments, expected",
    [
        (["plan", "--start", "5,5,5,5", "--goal", "15,15,15,15", "--interval", "1e-7"], "--interval 1e-07"),
        (
            ["plan", "--start", "5,5,5,5", "--goal", "15,15,15,15", "--csv", "/nonexistent/dir/x.csv"],
            "--csv /nonexistent/dir/x.csv: the folder /nonexistent/dir does not exist",
        ),
        (["fmu", "build", "--out", "{file}/sub"], "Not a directory"),
        (["report", "{missing}"], "no results.csv here"),
        (
            ["plan", "--start", "5,5,5,5", "--goal", "15,15,15,15", "--csv", "\x00"],
            "NUL byte",
        ),  # found by the fuzz test
        (["run", "paper", "-o", "out\x00"], "NUL byte"),
    ],
)
def test_bad_paths_and_arguments_are_one_line(tmp_path, arguments, expected):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    arguments = [a.format(file=blocker, missing=tmp_path / "missing") for a in arguments]
    (tmp_path / "missing").mkdir()
    started = time.perf_counter()
    result = CliRunner().invoke(main, arguments)
    check(result, 30.0, started)
    assert result.exit_code == 2 and expected in result.stderr, result.stderr
