"""The generic n-joint chained form (fmu_src/chain.c, issue 13) against SymPy and the paper.

SymPy re-derives z_j as repeated Lie derivatives of theta_n along the u1 field for 2 to 6
joints, each disc with its own k_i. The C recursion (Taylor-mode arithmetic along the flow) must
agree with it at random points, and so must its input transform and its inverse (a chain of
acos). For four joints it must also be the paper's Eq. 4 and the corrected Eq. 5, as written in
the tests' independent oracle.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from native import ChainModel, compile_library
from native import chain_model as model
from native import doubles as array
from oracle import chained, u2_corrected

sp = pytest.importorskip("sympy")

MAX_JOINTS = 8


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    lib = compile_library(["chain.c"], tmp_path_factory.mktemp("chain"), "chain")
    pointer = ctypes.POINTER(ctypes.c_double)
    lib.nh_chain_coordinates.argtypes = [ctypes.POINTER(ChainModel), pointer, pointer]
    lib.nh_chain_transform.argtypes = [ctypes.POINTER(ChainModel), pointer, pointer, pointer]
    lib.nh_chain_inverse.argtypes = [ctypes.POINTER(ChainModel), pointer, pointer]
    lib.nh_chain_inverse.restype = ctypes.c_double
    return lib


def c_coordinates(chain, ks, q):
    z = array([0.0] * len(q))
    chain.nh_chain_coordinates(ctypes.byref(model(ks)), array(q), z)
    return np.array(z[:])


def c_transform(chain, ks, q):
    a, e = ctypes.c_double(), ctypes.c_double()
    chain.nh_chain_transform(ctypes.byref(model(ks)), array(q), ctypes.byref(a), ctypes.byref(e))
    return a.value, e.value


def c_inverse(chain, ks, z):
    q = array([0.0] * len(z))
    slack = chain.nh_chain_inverse(ctypes.byref(model(ks)), array(z), q)
    return np.array(q[:]), slack


def symbolic(n: int):
    """z2..z_{n+1}, a = L_f1 z2 and e = dz2/dtheta1, by SymPy, as functions of (k_i, theta_i)."""
    theta = sp.symbols(f"theta1:{n + 1}", real=True)
    ks = sp.symbols(f"k1:{n}", positive=True)

    def lie(f):  # along f1: theta_{i+1}' = k_i cos theta_i (phi does not enter the z's)
        return sum(sp.diff(f, theta[i + 1]) * ks[i] * sp.cos(theta[i]) for i in range(n - 1))

    zs = [theta[-1]]
    for _ in range(n - 1):
        zs.insert(0, lie(zs[0]))
    a, e = lie(zs[0]), sp.diff(zs[0], theta[0])
    return sp.lambdify([ks, theta], [zs, a, e], "math")


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_the_recursion_is_sympys_lie_derivatives(chain, n):
    evaluate = symbolic(n)
    rng = np.random.default_rng(n)
    for _ in range(5):
        ks = list(rng.uniform(0.3, 0.9, n - 1))
        theta = list(rng.uniform(math.radians(10), math.radians(170), n))
        q = [rng.uniform(-3, 3), *theta]
        zs, a, e = evaluate(ks, theta)
        z = c_coordinates(chain, ks, q)
        assert z[0] == q[0]
        np.testing.assert_allclose(z[1:], zs, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(c_transform(chain, ks, q), (a, e), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7, 8])
def test_the_inverse_returns_the_joints(chain, n):
    rng = np.random.default_rng(10 + n)
    for _ in range(20):
        ks = list(rng.uniform(0.3, 0.9, n - 1))
        q = [rng.uniform(-3, 3), *rng.uniform(math.radians(10), math.radians(170), n)]
        back, slack = c_inverse(chain, ks, c_coordinates(chain, ks, q))
        assert slack > 0.0
        np.testing.assert_allclose(back, q, atol=1e-9)


def test_outside_the_domain_the_inverse_says_so(chain):
    """The negative control: z4 beyond k (|cos theta3| > 1) is no configuration."""
    ks = [0.5844] * 3
    z = c_coordinates(chain, ks, [0.0, 1.0, 1.2, 1.4, 0.5])
    z[3] = 1.5 * ks[2]
    _, slack = c_inverse(chain, ks, z)
    assert slack < 0.0


def test_four_joints_are_the_papers_eq4_and_the_corrected_eq5(chain):
    k = 0.5844
    rng = np.random.default_rng(4)
    for _ in range(10):
        theta = rng.uniform(math.radians(10), math.radians(170), 4)
        q = [0.3, *theta]
        np.testing.assert_allclose(c_coordinates(chain, [k] * 3, q)[1:], chained(k, theta), rtol=1e-12, atol=1e-15)
        a, e = c_transform(chain, [k] * 3, q)
        u1, v2 = 0.7, 0.01
        np.testing.assert_allclose((v2 - a * u1) / e, u2_corrected(k, theta, u1, v2), rtol=1e-11)


class ChainPoint(ctypes.Structure):
    _fields_ = [
        ("cosine", ctypes.c_double * (MAX_JOINTS - 1)),
        ("sine", ctypes.c_double * (MAX_JOINTS - 1)),
        ("worst", ctypes.c_double),
        ("a", ctypes.c_double),
        ("e", ctypes.c_double),
    ]


def c_point(chain, ks, z, transform=True):
    point = ChainPoint()
    chain.nh_chain_point.argtypes = [
        ctypes.POINTER(ChainModel),
        ctypes.POINTER(ctypes.c_double),
        ctypes.c_bool,
        ctypes.POINTER(ChainPoint),
    ]
    chain.nh_chain_point.restype = ctypes.c_bool
    inside = chain.nh_chain_point(ctypes.byref(model(ks)), array(z), transform, ctypes.byref(point))
    return inside, point


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7, 8])
def test_the_point_solve_from_z_agrees_with_the_configuration(chain, n):
    """From z alone (no trigonometry) the cosines, sines and the input transform must be those
    computed from the joints: two generated functions, one from each side of the map."""
    rng = np.random.default_rng(20 + n)
    for _ in range(20):
        ks = list(rng.uniform(0.3, 0.9, n - 1))
        # (near a singular angle the inverse is ill-conditioned: a cosine is a quotient by the
        # product of the later sines)
        q = [rng.uniform(-3, 3), *rng.uniform(math.radians(10), math.radians(170), n)]
        inside, point = c_point(chain, ks, c_coordinates(chain, ks, q))
        assert inside
        np.testing.assert_allclose(point.cosine[: n - 1], np.cos(q[1:n]), atol=1e-10)
        np.testing.assert_allclose(point.sine[: n - 1], np.sin(q[1:n]), atol=1e-8)
        assert point.worst == pytest.approx(max(np.cos(q[1:n]) ** 2), abs=1e-10)
        np.testing.assert_allclose((point.a, point.e), c_transform(chain, ks, q), rtol=1e-7, atol=1e-13)


def test_a_vanished_sine_leaves_the_earlier_cosines_undefined(chain):
    """z_n = k_{n-1} puts theta_{n-1} at 0: its sine vanishes, so theta_{n-2} cannot be read
    (the reported worst squared cosine is the undefined marker 4); just inside, it can."""
    ks = [0.5844] * 4
    z = c_coordinates(chain, ks, [0.0, 1.0, 1.2, 1.4, math.acos(0.999), 0.5])
    inside, point = c_point(chain, ks, z)
    assert inside and point.cosine[3] == pytest.approx(0.999)
    z[4] = ks[3]
    inside, point = c_point(chain, ks, z)
    assert not inside and point.worst == 4.0 and math.isnan(point.a)


SCAN_WIDTH = 4  # chain.h's NH_CHAIN_SCAN_WIDTH


def c_scan(chain, ks, rows, v1, v2):
    """nh_chain_scan on SCAN_WIDTH points of z (rows of n + 1 coordinates), each with its v1, v2."""
    stride = len(rows[0])
    z = array([value for row in rows for value in row])
    worst, u2 = array([0.0] * SCAN_WIDTH), array([0.0] * SCAN_WIDTH)
    pointer = ctypes.POINTER(ctypes.c_double)
    chain.nh_chain_scan.argtypes = [ctypes.POINTER(ChainModel), pointer, ctypes.c_int, *[pointer] * 4]
    chain.nh_chain_scan(ctypes.byref(model(ks)), z, stride, array(v1), array(v2), worst, u2)
    return list(worst), list(u2)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 8])
def test_the_scan_of_four_points_at_once_is_each_points_solve_to_the_bit(chain, n):
    """The scans and the verification solve four points interleaved (their chains of divisions
    overlap): each lane must give its own point's worst squared cosine and u2, bit for bit,
    whether the point is inside the domain, outside it or where a cosine is undefined (u2 is
    then 0)."""
    rng = np.random.default_rng(40 + n)
    ks = list(rng.uniform(0.3, 0.9, n - 1))
    kinds = set()
    for _ in range(30):
        rows, v2 = [], list(rng.uniform(-2, 2, SCAN_WIDTH))
        for _ in range(SCAN_WIDTH):
            q = [rng.uniform(-3, 3), *rng.uniform(math.radians(5), math.radians(175), n)]
            z = c_coordinates(chain, ks, q)
            roll = rng.uniform()
            if roll < 0.25:  # outside: theta1's cosine beyond 1 (the later joints' stay defined)
                z[1] += rng.choice([-1.0, 1.0]) * rng.uniform(5.0, 50.0)
            elif roll < 0.35:  # theta_{n-1} at 0: the earlier cosines undefined
                z[n - 1] = ks[-1]
            rows.append(list(z))
        v1 = list(rng.uniform(-1, 1, SCAN_WIDTH))
        worst, u2 = c_scan(chain, ks, rows, v1, v2)
        for p, row in enumerate(rows):
            inside, point = c_point(chain, ks, row)
            kinds.add("inside" if inside else ("undefined" if point.worst == 4.0 else "outside"))
            assert worst[p] == point.worst
            assert u2[p] == ((v2[p] - point.a * v1[p]) / point.e if inside else 0.0)
    assert kinds == {"inside", "outside", "undefined"} or n == 2  # (two joints: nothing to undefine)
    # the negative control: the lanes are not interchangeable
    rows = [list(c_coordinates(chain, ks, [0.0, *rng.uniform(0.5, 2.5, n)])) for _ in range(SCAN_WIDTH)]
    worst, _ = c_scan(chain, ks, rows, [0.5] * SCAN_WIDTH, [0.1] * SCAN_WIDTH)
    assert len(set(worst)) == SCAN_WIDTH
    assert worst[::-1] != [c_point(chain, ks, row)[1].worst for row in rows]
