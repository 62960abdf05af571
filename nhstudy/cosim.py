"""Co-simulation of the FMU with the two motor loops: what the arm really does when its motors lag.

A step-by-step master: at every communication step it feeds the FMU's planned commands to the
discretised motor loops as references, and feeds the FMU (input mode `deviation`) the motors'
mean speed over the step minus the command, so the plant moves with the motors' actual speeds
while the smooth plan stays exact inside the FMU. Optionally it replans at an interval: the FMU
plans again from the measured configuration over the remaining horizon (it restores its previous
FMU state, and so keeps the old plan, when the new one is not feasible).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from nhstudy.case import MAX_SAMPLES, Case, PlanOutcome
from nhstudy.errors import FMUError
from nhstudy.motors import (
    DigitalLoop,
    DiscreteLoop,
    IdealLoop,
    MotorParameters,
    digital_matrices,
    group_delay,
    speed_limit,
)
from nhstudy.runner import Manipulator, MotorModel


def plant_names(joints: int) -> list[str]:
    """The plant's configuration outputs: phi, theta1..thetan."""
    return ["phi", *[f"theta{j}" for j in range(1, joints + 1)]]


def chained_names(joints: int) -> list[str]:
    """The plant's chained coordinates z2..z(n+1)."""
    return [f"z{c}_plant" for c in range(2, joints + 2)]


TRACKING = ["path_progress", "tracking_error"]


@dataclass
class CosimResult:
    """Sampled at the communication points: commands, actual motor speeds, the plant."""

    case: Case
    times: np.ndarray
    command: np.ndarray  # (samples, 2) rad/s: the FMU's planned u1, u2 (of the plan in force)
    actual: np.ndarray  # (samples, 2) rad/s: the motors' output speeds
    plant: np.ndarray  # (samples, n + 1) rad: phi, theta1..thetan
    replans: int  # plans adopted after the first
    horizon_index: int  # the sample at t = T
    final_chained_error: np.ndarray  # z2..z(n+1) of the plant at t = T minus those of the goal
    control: str = "open"  # "open" or "replan" (the plan's commands), "track" (the FMU's references)
    done_time: float = math.nan  # track: when the FMU's controller said the motion was done (s)
    corrections: int = 0  # track: correction sequences it ran
    max_voltage: float = math.nan  # V: the largest motor voltage (digital loops)
    saturated_time: float = math.nan  # s: time either motor's voltage was at its limit (digital loops)
    progress: np.ndarray | None = None  # track: path_progress of the move in force at each sample
    path_error: np.ndarray | None = None  # track: tracking_error (z2..z(n+1) against the move) at each sample
    lost: bool = False  # track: the controller lost the path and stopped the motors

    @property
    def final_error(self) -> np.ndarray:
        """Joint error against the goal at t = T, the end of the planned motion (rad)."""
        return self.plant[self.horizon_index, 1:] - np.asarray(self.case.theta_goal)

    @property
    def rest_error(self) -> np.ndarray:
        """Joint error at the end of the settling time, when the motors have (nearly) stopped (rad)."""
        return self.plant[-1, 1:] - np.asarray(self.case.theta_goal)

    @property
    def tracking_error(self) -> np.ndarray:
        return self.command - self.actual

    def tracking_rms(self) -> np.ndarray:
        """RMS of command minus actual speed over the horizon, for each motor (rad/s)."""
        return np.sqrt(np.mean(self.tracking_error[: self.horizon_index] ** 2, axis=0))

    def tracking_max(self) -> np.ndarray:
        return np.max(np.abs(self.tracking_error[: self.horizon_index]), axis=0)


def _loops(motors: tuple[MotorParameters, MotorParameters] | None, step: float, digital: bool) -> list[Any]:
    if motors is None:
        return [IdealLoop(), IdealLoop()]
    return [DigitalLoop(m, step) if digital else DiscreteLoop(m, step) for m in motors]


def _voltage(loops: list[Any]) -> tuple[float, float]:
    """Largest voltage and total time saturated of digital loops (nan for the others)."""
    digital = [loop for loop in loops if isinstance(loop, DigitalLoop)]
    if not digital:
        return math.nan, math.nan
    return max(loop.max_voltage for loop in digital), sum(loop.saturated_time for loop in digital)


def cosimulate(
    manipulator: Manipulator,
    case: Case,
    motors: tuple[MotorParameters, MotorParameters] | None,
    step: float = 0.01,
    replan_interval: float | None = None,
    replan_margin: float = 1.0,
    settle: float = 0.0,
    feed: str = "deviation",
    digital: bool = False,
    native: bool = False,
) -> CosimResult:
    """Run the case with the motor loops in the loop (None: ideal motors).

    replan_interval: replan every so many seconds, the last time at least replan_margin seconds
    before the end (a plan over a very short horizon needs very fast motors). settle: go on this
    long after T with zero commands, so that the motors come to rest (their lag is recovered).
    feed: "deviation" (the FMU adds the motors' deviation from the plan to its smooth plan) or
    "speed" (input mode external: the FMU gets the motors' mean speeds, held over each step).
    digital: the motors as digital loops with their supply-voltage limit and mismatch
    (DigitalLoop) rather than the linear closed loop (DiscreteLoop). native: digital loops fed
    by deviation without replanning run in C (nhstudy/native/closed_loop.c), over whole steps.
    """
    if feed not in ("deviation", "speed"):
        raise ValueError(f"feed = {feed!r} (expected 'deviation' or 'speed')")
    if native and digital and feed == "deviation" and not replan_interval and motors is not None:
        return _open_loop_native(manipulator, case, motors, step, settle)
    mode = "deviation" if feed == "deviation" else "external"
    loops = _loops(motors, step, digital)
    end = case.T + settle
    steps = max(1, math.ceil(end / step - 1e-9))
    # Digital loops run whole steps (as the native masters do: the same grid, the same FMU clock).
    times = np.arange(steps + 1) * step if digital else np.minimum(np.arange(steps + 1) * step, end)
    command = np.zeros((steps + 1, 2))
    actual = np.zeros((steps + 1, 2))
    plant = np.zeros((steps + 1, len(plant_names(manipulator.joints))))
    manipulator.start(case, input_mode=mode)
    offset = 0.0  # the FMU's clock restarts at 0 with each plan
    next_replan = replan_interval if replan_interval else math.inf
    replans = 0
    horizon_index = int(np.argmin(np.abs(times - case.T)))
    chained = np.zeros(manipulator.joints)
    for k in range(steps + 1):
        if k == horizon_index:
            chained = np.array(manipulator.read(chained_names(manipulator.joints)))
        _sample(manipulator, loops, ("u1_command", "u2_command"), command[k], actual[k], plant[k])
        if k == steps:
            break
        h = step if digital else times[k + 1] - times[k]
        mean = [loop.advance(ref) for loop, ref in zip(loops, command[k], strict=True)]
        if feed == "deviation":
            manipulator.set_inputs(mean[0] - command[k, 0], mean[1] - command[k, 1])
        else:
            manipulator.set_inputs(mean[0], mean[1])
        manipulator.step(times[k] - offset, h)
        remaining = case.T - times[k + 1]  # the horizon is the case's, settling aside
        if replan_interval and times[k + 1] >= next_replan - 1e-9 and remaining >= replan_margin - 1e-9:
            next_replan += replan_interval
            if _replan(manipulator, case, remaining, times[k + 1] - offset, mode):
                offset = times[k + 1]
                replans += 1
                for loop, reference in zip(loops, command[k], strict=True):
                    loop.rebase(reference)
    return CosimResult(
        case=case,
        times=times,
        command=command,
        actual=actual,
        plant=plant,
        replans=replans,
        horizon_index=horizon_index,
        final_chained_error=chained - _chained_goal(manipulator, case),
        control="replan" if replan_interval else "open",
        max_voltage=_voltage(loops)[0],
        saturated_time=_voltage(loops)[1],
    )


@lru_cache(maxsize=256)
def _motor_models(motors: tuple[MotorParameters, MotorParameters], step: float) -> tuple[MotorModel, MotorModel]:
    """The native master's two motor loops (shared: closed_loop copies them, nothing writes them).
    Cached: building one, with its composed step, took about 0.2 ms, a twentieth of a case."""
    return (
        MotorModel.from_matrices(digital_matrices(motors[0], step)),
        MotorModel.from_matrices(digital_matrices(motors[1], step)),
    )


def _open_loop_native(
    manipulator: Manipulator, case: Case, motors: tuple[MotorParameters, MotorParameters], step: float, settle: float
) -> CosimResult:
    steps = max(1, math.ceil((case.T + settle) / step - 1e-9))
    times = np.arange(steps + 1) * step
    manipulator.start(case, input_mode="deviation")
    horizon_index = int(np.argmin(np.abs(times - case.T)))
    run = manipulator.closed_loop(
        _motor_models(motors, step),
        step,
        steps,
        plant_names(manipulator.joints),
        references_from=("u1_command", "u2_command"),
        deviation=True,
        once=(horizon_index, chained_names(manipulator.joints)),
    )
    return CosimResult(
        case=case,
        times=times,
        command=run.references,
        actual=run.actual,
        plant=run.samples,
        replans=0,
        horizon_index=horizon_index,
        final_chained_error=run.once - _chained_goal(manipulator, case),
        control="open",
        max_voltage=run.max_voltage,
        saturated_time=run.saturated_time,
    )


@dataclass(frozen=True)
class TrackingSettings:
    """The FMU's tracking controller (input mode ``tracking``): its parameters, as in variables.toml.

    Defaults are the FMU's; ``motor_lag`` None takes the motors' group delay (about 1 / bandwidth).
    """

    tracking_gain: float = 6.0  # 1/s: poles of the path error, per second of path time
    progress_gain: float = 2.0  # 1/s: pull of phi towards the scheduled path time
    ramp_time: float = 4.0  # s: smooth starts and stops, inside the route's time T
    correction_time: float = 0.1  # s: the shortest leg of a correction sequence
    max_corrections: int = 3  # correction sequences after the route
    goal_tolerance: float = 1e-6  # rad: done when every joint is this close at rest
    encoder_counts: int = 0  # counts per revolution of the angle measurement (0: exact)
    motor_lag: float | None = None  # s: the feedforward's lead

    def parameters(self, motors: tuple[MotorParameters, MotorParameters] | None) -> dict[str, float | int]:
        lag = self.motor_lag
        if lag is None:
            lag = 0.0 if motors is None else float(np.mean([group_delay(m) for m in motors]))
        return {
            "tracking_gain": float(self.tracking_gain),
            "progress_gain": float(self.progress_gain),
            "ramp_time": float(self.ramp_time),
            "correction_time": float(self.correction_time),
            "max_corrections": int(self.max_corrections),
            "goal_tolerance": float(self.goal_tolerance),
            "encoder_counts": int(self.encoder_counts),
            "motor_lag": float(lag),
        }


def track(
    manipulator: Manipulator,
    case: Case,
    motors: tuple[MotorParameters, MotorParameters] | None,
    step: float = 0.01,
    settle: float = 5.0,
    settings: TrackingSettings | None = None,
    native: bool = True,
) -> CosimResult:
    """Closed-loop execution: the FMU (input mode ``tracking``) is the arm's controller.

    At every communication step the FMU's speed references (from its plant, which the motors'
    actual speeds drive) go to the motor loops, and the motors' mean speeds over the step go back
    to the FMU as u1_external, u2_external. ``settle``: how long to run after T (the schedule's
    ramps and the final approach take some of it; the run ends at the first whole step past
    T + settle). The motors are digital loops (their supply limit, mismatch); their speed limits
    (a margin below the no-load speed) are the controller's u1_limit, u2_limit where the case
    sets none. ``native``: the loop runs in C (nhstudy/native/closed_loop.c); False runs this
    function's Python loop, the readable reference (ideal motors always do).
    """
    settings = settings or TrackingSettings()
    plan = manipulator.start(case, input_mode="tracking", overrides=tracking_parameters(case, motors, settings))
    duration = run_time(manipulator, plan, case.T, step) + settle
    steps = max(1, math.ceil(duration / step - 1e-9))
    if steps > MAX_SAMPLES:  # (checked before anything is allocated for them)
        raise FMUError(
            f"the tracked run takes {duration:,.6g} s, {steps:,} steps of {step:g} s (expected at most "
            f"{MAX_SAMPLES:,}: a longer motors.step, or a plan with fewer motions)"
        )
    times = np.arange(steps + 1) * step
    horizon_index = int(np.argmin(np.abs(times - case.T)))
    if native and motors is not None:
        run = manipulator.closed_loop(
            _motor_models(motors, step),
            step,
            steps,
            [*plant_names(manipulator.joints), *TRACKING],
            once=(horizon_index, chained_names(manipulator.joints)),
        )
        reference, actual, chained = run.references, run.actual, run.once
        plant, progress, path_error = run.samples[:, : -len(TRACKING)], run.samples[:, -2], run.samples[:, -1]
        max_voltage, saturated_time = run.max_voltage, run.saturated_time
    else:
        loops = _loops(motors, step, digital=True)
        reference = np.zeros((steps + 1, 2))
        actual = np.zeros((steps + 1, 2))
        plant = np.zeros((steps + 1, len(plant_names(manipulator.joints))))
        chained = np.zeros(manipulator.joints)
        progress, path_error = np.zeros(steps + 1), np.zeros(steps + 1)
        for k in range(steps + 1):
            if k == horizon_index:
                chained = np.array(manipulator.read(chained_names(manipulator.joints)))
            _sample(manipulator, loops, ("u1_reference", "u2_reference"), reference[k], actual[k], plant[k])
            progress[k], path_error[k] = manipulator.read(TRACKING)
            if k == steps:
                break
            mean = [loop.advance(ref) for loop, ref in zip(loops, reference[k], strict=True)]
            manipulator.set_inputs(mean[0], mean[1])
            manipulator.step(times[k], step)
        max_voltage, saturated_time = _voltage(loops)
    done_time = manipulator.read(["done_time"])[0]
    corrections = manipulator.read_integers(["tracking_corrections"])[0]
    lost = manipulator.read_booleans(["tracking_lost"])[0]
    # The plan's own z2..z(n+1) after its horizon are the goal's (to the plan's residual): no second
    # start of the FMU is needed to map the goal to chained coordinates.
    goal = np.array(manipulator.read([f"z{c}" for c in range(2, manipulator.joints + 2)]))
    return CosimResult(
        case=case,
        times=times,
        command=reference,
        actual=actual,
        plant=plant,
        replans=0,
        horizon_index=horizon_index,
        final_chained_error=chained - goal,
        control="track",
        done_time=done_time if done_time >= 0 else math.nan,
        corrections=corrections,
        max_voltage=max_voltage,
        saturated_time=saturated_time,
        progress=progress,
        path_error=path_error,
        lost=lost,
    )


def run_time(manipulator: Manipulator, plan: PlanOutcome, T: float, step: float) -> float:
    """How long a tracked case runs before its settling: T, or for a homing route (run motion by
    motion, each settled before the next) the FMU's bound on its run at this step."""
    if not plan.homing:
        return T
    bound = manipulator.read(["tracking_time_bound"])[0] + step * (1 + 5 * plan.segments)
    return max(T, bound)


def tracking_parameters(
    case: Case, motors: tuple[MotorParameters, MotorParameters] | None, settings: TrackingSettings
) -> dict[str, float | int]:
    """The FMU parameters of closed-loop execution beyond the case's: the controller's settings and
    the motors' speed limits where the case has none."""
    values = settings.parameters(motors)
    if motors is not None:
        for index, (name, limit) in enumerate((("u1_limit", case.u1_limit), ("u2_limit", case.u2_limit))):
            values[name] = float(limit) if limit > 0 else speed_limit(motors[index])
    return values


def _sample(
    manipulator: Manipulator,
    loops: list,
    speeds: tuple[str, str],
    command: np.ndarray,
    actual: np.ndarray,
    plant: np.ndarray,
) -> None:
    """One communication point: the two speed commands named, the loops' speeds, the plant."""
    values = manipulator.read([*speeds, *plant_names(manipulator.joints)])
    command[:] = values[:2]
    plant[:] = values[2:]
    actual[:] = [loop.speed(ref) for loop, ref in zip(loops, command, strict=True)]


REPLAN_TOLERANCE = 1e-12


def shift_polynomial(coefficients: list[float], elapsed: float) -> list[float]:
    """The coefficients of p(t + elapsed) for p(t) = sum_q coefficients[q] t^q (binomial expansion)."""
    return [
        sum(coefficients[p] * math.comb(p, q) * elapsed ** (p - q) for p in range(q, len(coefficients)))
        for q in range(len(coefficients))
    ]


def _replan(manipulator: Manipulator, case: Case, remaining: float, elapsed: float, mode: str) -> bool:
    """Plan again from the measured configuration; keep the old plan if the new one is not usable.

    Newton starts from the plan in force shifted to the present (v2 is a polynomial in time, so
    its remainder is a member of the same family): it converges in a few steps to the nearby
    solution. The tolerance is tight because b2..bn enter z3..z(n+1) scaled by b1, b1^2, ...: at the
    paper's 1e-6 they are so loosely fixed that u2 would jump at every replan.
    """
    measured = manipulator.read(plant_names(manipulator.joints))
    b = manipulator.read([f"b{i}" for i in range(1, manipulator.joints + 1)])
    shifted = (b[0], *shift_polynomial(b[1:], elapsed))
    saved = manipulator.save_state()
    try:
        for method in ("newton", "exact"):
            replanned = dataclasses.replace(
                case,
                theta_start=tuple(measured[1:]),
                phi_start=measured[0],
                T=remaining,
                method=method,
                b_initial=shifted,
                tolerance=min(case.tolerance, REPLAN_TOLERANCE),
            )
            if manipulator.start(replanned, input_mode=mode).feasible:
                return True
        manipulator.restore_state(saved)
        return False
    finally:
        manipulator.free_state(saved)


def _chained_goal(manipulator: Manipulator, case: Case) -> np.ndarray:
    """z2..z(n+1) of the goal, from the FMU's own chained form (its plan ends there: z at t >= T)."""
    saved = manipulator.save_state()
    try:
        manipulator.start(dataclasses.replace(case, theta_start=case.theta_goal), input_mode="deviation")
        return np.array(manipulator.read(chained_names(manipulator.joints)))
    finally:
        manipulator.restore_state(saved)
        manipulator.free_state(saved)
