"""The two motor loops, modelled with python-control: a DC motor with gearbox under a PI (or
PID) velocity controller, its loop analysis, and its discretisation for co-simulation.

Motor (armature current i, motor-shaft speed w_m; output speed w = w_m / N):
    L di/dt = V - R i - Kt w_m,    J dw_m/dt = Kt i - b w_m
so G(s) = w / V = (Kt / N) / ((L s + R)(J s + b) + Kt^2), with Kt also the back-emf constant (SI).
Gains from a bandwidth: neglecting L, G is first order, K / (tau s + 1) with K = (Kt/N) / (R b + Kt^2)
and tau = R J / (R b + Kt^2); a PI whose zero cancels that pole (Ki = Kp / tau) makes the loop
gain wb / s, i.e. a first-order closed loop of bandwidth wb, when Kp = wb tau / K. The inductance
moves the real bandwidth a little; analyse_loop reports the one python-control measures.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import control
import numpy as np

from nhstudy.errors import UsageError


@dataclass(frozen=True)
class MotorParameters:
    """One motor loop. Defaults: a small DC motor (about 2 W) with a 50:1 gearbox, as for a light arm."""

    inertia: float = 2.0e-6         # kg m^2 at the motor shaft (rotor plus reflected load)
    damping: float = 1.0e-6         # N m s/rad, viscous friction at the motor shaft
    torque_constant: float = 0.02   # N m/A, equal to the back-emf constant in V s/rad
    resistance: float = 2.0         # ohm
    inductance: float = 5.0e-4      # H
    gear_ratio: float = 50.0        # motor turns per output turn
    bandwidth: float | None = 20.0  # rad/s: the PI gains are chosen for this closed-loop bandwidth
    kp: float | None = None         # V s/rad: explicit gains instead of a bandwidth (all three or none)
    ki: float | None = None         # V/rad
    kd: float = 0.0                 # V s^2/rad: a derivative term makes it a PID
    derivative_filter: float = 1000.0  # rad/s, the derivative term's low-pass corner

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise UsageError(f"motors.{field.name} = {value!r} (expected a finite number)")
            positive = field.name not in ("damping", "inductance", "kd", "ki")
            if (positive and value <= 0) or (not positive and value < 0):
                raise UsageError(f"motors.{field.name} = {value!r} (expected a number {'>' if positive else '>='} 0)")
        if (self.kp is None) != (self.ki is None):
            raise UsageError("motors.kp and motors.ki go together (expected both, or a bandwidth)")
        if self.kp is None and self.bandwidth is None:
            raise UsageError("motors: give a bandwidth or the gains kp and ki")

    def as_dict(self) -> dict[str, float | None]:
        return asdict(self)


def motor(p: MotorParameters) -> control.TransferFunction:
    """Voltage to output-shaft speed."""
    electrical = [p.inductance, p.resistance]
    mechanical = [p.inertia, p.damping]
    denominator = np.polyadd(np.polymul(electrical, mechanical), [p.torque_constant**2])
    return control.tf([p.torque_constant / p.gear_ratio], denominator)


def first_order(p: MotorParameters) -> tuple[float, float]:
    """Gain K and time constant tau of the motor with its inductance neglected."""
    dc = p.resistance * p.damping + p.torque_constant**2
    return (p.torque_constant / p.gear_ratio) / dc, p.resistance * p.inertia / dc


def gains(p: MotorParameters) -> tuple[float, float, float]:
    """(kp, ki, kd): the explicit ones, or the PI that cancels the motor's pole for the bandwidth."""
    if p.kp is not None and p.ki is not None:
        return p.kp, p.ki, p.kd
    gain, tau = first_order(p)
    kp = p.bandwidth * tau / gain
    return kp, kp / tau, p.kd


def controller(p: MotorParameters) -> control.TransferFunction:
    kp, ki, kd = gains(p)
    s = control.tf("s")
    law = kp + ki / s
    if kd:
        law = law + kd * s / (s / p.derivative_filter + 1)
    return law


def open_loop(p: MotorParameters) -> control.TransferFunction:
    return controller(p) * motor(p)


def closed_loop(p: MotorParameters) -> control.TransferFunction:
    """Speed reference to output speed."""
    return control.feedback(open_loop(p), 1)


@dataclass(frozen=True)
class LoopAnalysis:
    """Margins, crossovers, bandwidth and step metrics of one loop, and its Bode data."""

    kp: float
    ki: float
    kd: float
    gain_margin: float         # absolute (inf: the phase never reaches -180 deg)
    phase_margin_deg: float
    phase_crossover: float     # rad/s, where the phase is -180 deg (nan if never)
    gain_crossover: float      # rad/s, where the loop gain is 1
    bandwidth: float           # rad/s, closed loop, -3 dB
    rise_time: float           # s, 10-90 %
    settling_time: float       # s, 2 %
    overshoot_percent: float
    omega: np.ndarray
    magnitude_db: np.ndarray   # open loop
    phase_deg: np.ndarray

    def summary(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in ("kp", "ki", "kd", "gain_margin", "phase_margin_deg",
                                                       "phase_crossover", "gain_crossover", "bandwidth",
                                                       "rise_time", "settling_time", "overshoot_percent")}


def analyse(loop: control.TransferFunction, closed: control.TransferFunction,
            gains_: tuple[float, float, float] = (math.nan, math.nan, math.nan)) -> LoopAnalysis:
    """Analyse an open loop (and its closed loop) with python-control."""
    gain_margin, phase_margin, phase_crossover, gain_crossover = control.margin(loop)
    step = control.step_info(closed)
    crossover = gain_crossover if math.isfinite(gain_crossover) and gain_crossover > 0 else 1.0
    omega = np.logspace(math.log10(crossover) - 3, math.log10(crossover) + 3, 400)
    response = control.frequency_response(loop, omega)
    return LoopAnalysis(
        kp=gains_[0], ki=gains_[1], kd=gains_[2],
        gain_margin=float(gain_margin), phase_margin_deg=float(phase_margin),
        phase_crossover=float(phase_crossover), gain_crossover=float(gain_crossover),
        bandwidth=float(control.bandwidth(closed)), rise_time=float(step["RiseTime"]),
        settling_time=float(step["SettlingTime"]), overshoot_percent=float(step["Overshoot"]),
        omega=omega, magnitude_db=20 * np.log10(np.abs(response.magnitude)),
        phase_deg=np.degrees(np.unwrap(response.phase)),
    )


def analyse_loop(p: MotorParameters) -> LoopAnalysis:
    return analyse(open_loop(p), closed_loop(p), gains(p))


class DiscreteLoop:
    """A closed motor loop discretised (zero-order hold on the reference) at the communication step.

    The controller is taken to run at that step, so the reference is held between samples. The
    state is augmented with the integral of the speed, which gives the exact mean speed over each
    step: what moves phi and joint 1.
    """

    def __init__(self, p: MotorParameters, step: float) -> None:
        system = control.ss(closed_loop(p))
        a, b, c, d = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
        n = a.shape[0]
        augmented = control.ss(np.block([[a, np.zeros((n, 1))], [c, np.zeros((1, 1))]]),
                               np.vstack([b, d]), np.hstack([c, np.zeros((1, 1))]), d)
        discrete = control.c2d(augmented, step, method="zoh")
        self.a = np.asarray(discrete.A)
        self.b = np.asarray(discrete.B)[:, 0]
        self.c, self.d = c[0], float(d[0, 0])
        self.step = step
        self.n = n
        self.x = np.zeros(n)  # at rest
        self._steady = -np.linalg.solve(a, b[:, 0])  # the state that holds a unit speed

    def speed(self, reference: float) -> float:
        """Output speed now, with `reference` applied."""
        return float(self.c @ self.x + self.d * reference)

    def advance(self, reference: float) -> float:
        """Hold `reference` over one step; return the mean output speed over it."""
        state = self.a @ np.append(self.x, 0.0) + self.b * reference
        self.x = state[: self.n]
        return float(state[self.n] / self.step)

    def rebase(self, reference: float) -> None:
        """Bumpless transfer to a new plan: keep the present speed but forget the accumulated lag.

        Without it the loop would still make up the old plan's lag after a replan from the
        measured configuration, which already accounts for that lag: it would be done twice.
        """
        self.x = self._steady * self.speed(reference)


class IdealLoop:
    """A motor that follows its reference exactly (the loop replaced by unity)."""

    def speed(self, reference: float) -> float:
        return reference

    def advance(self, reference: float) -> float:
        return reference

    def rebase(self, reference: float) -> None:
        return None
