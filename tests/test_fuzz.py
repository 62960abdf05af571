"""Property-based fuzzing of the FMI 2 and FMI 3 entry points through ctypes: random values (NaN,
inf, 0, huge, negative), random call sequences on Co-Simulation and Model Exchange instances,
NULL pointers, foreign FMU-state pointers. No call may crash, every status must be a valid
status, and every error must come with a logged message."""

from __future__ import annotations

import ctypes
import math
import zipfile
from typing import Any

import pytest
from fmpy import read_model_description

from nhstudy.fmu import fmu_path

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 1e-300, -1.0, math.pi, 0.5844, 20.0]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-10.0, max_value=100.0),
)
INTEGERS = st.one_of(
    st.sampled_from([-(2**31), -1, 0, 1, 2, 3, 50, 1001, 2**31 - 1]), st.integers(min_value=-5, max_value=300)
)
STEP_SIZES = st.one_of(
    st.sampled_from([math.nan, math.inf, -1.0, 0.0, 1e300, 1e-12]), st.floats(min_value=-1.0, max_value=25.0)
)
REFERENCES = st.one_of(st.integers(min_value=0, max_value=130), st.sampled_from([2**31, 2**32 - 1]))
OPERATION = st.one_of(
    st.tuples(st.just("setReal"), st.lists(REFERENCES, max_size=4), st.lists(NUMBERS, min_size=4, max_size=4)),
    st.tuples(st.just("setInteger"), st.lists(REFERENCES, max_size=4), st.lists(INTEGERS, min_size=4, max_size=4)),
    st.tuples(st.just("setEnumeration"), st.lists(REFERENCES, max_size=2), st.lists(INTEGERS, min_size=2, max_size=2)),
    st.tuples(st.just("setBoolean"), st.lists(REFERENCES, max_size=2), st.lists(st.booleans(), min_size=2, max_size=2)),
    st.tuples(st.just("getReal"), st.lists(REFERENCES, max_size=6)),
    st.tuples(st.just("getInteger"), st.lists(REFERENCES, max_size=3)),
    st.tuples(st.just("getEnumeration"), st.lists(REFERENCES, max_size=3)),
    st.tuples(st.just("getBoolean"), st.lists(REFERENCES, max_size=3)),
    st.tuples(st.just("setupExperiment"), st.booleans(), NUMBERS, NUMBERS, st.booleans(), NUMBERS),
    st.tuples(st.just("enterInitializationMode"), st.booleans(), NUMBERS, NUMBERS, st.booleans(), NUMBERS),
    st.tuples(st.just("exitInitializationMode")),
    st.tuples(st.just("doStep"), st.one_of(NUMBERS, st.just("now")), STEP_SIZES),
    st.tuples(st.just("reset")),
    st.tuples(st.just("terminate")),
    st.tuples(st.just("state")),
    st.tuples(st.just("foreignState")),
    st.tuples(st.just("null")),
    st.tuples(st.just("enterEventMode")),
    st.tuples(st.just("updateDiscreteStates")),
    st.tuples(st.just("enterContinuousTimeMode")),
    st.tuples(st.just("setTime"), NUMBERS),
    st.tuples(st.just("setStates"), st.integers(min_value=0, max_value=7), NUMBERS),
    st.tuples(st.just("getDerivatives"), st.integers(min_value=0, max_value=7)),
    st.tuples(st.just("completedIntegratorStep")),
)

LOGGER2 = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
LOGGER3 = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)


class Callbacks2(ctypes.Structure):
    _fields_ = [
        ("logger", LOGGER2),
        ("allocateMemory", ctypes.c_void_p),
        ("freeMemory", ctypes.c_void_p),
        ("stepFinished", ctypes.c_void_p),
        ("componentEnvironment", ctypes.c_void_p),
    ]


class Library:
    """One FMU's binary through raw ctypes, FMI 2 or FMI 3, with a logger that records (status, message)."""

    def __init__(self, fmi_version: int, tmp_path):
        fmu_file = fmu_path(fmi_version)
        md = read_model_description(str(fmu_file))
        with zipfile.ZipFile(fmu_file) as archive:
            archive.extractall(tmp_path)
        binary = next((tmp_path / "binaries").rglob("nhstudy.*"))
        self.version = fmi_version
        self.dll = ctypes.CDLL(str(binary))
        self.token = (md.guid if fmi_version == 2 else md.instantiationToken).encode()
        self.log: list[tuple[int, str]] = []
        self.calls = 0
        d, v = ctypes.c_double, ctypes.c_void_p
        if fmi_version == 2:
            self.logger = LOGGER2(
                lambda env, name, status, category, message: self.log.append((status, message.decode()))
            )
            self.callbacks = Callbacks2(logger=self.logger)
            self.dll.fmi2Instantiate.restype = v
            self.dll.fmi2DoStep.argtypes = [v, d, d, ctypes.c_int]
        else:
            self.logger = LOGGER3(lambda env, status, category, message: self.log.append((status, message.decode())))
            for name in ("fmi3InstantiateCoSimulation", "fmi3InstantiateModelExchange"):
                getattr(self.dll, name).restype = v
            self.dll.fmi3DoStep.argtypes = [v, d, d, ctypes.c_bool, v, v, v, v]
            self.dll.fmi3EnterInitializationMode.argtypes = [v, ctypes.c_bool, d, d, ctypes.c_bool, d]

    def fn(self, name: str) -> Any:
        """fmi2<Name> or fmi3<Name>."""
        return getattr(self.dll, f"fmi{self.version}{name[0].upper()}{name[1:]}")

    def instantiate(self, model_exchange: bool = False, token: bytes | None = None, name: bytes = b"fuzz"):
        token = self.token if token is None else token
        if self.version == 2:
            return self.dll.fmi2Instantiate(
                name, 0 if model_exchange else 1, token, b"file:///nowhere", ctypes.byref(self.callbacks), 0, 1
            )
        if model_exchange:
            return self.dll.fmi3InstantiateModelExchange(name, token, None, False, True, None, self.logger)
        return self.dll.fmi3InstantiateCoSimulation(
            name, token, None, False, True, False, False, None, 0, None, self.logger, None
        )

    def free(self, instance) -> None:
        self.fn("freeInstance")(ctypes.c_void_p(instance))


# The C types of each kind of value, per FMI version.
VALUE_TYPES = {
    2: {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Enumeration": ctypes.c_int, "Boolean": ctypes.c_int},
    3: {"Real": ctypes.c_double, "Integer": ctypes.c_int32, "Enumeration": ctypes.c_int64, "Boolean": ctypes.c_bool},
}
NAMES = {
    2: {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"},
    3: {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int64", "Boolean": "Boolean"},
}


def values_call(lib: Library, c, name: str, operation) -> int:
    kind = name[3:]
    ctype = VALUE_TYPES[lib.version][kind]
    references = operation[1]
    n = ctypes.c_size_t(len(references))
    vr = (ctypes.c_uint * max(1, len(references)))(*references)
    function = getattr(lib.dll, f"fmi{lib.version}{name[:3].capitalize()}{NAMES[lib.version][kind]}")
    if name.startswith("set"):
        values = operation[2][: len(references)]
        array = (ctype * max(1, len(values)))(*[v if ctype is ctypes.c_double else int(v) for v in values])
    else:
        array = (ctype * max(1, len(references)))()
    return function(c, vr, n, array) if lib.version == 2 else function(c, vr, n, array, n)


def time_now(lib: Library, c) -> float:
    """The FMU's time: FMI 2's last successful time, FMI 3's variable `time` (value reference 0)."""
    value = ctypes.c_double()
    if lib.version == 2:
        lib.dll.fmi2GetRealStatus(c, 2, ctypes.byref(value))  # fmi2LastSuccessfulTime
    else:
        lib.dll.fmi3GetFloat64(c, (ctypes.c_uint * 1)(0), ctypes.c_size_t(1), ctypes.byref(value), ctypes.c_size_t(1))
    return value.value


def call(lib: Library, instance, operation) -> int:
    """One operation: returns the status."""
    name = operation[0]
    c = ctypes.c_void_p(instance)
    d = ctypes.c_double
    v2 = lib.version == 2
    if name[:3] in ("set", "get") and name[3:] in ("Real", "Integer", "Enumeration", "Boolean"):
        return values_call(lib, c, name, operation)
    if name in ("setupExperiment", "enterInitializationMode"):
        _, tolerance_defined, tolerance, start, stop_defined, stop = operation
        if v2 and name == "setupExperiment":
            return lib.dll.fmi2SetupExperiment(
                c, int(tolerance_defined), d(tolerance), d(start), int(stop_defined), d(stop)
            )
        if v2:
            return lib.dll.fmi2EnterInitializationMode(c)
        return lib.dll.fmi3EnterInitializationMode(c, tolerance_defined, tolerance, start, stop_defined, stop)
    if name in ("exitInitializationMode", "reset", "terminate", "enterEventMode", "enterContinuousTimeMode"):
        return lib.fn(name)(c)
    if name == "doStep":
        current = time_now(lib, c) if operation[1] == "now" else operation[1]
        if v2:
            return lib.dll.fmi2DoStep(c, current, operation[2], 1)
        flags = [ctypes.c_bool() for _ in range(3)]
        last = ctypes.c_double()
        return lib.dll.fmi3DoStep(c, current, operation[2], True, *map(ctypes.byref, flags), ctypes.byref(last))
    if name == "state":
        return state_round_trip(lib, c)
    if name == "foreignState":  # pointers this instance did not hand out, and the state passed for its address
        bogus = (ctypes.c_char * 64)()
        state = ctypes.c_void_p()
        statuses = [
            lib.fn("setFMUstate" if v2 else "setFMUState")(c, bogus),
            lib.fn("freeFMUstate" if v2 else "freeFMUState")(c, ctypes.byref(ctypes.c_void_p(12345))),
        ]
        if lib.fn("getFMUstate" if v2 else "getFMUState")(c, ctypes.byref(state)) == 0:
            statuses.append(lib.fn("freeFMUstate" if v2 else "freeFMUState")(c, state))  # fmusim 0.0.39's mistake
        lib.calls += len(statuses)
        return max(statuses)
    if name == "null":  # NULL arrays with a non-zero count, NULL out-pointers
        get_real = lib.fn("getReal" if v2 else "getFloat64")
        statuses = [
            get_real(c, None, ctypes.c_size_t(3), None)
            if v2
            else get_real(c, None, ctypes.c_size_t(3), None, ctypes.c_size_t(3)),
            lib.fn("getFMUstate" if v2 else "getFMUState")(c, None),
            lib.fn("getContinuousStates")(c, None, ctypes.c_size_t(5)),
            lib.fn("completedIntegratorStep")(c, 1, None, None),
            lib.dll.fmi2GetStatus(c, 0, None) if v2 else lib.dll.fmi3GetNumberOfContinuousStates(c, None),
        ]
        lib.calls += len(statuses) - 1
        return max(statuses)
    if name == "updateDiscreteStates":
        if v2:
            info = (ctypes.c_int * 8)()
            return lib.dll.fmi2NewDiscreteStates(c, info)
        flags = [ctypes.c_bool() for _ in range(5)]
        next_time = ctypes.c_double()
        return lib.dll.fmi3UpdateDiscreteStates(c, *map(ctypes.byref, flags), ctypes.byref(next_time))
    if name == "setTime":
        return lib.fn("setTime")(c, d(operation[1]))
    if name == "setStates":
        x = (ctypes.c_double * 8)(*[operation[2]] * 8)
        return lib.fn("setContinuousStates")(c, x, ctypes.c_size_t(operation[1]))
    if name == "getDerivatives":
        dx = (ctypes.c_double * 8)()
        return lib.fn("getDerivatives" if v2 else "getContinuousStateDerivatives")(c, dx, ctypes.c_size_t(operation[1]))
    if name == "completedIntegratorStep":
        flags = (ctypes.c_int * 2)() if v2 else (ctypes.c_bool * 2)()
        return lib.fn(name)(c, 1, ctypes.byref(flags, 0), ctypes.byref(flags, ctypes.sizeof(flags) // 2))
    raise AssertionError(name)


def state_round_trip(lib: Library, c) -> int:
    """Get, serialize, deserialize, set and free FMU states."""
    suffix = "FMUstate" if lib.version == 2 else "FMUState"
    state, copy = ctypes.c_void_p(), ctypes.c_void_p()
    status = lib.fn("get" + suffix)(c, ctypes.byref(state))
    if status != 0:
        return status
    size = ctypes.c_size_t()
    statuses = [lib.fn("serialized" + suffix + "Size")(c, state, ctypes.byref(size))]
    buffer = (ctypes.c_char * max(1, size.value))()
    statuses.append(lib.fn("serialize" + suffix)(c, state, buffer, size))
    statuses.append(
        lib.fn(("deSerialize" if lib.version == 2 else "deserialize") + suffix)(c, buffer, size, ctypes.byref(copy))
    )
    statuses.append(lib.fn("set" + suffix)(c, copy if copy.value else state))
    statuses.append(lib.fn("free" + suffix)(c, ctypes.byref(state)))
    statuses.append(lib.fn("free" + suffix)(c, ctypes.byref(copy)))
    lib.calls += len(statuses)
    return max(statuses)


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def library(request, tmp_path_factory):
    return Library(request.param, tmp_path_factory.mktemp(f"fuzz{request.param}"))


def test_random_call_sequences_never_crash_and_always_explain_errors(library):
    lib = library

    @settings(max_examples=600, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(st.booleans(), st.lists(OPERATION, min_size=10, max_size=60))
    def sequence(model_exchange, operations):
        instance = lib.instantiate(model_exchange)
        assert instance
        try:
            for operation in operations:
                before = len(lib.log)
                status = call(lib, instance, operation)
                lib.calls += 1
                assert status in (0, 1, 2, 3, 4), (operation, status)
                if status >= 3:
                    errors = [m for s, m in lib.log[before:] if s >= 3]
                    assert errors and all(m.strip() for m in errors), (operation, lib.log[before:])
        finally:
            lib.free(instance)

    sequence()
    print(f"fuzz FMI {lib.version}: {lib.calls} FMI calls")
    assert lib.calls >= 10_000, lib.calls


def test_bad_instantiation_is_refused_with_a_message(library):
    lib = library
    before = len(lib.log)
    assert not lib.instantiate(token=b"{wrong-guid}")
    assert "does not match" in lib.log[-1][1]
    assert not lib.instantiate(name=b"")
    assert not lib.instantiate(model_exchange=True, token=b"{wrong}")
    if lib.version == 2:
        assert not lib.dll.fmi2Instantiate(b"x", 7, lib.token, b"", ctypes.byref(lib.callbacks), 0, 0)
        assert not lib.dll.fmi2Instantiate(b"x", 1, lib.token, b"", None, 0, 0)  # nowhere to log: just NULL
        assert len(lib.log) - before == 4
        # A NULL instance is refused without a crash (there is no logger to tell).
        assert lib.dll.fmi2DoStep(None, 0.0, 0.1, 1) == 3
    else:
        assert len(lib.log) - before == 3
        assert lib.dll.fmi3InstantiateCoSimulation(
            b"x", lib.token, None, False, False, False, False, None, 0, None, None, None
        )  # FMI 3: a NULL logger is allowed
        assert lib.dll.fmi3Terminate(None) == 3


def test_a_state_freed_wrongly_is_refused_and_the_instance_frees_it(library):
    """Stock fmusim 0.0.39 passes the state where its address belongs: an error with a message,
    not a crash, and the instance frees the state with itself (the sanitizer run sees no leak)."""
    lib = library
    instance = lib.instantiate()
    c = ctypes.c_void_p(instance)
    suffix = "FMUstate" if lib.version == 2 else "FMUState"
    state = ctypes.c_void_p()
    assert lib.fn("get" + suffix)(c, ctypes.byref(state)) == 0
    assert lib.fn("free" + suffix)(c, state) == 3
    assert "not an FMU state of this instance" in lib.log[-1][1]
    lib.free(instance)
