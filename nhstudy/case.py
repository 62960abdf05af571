"""One planning case (inputs, in SI units like the FMU) and what running it produced."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import pandas as pd

from nhstudy.errors import UsageError, counted
from nhstudy.parameters import PAPER_K, default

__all__ = [
    "JOINTS",
    "MAX_CASES",
    "MAX_JOINTS",
    "MAX_VERIFY_STEPS",
    "METHODS",
    "MIN_JOINTS",
    "PAPER_K",
    "Case",
    "CaseResult",
    "PlanOutcome",
    "too_long_to_verify",
]

JOINTS = 4  # the paper's manipulator, the default
MIN_JOINTS, MAX_JOINTS = 2, 8  # an FMU is built for each n in between
METHODS = ("newton", "exact", "family", "scp", "robust", "gentle", "homing")
# Bounds the FMU enforces (fmu_src/model.c), checked before anything runs:
MAX_ITERATIONS = 1_000_000  # newton_max_iterations
MAX_DOMAIN_POINTS = 10_000_000  # domain_check_points
MAX_SAMPLES = 1_000_000  # trajectory samples of one case (memory: about 200 bytes each)
MAX_VERIFY_STEPS = 1e7  # the FMU's NH_MAX_SUBSTEPS_PER_CALL: steps of integrator_max_step over T
MAX_CASES = 10_000_000  # a study of more is refused unless the caller raises the limit


def too_long_to_verify(T: float, integrator_max_step: float) -> bool:
    """Whether the FMU refuses horizon T: its verification takes at most MAX_VERIFY_STEPS steps of
    integrator_max_step (the same test as model.c's, so the CLI and study files refuse what it would)."""
    return T / integrator_max_step > MAX_VERIFY_STEPS


def _angles(name: str, values: Any, joints: int | None = None) -> tuple[float, ...]:
    angles = tuple(float(v) for v in values)
    if joints is not None and len(angles) != joints:
        raise UsageError(
            f"{name} = {list(values)} has {counted(len(angles), 'angle')} (expected {joints}, as theta_start)"
        )
    if not MIN_JOINTS <= len(angles) <= MAX_JOINTS:
        raise UsageError(
            f"{name} = {list(values)} has {counted(len(angles), 'angle')} "
            f"(expected {MIN_JOINTS} to {MAX_JOINTS}, one per joint)"
        )
    return angles


@dataclass(frozen=True)
class Case:
    """A start/goal pair and the planner settings; angles in rad, times in s.

    The defaults are the paper's Experiment 1 settings apart from the angles and Newton's
    tolerance (1e-12, not the paper's 1e-6), so a default plan passes its verification on the plant.
    """

    theta_start: tuple[float, ...]
    theta_goal: tuple[float, ...]
    # Defaults from the parameter table (nhstudy.parameters), which a test holds against the FMU.
    k: float = default("k")  # every disc's friction ratio, unless disc_ratios gives one each
    T: float = default("T")
    method: str = "newton"
    b_initial: tuple[float, ...] = ()  # Newton's start: n numbers (empty: 0.1 each)
    tolerance: float = default("tolerance")  # the paper stops Newton at 1e-6: its plans then miss end_error_limit
    max_iterations: int = default("max_iterations")
    phi_start: float = default("phi_start")
    integrator_max_step: float = default("integrator_max_step")
    integrator_tolerance: float = default("integrator_tolerance")
    domain_check_points: int = default("domain_check_points")
    u1_limit: float = default("u1_limit")  # rad/s, 0: none (the plan reports the shortest horizon within them)
    u2_limit: float = default("u2_limit")
    joint_clearance: float = default("joint_clearance")  # feasible paths keep th1..th(n-1) in [c, pi - c]
    end_error_limit: float = default("end_error_limit")  # rad: the plant must end this close at every joint
    disc_ratios: tuple[float, ...] = ()  # one friction ratio per disc, k_1 .. k_(n-1) (empty: k for each)

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta_start", _angles("theta_start", self.theta_start))
        joints = len(self.theta_start)
        object.__setattr__(self, "theta_goal", _angles("theta_goal", self.theta_goal, joints))
        b_initial = self.b_initial or (0.1,) * joints
        object.__setattr__(self, "b_initial", tuple(float(b) for b in b_initial))
        if self.method not in METHODS:
            raise UsageError(f"method = {self.method!r} (expected one of {', '.join(METHODS)})")
        if len(self.b_initial) != joints:
            raise UsageError(f"b_initial = {list(self.b_initial)} (expected {joints} numbers, one per joint)")
        object.__setattr__(self, "disc_ratios", tuple(float(r) for r in self.disc_ratios))
        if self.disc_ratios and (
            len(self.disc_ratios) != joints - 1 or not all(r > 0 and math.isfinite(r) for r in self.disc_ratios)
        ):
            raise UsageError(
                f"disc_ratios = {list(self.disc_ratios)} (expected {joints - 1} ratios > 0, one per disc of "
                f"{joints} joints, or none: k for every disc)"
            )

    @property
    def joints(self) -> int:
        """The manipulator's joint count n: the number of angles given."""
        return len(self.theta_start)

    @property
    def ratios(self) -> tuple[float, ...]:
        """Each disc's friction ratio k_1 .. k_(n-1): disc i turns joint i + 1."""
        return self.disc_ratios or (self.k,) * (self.joints - 1)

    @classmethod
    def from_degrees(cls, start_deg: Any, goal_deg: Any, **settings: Any) -> Case:
        """Build a case from joint angles in degrees, as the paper and the CLI give them."""
        return cls(
            theta_start=tuple(math.radians(a) for a in start_deg),
            theta_goal=tuple(math.radians(a) for a in goal_deg),
            **settings,
        )


@dataclass(frozen=True)
class PlanOutcome:
    """What the FMU's planner reported at initialization."""

    method: str
    converged: bool
    feasible: bool
    iterations: int
    residual: float
    b: tuple[float, ...]  # b1..bn
    s: float
    root_count: int
    domain_margin: float
    max_abs_u: tuple[float, float]
    horizon_min: float = float("nan")  # shortest T within the speed limits (T itself without limits)
    end_error: float = float("nan")  # rad: the plant under the plan at T, checked when it was planned
    min_sin: float = float("nan")  # smallest sin th1..th(n-1) along the path
    segments: int = 1  # polynomial segments of the route (b describes the first), or pure motions
    homing: bool = False  # a route of pure motions through the home configuration (b is then 0)
    wheel_travel: float = float("nan")  # rad: how far the wheel turns, back and forth summed


@dataclass
class CaseResult:
    """A case, its plan, and the sampled outputs of the FMU (plant and plan) over time."""

    case: Case
    plan: PlanOutcome
    columns: list[str]
    samples: np.ndarray  # one row per communication point: time, then `columns[1:]`
    messages: list[str] = field(default_factory=list)

    @cached_property
    def trajectory(self) -> pd.DataFrame:
        """Outputs over time in SI units (rad, rad/s), one row per communication point."""
        return pd.DataFrame(self.samples, columns=self.columns)

    def column(self, name: str) -> np.ndarray:
        return self.samples[:, self.columns.index(name)]

    @cached_property
    def theta_final(self) -> np.ndarray:
        """Joint angles of the integrated plant at the last sample (rad)."""
        last = self.samples[-1]
        return np.array([last[self.columns.index(f"theta{j}")] for j in range(1, self.case.joints + 1)])

    @property
    def error(self) -> np.ndarray:
        """Final joint error of the integrated plant against the goal (rad)."""
        return self.theta_final - np.asarray(self.case.theta_goal)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary; angles in degrees as at the CLI, every key with a unit naming it
        (as results.csv's columns)."""
        return {
            "method": self.plan.method,
            "converged": self.plan.converged,
            "feasible": self.plan.feasible,
            "iterations": self.plan.iterations,
            "residual": self.plan.residual,
            "b": list(self.plan.b),
            "s_rad": self.plan.s,
            "root_count": self.plan.root_count,
            "domain_margin": self.plan.domain_margin,
            "plan_end_error_rad": self.plan.end_error,
            "min_sin": self.plan.min_sin,
            "segments": self.plan.segments,
            "homing": self.plan.homing,
            "wheel_travel_rad": self.plan.wheel_travel,
            "k": None if self.case.disc_ratios else self.case.k,
            "disc_ratios": list(self.case.ratios),
            "T_s": self.case.T,
            # The inputs as the user gave them: degrees through radians and back, to 12 digits.
            "theta_start_deg": [round(math.degrees(a), 12) for a in self.case.theta_start],
            "theta_goal_deg": [round(math.degrees(a), 12) for a in self.case.theta_goal],
            "theta_final_deg": [math.degrees(a) for a in self.theta_final],
            "error_deg": [math.degrees(e) for e in self.error],
            "max_abs_u_rad_s": list(self.plan.max_abs_u),
        }
