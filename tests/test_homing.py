"""Routes of pure motions through the home configuration (fmu_src/homing.c) for 4 to 6 joints,
checked by an independent integration: SciPy's DOP853 turns each motion (joint 1 alone, or the
wheel with joint 1 held) and must land on the goal within 1e-9 rad with every joint 1..n-1
inside the clearance at every sample. A negative control perturbs one wheel motion by 1e-6 rad
and must then miss."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from native import compile_library
from scipy.integrate import solve_ivp

K = 0.5844
CLEARANCE = math.radians(2.0)
MAX_MOTIONS = 4096  # NH_PURE_MAX_MOTIONS in homing.h
JOINT1, WHEEL = 0, 1


class PureRoute(ctypes.Structure):
    _fields_ = [
        ("count", ctypes.c_int),
        ("kind", ctypes.c_ubyte * MAX_MOTIONS),
        ("amount", ctypes.c_double * MAX_MOTIONS),
    ]


class HomingWork(ctypes.Structure):
    _fields_ = [(name, PureRoute) for name in ("start_home", "goal_home", "last", "scratch", "prefix")]


@pytest.fixture(scope="module", params=[4, 5, 6], ids=lambda n: f"{n}joints")
def homing(request, tmp_path_factory):
    n = request.param
    work = tmp_path_factory.mktemp(f"homing{n}")
    (work / "variables.h").write_text(f"#define NH_JOINTS {n}\n")
    lib = compile_library(["homing.c", "flow.c"], work, "homing")
    states = ctypes.c_double * (n + 1)
    lib.nh_plan_homing.restype = ctypes.c_double
    lib.nh_plan_homing.argtypes = [ctypes.c_double, states, states, ctypes.c_double, ctypes.c_double]
    lib.nh_plan_homing.argtypes += [ctypes.POINTER(HomingWork), ctypes.POINTER(PureRoute)]
    space, route = HomingWork(), PureRoute()

    def plan(q_start, q_goal):
        margin = lib.nh_plan_homing(K, states(*q_start), states(*q_goal), math.sin(CLEARANCE), 1e-13, space, route)
        motions = [(int(route.kind[i]), float(route.amount[i])) for i in range(route.count)]
        return margin, motions

    return n, plan


def wheel_field(_phi, q):
    dq = np.zeros_like(q)
    dq[0] = 1.0
    dq[2:] = K * np.cos(q[1:-1])
    return dq


def replay(q_start, motions):
    """The motions by SciPy: (the end, the smallest distance of joints 1..n-1 to the clearance)."""
    q = np.array(q_start, dtype=float)
    room = math.inf
    for kind, amount in motions:
        if kind == JOINT1:
            q[1] += amount
            samples = q[:, None]
        else:
            run = solve_ivp(wheel_field, (0.0, amount), q, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
            samples = run.sol(np.linspace(0.0, amount, 24))
            q = run.y[:, -1]
        inner = samples[1:-1]
        room = min(room, float(np.min(inner - CLEARANCE)), float(np.min(math.pi - CLEARANCE - inner)))
    return q, room


def pairs(n, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        start = np.concatenate([[0.0], np.radians(rng.uniform(10, 170, n))])
        goal = np.concatenate([[0.0], np.radians(rng.uniform(10, 170, n))])
        yield start, goal


def test_routes_reach_the_goal_inside_the_clearance(homing):
    n, plan = homing
    planned = 0
    for start, goal in pairs(n, 8, seed=n):
        margin, motions = plan(start, goal)
        if margin < 0:
            continue
        planned += 1
        end, room = replay(start, motions)
        assert np.max(np.abs(end[1:] - goal[1:])) < 1e-9
        assert room > 0.0
        # Joint 1's own motions add up to its displacement; the wheel's do not (phi is free).
        assert sum(a for kind, a in motions if kind == JOINT1) == pytest.approx(goal[1] - start[1], abs=1e-12)
    # On these seeds: all 8 pairs for four and five joints, 5 of 8 for six (36 of 40 on three other
    # seeds each; the README's table has the shares on 300 pairs).
    assert planned >= {4: 8, 5: 8, 6: 5}[n]


def test_a_perturbed_motion_misses(homing):
    n, plan = homing
    start, goal, motions = next((s, g, m) for s, g in pairs(n, 8, seed=n) for margin, m in [plan(s, g)] if margin >= 0)
    wheel = next(i for i, (kind, _) in enumerate(motions) if kind == WHEEL)
    motions[wheel] = (WHEEL, motions[wheel][1] + 1e-6)
    end, _ = replay(start, motions)
    assert np.max(np.abs(end[1:] - goal[1:])) > 1e-8


def test_joint1_stays_inside_and_start_inside_clearance_is_refused(homing):
    n, plan = homing
    start, goal = next(pairs(n, 1, seed=n + 10))
    start[2] = math.radians(1.0)  # joint 2 inside the clearance already
    margin, _ = plan(start, goal)
    assert margin < 0
