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
from dataclasses import asdict, dataclass, fields, replace
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from nhstudy.errors import UsageError
from nhstudy.loop_step import DigitalLoopMatrices, composed_step

if TYPE_CHECKING:  # python-control takes about 2 s to import: only what builds or analyses a loop needs it
    import control


@dataclass(frozen=True)
class MotorParameters:
    """One motor loop. Defaults: a small DC motor (about 2 W) with a 50:1 gearbox, as for a light arm."""

    inertia: float = 2.0e-6  # kg m^2 at the motor shaft (rotor plus reflected load)
    damping: float = 1.0e-6  # N m s/rad, viscous friction at the motor shaft
    torque_constant: float = 0.02  # N m/A, equal to the back-emf constant in V s/rad
    resistance: float = 2.0  # ohm
    inductance: float = 5.0e-4  # H
    gear_ratio: float = 50.0  # motor turns per output turn
    bandwidth: float | None = 20.0  # rad/s: the PI gains are chosen for this closed-loop bandwidth
    kp: float | None = None  # V s/rad: explicit gains instead of a bandwidth (all three or none)
    ki: float | None = None  # V/rad
    kd: float = 0.0  # V s^2/rad: a derivative term makes it a PID
    derivative_filter: float = 1000.0  # rad/s, the derivative term's low-pass corner
    supply_voltage: float | None = 12.0  # V: the drive saturates here (None: no limit); digital loops only
    mismatch: float = 0.0  # the simulated motor's inertia is (1 + m) and its torque constant
    # (1 - m) times the one the gains were tuned for; digital loops only
    control_period: float = 1.0e-3  # s: the digital speed controller's sample time

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise UsageError(f"motors.{field.name} = {value!r} (expected a finite number)")
            if field.name == "mismatch":
                if not -0.9 <= value <= 0.9:
                    raise UsageError(f"motors.mismatch = {value!r} (expected a number in [-0.9, 0.9])")
                continue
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
    import control

    electrical = [p.inductance, p.resistance]
    mechanical = [p.inertia, p.damping]
    denominator = np.polyadd(np.polymul(electrical, mechanical), [p.torque_constant**2])
    return control.tf([p.torque_constant / p.gear_ratio], denominator)


@lru_cache(maxsize=256)
def group_delay(p: MotorParameters) -> float:
    """How long the speed loop lags a slowly varying reference (s): -G'(0)/G(0) of its closed loop,
    plus half a control period for the digital controller's sample and hold. With the PI that
    cancels the motor's pole it is 1 / bandwidth."""
    loop = closed_loop(p)
    numerator = np.atleast_1d(np.squeeze(loop.num[0][0]))
    denominator = np.atleast_1d(np.squeeze(loop.den[0][0]))
    continuous = denominator[-2] / denominator[-1] - (numerator[-2] / numerator[-1] if numerator.size > 1 else 0.0)
    return float(continuous + 0.5 * p.control_period)


def no_load_speed(p: MotorParameters) -> float:
    """Output speed (rad/s) the motor reaches at its supply voltage with no load: where the back-emf
    and the friction take all of it (inf without a supply limit)."""
    if p.supply_voltage is None:
        return math.inf
    return p.supply_voltage * (p.torque_constant / p.gear_ratio) / (p.resistance * p.damping + p.torque_constant**2)


SPEED_MARGIN = 0.8  # plans keep this share of the no-load speed, leaving the rest to the speed loop


def speed_limit(p: MotorParameters) -> float:
    """The speed a plan may ask of this motor (rad/s; 0: no limit): a margin below its no-load speed."""
    speed = no_load_speed(p)
    return SPEED_MARGIN * speed if math.isfinite(speed) else 0.0


def simulated(p: MotorParameters) -> MotorParameters:
    """The motor actually simulated: the tuned one with its mismatch applied (gains stay as tuned)."""
    kp, ki, kd = gains(p)
    return replace(
        p,
        inertia=p.inertia * (1.0 + p.mismatch),
        torque_constant=p.torque_constant * (1.0 - p.mismatch),
        kp=kp,
        ki=ki,
        kd=kd,
        mismatch=0.0,
    )


def first_order(p: MotorParameters) -> tuple[float, float]:
    """Gain K and time constant tau of the motor with its inductance neglected."""
    dc = p.resistance * p.damping + p.torque_constant**2
    return (p.torque_constant / p.gear_ratio) / dc, p.resistance * p.inertia / dc


def gains(p: MotorParameters) -> tuple[float, float, float]:
    """(kp, ki, kd): the explicit ones, or the PI that cancels the motor's pole for the bandwidth."""
    if p.kp is not None and p.ki is not None:
        return p.kp, p.ki, p.kd
    gain, tau = first_order(p)
    assert p.bandwidth is not None  # __post_init__: gains or a bandwidth
    kp = p.bandwidth * tau / gain
    return kp, kp / tau, p.kd


def controller(p: MotorParameters) -> control.TransferFunction:
    import control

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
    import control

    return control.feedback(open_loop(p), 1)


@dataclass(frozen=True)
class LoopAnalysis:
    """Margins, crossovers, bandwidth and step metrics of one loop, and its Bode data."""

    kp: float
    ki: float
    kd: float
    gain_margin: float  # absolute (inf: the phase never reaches -180 deg)
    phase_margin_deg: float
    phase_crossover: float  # rad/s, where the phase is -180 deg (nan if never)
    gain_crossover: float  # rad/s, where the loop gain is 1
    bandwidth: float  # rad/s, closed loop, -3 dB
    rise_time: float  # s, 10-90 %
    settling_time: float  # s, 2 %
    overshoot_percent: float
    omega: np.ndarray
    magnitude_db: np.ndarray  # open loop
    phase_deg: np.ndarray

    def summary(self) -> dict[str, float]:
        return {
            name: getattr(self, name)
            for name in (
                "kp",
                "ki",
                "kd",
                "gain_margin",
                "phase_margin_deg",
                "phase_crossover",
                "gain_crossover",
                "bandwidth",
                "rise_time",
                "settling_time",
                "overshoot_percent",
            )
        }


def analyse(
    loop: control.TransferFunction,
    closed: control.TransferFunction,
    gains_: tuple[float, float, float] = (math.nan, math.nan, math.nan),
) -> LoopAnalysis:
    """Analyse an open loop (and its closed loop) with python-control."""
    import control

    gain_margin, phase_margin, phase_crossover, gain_crossover = control.margin(loop)
    step = control.step_info(closed)
    crossover = gain_crossover if math.isfinite(gain_crossover) and gain_crossover > 0 else 1.0
    omega = np.logspace(math.log10(crossover) - 3, math.log10(crossover) + 3, 400)
    response = control.frequency_response(loop, omega)
    return LoopAnalysis(
        kp=gains_[0],
        ki=gains_[1],
        kd=gains_[2],
        gain_margin=float(gain_margin),
        phase_margin_deg=float(phase_margin),
        phase_crossover=float(phase_crossover),
        gain_crossover=float(gain_crossover),
        bandwidth=float(control.bandwidth(closed)),
        rise_time=float(step["RiseTime"]),
        settling_time=float(step["SettlingTime"]),
        overshoot_percent=float(step["Overshoot"]),
        omega=omega,
        magnitude_db=20 * np.log10(np.abs(response.magnitude)),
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
        import control

        system = control.ss(closed_loop(p))
        a, b, c, d = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
        n = a.shape[0]
        augmented = control.ss(
            np.block([[a, np.zeros((n, 1))], [c, np.zeros((1, 1))]]),
            np.vstack([b, d]),
            np.hstack([c, np.zeros((1, 1))]),
            d,
        )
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


@lru_cache(maxsize=256)
def digital_matrices(p: MotorParameters, step: float) -> DigitalLoopMatrices:
    """The matrices of p's digital loop for a communication step (a whole number of control periods)."""
    import control

    substeps = max(1, round(step / p.control_period))
    period = step / substeps
    # (the period is adjusted to divide the step exactly)
    motor_ = simulated(p)
    J, b, Kt, R, L, N = (
        motor_.inertia,
        motor_.damping,
        motor_.torque_constant,
        motor_.resistance,
        motor_.inductance,
        motor_.gear_ratio,
    )
    if L > 0:
        a = np.array([[-R / L, -Kt / L, 0.0], [Kt / J, -b / J, 0.0], [0.0, 1.0 / N, 0.0]])
        bb = np.array([[1.0 / L], [0.0], [0.0]])
    else:  # the current follows the voltage at once: i = (V - Kt w) / R
        a = np.array([[-(b + Kt**2 / R) / J, 0.0], [1.0 / N, 0.0]])
        bb = np.array([[Kt / (R * J)], [0.0]])
    n = a.shape[0]
    discrete = control.c2d(control.ss(a, bb, np.eye(n), np.zeros((n, 1))), period, method="zoh")
    speed_row = np.zeros(n)
    speed_row[n - 2] = 1.0 / N
    kp, ki, kd = gains(p)
    return DigitalLoopMatrices(
        a=np.asarray(discrete.A),
        b=np.asarray(discrete.B)[:, 0],
        speed_row=speed_row,
        kp=kp,
        ki=ki,
        kd=kd,
        derivative_tau=1.0 / p.derivative_filter,
        voltage_limit=math.inf if p.supply_voltage is None else p.supply_voltage,
        period=period,
        substeps=substeps,
    )


def _dot(row: list[float], x: list[float]) -> float:
    total = 0.0
    for a, b in zip(row, x, strict=True):
        total += a * b
    return total


class DigitalLoop:
    """A motor under a digital PI (optionally PID) speed controller that samples at its control
    period, with a supply-voltage limit and anti-windup (the integral is held while the voltage
    is saturated in the direction the error pushes). The gains are tuned for the nominal motor;
    the simulated one carries the mismatch. Records the largest voltage and the time saturated.
    """

    def __init__(self, p: MotorParameters, step: float, anti_windup: bool = True) -> None:
        self.m = digital_matrices(p, step)
        self.anti_windup = anti_windup
        self.step = step
        # Plain floats summed left to right, as the native master does, so that both agree to the
        # last bit rather than to numpy's summation order.
        self._a = [[float(v) for v in row] for row in self.m.a]
        self._b = [float(v) for v in self.m.b]
        self._speed_row = [float(v) for v in self.m.speed_row]
        composed = composed_step(self.m)
        self._composed = (
            None
            if composed is None
            else (
                [[float(v) for v in row] for row in composed.voltage_rows],
                [[float(v) for v in row] for row in composed.end],
                composed.bound,
            )
        )
        self.x = [0.0] * len(self._b)
        self.integral = 0.0
        self.derivative = 0.0
        self.last_error = 0.0
        self.max_voltage = 0.0
        self.saturated_time = 0.0

    def speed(self, reference: float) -> float:
        """Output speed now (rad/s)."""
        return _dot(self._speed_row, self.x)

    def advance(self, reference: float) -> float:
        """Hold `reference` over one communication step; return the mean output speed over it."""
        m = self.m
        start = self.x[-1]
        if self._composed is not None and self.derivative == 0.0 and self._composed_step(reference):
            return (self.x[-1] - start) / self.step
        for _ in range(m.substeps):
            error = reference - _dot(self._speed_row, self.x)
            self.derivative = (m.derivative_tau * self.derivative + m.kd * (error - self.last_error)) / (
                m.derivative_tau + m.period
            )
            self.last_error = error
            unlimited = m.kp * error + self.integral + self.derivative
            voltage = min(max(unlimited, -m.voltage_limit), m.voltage_limit)
            saturated = voltage != unlimited
            if not (saturated and self.anti_windup) or error * unlimited < 0.0:
                self.integral += m.ki * m.period * error
            if saturated:
                self.saturated_time += m.period
            self.max_voltage = max(self.max_voltage, abs(voltage))
            self.x = [_dot(row, self.x) + b * voltage for row, b in zip(self._a, self._b, strict=True)]
        return (self.x[-1] - start) / self.step

    def _composed_step(self, reference: float) -> bool:
        """The whole step from the composed map; False, with nothing changed, if a voltage would
        come near the limit (the substeps then decide on saturation and anti-windup). last_error
        is read by a derivative term only, which a composed loop has not."""
        assert self._composed is not None
        rows, end, bound = self._composed
        s = [*self.x, self.integral, reference]
        largest = 0.0
        for row in rows:
            magnitude = abs(_dot(row, s))
            if not magnitude < bound:  # NaN too
                return False
            largest = max(largest, magnitude)
        *self.x, self.integral = [_dot(row, s) for row in end]
        self.max_voltage = max(self.max_voltage, largest)
        return True

    def rebase(self, reference: float) -> None:
        """Replanning keeps the loop as it is: a digital loop has no closed-form steady state to jump to."""
        return None


class IdealLoop:
    """A motor that follows its reference exactly (the loop replaced by unity)."""

    def speed(self, reference: float) -> float:
        return reference

    def advance(self, reference: float) -> float:
        return reference

    def rebase(self, reference: float) -> None:
        return None
