"""homing.c and pure.c compiled alone as a shared library, and their types for ctypes.

For the tests and benchmarks/bench_homing.py: the planner is not in the FMU yet. Standard
library only, like build_fmu.py beside it. A variables.h defining NH_JOINTS is all the C needs.
"""

from __future__ import annotations

import ctypes
import functools
import subprocess
import types as types_module
from pathlib import Path

SOURCE_DIR = Path(__file__).resolve().parent
SOURCES = ["homing.c", "flow.c", "pure.c", "integrator.c", "kinematics.c"]
JOINT1, WHEEL = 0, 1  # PureKind


def max_motions(joints: int) -> int:
    """NH_PURE_MAX_MOTIONS in homing.h for `joints` joints."""
    return 4096 if joints <= 6 else 32768


@functools.cache
def types(joints: int) -> types_module.SimpleNamespace:
    """PureRoute, PureTiming, PureCursor and HomingWork as the C code for `joints` joints lays them
    out (the route arrays' length depends on n), and their MAX_MOTIONS."""
    motions = max_motions(joints)

    class PureRoute(ctypes.Structure):
        _fields_ = [
            ("count", ctypes.c_int),
            ("kind", ctypes.c_ubyte * motions),
            ("amount", ctypes.c_double * motions),
        ]

    class PureTiming(ctypes.Structure):
        _fields_ = [("count", ctypes.c_int), ("T", ctypes.c_double), ("offset", ctypes.c_double * (motions + 1))]

    class HomingWork(ctypes.Structure):
        _fields_ = [
            *[(name, PureRoute) for name in ("start_home", "goal_home", "last", "scratch")],
            ("end_miss", ctypes.c_double),
        ]

    return types_module.SimpleNamespace(
        PureRoute=PureRoute,
        PureTiming=PureTiming,
        HomingWork=HomingWork,
        PureCursor=pure_cursor(joints),
        MAX_MOTIONS=motions,
    )


def pure_cursor(joints: int) -> type[ctypes.Structure]:
    """PureCursor for `joints` joints (its arrays have joints + 1 states)."""

    class PureCursor(ctypes.Structure):
        _fields_ = [
            ("motion", ctypes.c_int),
            ("start", ctypes.c_double * (joints + 1)),
            ("q", ctypes.c_double * (joints + 1)),
        ]

    return PureCursor


def _ratios(ratios: float | list[float] | tuple[float, ...], joints: int) -> list[float]:
    """One ratio for every disc, or one each."""
    if isinstance(ratios, int | float):
        return [float(ratios)] * (joints - 1)
    return [float(k) for k in ratios]


def compile_homing(joints: int, work: Path, compiler: str = "cc") -> ctypes.CDLL:
    """The library for `joints` joints, built in `work`, with every function's signature set;
    `lib.discs(k)` makes the disc ratios the functions take from one ratio or a list of n - 1, and
    `lib.types` holds the structures they take."""
    (work / "variables.h").write_text(f"#define NH_JOINTS {joints}\n")
    target = work / f"homing{joints}.so"
    flags = ["-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", f"-I{work}", f"-I{SOURCE_DIR}"]
    sources = [str(SOURCE_DIR / name) for name in SOURCES]
    subprocess.run([compiler, *flags, *sources, "-o", str(target), "-lm"], check=True, capture_output=True)
    lib = ctypes.CDLL(str(target))
    states = ctypes.c_double * (joints + 1)
    pair = ctypes.c_double * 2
    laid = types(joints)
    route, timing, real = ctypes.POINTER(laid.PureRoute), ctypes.POINTER(laid.PureTiming), ctypes.c_double
    out = ctypes.POINTER(ctypes.c_double)
    discs = ctypes.c_double * (joints - 1)  # Discs: k_1 .. k_{n-1}
    signatures = {
        "nh_plan_homing": (
            ctypes.c_double,
            [discs, states, states, ctypes.c_double, ctypes.c_double, ctypes.POINTER(laid.HomingWork), route],
        ),
        "nh_homing_apply": (
            ctypes.c_double,
            [discs, route, ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double, states],
        ),
        "nh_pure_time": (ctypes.c_double, [route, ctypes.c_double, pair, timing]),
        "nh_pure_peak_speeds": (None, [route, timing, pair]),
        "nh_pure_plant_error": (
            ctypes.c_double,
            [discs, route, timing, states, states, real, real, ctypes.c_long, out, states, ctypes.c_void_p],
        ),
    }
    lib.types = laid  # the structures as this library lays them out
    lib.cursor_type = laid.PureCursor  # the one class the signature below accepts
    lib.discs = lambda ratios: discs(*_ratios(ratios, joints))
    signatures["nh_pure_consistent"] = (ctypes.c_bool, [route, timing, ctypes.POINTER(lib.cursor_type)])
    for name, (result, arguments) in signatures.items():
        function = getattr(lib, name)
        function.restype = result
        function.argtypes = arguments
    return lib
