"""The plant's integrator (fmu_src/integrator.c, DOP853) on problems with known solutions.

A wrong coefficient among the hundred-odd of the 8(5,3) pair would not show as a crash: the
method would still converge, only at a lower order. So these tests measure the order: with the
tolerance out of the way every step is accepted and as long as max_step, and halving the step
must divide the error by about 2^8 (the solution) and by 2^7 or more (the continuous extension
between the steps). The same measurement of Euler's method, a negative control, gives 2.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from native import compile_library

from nhstudy import Case

MAX_STATES = 16  # NH_MAX_STATES in integrator.h
DERIVATIVE = ctypes.CFUNCTYPE(
    None, ctypes.c_void_p, ctypes.c_double, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double)
)


class Stepper(ctypes.Structure):
    _fields_ = [
        ("tolerance", ctypes.c_double),
        ("max_step", ctypes.c_double),
        ("next_step", ctypes.c_double),
        ("steps", ctypes.c_long),
        ("rejected", ctypes.c_long),
        ("reached", ctypes.c_double),
        ("max_attempts", ctypes.c_long),
    ]


class DenseStep(ctypes.Structure):
    _fields_ = [
        ("t0", ctypes.c_double),
        ("h", ctypes.c_double),
        ("t1", ctypes.c_double),
        ("n", ctypes.c_int),
        ("has_end_derivative", ctypes.c_int),
        ("has_interpolant", ctypes.c_int),
        ("coefficients", (ctypes.c_double * MAX_STATES) * 8),
        ("end_derivative", ctypes.c_double * MAX_STATES),
    ]


@pytest.fixture(scope="module")
def integrator(tmp_path_factory):
    library = compile_library(["integrator.c"], tmp_path_factory.mktemp("integrator"), "integrator")
    library.nh_dopri_advance.restype = ctypes.c_int
    library.nh_dopri_advance.argtypes = [
        ctypes.POINTER(Stepper),
        DERIVATIVE,
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_int,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.POINTER(ctypes.c_double),
    ]
    library.nh_dopri_step.restype = ctypes.c_int
    library.nh_dopri_step.argtypes = [
        ctypes.POINTER(Stepper),
        DERIVATIVE,
        ctypes.c_void_p,
        ctypes.c_int,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_int,
        ctypes.c_double,
        ctypes.POINTER(ctypes.c_double),
        ctypes.POINTER(DenseStep),
    ]
    library.nh_dense_evaluate.restype = None
    library.nh_dense_evaluate.argtypes = [ctypes.POINTER(DenseStep), ctypes.c_double, ctypes.POINTER(ctypes.c_double)]
    return library


def exact(t: float) -> float:
    return math.exp(math.sin(t))


@DERIVATIVE
def growth(_context, t, x, dx):  # y' = cos(t) y: y = exp(sin t) from y(0) = 1
    dx[0] = math.cos(t) * x[0]


def fixed_steps(integrator, h: float, duration: float = 2.0) -> float:
    """The error at the end of `duration` in steps of exactly h (none rejected)."""
    stepper = Stepper(tolerance=1e3, max_step=h, next_step=h)
    x = (ctypes.c_double * 1)(1.0)
    assert integrator.nh_dopri_advance(ctypes.byref(stepper), growth, None, None, 1, 0.0, duration, x) == 0
    assert stepper.rejected == 0 and stepper.steps == round(duration / h)
    return abs(x[0] - exact(duration))


def interpolation_error(integrator, h: float, duration: float = 2.0) -> float:
    """The largest error of the continuous extension at 0.3 and 0.7 of every step of exactly h."""
    stepper = Stepper(tolerance=1e3, max_step=h, next_step=h)
    x = (ctypes.c_double * 1)(1.0)
    dense = DenseStep()
    worst, t = 0.0, 0.0
    while t < duration - 1e-12:
        status = integrator.nh_dopri_step(ctypes.byref(stepper), growth, None, 1, t, duration, 0, t, x, dense)
        assert status == 0 and dense.has_interpolant == 1
        for fraction in (0.3, 0.7):
            at = dense.t0 + fraction * dense.h
            y = (ctypes.c_double * 1)()
            integrator.nh_dense_evaluate(ctypes.byref(dense), at, y)
            worst = max(worst, abs(y[0] - exact(at)))
        t = dense.t1
    return worst


def observed_order(error_of_step) -> float:
    return math.log2(error_of_step(0.2) / error_of_step(0.1))


def test_the_solution_is_of_order_eight(integrator):
    order = observed_order(lambda h: fixed_steps(integrator, h))
    assert 7.5 < order < 9.0, order


def test_the_continuous_extension_is_of_order_seven_or_more(integrator):
    order = observed_order(lambda h: interpolation_error(integrator, h))
    assert order > 6.5, order


def test_the_order_measurement_tells_euler_apart():
    """Negative control: the same measurement of Euler's method finds order 1."""

    def euler(h: float, duration: float = 2.0) -> float:
        y, t = 1.0, 0.0
        for _ in range(round(duration / h)):
            y, t = y + h * math.cos(t) * y, t + h
        return abs(y - exact(duration))

    assert observed_order(euler) < 1.5


def test_adaptive_steps_meet_the_tolerance(integrator):
    """At the plans' tolerance the error control keeps the global error near it, in far fewer
    steps than a fixed step of that accuracy would take; a step that passes the sample gets its
    interpolant and one that ends before it does not."""
    stepper = Stepper(tolerance=1e-12, max_step=10.0)
    x = (ctypes.c_double * 1)(1.0)
    assert integrator.nh_dopri_advance(ctypes.byref(stepper), growth, None, None, 1, 0.0, 20.0, x) == 0
    assert abs(x[0] - exact(20.0)) < 1e-10
    assert stepper.steps < 400
    stepper = Stepper(tolerance=1e-12, max_step=0.5)
    x = (ctypes.c_double * 1)(1.0)
    dense = DenseStep()
    integrator.nh_dopri_step(ctypes.byref(stepper), growth, None, 1, 0.0, 20.0, 1, math.inf, x, dense)
    assert dense.has_interpolant == 0 and dense.t1 > 0.0
    integrator.nh_dopri_step(ctypes.byref(stepper), growth, None, 1, dense.t1, 20.0, 0, dense.t1, x, dense)
    assert dense.has_interpolant == 1


def test_a_step_bound_of_zero_fails_instead_of_stepping_in_place(integrator):
    """A restored FMU state can carry max_step = 0: the integrator must answer -1, not accept
    zero-length steps (planned mode's loop waits for the steps to pass the sample, so it would
    never return). The model also refuses such states; this is the integrator's own guard."""
    for bound in (0.0, -1.0):  # (NaN is no bound to fmin: the steps go on as without one)
        stepper = Stepper(tolerance=1e-12, max_step=bound)
        x = (ctypes.c_double * 1)(1.0)
        dense = DenseStep()
        status = integrator.nh_dopri_step(ctypes.byref(stepper), growth, None, 1, 0.0, 1.0, 1, 0.5, x, dense)
        assert status == -1 and stepper.steps == 0, bound
        stepper = Stepper(tolerance=1e-12, max_step=bound)
        assert integrator.nh_dopri_advance(ctypes.byref(stepper), growth, None, None, 1, 0.0, 1.0, x) == -1


def _stepped(manipulator, step: float, steps: int) -> np.ndarray:
    names = ["phi", "theta1", "theta2", "theta3", "theta4"]
    rows = []
    for i in range(steps):
        manipulator.step(i * step, step)
        rows.append(manipulator.read(names))
    return np.array(rows)


@pytest.mark.parametrize("method", ["exact", "robust"])
def test_stepping_replays_the_verification_to_the_bit(manipulator, method):
    """Planned-mode stepping replays the steps the plan's verification took (integrators.h's
    StepLog) instead of integrating again. A restored FMU state does not use the log and
    integrates afresh: both give the same plant to the bit, on a grid that falls inside the
    steps and one that is longer than many of them."""
    rng = np.random.default_rng(4)
    start, goal = rng.uniform(10, 170, 4), rng.uniform(10, 170, 4)
    case = (
        Case.from_degrees([5, 5, 5, 5], [15, 15, 15, 15], method=method)
        if method == "exact"
        else Case.from_degrees(start, goal, method=method)
    )
    for step, steps in ((0.037, 541), (1.3, 16)):  # both past T = 20 s
        plan = manipulator.start(case)
        assert plan.feasible
        saved = manipulator.save_state()
        replayed = _stepped(manipulator, step, steps)
        manipulator.restore_state(saved)
        integrated = _stepped(manipulator, step, steps)
        manipulator.free_state(saved)
        assert np.array_equal(replayed, integrated)
        assert np.max(np.abs(replayed[-1, 1:] - case.theta_goal)) < 1e-8  # it is the plan, at its goal
