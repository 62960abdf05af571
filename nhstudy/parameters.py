"""The one table of case parameters: for each, its Case field, FMU variable, study key, CLI option,
unit, range and default.

Case's defaults, the study-file checks and defaults, the CLI's options (defaults, help, checks)
and the FMU parameter values of a case all come from this table; a test holds it against the
FMU's model description (its start, min and max, which fmu_src/variables.toml generates), so
the Python side and the FMU cannot drift apart.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import cache
from typing import Any

PAPER_K = 0.5844  # docs/model.md: the value the paper's printed boundary values imply


@dataclass(frozen=True)
class Parameter:
    """One case parameter. Values are SI inside (rad, s) and `display` at the CLI and in study files."""

    field: str  # the Case attribute
    fmu: str  # the FMU variable
    study_key: str | None  # where a study file sets it ("planner.tolerance"); None: not from studies
    option: str | None  # the CLI option of `nhstudy plan`; None: not at the CLI
    default: float  # SI
    low: float | None = None  # the range the FMU enforces, SI; None: unbounded
    high: float | None = None
    open_low: bool = False  # the bound itself is excluded
    open_high: bool = False
    integer: bool = False
    display: str = ""  # "deg": angles in degrees at the CLI and in study files
    unit: str = ""  # the SI unit (the FMU's)
    help: str = ""
    expected: str = ""  # how a refusal says what was expected (derived from the range if empty)

    def to_si(self, value: float) -> float:
        return math.radians(value) if self.display == "deg" else value

    def from_si(self, value: float) -> float:
        return math.degrees(value) if self.display == "deg" else value

    @property
    def default_display(self) -> float:
        return self.from_si(self.default)

    def expectation(self) -> str:
        """What a refusal says was expected, in display units."""
        if self.expected:
            return self.expected
        kind = "an integer" if self.integer else ("an angle" if self.display == "deg" else "a number")
        unit = " deg" if self.display == "deg" else (f" {self.unit}" if self.unit else "")
        low = None if self.low is None else self.from_si(self.low)
        high = None if self.high is None else self.from_si(self.high)
        if high is None and low is not None:
            return f"{kind} {'>' if self.open_low else '>='} {low:g}{unit}"
        if self.integer and low is not None and high is not None:
            return f"an integer in {int(low)} .. {int(high)}"
        if low is not None and high is not None:
            left, right = "(" if self.open_low else "[", ")" if self.open_high else "]"
            return f"{kind} in {left}{low:g}, {high:g}{right}{unit}"
        return "a finite number"

    def refusal(self, value: Any) -> str | None:
        """None if the value (display units) is allowed, else what was expected."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return "an integer" if self.integer else "a number"
        if self.integer and not float(value).is_integer():
            return "an integer"
        if not math.isfinite(value):
            return "a finite number"
        si = self.to_si(float(value))
        if self.low is not None and (si < self.low or (self.open_low and si == self.low)):
            return self.expectation()
        if self.high is not None and (si > self.high or (self.open_high and si == self.high)):
            return self.expectation()
        return None


PARAMETERS: tuple[Parameter, ...] = (
    Parameter("k", "k", "sweep.k", "--k", PAPER_K, low=0.0, open_low=True, help="Friction ratio r/R."),
    Parameter("T", "T", "sweep.T", "--T", 20.0, low=0.0, open_low=True, unit="s", help="Horizon in seconds."),
    Parameter(
        "tolerance",
        "newton_tolerance",
        "planner.tolerance",
        "--tolerance",
        1e-12,
        low=0.0,
        open_low=True,
        help="Newton stops when the end error e in z2..z(n+1) is below this (the paper: 1e-6).",
    ),
    Parameter(
        "max_iterations",
        "newton_max_iterations",
        "planner.max_iterations",
        "--max-iterations",
        50,
        low=1,
        high=1_000_000,
        integer=True,
        help="Newton iteration limit.",
    ),
    Parameter(
        "integrator_max_step",
        "integrator_max_step",
        "planner.integrator_max_step",
        None,
        2.0,
        low=0.0,
        open_low=True,
        unit="s",
        help="Longest internal step of the plant integrator.",
    ),
    Parameter(
        "integrator_tolerance",
        "integrator_tolerance",
        "planner.integrator_tolerance",
        None,
        1e-12,
        low=0.0,
        open_low=True,
        help="Local error bound of the plant integrator.",
    ),
    Parameter(
        "domain_check_points",
        "domain_check_points",
        "planner.domain_check_points",
        None,
        1001,
        low=2,
        high=10_000_000,
        integer=True,
        help="Points along the path where Eq. 10's domain is checked.",
    ),
    Parameter(
        "joint_clearance",
        "joint_clearance",
        "planner.joint_clearance_deg",
        "--clearance",
        math.radians(2.0),
        low=0.0,
        high=math.pi / 2,
        open_high=True,
        display="deg",
        unit="rad",
        help="Joint clearance in degrees: a feasible path keeps th1..th(n-1) in [c, 180 - c].",
    ),
    Parameter(
        "end_error_limit",
        "end_error_limit",
        "planner.end_error_limit_deg",
        "--end-error-limit",
        1e-8,
        low=0.0,
        open_low=True,
        display="deg",
        unit="rad",
        help="Degrees: a feasible plan brings the plant (Eq. 2 under its commands) this close to the goal.",
    ),
    Parameter(
        "u1_limit",
        "u1_limit",
        "sweep.u1_limit",
        None,
        0.0,
        low=0.0,
        unit="rad/s",
        expected="a speed >= 0 in rad/s (0: no limit)",
        help="Speed limit of motor 1, rad/s (0: none).",
    ),
    Parameter(
        "u2_limit",
        "u2_limit",
        "sweep.u2_limit",
        None,
        0.0,
        low=0.0,
        unit="rad/s",
        expected="a speed >= 0 in rad/s (0: no limit)",
        help="Speed limit of motor 2, rad/s (0: none).",
    ),
    Parameter("phi_start", "phi_start", None, None, 0.0, unit="rad", help="Initial friction-wheel angle."),
)
BY_FIELD = {parameter.field: parameter for parameter in PARAMETERS}
BY_OPTION = {parameter.option: parameter for parameter in PARAMETERS if parameter.option}
BY_STUDY_KEY = {parameter.study_key: parameter for parameter in PARAMETERS if parameter.study_key}


@cache
def _word(name: str) -> re.Pattern[str]:
    return re.compile(rf"\b{re.escape(name)}\b")


def in_users_words(message: str, where: str) -> str:
    """The FMU names its variables; a user of a study file (where="study") or of the CLI
    (where="cli") needs the keys or options: say which is which, after the message."""
    if not message:
        return message
    named = []
    for parameter in PARAMETERS:
        key = parameter.study_key if where == "study" else parameter.option
        if key and key != parameter.fmu and _word(parameter.fmu).search(message):
            named.append(f"{parameter.fmu} is {key}" + (" (in deg)" if parameter.display == "deg" else ""))
    if not named:
        return message
    return f"{message} [{'in the study file' if where == 'study' else 'options'}: {', '.join(named)}]"


def default(field: str) -> Any:
    """The table's default of a Case field (SI), as an int for integer parameters."""
    parameter = BY_FIELD[field]
    return int(parameter.default) if parameter.integer else parameter.default


def fmu_values(case: Any) -> dict[str, float | int]:
    """The FMU parameter values of a case's scalar settings (SI; ints for Integers)."""
    return {p.fmu: int(getattr(case, p.field)) if p.integer else float(getattr(case, p.field)) for p in PARAMETERS}
