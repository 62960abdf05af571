"""Property-based fuzzing of the FMI 2 entry points through ctypes: random values (NaN, inf, 0,
huge, negative), random call sequences, NULL pointers. No call may crash, every status must be a
valid fmi2Status, and every error must come with a logged message."""

from __future__ import annotations

import ctypes
import math
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

CALLS = {"count": 0}
NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 1e-300, -1.0, math.pi, 0.5844, 20.0]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-10.0, max_value=100.0),
)
INTEGERS = st.one_of(st.sampled_from([-(2**31), -1, 0, 1, 2, 3, 50, 1001, 2**31 - 1]),
                     st.integers(min_value=-5, max_value=300))
STEP_SIZES = st.one_of(st.sampled_from([math.nan, math.inf, -1.0, 0.0, 1e300, 1e-12]),
                       st.floats(min_value=-1.0, max_value=25.0))
REFERENCES = st.one_of(st.integers(min_value=0, max_value=80), st.sampled_from([2**31, 2**32 - 1]))
OPERATION = st.one_of(
    st.tuples(st.just("setReal"), st.lists(REFERENCES, max_size=4), st.lists(NUMBERS, min_size=4, max_size=4)),
    st.tuples(st.just("setInteger"), st.lists(REFERENCES, max_size=4), st.lists(INTEGERS, min_size=4, max_size=4)),
    st.tuples(st.just("setBoolean"), st.lists(REFERENCES, max_size=2), st.lists(st.booleans(), min_size=2,
                                                                                   max_size=2)),
    st.tuples(st.just("getReal"), st.lists(REFERENCES, max_size=6)),
    st.tuples(st.just("getInteger"), st.lists(REFERENCES, max_size=3)),
    st.tuples(st.just("getBoolean"), st.lists(REFERENCES, max_size=3)),
    st.tuples(st.just("setupExperiment"), st.booleans(), NUMBERS, NUMBERS, st.booleans(), NUMBERS),
    st.tuples(st.just("enterInitializationMode")),
    st.tuples(st.just("exitInitializationMode")),
    st.tuples(st.just("doStep"), st.one_of(NUMBERS, st.just("now")), STEP_SIZES),
    st.tuples(st.just("reset")),
    st.tuples(st.just("terminate")),
    st.tuples(st.just("state")),
    st.tuples(st.just("null")),
    st.tuples(st.just("modelExchange"), NUMBERS),
)


class Library:
    """The FMU's binary through raw ctypes, with a logger that records (status, message)."""

    def __init__(self, fmu_file, tmp_path):
        md = read_model_description(str(fmu_file))
        with zipfile.ZipFile(fmu_file) as archive:
            archive.extractall(tmp_path)
        binary = next((tmp_path / "binaries").rglob("nhstudy.*"))
        self.dll = ctypes.CDLL(str(binary))
        self.guid = md.guid.encode()
        self.log: list[tuple[int, str]] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, name, status, category, message: self.log.append((status, message.decode())))
        for name in ("fmi2Instantiate",):
            getattr(self.dll, name).restype = ctypes.c_void_p
        self.double = ctypes.c_double

    def instantiate(self, kind: int = 1):
        return self.dll.fmi2Instantiate(b"fuzz", kind, self.guid, b"file:///nowhere", ctypes.byref(self.callbacks),
                                        0, 1)


def call(lib: Library, instance, operation) -> int:
    """One operation: returns the fmi2Status (or -1 for calls that return nothing)."""
    name = operation[0]
    c = ctypes.c_void_p(instance)
    d = ctypes.c_double
    if name in ("setReal", "setInteger", "setBoolean"):
        references, values = operation[1], operation[2][: len(operation[1])]
        kind = {"setReal": d, "setInteger": ctypes.c_int, "setBoolean": ctypes.c_int}[name]
        array = (kind * max(1, len(values)))(*[int(v) if kind is not d else v for v in values])
        vr = (ctypes.c_uint * max(1, len(references)))(*references)
        return getattr(lib.dll, f"fmi2{name[0].upper()}{name[1:]}")(c, vr, ctypes.c_size_t(len(references)), array)
    if name in ("getReal", "getInteger", "getBoolean"):
        references = operation[1]
        kind = d if name == "getReal" else ctypes.c_int
        out = (kind * max(1, len(references)))()
        vr = (ctypes.c_uint * max(1, len(references)))(*references)
        return getattr(lib.dll, f"fmi2{name[0].upper()}{name[1:]}")(c, vr, ctypes.c_size_t(len(references)), out)
    if name == "setupExperiment":
        _, tolerance_defined, tolerance, start, stop_defined, stop = operation
        return lib.dll.fmi2SetupExperiment(c, int(tolerance_defined), d(tolerance), d(start), int(stop_defined),
                                           d(stop))
    if name in ("enterInitializationMode", "exitInitializationMode", "reset", "terminate"):
        return getattr(lib.dll, f"fmi2{name[0].upper()}{name[1:]}")(c)
    if name == "doStep":
        current = operation[1]
        if current == "now":
            status = ctypes.c_double()
            lib.dll.fmi2GetRealStatus(c, 2, ctypes.byref(status))  # fmi2LastSuccessfulTime
            current = status.value
        return lib.dll.fmi2DoStep(c, d(current), d(operation[2]), 1)
    if name == "state":
        state = ctypes.c_void_p()
        status = lib.dll.fmi2GetFMUstate(c, ctypes.byref(state))
        if status == 0:
            size = ctypes.c_size_t()
            lib.dll.fmi2SerializedFMUstateSize(c, state, ctypes.byref(size))
            buffer = (ctypes.c_char * size.value)()
            lib.dll.fmi2SerializeFMUstate(c, state, buffer, size)
            status = max(status, lib.dll.fmi2SetFMUstate(c, state))
            lib.dll.fmi2FreeFMUstate(c, ctypes.byref(state))
            CALLS["count"] += 4
        return status
    if name == "null":  # NULL arrays with a non-zero count, NULL out-pointers
        statuses = [lib.dll.fmi2GetReal(c, None, ctypes.c_size_t(3), None),
                    lib.dll.fmi2SetReal(c, None, ctypes.c_size_t(1), None),
                    lib.dll.fmi2GetFMUstate(c, None),
                    lib.dll.fmi2GetStatus(c, 0, None)]
        CALLS["count"] += 3
        return max(statuses)
    if name == "modelExchange":  # ME entry points on a CS instance
        return lib.dll.fmi2SetTime(c, d(operation[1]))
    raise AssertionError(name)


@pytest.fixture(scope="module")
def library(fmu_file, tmp_path_factory):
    return Library(fmu_file, tmp_path_factory.mktemp("fuzz"))


def test_random_call_sequences_never_crash_and_always_explain_errors(library):
    lib = library
    for name in ("fmi2DoStep",):
        getattr(lib.dll, name).argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]

    @settings(max_examples=1000, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(st.lists(OPERATION, min_size=10, max_size=60))
    def sequence(operations):
        instance = lib.instantiate()
        assert instance
        try:
            for operation in operations:
                before = len(lib.log)
                status = call(lib, instance, operation)
                CALLS["count"] += 1
                assert status in (0, 1, 2, 3, 4), (operation, status)
                if status >= 3:
                    errors = [m for s, m in lib.log[before:] if s >= 3]
                    assert errors and all(m.strip() for m in errors), (operation, lib.log[before:])
        finally:
            lib.dll.fmi2FreeInstance(ctypes.c_void_p(instance))

    sequence()
    print(f"fuzz: {CALLS['count']} FMI calls")
    assert CALLS["count"] >= 10_000, CALLS["count"]


def test_bad_instantiation_is_refused_with_a_message(library):
    lib = library
    before = len(lib.log)
    assert not lib.dll.fmi2Instantiate(b"x", 1, b"{wrong-guid}", b"", ctypes.byref(lib.callbacks), 0, 0)
    assert "does not match" in lib.log[-1][1]
    assert not lib.dll.fmi2Instantiate(b"", 1, lib.guid, b"", ctypes.byref(lib.callbacks), 0, 0)
    assert not lib.dll.fmi2Instantiate(b"x", 7, lib.guid, b"", ctypes.byref(lib.callbacks), 0, 0)
    assert not lib.dll.fmi2Instantiate(b"x", 1, lib.guid, b"", None, 0, 0)  # nowhere to log: just NULL
    assert len(lib.log) - before == 3
    # A NULL instance is refused without a crash (there is no logger to tell).
    assert lib.dll.fmi2DoStep(None, ctypes.c_double(0.0), ctypes.c_double(0.1), 1) == 3
