"""The plant's flow under constant motor speeds (fmu_src/flow.c, Taylor series) against an
independent integration: SciPy's DOP853 at a tight tolerance, and theta2's closed form."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from native import compile_library
from scipy.integrate import solve_ivp

K = 0.5844


@pytest.fixture(scope="module", params=range(2, 9), ids=lambda n: f"{n}joints")
def flow(request, tmp_path_factory):
    n = request.param
    work = tmp_path_factory.mktemp(f"flow{n}")
    # flow.c needs the joint count alone of the generated header.
    (work / "variables.h").write_text(f"#define NH_JOINTS {n}\n")
    lib = compile_library(["flow.c"], work, "flow")
    lib.nh_plant_flow.restype = ctypes.c_int
    lib.nh_plant_flow.argtypes = (
        [ctypes.c_double * (n - 1)] + [ctypes.c_double] * 5 + [ctypes.c_long, ctypes.POINTER(ctypes.c_double)]
    )

    def run(q, u1, u2, duration, tolerance=1e-12, max_step=1.0, max_steps=1000):
        state = (ctypes.c_double * (n + 1))(*q)
        status = lib.nh_plant_flow(
            (ctypes.c_double * (n - 1))(*[K] * (n - 1)), u1, u2, duration, tolerance, max_step, max_steps, state
        )
        return status, np.array(state[:])

    return n, run


def plant(u1, u2):
    def derivative(_t, q):
        dq = np.empty_like(q)
        dq[0], dq[1] = u1, u2
        dq[2:] = K * np.cos(q[1:-1]) * u1
        return dq

    return derivative


def test_flow_matches_dop853_and_theta2_closed_form(flow):
    n, run = flow
    rng = np.random.default_rng(n)
    worst = 0.0
    for _ in range(40):
        q = np.concatenate([[rng.uniform(-3, 3)], rng.uniform(0.05, np.pi - 0.05, n)])
        u1, u2 = rng.uniform(-20, 20, 2)
        duration = rng.choice([0.001, 0.01, 0.05, 0.3])
        status, end = run(q, u1, u2, duration, max_step=0.01)
        assert status == 0
        oracle = solve_ivp(plant(u1, u2), (0, duration), q, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
        theta2 = q[2] + K * u1 * (np.sin(q[1] + u2 * duration) - np.sin(q[1])) / u2
        assert end[0] == pytest.approx(q[0] + u1 * duration, abs=1e-13)
        assert end[1] == pytest.approx(q[1] + u2 * duration, abs=1e-13)
        assert end[2] == pytest.approx(theta2, abs=1e-12)
        worst = max(worst, float(np.max(np.abs(end - oracle))))
    assert worst < 1e-10, worst


def test_a_loose_tolerance_is_seen_by_the_same_check(flow):
    """The negative control: at tolerance 1e-2 one long step leaves errors the oracle sees."""
    n, run = flow
    q = np.concatenate([[0.0], np.linspace(0.4, 2.6, n)])
    status, end = run(q, 15.0, -12.0, 0.5, tolerance=1e-2, max_step=0.5)
    oracle = solve_ivp(plant(15.0, -12.0), (0, 0.5), q, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    assert status == 0
    assert np.max(np.abs(end - oracle)) > 1e-8


def test_motor1_at_rest_moves_theta1_alone_and_bad_input_is_refused(flow):
    n, run = flow
    q = np.concatenate([[0.3], np.full(n, 1.0)])
    status, end = run(q, 0.0, 2.0, 0.25)
    assert status == 0
    assert end[1] == pytest.approx(1.5, abs=1e-15)
    assert np.array_equal(np.delete(end, 1), np.delete(q, 1))
    assert run(q, float("nan"), 1.0, 0.1)[0] == -1
    assert run(q, 1.0, 1.0, 10.0, max_step=0.01, max_steps=5)[0] == -2
