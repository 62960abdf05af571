"""A digital motor loop's discrete matrices, and its communication step composed into one map.

Kept apart from nhstudy.motors (which designs the loops with python-control, a slow import) so
that the runner can hand the native master these numbers without importing it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DigitalLoopMatrices:
    """A motor discretised at the control period (zero-order hold on the voltage), as plain arrays.

    State x = [current, motor-shaft speed, output angle] (without inductance: [speed, angle]);
    x+ = a x + b V; the output speed is speed_row @ x. The same numbers drive the native master.
    """

    a: np.ndarray
    b: np.ndarray
    speed_row: np.ndarray
    kp: float
    ki: float
    kd: float
    derivative_tau: float  # s: the derivative's filter time constant
    voltage_limit: float  # V (inf: none)
    period: float  # s
    substeps: int  # control periods per communication step


# A whole step is taken from the composed map only while every voltage stays this far (relative)
# inside the limit: the map's rounding differs from the substeps' by about 1e-16, so the two
# cannot decide differently on saturation. Shared with the native master through MotorModel.
SATURATION_MARGIN = 1e-9
MAX_COMPOSED_SUBSTEPS = 64  # the native master's room for voltage rows
MAX_AUGMENTED = 5  # the native master's augmented state: at most 3 motor states, integral, reference


@dataclass(frozen=True)
class ComposedStep:
    """A PI loop's whole communication step as one linear map, valid while the voltage is unsaturated.

    On the augmented state s = [x..., integral, reference] (the reference held over the step) the
    loop is linear until the voltage reaches its limit: substep k's voltage is voltage_rows[k] @ s
    and the step ends at end @ s (x and the integral). Summing these few products instead of
    running the substeps is about six times less work; the substeps were the native master's
    largest cost.
    """

    voltage_rows: np.ndarray  # (substeps, states + 2)
    end: np.ndarray  # (states + 1, states + 2)
    bound: float  # V: the largest voltage magnitude the map is used for


def composed_step(m: DigitalLoopMatrices) -> ComposedStep | None:
    """The composed map of m's unsaturated PI loop over one communication step (None for a PID
    loop, whose derivative term is left to the substeps, or too many substeps)."""
    if m.kd != 0.0 or m.substeps > MAX_COMPOSED_SUBSTEPS:
        return None
    n = m.a.shape[0]
    gain_row = np.concatenate([-m.kp * m.speed_row, [1.0, m.kp]])  # V = kp (r - c x) + integral
    step_map = np.zeros((n + 2, n + 2))
    step_map[:n, :n] = m.a
    step_map[:n] += np.outer(m.b, gain_row)
    kip = m.ki * m.period
    step_map[n, :n] = -kip * m.speed_row  # integral += ki period (r - c x)
    step_map[n, n], step_map[n, n + 1] = 1.0, kip
    step_map[n + 1, n + 1] = 1.0  # the reference is held
    power = np.eye(n + 2)
    rows = []
    for _ in range(m.substeps):
        rows.append(gain_row @ power)
        power = step_map @ power
    return ComposedStep(np.array(rows), power[: n + 1].copy(), m.voltage_limit * (1.0 - SATURATION_MARGIN))
