"""nhstudy: plan and study a two-motor, four-joint nonholonomic manipulator through its FMU."""

from nhstudy.case import JOINTS, METHODS, PAPER_K, Case, CaseResult, PlanOutcome
from nhstudy.errors import FMUError, UsageError
from nhstudy.runner import Manipulator, plan_case

__version__ = "0.1.0"
__all__ = [
    "JOINTS",
    "METHODS",
    "PAPER_K",
    "Case",
    "CaseResult",
    "FMUError",
    "Manipulator",
    "PlanOutcome",
    "UsageError",
    "plan_case",
]
