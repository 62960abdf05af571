"""Study files (TOML): parse, validate before anything runs, and expand into cases.

Every error names the file, the key, the value and what was expected, on one line.
Angles in study files are degrees, as at the CLI.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from nhstudy.case import (
    JOINTS,
    MAX_CASES,
    MAX_JOINTS,
    MAX_SAMPLES,
    MAX_VERIFY_STEPS,
    METHODS,
    MIN_JOINTS,
    Case,
    too_long_to_verify,
)
from nhstudy.errors import UsageError
from nhstudy.filters import FilterError, select
from nhstudy.motors import MotorParameters, speed_limit
from nhstudy.parameters import BY_STUDY_KEY, Parameter, default

SCHEMA: dict[str, set[str]] = {
    "": {"study", "sweep", "planner", "starts", "goals", "output", "motors"},
    "motors": {
        "bandwidth",
        "step",
        "replan_interval",
        "settle",
        "motor1",
        "motor2",
        "control",
        "mismatch",
        "encoder_counts",
    },
    "study": {"name", "description"},
    # the table's parameters, where study files set them, and the keys that are not parameters
    "sweep": {key.split(".")[1] for key in BY_STUDY_KEY if key.startswith("sweep.")}
    | {"method", "pairing", "stretch", "joints"},
    "planner": {key.split(".")[1] for key in BY_STUDY_KEY if key.startswith("planner.")} | {"b_initial"},
    "starts": {"list_deg", "grid_deg", "random"},
    "goals": {"list_deg", "grid_deg", "random"},
    "random": {"count", "seed", "low_deg", "high_deg"},
    "output": {"keep_trajectories", "sample_interval"},
    "keep_trajectories": {"first", "where", "all"},
    "range": {"from", "to", "count", "step"},
    "motor": {f.name for f in dataclass_fields(MotorParameters)},
}
MAX_AXIS = 100_000
MAX_STUDY_BYTES = 10_000_000  # a study file is configuration, not data
MAX_CONFIGURATIONS = 1_000_000  # starts or goals of one study, checked before any is generated
CONTROLS = ("open", "replan", "track")  # the plan's commands; replanned at an interval; the FMU's tracking
CASE_COLUMNS = [
    "k",  # every disc's ratio; empty where each disc has its own
    *[f"k{i}" for i in range(1, MAX_JOINTS)],  # each disc's ratio (disc i turns joint i + 1)
    "T_s",
    "method",
    "joints",
    "bandwidth_rad_s",
    "control",
    "mismatch",
    "encoder_counts",
    "u1_limit_rad_s",
    "u2_limit_rad_s",
    # One schema for every study: MAX_JOINTS joints, those past a case's n empty.
    *[f"start{j}_deg" for j in range(1, MAX_JOINTS + 1)],
    *[f"goal{j}_deg" for j in range(1, MAX_JOINTS + 1)],
]


class StudyError(UsageError):
    """A study file that cannot run; the message is one line naming file, key, value, expectation."""


@dataclass(frozen=True)
class PlannedCase:
    """A case of a study: its position, its stable id, and whether to keep its trajectory."""

    index: int
    case_id: str
    case: Case
    keep_trajectory: bool
    start_deg: tuple[float, ...]  # as written in the study file (the case holds them in rad)
    goal_deg: tuple[float, ...]
    motors: MotorSetup | None = None  # co-simulate with these motor loops too
    stretch: bool = False  # a plan over the speed limits at T runs at the shortest T within them


@dataclass(frozen=True)
class MotorSetup:
    """The motor loops of a case and how to co-simulate them."""

    motor1: MotorParameters
    motor2: MotorParameters
    bandwidth: float | None  # the swept bandwidth (rad/s), None when the gains are fixed
    step: float  # communication step of the co-simulation (s)
    replan_interval: float  # s (control "replan")
    settle: float  # s after T, for the motors to come to rest
    control: str = "open"  # one of CONTROLS
    mismatch: float = 0.0  # the simulated motors' inertia (1 + m) and torque constant (1 - m) times the tuned
    encoder_counts: int = 0  # control "track": the controller's encoders, counts per revolution (0: exact)


@dataclass
class Study:
    path: Path
    name: str
    description: str
    k: list[float | tuple[float, ...]]  # a ratio for every disc, or one ratio per disc
    T: list[float]
    limits: list[tuple[float, float]]  # (u1_limit, u2_limit) pairs, rad/s, 0: none
    methods: list[str]
    starts: dict[int, np.ndarray]  # by joint count n: (configurations, n) in degrees
    goals: dict[int, np.ndarray]
    pairing: str
    planner: dict[str, Any]
    sample_interval: float
    keep: dict[str, Any]
    motors: list[MotorSetup | None]
    text: str
    digest: str
    stretch: bool = False  # [sweep] stretch: plans over the speed limits run at the shortest T within them
    case_count: int = 0  # from the axes, before any case is built
    joints: list[int] = field(
        default_factory=lambda: [JOINTS]
    )  # the joint counts swept (each with as many configurations)

    # Cases are built on demand from their index (a mixed-radix number over the axes, the
    # configurations varying fastest): loading a study of millions of cases builds none, and a
    # run builds each in the worker that runs it.

    def _sizes(self) -> list[int]:
        n = self.joints[0]
        starts, goals = len(self.starts[n]), len(self.goals[n])
        pairs = starts if self.pairing == "zip" else starts * goals
        sizes = [len(self.motors), len(self.k), len(self.T), len(self.limits), len(self.methods), pairs]
        return [len(self.joints), *sizes]

    def _entry(self, index: int) -> tuple[int, str, Case, tuple[float, ...], tuple[float, ...], MotorSetup | None]:
        if not 0 <= index < self.case_count:
            raise IndexError(f"case {index} of a study of {self.case_count}")
        digits = []
        rest = index
        for size in reversed(self._sizes()):
            rest, digit = divmod(rest, size)
            digits.append(digit)
        pair, method, limits, horizon, k, setup, joint_count = digits
        n = self.joints[joint_count]
        starts, goals = self.starts[n], self.goals[n]
        if self.pairing == "zip":
            start, goal = starts[pair], goals[pair]
        else:
            start, goal = starts[pair // len(goals)], goals[pair % len(goals)]
        motors = self.motors[setup]
        u1_limit, u2_limit = self.limits[limits]
        if motors is not None:  # with motors, plans keep within what they can turn (unless the sweep says)
            u1_limit = u1_limit or speed_limit(motors.motor1)
            u2_limit = u2_limit or speed_limit(motors.motor2)
        planner = self.planner
        ratio = self.k[k]
        case = Case.from_degrees(
            start,
            goal,
            k=ratio if isinstance(ratio, float) else default("k"),
            disc_ratios=ratio if isinstance(ratio, tuple) else (),
            T=self.T[horizon],
            method=self.methods[method],
            b_initial=tuple(planner["b_initial"]),  # n numbers, or none (several n): the default
            tolerance=planner["tolerance"],
            max_iterations=planner["max_iterations"],
            integrator_max_step=planner["integrator_max_step"],
            integrator_tolerance=planner["integrator_tolerance"],
            u1_limit=u1_limit,
            u2_limit=u2_limit,
            domain_check_points=planner["domain_check_points"],
            joint_clearance=planner["joint_clearance"],
            end_error_limit=planner["end_error_limit"],
        )
        return (index, case_id(case, motors), case, tuple(map(float, start)), tuple(map(float, goal)), motors)

    def cases_for(self, indices: Iterable[int]) -> list[PlannedCase]:
        """The cases at these indices, with whether the study keeps their trajectories."""
        entries = [self._entry(index) for index in indices]
        keep = self.keep
        if "where" in keep and entries:
            chosen = select(_case_table(entries), keep["where"]).to_numpy()
        elif keep.get("all"):
            chosen = np.ones(len(entries), dtype=bool)
        else:
            chosen = np.array([entry[0] < keep.get("first", 0) for entry in entries], dtype=bool)
        return [
            PlannedCase(index, identifier, case, bool(kept), start, goal, setup, self.stretch)
            for (index, identifier, case, start, goal, setup), kept in zip(entries, chosen, strict=True)
        ]

    def case_at(self, index: int) -> PlannedCase:
        return self.cases_for([index])[0]

    def case_id_at(self, index: int) -> str:
        """The id of the case at this index (without deciding whether its trajectory is kept)."""
        return self._entry(index)[1]

    def iter_cases(self, indices: Iterable[int] | None = None, block: int = 2048) -> Iterator[PlannedCase]:
        """The cases in order (or those at `indices`), built a block at a time."""
        source = iter(range(self.case_count) if indices is None else indices)
        while batch := list(itertools.islice(source, block)):
            yield from self.cases_for(batch)

    @property
    def cases(self) -> list[PlannedCase]:
        """Every case, built now: for small studies and tests (a run iterates instead)."""
        return list(self.iter_cases())

    def case_table(self) -> pd.DataFrame:
        """One row per case: index, id and the swept inputs (degrees), for filters and reports."""
        return _case_table([(c.index, c.case_id, c.case, c.start_deg, c.goal_deg, c.motors) for c in self.cases])


class _Checker:
    """Validation helpers that build the one-line messages."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.joints_from = "sweep.joints"  # where the joint count came from (joint_axis says)

    def joint_count(self, joints: int) -> str:
        """How the messages say where the expected joint count comes from."""
        if self.joints_from == "sweep.joints":
            return f"sweep.joints = {joints}"
        return f"{joints} like {self.joints_from}; sweep.joints sets n"

    def fail(self, key: str, value: Any, expected: str) -> StudyError:
        if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
            value = int(value)  # values pass through float(); show 0, not 0.0, for what was written 0
        shown = json.dumps(value) if isinstance(value, str | int | float | bool | list) else repr(value)
        return StudyError(f"{self.path}: {key} = {shown} (expected {expected})")

    def keys(self, table: Any, schema: str, key: str) -> dict[str, Any]:
        if not isinstance(table, dict):
            raise self.fail(key or "(file)", table, "a table")
        for name in table:
            if name not in SCHEMA[schema]:
                where = f"{key}.{name}" if key else name
                allowed = ", ".join(sorted(SCHEMA[schema]))
                raise StudyError(f"{self.path}: unknown key {where} (expected one of: {allowed})")
        return table

    def number(self, value: Any, key: str, positive: bool = False, integer: bool = False) -> float:
        kinds = (int,) if integer else (int, float)
        if isinstance(value, bool) or not isinstance(value, kinds):
            raise self.fail(key, value, "an integer" if integer else "a number")
        if not math.isfinite(value):
            raise self.fail(key, value, "a finite number")
        if positive and not value > 0:
            raise self.fail(key, value, "a number > 0")
        return value

    def axis(self, value: Any, key: str, positive: bool = True) -> list[float]:
        """A number, a non-empty list of numbers, or a range {from, to, count | step}."""
        if isinstance(value, dict):
            self.keys(value, "range", key)
            if "from" not in value or "to" not in value or ("count" in value) == ("step" in value):
                raise self.fail(key, value, "a range {from, to, count} or {from, to, step}")
            low = self.number(value["from"], f"{key}.from", positive)
            high = self.number(value["to"], f"{key}.to", positive)
            # The size first: a range is refused before any of its values exists.
            if "count" in value:
                count = int(self.number(value["count"], f"{key}.count", positive=True, integer=True))
                if count > MAX_AXIS:
                    raise self.fail(f"{key}.count", count, f"at most {MAX_AXIS:,} values")
                values = np.linspace(low, high, count).tolist() if count > 1 else [low]
            else:
                step = self.number(value["step"], f"{key}.step", positive=True)
                if high < low:
                    raise self.fail(f"{key}.to", high, f"a number >= from = {low} with a step")
                count = math.floor((high - low) / step + 1e-9) + 1
                if count > MAX_AXIS:
                    raise self.fail(
                        f"{key}.step",
                        step,
                        f"a step giving at most {MAX_AXIS:,} values from "
                        f"{low:g} to {high:g} (this one gives {count:,})",
                    )
                values = [low + i * step for i in range(count)]
            return [float(v) for v in values]
        values = value if isinstance(value, list) else [value]
        if not values:
            raise self.fail(key, value, "a non-empty list")
        return [
            float(self.number(v, f"{key}[{i}]" if isinstance(value, list) else key, positive))
            for i, v in enumerate(values)
        ]

    def ratios(self, table: dict[str, Any], joint_counts: list[int]) -> list[float | tuple[float, ...]]:
        """sweep.k: each value a ratio for every disc, or a list of n - 1 ratios, one per disc."""
        raw = table.get("k")
        if not isinstance(raw, list) or not any(isinstance(value, list) for value in raw):
            return list(self.swept(table, BY_STUDY_KEY["sweep.k"]))
        parameter = BY_STUDY_KEY["sweep.k"]
        values: list[float | tuple[float, ...]] = []
        for i, value in enumerate(raw):
            key = f"sweep.k[{i}]"
            if not isinstance(value, list):
                refusal = parameter.refusal(value)
                if refusal:
                    raise self.fail(key, value, refusal + ", or a list of one per disc")
                values.append(float(value))
                continue
            if len(joint_counts) > 1 or len(value) != joint_counts[0] - 1:
                expected = (
                    f"{joint_counts[0] - 1} ratios, one per disc of {self.joint_count(joint_counts[0])}"
                    if len(joint_counts) == 1
                    else "a number: a list of one ratio per disc needs one joint count"
                )
                raise self.fail(key, value, expected)
            for d, ratio in enumerate(value):
                refusal = parameter.refusal(ratio)
                if refusal:
                    raise self.fail(f"{key}[{d}]", ratio, refusal)
            values.append(tuple(float(ratio) for ratio in value))
        return values

    def swept(self, table: dict[str, Any], parameter: Parameter) -> list[float]:
        """A sweep axis of a table parameter: its values, each checked against the table's range."""
        key = parameter.study_key or parameter.field
        raw = table.get(key.split(".")[-1], parameter.default_display)
        values = self.axis(raw, key, positive=False)
        for i, value in enumerate(values):
            refusal = parameter.refusal(value)
            if refusal:
                raise self.fail(key + (f"[{i}]" if isinstance(raw, list) else ""), value, refusal)
        return [parameter.to_si(value) for value in values]

    def angle(self, value: Any, key: str, joint: int, joints: int) -> float:
        angle = float(self.number(value, key))
        if joint < joints and not 0.0 < angle < 180.0:
            raise self.fail(key, value, f"an angle in (0, 180) deg for joints 1..{joints - 1}")
        return angle

    def configuration(self, value: Any, key: str, joints: int) -> list[float]:
        if not isinstance(value, list) or len(value) != joints:
            raise self.fail(key, value, f"{joints} joint angles in degrees (one per joint; {self.joint_count(joints)})")
        return [self.angle(v, f"{key}[{j}]", j + 1, joints) for j, v in enumerate(value)]

    def per_joint(self, value: Any, key: str, joints: int) -> list[float]:
        """A bound given once for every joint or as one number per joint."""
        values = value if isinstance(value, list) else [value] * joints
        if len(values) != joints:
            raise self.fail(key, value, f"a number or {joints} numbers (degrees; {self.joint_count(joints)})")
        return [
            self.angle(v, f"{key}[{j}]" if isinstance(value, list) else key, j + 1, joints)
            for j, v in enumerate(values)
        ]

    def listed_joints(self, table: Any) -> int | None:
        """The joint count a set of listed configurations implies (its first one's length)."""
        if not isinstance(table, dict):
            return None
        listed = table.get("list_deg") or table.get("grid_deg")
        if isinstance(listed, list) and listed:
            first = listed[0] if "list_deg" in table else listed
            return len(first) if isinstance(first, list) else None
        return None

    def configuration_set(self, table: Any, key: str, joints: int) -> np.ndarray:
        self.keys(table, key, key)
        kinds = [name for name in ("list_deg", "grid_deg", "random") if name in table]
        if len(kinds) != 1:
            raise self.fail(key, table, "exactly one of list_deg, grid_deg, random")
        kind = kinds[0]
        value = table[kind]
        where = f"{key}.{kind}"
        if kind == "list_deg":
            if not isinstance(value, list) or not value:
                raise self.fail(where, value, "a non-empty list of configurations")
            return np.array([self.configuration(c, f"{where}[{i}]", joints) for i, c in enumerate(value)])
        if kind == "grid_deg":
            if not isinstance(value, list) or len(value) != joints:
                raise self.fail(
                    where, value, f"{joints} per-joint axes (number, list or range; {self.joint_count(joints)})"
                )
            axes = []
            for j, axis in enumerate(value):
                values = self.axis(axis, f"{where}[{j}]", positive=False)
                axes.append([self.angle(v, f"{where}[{j}]", j + 1, joints) for v in values])
            size = math.prod(len(axis) for axis in axes)
            if size > MAX_CONFIGURATIONS:
                raise self.fail(
                    where,
                    f"{' x '.join(str(len(a)) for a in axes)} = {size:,} configurations",
                    f"at most {MAX_CONFIGURATIONS:,}",
                )
            return np.array(list(itertools.product(*axes)))
        self.keys(value, "random", where)
        for needed in ("count", "seed"):
            if needed not in value:
                raise StudyError(f"{self.path}: missing key {where}.{needed} (expected an integer)")
        count = int(self.number(value["count"], f"{where}.count", positive=True, integer=True))
        if count > MAX_CONFIGURATIONS:
            raise self.fail(f"{where}.count", count, f"at most {MAX_CONFIGURATIONS:,} configurations")
        seed = int(self.number(value["seed"], f"{where}.seed", integer=True))
        if not 0 <= seed < 2**63:
            raise self.fail(f"{where}.seed", seed, "an integer in 0 .. 2**63 - 1")
        low = self.per_joint(value.get("low_deg", 10.0), f"{where}.low_deg", joints)
        high = self.per_joint(value.get("high_deg", 170.0), f"{where}.high_deg", joints)
        for j in range(joints):
            if high[j] < low[j]:
                raise self.fail(f"{where}.high_deg", value.get("high_deg"), "bounds >= low_deg")
        rng = np.random.default_rng(seed)  # the same seed draws each n's configurations afresh
        return rng.uniform(low, high, size=(count, joints))

    def joint_axis(self, sweep: dict[str, Any], data: dict[str, Any]) -> list[int]:
        """sweep.joints: an integer or a list of them in MIN_JOINTS..MAX_JOINTS; without it, as many
        as the listed configurations have, else the paper's four."""
        listed = [self.listed_joints(data.get(name)) for name in ("starts", "goals")]
        implied = next((n for n in listed if n is not None), JOINTS)
        if "joints" not in sweep:
            first = next((name for name, n in zip(("starts", "goals"), listed, strict=True) if n is not None), None)
            table = data.get(first) if first else None
            if isinstance(table, dict):
                self.joints_from = f"{first}.list_deg[0]" if table.get("list_deg") else f"{first}.grid_deg"
            else:
                self.joints_from = "the paper's arm"
        raw = sweep.get("joints", implied)
        values = raw if isinstance(raw, list) else [raw]
        if not values:
            raise self.fail("sweep.joints", raw, "a non-empty list")
        for i, value in enumerate(values):
            key = f"sweep.joints[{i}]" if isinstance(raw, list) else "sweep.joints"
            if isinstance(value, bool) or not isinstance(value, int) or not MIN_JOINTS <= value <= MAX_JOINTS:
                raise self.fail(key, value, f"an integer joint count in {MIN_JOINTS} .. {MAX_JOINTS}")
        values = list(dict.fromkeys(values))
        if len(values) > 1 and any(n is not None for n in listed):
            raise self.fail(
                "sweep.joints", raw, "one joint count where configurations are listed (random ones suit every n)"
            )
        return values


def _motor_setups(table: Any, check: _Checker) -> list[MotorSetup | None]:
    """[motors]: the cases' motor loops; a list of bandwidths is a sweep axis. None: no motors."""
    if table is None:
        return [None]
    check.keys(table, "motors", "motors")
    step = float(check.number(table.get("step", 0.01), "motors.step", positive=True))
    replan = float(check.number(table.get("replan_interval", 0.5), "motors.replan_interval"))
    settle = float(check.number(table.get("settle", 8.0), "motors.settle"))
    for key, value in (("motors.replan_interval", replan), ("motors.settle", settle)):
        if value < 0:
            raise check.fail(key, value, "a number >= 0 (0: none)")
    motors = []
    for name in ("motor1", "motor2"):
        fields = check.keys(table.get(name, {}), "motor", f"motors.{name}")
        motors.append((name, fields))
    bandwidths: list[float | None] = [None]
    if "bandwidth" in table:
        bandwidths = list(check.axis(table["bandwidth"], "motors.bandwidth"))
    controls = _controls(table.get("control", ["open", "replan"] if replan > 0 else ["open"]), replan, check)
    mismatches = check.axis(table.get("mismatch", 0.0), "motors.mismatch", positive=False)
    for i, value in enumerate(mismatches):
        if not -0.9 <= value <= 0.9:
            raise check.fail(
                "motors.mismatch" + (f"[{i}]" if len(mismatches) > 1 else ""), value, "a number in [-0.9, 0.9]"
            )
    encoders = [
        int(value) for value in check.axis(table.get("encoder_counts", 0), "motors.encoder_counts", positive=False)
    ]
    for i, value in enumerate(encoders):
        if value != 0 and not 4 <= value <= 2**30:
            raise check.fail(
                "motors.encoder_counts" + (f"[{i}]" if len(encoders) > 1 else ""),
                value,
                "0 (exact angles) or 4 .. 1073741824 counts per revolution",
            )
    setups: list[MotorSetup | None] = []
    for bandwidth, mismatch in itertools.product(bandwidths, mismatches):
        parameters = []
        for name, fields in motors:
            values = dict(fields)
            if bandwidth is not None:
                values["bandwidth"] = bandwidth
            if "mismatch" in table:
                values["mismatch"] = mismatch
            try:
                parameters.append(MotorParameters(**values))
            except UsageError as error:  # its message names motors.FIELD; make it motors.motorN.FIELD
                message = str(error).replace("motors.", f"motors.{name}.", 1)
                raise StudyError(f"{check.path}: {message}") from None
        for control in controls:
            # Encoders are the tracking controller's: the open-loop modes do not read the angles.
            for counts in encoders if control == "track" else [0]:
                setups.append(
                    MotorSetup(
                        parameters[0],
                        parameters[1],
                        bandwidth,
                        step,
                        replan,
                        settle,
                        control,
                        parameters[0].mismatch,
                        counts,
                    )
                )
    return setups


def _controls(value: Any, replan: float, check: _Checker) -> list[str]:
    """motors.control: one of CONTROLS or a non-empty list of them; replan needs replan_interval > 0."""
    values = value if isinstance(value, list) else [value]
    if not values:
        raise check.fail("motors.control", value, "a non-empty list")
    for i, control in enumerate(values):
        key = f"motors.control[{i}]" if isinstance(value, list) else "motors.control"
        if control not in CONTROLS:
            raise check.fail(key, control, f"one of {', '.join(CONTROLS)}")
        if control == "replan" and replan <= 0:
            raise check.fail(key, control, "replan_interval > 0 for replanning")
    return list(dict.fromkeys(values))


def load_study(path: Path | str, max_cases: int | None = None, shown_as: str | None = None) -> Study:
    """Read and validate a study file; raise StudyError (one line) if anything is wrong.

    Builds no case: Study.iter_cases and Study.cases_for build them on demand. max_cases:
    studies with more cases are refused (default MAX_CASES). shown_as: what the messages call the
    file (a shipped study's name rather than its path inside the installed package)."""
    max_cases = MAX_CASES if max_cases is None else max_cases
    path = Path(path)
    check = _Checker(Path(shown_as) if shown_as else path)
    try:
        size = path.stat().st_size
        if size > MAX_STUDY_BYTES:
            raise StudyError(
                f"{check.path}: {size:,} bytes (expected a study file of at most {MAX_STUDY_BYTES:,} bytes)"
            )
        text = path.read_bytes().decode("utf-8")
    except OSError as error:
        raise StudyError(f"{check.path}: cannot read the study file ({error.strerror})") from None
    except UnicodeDecodeError as error:
        raise StudyError(f"{check.path}: byte {error.start} is not UTF-8 (expected a UTF-8 TOML file)") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise StudyError(f"{check.path}: invalid TOML ({error})") from None
    check.keys(data, "", "")
    study_table = check.keys(data.get("study", {}), "study", "study")
    name = study_table.get("name", path.stem)
    description = study_table.get("description", "")
    for key, value in (("study.name", name), ("study.description", description)):
        if not isinstance(value, str):
            raise check.fail(key, value, "a string")

    sweep = check.keys(data.get("sweep", {}), "sweep", "sweep")
    horizons = check.swept(sweep, BY_STUDY_KEY["sweep.T"])
    speed_limits = [check.swept(sweep, BY_STUDY_KEY[f"sweep.{limit}"]) for limit in ("u1_limit", "u2_limit")]
    limits = [(u1, u2) for u1, u2 in itertools.product(*speed_limits)]
    methods_raw = sweep.get("method", "robust")  # the paper study names its method: newton
    methods = methods_raw if isinstance(methods_raw, list) else [methods_raw]
    if not methods:
        raise check.fail("sweep.method", methods_raw, "a non-empty list")
    for i, method in enumerate(methods):
        if method not in METHODS:
            key = f"sweep.method[{i}]" if isinstance(methods_raw, list) else "sweep.method"
            raise check.fail(key, method, f"one of {', '.join(METHODS)}")

    planner_table = check.keys(data.get("planner", {}), "planner", "planner")
    planner: dict[str, Any] = {}
    for study_key, parameter in BY_STUDY_KEY.items():  # ranges and defaults from the parameter table
        section, key = study_key.split(".")
        if section != "planner":
            continue
        value = planner_table.get(key, parameter.default_display)
        refusal = parameter.refusal(value)
        if refusal:
            raise check.fail(study_key, value, refusal)
        planner[parameter.field] = int(value) if parameter.integer else parameter.to_si(float(value))
    joint_counts = check.joint_axis(sweep, data)
    k_values = check.ratios(sweep, joint_counts)
    # The FMU refuses a horizon whose verification would need too many integrator steps: so do we.
    if too_long_to_verify(max(horizons), planner["integrator_max_step"]):
        raise check.fail(
            "sweep.T",
            max(horizons),
            f"a horizon of at most {MAX_VERIFY_STEPS:,.0f} x "
            f"planner.integrator_max_step = {MAX_VERIFY_STEPS * planner['integrator_max_step']:g} s",
        )

    if "starts" not in data or "goals" not in data:
        missing = "starts" if "starts" not in data else "goals"
        raise StudyError(f"{check.path}: missing table [{missing}] (expected list_deg, grid_deg or random)")
    starts = {n: check.configuration_set(data["starts"], "starts", n) for n in joint_counts}
    goals = {n: check.configuration_set(data["goals"], "goals", n) for n in joint_counts}
    # After the configurations: a list of the wrong length is theirs to name, not b_initial's.
    b_initial = planner_table.get("b_initial", [])
    if not isinstance(b_initial, list) or (b_initial and (len(joint_counts) > 1 or len(b_initial) != joint_counts[0])):
        expected = f"{joint_counts[0]} numbers, one per joint" if len(joint_counts) == 1 else "no list with several n"
        raise check.fail("planner.b_initial", b_initial, f"{expected} (default 0.1 each)")
    planner["b_initial"] = [float(check.number(b, f"planner.b_initial[{i}]")) for i, b in enumerate(b_initial)]
    pairing = sweep.get("pairing", "product")
    # Repeated values are one case each (a case id is its parameters), kept where they first appear.
    k_values = list(dict.fromkeys(k_values))
    horizons, methods = (list(dict.fromkeys(values)) for values in (horizons, methods))
    limits = list(dict.fromkeys(limits))
    if pairing not in ("product", "zip"):
        raise check.fail("sweep.pairing", pairing, '"product" (every start with every goal) or "zip" (i-th with i-th)')
    first = joint_counts[0]
    if pairing == "zip" and len(starts[first]) != len(goals[first]):
        raise check.fail(
            "sweep.pairing",
            pairing,
            f"as many starts as goals for zip (have {len(starts[first])} and {len(goals[first])})",
        )
    for n in joint_counts:
        if pairing == "zip":
            pairs = _unique_rows(np.hstack([starts[n], goals[n]]))
            starts[n], goals[n] = pairs[:, :n], pairs[:, n:]
        else:
            starts[n], goals[n] = _unique_rows(starts[n]), _unique_rows(goals[n])
    if len({(len(starts[n]), len(goals[n])) for n in joint_counts}) > 1:  # (random draws of one seed repeat
        raise check.fail("sweep.joints", joint_counts, "configurations that stay distinct for every n")

    output = check.keys(data.get("output", {}), "output", "output")
    sample_interval = float(check.number(output.get("sample_interval", 0.1), "output.sample_interval", True))
    if max(horizons) / sample_interval > MAX_SAMPLES:
        raise check.fail(
            "output.sample_interval", sample_interval, f"at most {MAX_SAMPLES:,} samples over T = {max(horizons):g} s"
        )
    keep = check.keys(output.get("keep_trajectories", {"first": 0}), "keep_trajectories", "output.keep_trajectories")
    if len(keep) != 1:
        raise check.fail("output.keep_trajectories", keep, "exactly one of first, where, all")
    if "first" in keep:
        check.number(keep["first"], "output.keep_trajectories.first", integer=True)
        if keep["first"] < 0:
            raise check.fail("output.keep_trajectories.first", keep["first"], "an integer >= 0")
    if "all" in keep and not isinstance(keep["all"], bool):
        raise check.fail("output.keep_trajectories.all", keep["all"], "true or false")
    if "where" in keep and not isinstance(keep["where"], str):
        raise check.fail("output.keep_trajectories.where", keep["where"], "a filter string")

    stretch = sweep.get("stretch", False)
    if not isinstance(stretch, bool):
        raise check.fail("sweep.stretch", stretch, "true or false")
    motors = list({repr(setup): setup for setup in _motor_setups(data.get("motors"), check)}.values())
    for setup in motors:
        if setup is not None and (max(horizons) + setup.settle) / setup.step > MAX_SAMPLES:
            raise check.fail(
                "motors.step",
                setup.step,
                f"a step giving at most {MAX_SAMPLES:,} co-simulation steps "
                f"over T + settle = {max(horizons) + setup.settle:g} s",
            )
    study = Study(
        path=path,
        name=name,
        description=description,
        k=k_values,
        T=horizons,
        limits=limits,
        methods=methods,
        starts=starts,
        goals=goals,
        pairing=pairing,
        planner=planner,
        sample_interval=sample_interval,
        keep=keep,
        motors=motors,
        text=text,
        digest="",
        stretch=stretch,
        joints=joint_counts,
    )
    # Counted and refused before the digest, which writes every configuration out as text.
    study.case_count = _count_cases(study, check, max_cases)
    motor_keys = [None if m is None else repr(m) for m in motors]
    canonical = json.dumps(
        {
            "motors": motor_keys,
            "limits": limits,
            "k": k_values,
            "T": horizons,
            "methods": methods,
            # (four joints alone hash as before the joints axis existed: their runs resume)
            **(
                {"starts": starts[JOINTS].tolist(), "goals": goals[JOINTS].tolist()}
                if joint_counts == [JOINTS]
                else {
                    "joints": joint_counts,
                    "starts": {n: a.tolist() for n, a in starts.items()},
                    "goals": {n: a.tolist() for n, a in goals.items()},
                }
            ),
            "pairing": pairing,
            "planner": planner,
            "sample_interval": sample_interval,
            "keep": keep,
            "stretch": stretch,
        },
        sort_keys=True,
    )
    study.digest = hashlib.sha256(canonical.encode()).hexdigest()
    _check_filter(study, check)
    return study


def case_id(case: Case, motors: MotorSetup | None = None) -> str:
    """A stable id from the parameters alone: the same case has the same id in every run."""
    payload = json.dumps(
        [
            case.k,
            case.T,
            case.method,
            case.theta_start,
            case.theta_goal,
            case.b_initial,
            case.tolerance,
            case.max_iterations,
            case.integrator_max_step,
            case.integrator_tolerance,
            case.domain_check_points,
            None if motors is None else repr(motors),
            case.u1_limit,
            case.u2_limit,
            case.joint_clearance,
            case.end_error_limit,
            # (only where set: the ids of cases with one k stay as they were)
            *([list(case.disc_ratios)] if case.disc_ratios else []),
        ]
    )
    return hashlib.sha1(payload.encode()).hexdigest()[:12]


def _count_cases(study: Study, check: _Checker, max_cases: int) -> int:
    """The number of cases, from the axes alone, refused above max_cases before anything is built."""
    total = math.prod(study._sizes())
    if total > max_cases:
        raise StudyError(
            f"{check.path}: {total:,} cases (expected at most {max_cases:,} in one study: split it, or raise "
            "the limit with --max-cases)"
        )
    return total


def _check_filter(study: Study, check: _Checker) -> None:
    """A `where` filter is parsed and tried on the first case now, so a bad one fails before the run."""
    if "where" not in study.keep or study.case_count == 0:
        return
    table = _case_table([study._entry(0)])
    try:
        select(table, study.keep["where"])
    except FilterError as error:
        # An unknown column's message lists the columns already: once is enough.
        columns = "" if "expected one of" in str(error) else f" ({', '.join(table.columns)})"
        raise check.fail(
            "output.keep_trajectories.where", study.keep["where"], f"a filter over the case columns{columns}: {error}"
        ) from None


def _unique_rows(rows: np.ndarray) -> np.ndarray:
    """Rows in their order of first appearance, each once (a repeated configuration is one case)."""
    if len(rows) == 0:
        return rows
    # pandas hashes the rows: a million configurations in a fraction of a second, where
    # np.unique(axis=0) sorted them for seconds
    return rows[~pd.DataFrame(rows).duplicated().to_numpy()]


def case_inputs(
    index: int,
    identifier: str,
    case: Case,
    start_deg: tuple[float, ...],
    goal_deg: tuple[float, ...],
    motors: MotorSetup | None = None,
) -> dict[str, Any]:
    """The input columns of a case, as results.csv and the case table show them."""
    row: dict[str, Any] = {
        "case_index": index,
        "case_id": identifier,
        "k": "" if case.disc_ratios else case.k,
        **{f"k{i + 1}": ratio for i, ratio in enumerate(case.ratios)},
        "T_s": case.T,
        "method": case.method,
        "joints": case.joints,
        "bandwidth_rad_s": motors.bandwidth if motors and motors.bandwidth is not None else "",
        "control": motors.control if motors else "",
        "mismatch": motors.mismatch if motors else "",
        "encoder_counts": motors.encoder_counts if motors else "",
        "u1_limit_rad_s": case.u1_limit,
        "u2_limit_rad_s": case.u2_limit,
    }
    for j in range(case.joints):
        row[f"start{j + 1}_deg"] = start_deg[j]
        row[f"goal{j + 1}_deg"] = goal_deg[j]
    return row


def _case_table(cases: list[tuple[Any, ...]]) -> pd.DataFrame:
    return pd.DataFrame([case_inputs(*entry) for entry in cases])
