"""The closed form for n joints (issue 13): a polynomial of degree n-1 in s = b1 T, all real roots.

SymPy eliminates the n-1 coefficients of v2 from the n end conditions and must find the formula
of docs/planners.md. The C root finder must return the roots of polynomials built from known
roots. And each n's FMU, given a goal whose polynomial has n-1 chosen roots, must report all of
them and plan with one.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from native import ChainModel, chain_model, compile_library, doubles

from nhstudy import Case, Manipulator

K = 0.5844


def closed_form(n: int, z_start, z_goal) -> list:
    """Coefficients of s^0 .. s^(n-1): sum_m (N+m)!/((N-m)! m!) s^(N-m) (z_{m+2,i} + (-1)^(m+N+1) z_{m+2,f})."""
    N = n - 1
    coefficients = [0] * (N + 1)
    for m in range(N + 1):
        weight = math.factorial(N + m) // (math.factorial(N - m) * math.factorial(m))
        coefficients[N - m] = weight * (z_start[m] + (-1) ** (m + N + 1) * z_goal[m])
    return coefficients


@pytest.mark.parametrize("n", range(2, 8))
def test_the_closed_form_is_the_elimination_of_v2(n):
    sp = pytest.importorskip("sympy")
    s, t = sp.symbols("s t")
    zi, zf = sp.symbols(f"zi2:{n + 2}"), sp.symbols(f"zf2:{n + 2}")
    b = sp.symbols(f"b2:{n + 1}")  # v2's n-1 coefficients, with T = 1 (so b1 = s)
    v2 = sum(coefficient * t**p for p, coefficient in enumerate(b))
    z = [zi[0] + sp.integrate(v2, (t, 0, t))]
    for c in range(1, n):
        z.append(zi[c] + s * sp.integrate(z[-1], (t, 0, t)))  # z_{c+2}' = z_{c+1} v1
    equations = [sp.expand(zc.subs(t, 1) - zf[c]) for c, zc in enumerate(z)]
    matrix, rhs = sp.linear_eq_to_matrix(equations, b)
    determinant = sp.expand(matrix.row_join(rhs).det())  # zero exactly where the n equations agree
    formula = sum(c * s**p for p, c in enumerate(closed_form(n, zi, zf)))
    ratio = sp.simplify(determinant / formula)
    assert ratio.free_symbols <= {s}, ratio  # the same polynomial, up to a power of s and a number
    assert sp.simplify(determinant - ratio * formula) == 0


@pytest.fixture(scope="module")
def linalg(tmp_path_factory):
    lib = compile_library(["linalg.c"], tmp_path_factory.mktemp("linalg"), "linalg")
    pointer = ctypes.POINTER(ctypes.c_double)
    lib.nh_real_roots_polynomial.argtypes = [pointer, ctypes.c_int, pointer]
    lib.nh_real_roots_polynomial.restype = ctypes.c_int
    return lib


def c_roots(linalg, coefficients) -> np.ndarray:
    roots = doubles([0.0] * len(coefficients))
    count = linalg.nh_real_roots_polynomial(doubles(list(coefficients)), len(coefficients) - 1, roots)
    return np.array(roots[:count])


@pytest.mark.parametrize("degree", [4, 5, 6, 7])
def test_every_real_root_is_found(linalg, degree):
    rng = np.random.default_rng(degree)
    for _ in range(50):
        complex_pairs = int(rng.integers(0, degree // 2 + 1))
        real = np.sort(rng.uniform(-30, 30, degree - 2 * complex_pairs))
        if len(real) > 1 and np.min(np.diff(real)) < 1e-3:
            continue  # nearly double roots are a different (ill-conditioned) question
        polynomial = np.poly1d(real, r=True) * rng.uniform(0.1, 10.0)
        for _ in range(complex_pairs):  # (x - a)^2 + b^2 with b > 0: no real root
            a, b = rng.uniform(-5, 5), rng.uniform(0.5, 30)
            polynomial *= np.poly1d([1.0, -2 * a, a * a + b * b])
        found = c_roots(linalg, polynomial.coeffs[::-1])
        expected = np.sort(np.real(polynomial.roots[np.abs(np.imag(polynomial.roots)) < 1e-9]))
        assert len(found) == len(expected) == len(real)
        np.testing.assert_allclose(found, real, rtol=1e-9, atol=1e-9)


def test_a_polynomial_without_real_roots_has_none(linalg):
    """The negative control: x^6 + 1 and (x^2 + 1)(x^2 + 4) have no real root; x^4 - 5x^2 + 4 has four."""
    assert len(c_roots(linalg, [1, 0, 0, 0, 0, 0, 1])) == 0
    assert len(c_roots(linalg, [4, 0, 5, 0, 1])) == 0
    np.testing.assert_allclose(c_roots(linalg, [4, 0, -5, 0, 1]), [-2, -1, 1, 2], atol=1e-12)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    lib = compile_library(["chain.c"], tmp_path_factory.mktemp("chain"), "chain")
    pointer = ctypes.POINTER(ctypes.c_double)
    lib.nh_chain_coordinates.argtypes = [ctypes.POINTER(ChainModel), pointer, pointer]
    lib.nh_chain_inverse.argtypes = [ctypes.POINTER(ChainModel), pointer, pointer]
    lib.nh_chain_inverse.restype = ctypes.c_double
    return lib


def goal_with_roots(chain, n: int, start: np.ndarray, roots: np.ndarray) -> np.ndarray | None:
    """The goal whose closed-form polynomial from `start` is a multiple of prod (s - r): each
    coefficient holds one goal coordinate, so the goal's z follows; None if that is no configuration."""
    model = chain_model([K] * (n - 1))
    z_start = doubles([0.0] * (n + 1))
    chain.nh_chain_coordinates(ctypes.byref(model), doubles([0.0, *start]), z_start)
    zi = np.array(z_start[1:])
    wanted = np.poly1d(roots, r=True).coeffs[::-1]  # s^0 .. s^(n-1)
    N = n - 1
    for scale in (1e-3, 1e-2, 1e-1, 1e-4):
        z_goal = [0.0] * (n + 1)
        for m in range(N + 1):
            weight = math.factorial(N + m) / (math.factorial(N - m) * math.factorial(m))
            sign = (-1) ** (m + N + 1)
            z_goal[m + 1] = sign * (scale * wanted[N - m] / weight - zi[m])
        q = doubles([0.0] * (n + 1))
        if chain.nh_chain_inverse(ctypes.byref(model), doubles(z_goal), q) > 0.05:
            return np.array(q[1:])
    return None


@pytest.mark.parametrize("n", range(2, 9))
def test_each_joint_count_finds_all_roots_of_a_constructed_case(chain, n):
    rng = np.random.default_rng(100 + n)
    roots = np.linspace(-6.0, 6.0, n - 1) + 0.37  # distinct, none at zero
    for _ in range(200):
        start = rng.uniform(math.radians(40), math.radians(140), n)
        goal = goal_with_roots(chain, n, start, roots)
        if goal is not None:
            break
    assert goal is not None, "no constructed goal inside the domain"
    with Manipulator(joints=n) as manipulator:
        assert manipulator.joints == n
        plan = manipulator.start(Case(tuple(start), tuple(goal), method="exact", T=20.0))
    assert plan.root_count == n - 1
    assert np.min(np.abs(roots - plan.s)) < 1e-6 * max(1.0, abs(plan.s))
    assert len(plan.b) == n


def test_multiple_roots_are_counted_once(linalg):
    """(x-1)^2 (x-2)^2 (x-3) and (x-1)^4 (x-2)(x-3)(x-4): a touching root is one root, not a
    bracketed one beside it (found by review: 0.99999998 and 1 both came back)."""
    for roots, distinct in (([1, 1, 2, 2, 3], [1, 2, 3]), ([1, 1, 1, 1, 2, 3, 4], [1, 2, 3, 4])):
        found = c_roots(linalg, np.poly1d(roots, r=True).coeffs[::-1])
        assert len(found) == len(distinct)
        np.testing.assert_allclose(found, distinct, atol=1e-3)
