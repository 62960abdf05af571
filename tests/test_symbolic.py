"""SymPy re-derives the chained form and the input transform and checks the C formulas."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import experiment
from oracle import integrate_plant, u2_as_printed

from nhstudy import Case

sp = pytest.importorskip("sympy")

k, phi, t1, t2, t3, t4, u1, u2 = sp.symbols("k phi theta1 theta2 theta3 theta4 u1 u2", real=True)
q = sp.Matrix([phi, t1, t2, t3, t4])
p1 = sp.Matrix([1, 0, k * sp.cos(t1), k * sp.cos(t2), k * sp.cos(t3)])
p2 = sp.Matrix([0, 1, 0, 0, 0])


def lie(f, vector):
    return (sp.Matrix([f]).jacobian(q) * vector)[0]


def chained_symbolic():
    """z5 = th4 and each z_{i-1} = L_{p1} z_i (docs/model.md), so that z_{i+1}' = z_i u1."""
    z5 = t4
    z4 = lie(z5, p1)  # k cos th3
    z3 = lie(z4, p1)  # -k^2 sin th3 cos th2
    z2 = lie(z3, p1)  # k^3 (...)
    return [sp.simplify(z) for z in (z2, z3, z4, z5)]


def test_chain_is_the_papers_eq4():
    z2, z3, z4, z5 = chained_symbolic()
    c1, c2, c3, s2, s3 = sp.cos(t1), sp.cos(t2), sp.cos(t3), sp.sin(t2), sp.sin(t3)
    assert sp.simplify(z4 - k * c3) == 0
    assert sp.simplify(z3 + k**2 * c2 * s3) == 0
    assert sp.simplify(z2 - k**3 * (c1 * s2 * s3 - c2**2 * c3)) == 0
    for z in (z3, z4, z5):  # the chain: no coordinate but z2 is moved by u2
        assert sp.simplify(lie(z, p2)) == 0


def test_input_transform_is_the_corrected_eq5():
    z2 = chained_symbolic()[0]
    v2 = sp.expand(lie(z2, p1) * u1 + lie(z2, p2) * u2)
    c1, c2, c3 = sp.cos(t1), sp.cos(t2), sp.cos(t3)
    s1, s2, s3 = sp.sin(t1), sp.sin(t2), sp.sin(t3)
    corrected = k**4 * c2 * (c1**2 * s3 + 3 * c1 * s2 * c3 + c2**2 * s3) * u1 - k**3 * s1 * s2 * s3 * u2
    assert sp.simplify(v2 - corrected) == 0
    printed = k**4 * c2 * (3 * c1 * s2 * s3 + s3 * c2**2 + s3 * c2**2) * u1 - k**3 * s1 * s2 * s3 * u2
    assert sp.simplify(v2 - printed) != 0


def random_configurations(count: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(np.radians(10), np.radians(170), size=(count, 4))


def test_c_chained_coordinates_and_transform_match_sympy(manipulator):
    """At random start points, the FMU's z(0) (C's Eq. 4) and u2(0) (C's inverse transform)."""
    z_funcs = sp.lambdify((k, t1, t2, t3, t4), chained_symbolic(), "numpy")
    z2 = chained_symbolic()[0]
    v2_func = sp.lambdify((k, t1, t2, t3, t4, u1, u2), lie(z2, p1) * u1 + lie(z2, p2) * u2, "numpy")
    checked = 0
    for theta in random_configurations(12):
        goal = np.clip(theta + 0.05, 0.1, 3.0)
        kk = 0.3 + 0.6 * theta[0] / np.pi
        result = manipulator.run(
            Case(theta_start=tuple(theta), theta_goal=tuple(goal), k=kk, method="exact"), output_interval=1.0
        )
        first = result.samples[0]
        fmu_z = [first[result.columns.index(f"z{c}")] for c in (2, 3, 4, 5)]
        np.testing.assert_allclose(fmu_z, z_funcs(kk, *theta), rtol=1e-12, atol=1e-14)
        if result.plan.feasible:
            # v2(0) = b2 by construction; the C transform must give it back from u1(0), u2(0).
            u1_0 = first[result.columns.index("u1_command")]
            u2_0 = first[result.columns.index("u2_command")]
            assert v2_func(kk, *theta, u1_0, u2_0) == pytest.approx(result.plan.b[1], rel=1e-9, abs=1e-15)
            checked += 1
    assert checked >= 3


def test_printed_eq5_does_not_reach_the_goal(manipulator):
    case = experiment(1, tolerance=1e-12)
    result = manipulator.run(case)
    times = result.column("time")
    start = np.array(case.theta_start)
    # Loose tolerance is enough to show a miss of degrees, and keeps the stiff wrong run short.
    wrong = integrate_plant(case.k, result.plan.b, start, case.T, times, transform=u2_as_printed, rtol=1e-8)
    right = integrate_plant(case.k, result.plan.b, start, case.T, times)
    goal = np.array(case.theta_goal)
    assert np.max(np.abs(np.degrees(right[-1, 1:] - goal))) < 1e-6
    assert np.max(np.abs(np.degrees(wrong[-1, 1:] - goal))) > 0.1
